"""Vibration against rolling noise: a Pareto front by Chebyshev scalarisation, all weights
in parallel.

Objective k: a smooth maximum (0.2 dB temperature) of ``(1 - w_k) (L_vib - L_vib,0 + R)`` and
``w_k (L_noise - L_noise,0 + R)`` [dB], ``R = 40 dB`` putting the reference point below every
design (``L_vib``: the problem's aggregated level at f_s; ``L_noise``:
:meth:`DesignProblem.noise_level`: the decay-rate proxy, or with ``--noise esd`` the rail energy
of the modulated contact force near f_pp), plus the deflection penalty.
Unlike weighted sums, the Chebyshev form also finds the points of a non-convex front (soft
pads against stiff pads is one).  One start per weight (from the baseline), projected Adam as
in :mod:`optimise.optimizer`, one compiled step for all weights.  The front is the
non-dominated subset of the best feasible design of each weight.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .problem import DesignProblem

__all__ = ["pareto_front"]

_SHIFT_DB = 40.0
_TAU_DB = 0.2


def pareto_front(problem: DesignProblem, n_points: int = 7, max_steps: int = 120, learning_rate: float = 0.05):
    """Returns a list of dicts ``{weight_noise, vibration_db, noise_db, u}`` (non-dominated, by
    vibration level) with levels in the problem's units / the noise model's (NOISE_MODELS)."""
    if n_points < 2:
        raise ValueError(f"--pareto {n_points}: need at least 2 points")
    base_track = problem.base
    vib0 = float(problem.aggregate(problem.levels(base_track)))
    noise0 = float(problem.noise_level(base_track))

    def vibration(u):
        track = problem.to_track(u)
        return problem.aggregate(problem.levels(track)), problem.deflection_ratio(track)

    def noise_of(u):
        return problem.noise_level(problem.to_track(u))

    def chebyshev(vib, noise, w):
        terms = jnp.stack([(1.0 - w) * (vib - vib0 + _SHIFT_DB), w * (noise - noise0 + _SHIFT_DB)])
        return _TAU_DB * jax.scipy.special.logsumexp(terms / _TAU_DB)

    def scalar(vib, noise, ratio, w):
        violation = jax.nn.relu(ratio - 1.0)
        return chebyshev(vib, noise, w) + 100.0 * violation**2 + 1e3 * violation

    tx = optax.adam(optax.exponential_decay(learning_rate, transition_steps=1, decay_rate=0.97, end_value=1e-3))

    # The two objectives and their gradients are compiled separately and joined by the chain
    # rule: one program holding both the vmapped parametric solver and the modulation band
    # level wedges XLA's CPU runtime (0 % CPU, never returns; seen with JAX 0.10.2 on 2 cores).
    def vibration_and_gradients(u):
        (vib, ratio), pullback = jax.vjp(vibration, u)
        one, zero = jnp.ones_like(vib), jnp.zeros_like(vib)
        return (vib, pullback((one, zero))[0]), (ratio, pullback((zero, one))[0])

    vib_step = jax.jit(jax.vmap(vibration_and_gradients))
    noise_step = jax.jit(jax.vmap(jax.value_and_grad(noise_of)))

    @jax.jit
    def update(u, state, w, vib, g_vib, nse, g_noise, ratio, g_ratio):
        d_vib, d_noise, d_ratio = jax.vmap(jax.grad(scalar, argnums=(0, 1, 2)))(vib, nse, ratio, w)
        g = d_vib[:, None] * g_vib + d_noise[:, None] * g_noise + d_ratio[:, None] * g_ratio
        updates, state = jax.vmap(tx.update)(g, state, u)
        return jnp.clip(optax.apply_updates(u, updates), 0.0, 1.0), state

    def step(u, state, w):
        (vib, g_vib), (ratio, g_ratio) = vib_step(u)
        nse, g_noise = noise_step(u)
        u, state = update(u, state, w, vib, g_vib, nse, g_noise, ratio, g_ratio)
        return u, state, vib, nse, ratio

    weights = np.linspace(0.0, 1.0, n_points)
    u = jnp.asarray(np.repeat(np.clip(problem.to_u(base_track), 0.0, 1.0)[None, :], n_points, axis=0))
    state = jax.vmap(tx.init)(u)
    best = [None] * n_points
    for _ in range(max_steps):
        u_prev = np.asarray(u)
        u, state, vib, noise, ratio = step(u, state, jnp.asarray(weights))
        vib, noise, ratio = np.asarray(vib), np.asarray(noise), np.asarray(ratio)
        for k in range(n_points):
            if ratio[k] <= 1.0:
                score = float(chebyshev(vib[k], noise[k], weights[k]))
                if best[k] is None or score < best[k][0]:
                    best[k] = (score, float(vib[k]), float(noise[k]), u_prev[k].copy())
    points = [
        {"weight_noise": float(w), "vibration_db": b[1], "noise_db": b[2], "u": b[3]} for w, b in zip(weights, best) if b is not None
    ]
    front = [p for p in points if not any(q["vibration_db"] <= p["vibration_db"] and q["noise_db"] <= p["noise_db"] and q is not p and (q["vibration_db"] < p["vibration_db"] or q["noise_db"] < p["noise_db"]) for q in points)]
    unique = []
    for p in sorted(front, key=lambda p: p["vibration_db"]):
        if not unique or abs(p["vibration_db"] - unique[-1]["vibration_db"]) > 0.01 or abs(p["noise_db"] - unique[-1]["noise_db"]) > 0.01:
            unique.append(p)
    return unique, {"vibration_db": vib0, "noise_db": noise0, "all_points": points}

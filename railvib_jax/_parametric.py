"""Parametric excitation: the wheel/rail response at the sleeper-passing frequency.

A vehicle with static load ``P`` and contact-point dynamic stiffness ``D(w) = 1/alpha_veh``
rolls at speed ``v`` over the periodically supported rail.  The rail displacement at the
contact point is ``y_v(t) = sum_m x_m exp(-i W_m t)``, ``W_m = 2 pi m v / l``, and
(Nordborg eq. 15, y upwards)

    x_m = - sum_n a_{m-n}(W_n) D(W_n) x_n  -  P a_m(0),      m, n = -N..N,

i.e. ``x = A x + b``.  The dynamic contact force on the rail at harmonic ``n`` is
``F_n = -D(W_n) x_n`` and the wheel displacement ``x_n + F_n / k_H``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_inputs, max_frequency
from ._coefficients import _coefficients_scalar, default_nodes
from ._precision import is_concrete
from ._velocity import default_kappa_nodes, moving_coefficients_scalar
from .tracks import Track

__all__ = [
    "ParametricResponse",
    "parametric_response",
    "sleeper_passing_amplitude",
    "DEFAULT_HARMONICS",
    "NEAR_SINGULAR_MARGIN",
]

#: Harmonics N (m = -N..N) kept by default: 2|x_1| differs by < 1e-6 (relative) from N = 10
#: for every track of the seed's Figs. 6-13 at f_s = 5-150 Hz (measured worst case: N = 3:
#: 3.4e-5, N = 4: 2.0e-6, N = 5: 4.3e-7; tests/test_parametric.py).
DEFAULT_HARMONICS = 5

#: ``near_singular`` is set when an eigenvalue of A lies within this distance of 1, i.e. when
#: the truncated system amplifies by more than 1/margin = 1000 (a resonance with Q > 1000,
#: far beyond any damped track: Table 1 and the figure variants stay above 0.1).
NEAR_SINGULAR_MARGIN = 1e-3

SOLVERS = ("direct", "iteration", "three-term")


class ParametricResponse(NamedTuple):
    """Result of :func:`parametric_response` (SI units).

    Attributes:
        x: complex ``x_{-N..N}`` [m], rail displacement at the contact point, index ``N + m``.
        rail_amplitude: ``2 |x_m|`` for m = 1..N [m] (peak amplitude of each harmonic).
        wheel_amplitude: ``2 |x_m + F_m / k_H|`` for m = 1..N [m].
        contact_force: complex dynamic contact force on the rail ``F_m = -D(W_m) x_m`` [N],
            m = 1..N (peak amplitude ``2 |F_m|``).
        frequencies_hz: ``m f_s`` for m = 1..N [Hz].
        spectral_radius: max |eigenvalue| of A [-] (the iteration converges iff < 1).
        singularity_margin: ``min |1 - eigenvalue of A|`` [-]; 1/margin bounds the
            amplification of the truncated system.
        near_singular: ``singularity_margin < NEAR_SINGULAR_MARGIN`` (parametric
            instability of the truncated system).
        iterations: iterations used by the ``iteration`` solver (0 otherwise).
        converged: the solver's convergence test passed (always True for ``direct`` and
            ``three-term``).
    """

    x: jax.Array
    rail_amplitude: jax.Array
    wheel_amplitude: jax.Array
    contact_force: jax.Array
    frequencies_hz: jax.Array
    spectral_radius: jax.Array
    singularity_margin: jax.Array
    near_singular: jax.Array
    iterations: jax.Array
    converged: jax.Array


def _coefficient_table(track, omegas, n_coef, low_velocity, speed, n_nodes, n_kappa):
    """a_j(W_n) for j = -n_coef..n_coef at W_n >= 0 (n = 0..N), shape (N+1, 2 n_coef + 1)."""
    if low_velocity:
        fn = functools.partial(_coefficients_scalar, track, n_max=n_coef, n_nodes=n_nodes)
    else:
        fn = functools.partial(moving_coefficients_scalar, track, speed=speed, n_max=n_coef, n_kappa=n_kappa)
    return jax.vmap(fn)(omegas)


def _solve(track, vehicle, speed, n_harmonics, solver, low_velocity, max_iterations, tolerance, n_nodes, n_kappa, diagnostics=True):
    n = n_harmonics
    l = track.sleeper_spacing
    w1 = 2.0 * jnp.pi * speed / l
    m = np.arange(-n, n + 1)
    omegas = w1 * np.arange(0, n + 1)
    table = _coefficient_table(track, omegas, 2 * n, low_velocity, speed, n_nodes, n_kappa)  # (N+1, 4N+1)
    # a_j(-W) = conj(a_-j(W)) (real-valued time signals; a_j = a_-j only in the low-velocity limit).
    full = jnp.concatenate([jnp.conj(table[:0:-1, ::-1]), table], axis=0)  # rows n = -N..N
    static = table[0]  # a_j(0), j = -2N..2N
    d = jax.vmap(vehicle.dynamic_stiffness)(w1 * m)  # D(W_n)
    # A[m, n] = -a_{m-n}(W_n) D(W_n); column index n, a index (m - n) + 2N.
    idx = (m[:, None] - m[None, :]) + 2 * n
    a_mn = full[np.broadcast_to(np.arange(2 * n + 1)[None, :], idx.shape), idx]
    amat = -a_mn * d[None, :]
    b = -vehicle.static_load * static[2 * n - n : 2 * n + n + 1]
    eye = jnp.eye(2 * n + 1, dtype=amat.dtype)
    if diagnostics:
        eig = jnp.linalg.eigvals(amat)
        spectral_radius = jnp.max(jnp.abs(eig))
        margin = jnp.min(jnp.abs(1.0 - eig))
    else:  # the eigenvalues cost more to compile and differentiate than the solve itself
        spectral_radius = margin = jnp.array(jnp.nan)
    iterations = jnp.array(0)
    converged = jnp.array(True)
    if solver == "direct":
        x = jnp.linalg.solve(eye - amat, b)
    elif solver == "iteration":
        # Nordborg: x^{k+1} = A x^k + b from x^0 = b, stopped when the update falls below
        # tolerance * |x| (a fixed-length scan, so it is reverse-differentiable).
        def step(carry, _):
            x, done, count = carry
            new = amat @ x + b
            size = jnp.linalg.norm(new)
            small = jnp.isfinite(size) & (jnp.linalg.norm(new - x) <= tolerance * size)
            x = jnp.where(done, x, new)
            count = jnp.where(done, count, count + 1)
            return (x, done | small, count), None

        (x, converged, iterations), _ = jax.lax.scan(step, (b, jnp.array(False), jnp.array(0)), None, length=max_iterations)
        converged = converged & (spectral_radius < 1.0)
    else:  # three-term closed form, seed eq. 17: x_1 = -P a_1(0) / (1 + a_0(W_1) D(W_1))
        x1 = -vehicle.static_load * static[2 * n + 1] / (1.0 + table[1, 2 * n] * d[n + 1])
        x0 = -vehicle.static_load * static[2 * n]
        x = jnp.zeros(2 * n + 1, dtype=amat.dtype).at[n].set(x0).at[n + 1].set(x1).at[n - 1].set(jnp.conj(x1))
    pos = x[n + 1 :]
    force = -d[n + 1 :] * pos
    wheel = pos + force * vehicle.contact_compliance
    return ParametricResponse(
        x=x,
        rail_amplitude=2.0 * jnp.abs(pos),
        wheel_amplitude=2.0 * jnp.abs(wheel),
        contact_force=force,
        frequencies_hz=w1 * np.arange(1, n + 1) / (2.0 * jnp.pi),
        spectral_radius=spectral_radius,
        singularity_margin=margin,
        near_singular=margin < NEAR_SINGULAR_MARGIN,
        iterations=iterations,
        converged=converged,
    )


_solve_jit = jax.jit(_solve, static_argnums=(3, 4, 5, 6, 8, 9, 10))


def parametric_amplitudes(track, vehicle, speed, n_harmonics: int = DEFAULT_HARMONICS):
    """Fast path for objectives (no input checks, no eigenvalue diagnostics): ``(rail_amplitude,
    wheel_amplitude, contact_force)`` of :func:`parametric_response`, direct solver, low velocity.
    Callers must validate their inputs (the optimiser does, in ``make_problem``)."""
    r = _solve(track, vehicle, speed, int(n_harmonics), "direct", True, 1, 1e-12, default_nodes(2 * n_harmonics), 1, False)
    return r.rail_amplitude, r.wheel_amplitude, r.contact_force


def _check_parametric(function_name, track, vehicle, speed, n_harmonics, solver, low_velocity, max_iterations, tolerance):
    if not isinstance(track, Track):
        raise TypeError(f"{function_name}: track must be a railvib_jax.Track, got {type(track).__name__}")
    if not hasattr(vehicle, "dynamic_stiffness") or not hasattr(vehicle, "static_load"):
        raise TypeError(f"{function_name}: vehicle must be a railvib_jax.vehicles model, got {type(vehicle).__name__}")
    if not isinstance(n_harmonics, (int, np.integer)) or isinstance(n_harmonics, bool) or not 1 <= n_harmonics <= 20:
        raise ValueError(f"{function_name}: n_harmonics={n_harmonics!r} must be an integer in [1, 20]")
    if solver not in SOLVERS:
        raise ValueError(f"{function_name}: solver={solver!r} is not one of {SOLVERS}")
    if not isinstance(low_velocity, bool):
        raise ValueError(f"{function_name}: low_velocity={low_velocity!r} must be True or False")
    if not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ValueError(f"{function_name}: max_iterations={max_iterations!r} must be an integer >= 1")
    if not (isinstance(tolerance, float | int) and 0 < tolerance < 1):
        raise ValueError(f"{function_name}: tolerance={tolerance!r} must be a number in (0, 1)")
    check_inputs(function_name, track, None, speed=speed)
    if is_concrete(speed):
        v = np.asarray(speed, dtype=np.float64)
        if np.any(v <= 0):
            raise ValueError(f"{function_name}: speed={v.ravel()[np.argmax(v.ravel() <= 0)]:g} m/s must be > 0")
        concrete_track = all(is_concrete(leaf) and np.ndim(leaf) == 0 for leaf in jax.tree_util.tree_leaves(track))
        if concrete_track:
            f_top = 2 * n_harmonics * float(np.max(v)) / float(track.sleeper_spacing)
            f_max = min(max_frequency(track), vehicle.max_frequency_hz())
            if f_top > f_max:
                raise ValueError(
                    f"{function_name}: speed={float(np.max(v)):g} m/s with n_harmonics={n_harmonics} needs the "
                    f"receptances up to {f_top:.6g} Hz, above the valid range {f_max:.6g} Hz "
                    "(of the track, or of the vehicle's table)"
                )


def parametric_response(
    track,
    vehicle,
    speed,
    n_harmonics: int = DEFAULT_HARMONICS,
    *,
    solver: str = "direct",
    low_velocity: bool = True,
    max_iterations: int = 200,
    tolerance: float = 1e-12,
    n_nodes: int | None = None,
    n_kappa: int | None = None,
) -> ParametricResponse:
    """Response of wheel and rail at the sleeper-passing frequency and its harmonics.

    Solves Nordborg's eq. 15, ``x = A x + b`` truncated to ``m = -N..N``.

    Args:
        track: the track.
        vehicle: a model from :mod:`railvib_jax.vehicles` (static load and contact-point
            dynamic stiffness).
        speed: train speed v [m/s], a scalar (``jax.vmap`` over speeds and tracks).
        n_harmonics: N, the highest harmonic of ``f_s = v / l`` kept (static).
        solver: ``"direct"`` (LU solve of ``(I - A) x = b``), ``"iteration"`` (the seed's
            ``x^{k+1} = A x^k + b``; converges only if the spectral radius of A is < 1,
            i.e. when every kept harmonic ``N f_s`` lies below the wheel/track resonance;
            check ``converged``) or ``"three-term"`` (seed eq. 17).
        low_velocity: use the seed's low-velocity coefficients ``a_n(w)`` (eq. 7, default)
            or the velocity-dependent ones (eq. 6; see :func:`moving_receptance_coefficients`).
        max_iterations, tolerance: for ``solver="iteration"`` (relative update norm).
        n_nodes: Gauss-Legendre nodes of the bay quadrature (default
            ``default_nodes(2 N)``).
        n_kappa: wavenumber quadrature nodes for ``low_velocity=False``.

    Returns:
        :class:`ParametricResponse`.

    Example:
        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> from railvib_jax import parametric_response, tracks, vehicles
        >>> r = parametric_response(tracks.table1(), vehicles.seed_wheel(), speed=1.0)
        >>> round(float(r.rail_amplitude[0]) * 1e6, 2)  # [um]; 2 P |a_1(0)| = 16.48 as v -> 0
        16.49
    """
    _check_parametric(
        "parametric_response", track, vehicle, speed, n_harmonics, solver, low_velocity, max_iterations, tolerance
    )
    n_nodes = default_nodes(2 * n_harmonics) if n_nodes is None else int(n_nodes)
    n_kappa = default_kappa_nodes() if n_kappa is None else int(n_kappa)
    result = _solve_jit(
        track, vehicle, speed, int(n_harmonics), solver, low_velocity, int(max_iterations), float(tolerance), n_nodes, n_kappa
    )
    if solver == "iteration" and is_concrete(result.converged) and not bool(np.all(result.converged)):
        raise ValueError(
            f"parametric_response: the iteration did not converge (spectral radius of A = "
            f"{float(np.max(result.spectral_radius)):.3g}; it must be < 1, i.e. every harmonic below the "
            "wheel/track resonance): use solver='direct'"
        )
    return result


def sleeper_passing_amplitude(track, vehicle, speed, n_harmonics: int = DEFAULT_HARMONICS):
    """``2 |x_1|`` [m]: peak rail (= wheel, for a rigid contact) displacement at f_s = v/l."""
    return parametric_response(track, vehicle, speed, n_harmonics).rail_amplitude[0]

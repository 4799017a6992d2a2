"""Dynamic force into the ballast at the sleeper-passing frequency (from the support forces).

While the wheel rolls at ``x = vt`` with contact forces ``F_n e^{-i W_n t}`` on the rail
(``F_0 = -P``, ``F_n = -D(W_n) x_n``), the total force that all sleepers pass to the ballast
is periodic with ``T = l/v`` (shifting t by T maps sleeper j onto j + 1).  With the moving-load
response at a fixed point, ``Y(x0, w) = G^_w((W_n - w)/v; x0) / (2 pi v)``, the shift rule
``G^(kappa; x0 + jl) = e^{-i kappa j l} G^(kappa; x0)`` and Poisson's sum over the sleepers,

    sum_j y(j l, t) = (1/l) sum_n F_n sum_p G^_{W_p}(k_{n-p}; 0) e^{-i W_p t},

so the ballast force at harmonic p is

    B_p = T(W_p) / (l alpha_s(W_p)) * sum_n F_n G^_{W_p}(k_{n-p}; 0),
    T(w) = k* / (k* - m_s w^2),                                             (T13)

``T`` being the sleeper's force transmissibility (bed force / pad force; the same for the
beam, rigid and mass models, since the bending and roll terms integrate to zero over a
free-free sleeper).  The transforms at the bay harmonics come from the lattice identity (T13a,
:func:`railvib_jax._velocity.support_harmonic_transforms`): one lattice sum per frequency.
Static check (tested): ``B_0 = -P`` from the static load alone, because
``G^_0(k_m; 0) / (l alpha_s(0)) = delta_m0`` is the equilibrium of the support reactions.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks
from ._parametric import (
    DEFAULT_HARMONICS,
    ParametricResponse,
    check_parametric,
    solve,
    traced_checks,
    train_offset_classes,
)
from ._supports import sleeper_transmissibility, support_receptance_scalar
from ._velocity import support_harmonic_transforms
from .trains import Train

__all__ = ["ballast_force", "ballast_force_harmonics"]


def ballast_force_harmonics(
    track,
    vehicle,
    speed,
    n_harmonics: int = DEFAULT_HARMONICS,
    p_max: int = 1,
    harmonics=None,
    x=None,
    per_wheel: bool = False,
    offset_classes=None,
):
    """``B_p`` for p = 0..p_max (or for the given ``harmonics``) [N] (complex; pure,
    jit/vmap/grad-able, no eager checks).

    For a :class:`railvib_jax.trains.Train` the sum runs over every wheel (T18): wheel j at
    ``vt - p_j`` is wheel 0 delayed by ``p_j / v``, so its forces enter with
    ``exp(i (k_p - k_n) p_j)``; one wheel is the row ``p = 0``.  ``x``: the solution of the
    parametric system (``ParametricResponse.x``) if already known; else it is solved here.
    ``per_wheel``: each wheel's term (harmonics, W) instead of their sum.  ``offset_classes``
    (static): :func:`railvib_jax._parametric.train_offset_classes` of the train, taken where its
    positions were concrete (by default from ``vehicle`` here, None once they are traced), so that
    the solve computes each distinct wheel offset once."""
    n = n_harmonics
    harmonics = tuple(range(p_max + 1)) if harmonics is None else tuple(harmonics)
    if x is None:
        classes = train_offset_classes(vehicle) if offset_classes is None else offset_classes
        x = solve(track, vehicle, speed, n, offset_classes=classes).x
    else:  # the run-time checks solve() makes
        speed = traced_checks(track, vehicle, speed, n)
    l = track.sleeper_spacing
    w1 = 2.0 * jnp.pi * speed / l
    m = np.arange(-n, n + 1)
    if isinstance(vehicle, Train):
        d = jax.vmap(vehicle.dynamic_stiffness, out_axes=1)(w1 * m)  # (W, 2N+1)
        load, p = vehicle.static_load, jnp.asarray(vehicle.positions, dtype=jnp.float64)
    else:
        d = jax.vmap(vehicle.dynamic_stiffness)(w1 * m)[None]
        x, load, p = x[None], jnp.asarray(vehicle.static_load)[None], jnp.zeros(1)
    forces = (-d * x).at[:, n].set(-load + 0j)  # F^(j)_n, F^(j)_0 = -P_j
    k_n = 2.0 * jnp.pi * m / l

    def harmonic(q):
        omega = w1 * q
        g_hat = support_harmonic_transforms(track, omega, m - q)  # G^(k_(n-q); 0), n = -N..N
        delay = jnp.exp(1j * (2.0 * jnp.pi * q / l - k_n)[None, :] * p[:, None])  # e^{i (k_q - k_n) p_j}
        terms = jnp.sum(forces * delay * g_hat[None, :], axis=1)  # (W,)
        terms = sleeper_transmissibility(track, omega) / (l * support_receptance_scalar(track, omega)) * terms
        return terms if per_wheel else jnp.sum(terms)

    # One copy of the harmonic's kernel, batched over the harmonics (a smaller program than one per harmonic).
    return jax.vmap(harmonic)(jnp.asarray(harmonics, dtype=jnp.float64))


@functools.partial(jax.jit, static_argnames=("n_harmonics", "per_wheel", "offset_classes"))
def _ballast_force(track, vehicle, speed, n_harmonics, x, per_wheel=False, offset_classes=None):
    return ballast_force_harmonics(
        track, vehicle, speed, n_harmonics, harmonics=(1,), x=x, per_wheel=per_wheel, offset_classes=offset_classes
    )[0]  # B_1 only


@_checks.public
def ballast_force(
    track,
    vehicle,
    speed,
    *,
    n_harmonics: int = DEFAULT_HARMONICS,
    response: ParametricResponse | None = None,
    per_wheel: bool = False,
):
    """Dynamic force into the ballast at ``f_s = v/l``, summed over all sleepers [N, complex
    amplitude ``B_1``; peak ``2|B_1|``] (docs/theory.md T13).  ``speed`` [m/s], a scalar;
    jit/vmap/grad-safe like :func:`parametric_response`.  With a
    :class:`railvib_jax.trains.Train` it is the coherent sum over all wheels and sleepers
    (T18): the axles' contributions add or cancel with the phase ``k_1 p_j`` of each wheel.

    Valid range: ``speed`` [m/s] finite and > 0 with ``n_harmonics speed / sleeper_spacing <=
    max_frequency(track)`` (and within a tabulated vehicle's range).

    ``response`` (keyword): the :func:`parametric_response` of the same ``track``, ``vehicle``,
    ``speed`` and ``n_harmonics``, when it is computed anyway: its wheel/rail solution ``x`` is
    used instead of solving the system (eq. 15) a second time (the same numbers to rounding).
    Its shape is checked; that it belongs to these inputs is the caller's promise (inside
    ``jit`` it cannot be checked).  A response computed with ``low_velocity=False`` gives the
    ballast force of the velocity-dependent solution.

    ``per_wheel`` (keyword): for a Train, each wheel's term (W,) [N] instead of their sum, with
    its phase ``k_1 p_j``: the sum is the coherent ballast force; weighted by the coherence of
    the wheels' position errors (:func:`railvib_jax.expected_energy`) they give the expected
    energy over a fleet's geometry (T28).
    """
    check_parametric("ballast_force", track, vehicle, speed, n_harmonics)
    x = None
    if response is not None:
        if not isinstance(response, ParametricResponse):
            raise TypeError(
                f"ballast_force: response must be the ParametricResponse of parametric_response(...), got {type(response).__name__}"
            )
        x = response.x
        shape = ((vehicle.n_wheels,) if isinstance(vehicle, Train) else ()) + (2 * int(n_harmonics) + 1,)
        if np.shape(x) != shape:
            raise _checks.InputError(
                "ballast_force",
                "response.x",
                f"has shape {np.shape(x)}, but n_harmonics={int(n_harmonics)} with this vehicle needs "
                f"{shape}: pass the parametric_response of the same vehicle and n_harmonics",
                separator=" ",
            )
    per_wheel = _checks.boolean("ballast_force", "per_wheel", per_wheel)
    # The offset classes while the positions are concrete (the train is traced inside the jit).
    return _ballast_force(
        track,
        vehicle,
        speed,
        int(n_harmonics),
        x,
        per_wheel and isinstance(vehicle, Train),
        train_offset_classes(vehicle) if x is None else None,
    )

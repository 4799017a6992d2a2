"""Free bending waves of the periodic rail as seen by a moving load: wavenumber, phase speed,
critical speed (seed 2.1.2; docs/theory.md section 9).

A harmonic force ``exp(-i w0 t)`` moving at ``v`` excites at a fixed point the frequencies where
``w0 - w = +-v kappa_B(w)``, i.e. ``f = f0 (1 -+ v / c_B)^-1`` with the phase speed
``c_B = w / kappa_B`` of the least-decaying Floquet wave (its phase per bay ``Im gamma`` unfolded
onto the space harmonic nearest the free rail's wavenumber ``(m w^2 / EI)^(1/4)``).  The
critical speed is the least ``c_B`` over the frequencies where that wave propagates.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _green, _inputs, _rail, tracks
from ._inputs import traced_frequency

__all__ = ["bending_wavenumber", "bending_wave_speed", "CriticalSpeed", "critical_speed", "PROPAGATION_RATIO"]

#: A wave "propagates" when its attenuation per bay is below this fraction of its phase per bay,
#: ``-Re gamma < 0.1 kappa_B l``: it decays by less than a factor ``e`` over ten radians of
#: phase (5.5 dB per wavelength).  Below the track's cut-on the decaying static bowl has
#: ``-Re gamma`` about ``kappa_B l``.
PROPAGATION_RATIO = 0.1


def _wavenumber_scalar(track, w):
    gamma = _green.bay_operators(track, w).waves.gamma[0]
    l = track.sleeper_spacing
    theta = jnp.abs(gamma.imag)  # phase per bay in [0, pi]
    k_free = _rail.free_wavenumber(track, w)
    m0 = jnp.floor(k_free * l / (2.0 * np.pi))
    cands = 2.0 * np.pi * jnp.stack([m0, m0 + 1.0, m0]) + jnp.stack([theta, -theta, -theta])
    cands = jnp.where(cands >= 0.0, cands, jnp.inf)
    kl = cands[jnp.argmin(jnp.abs(cands - k_free * l))]
    return kl / l, -gamma.real


@jax.jit
def _bending_wavenumber(track, omega):
    omega = traced_frequency("bending_wavenumber", track, omega)
    return jnp.vectorize(functools.partial(_wavenumber_scalar, track))(omega)


@_checks.public
def bending_wavenumber(track, omega):
    """Real wavenumber ``kappa_B`` [rad/m] of the least-decaying free wave and its attenuation
    per bay ``-Re gamma`` [Np].

    ``kappa_B`` is the phase per bay ``Im gamma`` unfolded onto the space harmonic nearest the
    free rail's ``(m w^2 / EI)^(1/4)`` (docs/theory.md section 9).

    Args:
        track: the track.
        omega: angular frequency [rad/s], any shape, within the validated range.

    Returns:
        ``(kappa_B, attenuation)``: two float64 arrays of the shape of ``omega`` [rad/m, Np].
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        tracks.check_track("bending_wavenumber", track)
        _inputs.check_frequency("bending_wavenumber", track, omega)
    track = tracks.traced_track("bending_wavenumber", track)
    return _bending_wavenumber(track, omega)


@jax.jit
def _bending_wave_speed(track, omega):
    kappa, _ = _bending_wavenumber(track, omega)
    return omega / kappa


@_checks.public
def bending_wave_speed(track, omega):
    """Phase speed ``c_B = omega / kappa_B`` [m/s] of the least-decaying free wave
    (:func:`bending_wavenumber`) at ``omega`` [rad/s] (any shape, ``!= 0``): the Doppler peaks
    of a moving harmonic force lie near ``f0 (1 -+ v / c_B)^-1`` (seed 2.1.2).

    Valid range: ``omega`` [rad/s] real, finite, ``!= 0``, ``|omega| <= 2 pi
    max_frequency(track)`` (the rail wavenumber ``|k| l <= 12``; 13.5 kHz for Table 1).
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        tracks.check_track("bending_wave_speed", track)
        _inputs.check_frequency("bending_wave_speed", track, omega)
        w = _checks.real("bending_wave_speed", "omega", omega, "rad/s")
        if w is not None and np.any(w == 0):
            raise _checks.InputError(
                "bending_wave_speed", "omega", "0 rad/s has no phase speed: omega must be != 0", separator="="
            )
    track = tracks.traced_track("bending_wave_speed", track)
    omega = _checks.traced(
        omega, jnp.all(jnp.asarray(omega) != 0), "bending_wave_speed: omega must be != 0 (no phase speed at 0 rad/s)"
    )
    return _bending_wave_speed(track, omega)


class CriticalSpeed(NamedTuple):
    """The least phase speed of a propagating free wave and where it occurs.

    Attributes:
        speed: critical speed [m/s] (float64 JAX scalar).
        frequency_hz: frequency [Hz] at which it occurs (float64 JAX scalar).
    """

    speed: jax.Array
    frequency_hz: jax.Array


@functools.partial(jax.jit, static_argnames=("n_frequencies",))
def _critical_speed(track, n_frequencies):
    log_top = jnp.log(_inputs.frequency_limit(track))
    f = jnp.exp(log_top * jnp.linspace(0.0, 1.0, n_frequencies))  # 1 Hz .. max_frequency, log-spaced
    omega = 2.0 * np.pi * f
    kappa, attenuation = jax.vmap(functools.partial(_wavenumber_scalar, track))(omega)
    propagating = (attenuation < PROPAGATION_RATIO * kappa * track.sleeper_spacing) & (kappa > 0)
    safe_kappa = jnp.where(propagating, kappa, 1.0)  # double where: finite gradients everywhere
    speed = jnp.where(propagating, omega / safe_kappa, jnp.inf)
    i = jnp.argmin(speed)
    return CriticalSpeed(speed[i], f[i])


@_checks.public
def critical_speed(track, *, n_frequencies: int = 4000) -> CriticalSpeed:
    """Critical speed [m/s] of the track and the frequency [Hz] where it occurs (seed 2.1.2;
    docs/theory.md section 9).

    The least phase speed :func:`bending_wave_speed` of a propagating free wave (attenuation per
    bay below :data:`PROPAGATION_RATIO` of its phase per bay) on ``n_frequencies`` log-spaced
    frequencies from 1 Hz to :func:`~railvib_jax.max_frequency`.  A load moving at this speed
    travels with a free wave and its response grows without bound but for damping.  Only the
    least-decaying Floquet wave at each frequency is considered, and only while it propagates:
    the heavily damped low branch where rail and sleepers move together on the ballast (below
    the track's cut-on, attenuation about its phase per bay) has lower phase speeds but is
    excluded by :data:`PROPAGATION_RATIO`, so this is the critical speed of the rail's bending
    waves, not of the ballast-and-ground system.  Traceable:
    ``jax.jit(critical_speed)`` works, and the speed is differentiable at the fixed grid point.

    Args:
        track: the track (unbatched; ``jax.vmap`` over several).
        n_frequencies: frequency grid (keyword, static, in [16, 10^6]).

    Returns:
        :class:`CriticalSpeed` ``(speed [m/s], frequency_hz [Hz])`` of JAX scalars.

    Example:
        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> import railvib_jax as rv
        >>> v, f = rv.critical_speed(rv.tracks.table1())
        >>> round(float(v)), round(float(f))  # Table 1: reached near the pinned-pinned frequency
        (1203, 930)
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        tracks.check_track("critical_speed", track)
        n_frequencies = _checks.integer("critical_speed", "n_frequencies", n_frequencies, 16, 10**6)
    track = tracks.traced_track("critical_speed", track)
    return _critical_speed(track, n_frequencies)

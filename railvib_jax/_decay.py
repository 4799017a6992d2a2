"""The EN 15461 track decay rate per one-third-octave band (docs/theory.md T27).

EN 15461:2008+A1:2010, *Railway applications - Noise emission - Characterisation of the dynamic
properties of track sections for pass by noise measurements*: the response at mid-span to a
force at each of 29 positions along the rail (6.7, Figure 2), reduced to one-third-octave band
magnitudes ``|A(x_n)|``, gives (clause 7, Formula 1; Annex A)

    DR = 10 log10(e) / sum_n |A(x_n)|^2 / |A(x_0)|^2 dx_n      [dB/m]

with ``dx_n`` the length of rail each position stands for (A.2).  ISO 3095:2013 (6.2, Figure 3)
sets its minimum for a reference track (optimise/catalogue/iso3095_min_decay.csv).

This is not the decay of a Floquet wave (:func:`railvib_jax.decay_rate`): the sum weights the
near field of the excitation, where ``|G|`` exceeds its propagating part; for a nearly free rail
(``|G(0)|^2`` twice the propagating wave's) it is twice the Floquet rate, on Table 1 1.5 to 2.6
times it in the bands 1.25-5 kHz.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _green, _inputs, _rail, tracks
from ._bands import band_rule
from ._inputs import check_inputs
from ._precision import is_concrete

__all__ = [
    "EN15461_POSITIONS_SPANS",
    "DECAY_CONSTANT_DB",
    "HALF_BAND",
    "DEFAULT_POINTS_PER_BAND",
    "en15461_weights",
    "en15461_decay_rate",
]

#: EN 15461 6.7 and Figure 2: the 29 excitation positions [sleeper spans] from the response
#: point at mid-span: quarter spans to 2.5, half spans to 4, whole spans to 8, then 10, 12, 16,
#: 20, 24, 30, 36, 42, 48, 54 and 66 (no 60).  As transcribed by the MIT-licensed package
#: phonometry (environment/sources/track_decay.py, read from BS EN 15461:2008+A1:2010) and by an
#: independent measurement script; read-only.
EN15461_POSITIONS_SPANS = np.array(
    [
        0.0,
        0.25,
        0.5,
        0.75,
        1.0,
        1.25,
        1.5,
        1.75,
        2.0,
        2.25,
        2.5,
        3.0,
        3.5,
        4.0,
        5.0,
        6.0,
        7.0,
        8.0,
        10.0,
        12.0,
        16.0,
        20.0,
        24.0,
        30.0,
        36.0,
        42.0,
        48.0,
        54.0,
        66.0,
    ]
)
EN15461_POSITIONS_SPANS.setflags(write=False)
#: ``10 log10(e)`` [dB per neper of energy]; the standard prints it rounded, 4,343 (1.3e-5 off).
DECAY_CONSTANT_DB = 10.0 / math.log(10.0)
#: Band edges ``f_c 2^(-+1/6)`` [-]: the base-2 one-third octave of the nominal centre ``f_c``.
HALF_BAND = 2.0 ** (1.0 / 6.0)
#: Gauss-Legendre points per band of the default rule (four panels of 8; see
#: :func:`en15461_decay_rate` for the measured convergence).
DEFAULT_POINTS_PER_BAND = 32

_NAME = "en15461_decay_rate"


def en15461_weights(positions):
    """``dx_n`` [m] of EN 15461 A.2 for positions ``x_0 = 0 < x_1 < ... < x_N`` [m] (last axis):
    from halfway to the position before to halfway to the one after; ``x_0`` from 0 to halfway
    to ``x_1``; ``x_N`` symmetric about itself (``x_N - x_{N-1}``).  NumPy or JAX arrays."""
    xp = jnp if isinstance(positions, jax.Array) else np
    x = xp.asarray(positions)
    mid = 0.5 * (x[..., 1:] + x[..., :-1])
    lower = xp.concatenate([x[..., :1] * 0.0, mid], axis=-1)
    upper = xp.concatenate([mid, x[..., -1:] + 0.5 * (x[..., -1:] - x[..., -2:-1])], axis=-1)
    return upper - lower


def _check_bands(track, bands_hz):
    """Eager: ``bands_hz`` [Hz] real, 0-d or 1-d, > 0, finite, upper edge within the track's range."""
    _checks.reject_low_precision(_NAME, bands_hz=bands_hz)
    arr = _checks.real(_NAME, "bands_hz", bands_hz, "Hz")
    if np.ndim(bands_hz) > 1:
        raise _checks.InputError(
            _NAME,
            "bands_hz",
            f"must be a number or a 1-d array of band centres [Hz], got shape {np.shape(bands_hz)}",
            separator=" ",
        )
    if arr is None:
        return
    if arr.size == 0:
        raise _checks.InputError(_NAME, "bands_hz", "is empty: give at least one band centre [Hz]", separator=" ")
    _checks.positive(_NAME, "bands_hz", arr, "Hz")
    if not all(is_concrete(v) and np.ndim(v) == 0 for v in jax.tree_util.tree_leaves(track)):
        return  # traced track: checked at run time
    f_max = _inputs.concrete_max_frequency(track)
    top = float(np.max(arr))
    if top * HALF_BAND > f_max:
        raise _checks.InputError(
            _NAME,
            "bands_hz",
            f"{top:g} Hz has its upper band edge {top * HALF_BAND:.6g} Hz above the validated range of "
            f"this track (railvib_jax.max_frequency = {f_max:.6g} Hz): bands_hz must be in (0, {f_max / HALF_BAND:.6g}] Hz",
            separator="=",
        )


def _check_positions(positions):
    """Eager: ``positions`` [m] real, 1-d, at least 2, starting at 0 and strictly increasing."""
    _checks.reject_low_precision(_NAME, positions=positions)
    arr = _checks.real(_NAME, "positions", positions, "m")
    if np.ndim(positions) != 1 or np.shape(positions)[0] < 2:
        raise _checks.InputError(
            _NAME,
            "positions",
            f"must be a 1-d array of at least 2 distances [m], got shape {np.shape(positions)}",
            separator=" ",
        )
    if arr is None:
        return
    if arr[0] != 0.0 or np.any(np.diff(arr) <= 0.0):
        raise _checks.InputError(
            _NAME, "positions", "must start at 0 m (the response point) and increase strictly [m]", separator=" "
        )


def _band_energy(track, omega, x0, x):
    """``|G(x0 + x_n | x0)|^2`` [m^2/N^2] at one frequency ``omega`` [rad/s], all positions
    ``x`` (N,) [m]: one set of bay operators serves every position."""
    ops = _green.bay_operators(track, omega)
    g = jax.vmap(lambda xn: _green.green_from_operators(ops, track.sleeper_spacing, x0 + xn, x0))(x)
    return g.real**2 + g.imag**2  # |g|^2, smooth for the gradient where g = 0


def _peak_frequencies(track):
    """The pinned-pinned frequencies [Hz] (3,): flexural waves of wavenumber ``n pi / l``,
    ``n = 1, 2, 3`` (``|k| l <= 12`` admits no more), where the lightly damped rail has
    resonance peaks only the rail loss factor widens (nodes at every support)."""
    n = jnp.arange(1.0, 4.0)
    return _rail.flexural_frequency(track, n * jnp.pi / track.sleeper_spacing) / (2.0 * jnp.pi)


def _band_nodes(track, lo, hi, nodes, weights):
    """Frequencies [Hz] (B, P) and weights (B, P) for the band mean ``(1/(hi - lo)) int g df``.

    ``f = c + s sinh(u)``, ``u`` linear in the Gauss-Legendre variable (sinh transformation):
    it turns a peak ``1/((f - c)^2 + s^2)`` into ``1/(s cosh u)``, smooth, so the rule converges
    as on a smooth integrand.  ``c`` is the pinned-pinned frequency nearest the band, clipped into
    it, and ``s`` combines the peak's half width ``eta_r f_pp / 2`` (half power of ``|G|^2``;
    ``eta_r`` at least 1e-3) with its distance outside the band: for a peak far from the band
    ``s`` exceeds the band width and the map is nearly linear (plain Gauss-Legendre)."""
    peaks = _peak_frequencies(track)[None, :]  # (1, 3)
    half = 0.5 * jnp.maximum(track.rail_loss_factor, 1e-3) * peaks
    c = jnp.clip(peaks, lo[:, None], hi[:, None])  # (B, 3)
    scale = jnp.sqrt(half**2 + (peaks - c) ** 2)
    j = jnp.argmin(scale / (hi - lo)[:, None], axis=1)[:, None]
    c, scale = (jnp.take_along_axis(a, j, axis=1) for a in (c, scale))  # (B, 1)
    u_lo, u_hi = jnp.arcsinh((lo[:, None] - c) / scale), jnp.arcsinh((hi[:, None] - c) / scale)
    u = u_lo + (u_hi - u_lo) * nodes[None, :]
    f = c + scale * jnp.sinh(u)
    w = weights[None, :] * scale * jnp.cosh(u) * (u_hi - u_lo) / (hi - lo)[:, None]
    return f, w


@functools.partial(jax.jit, static_argnames=("in_spans",))
def _en15461(track, bands, offsets, nodes, weights, in_spans):
    l = track.sleeper_spacing
    x = offsets * l if in_spans else offsets  # positions from the response point [m]
    x0 = 0.5 * l  # mid-span (6.7)
    dx = en15461_weights(x)
    b = bands.reshape(-1)
    f, w = _band_nodes(track, b / HALF_BAND, b * HALF_BAND, nodes, weights)  # (B, P) [Hz], (B, P)
    e = jax.vmap(lambda om: _band_energy(track, om, x0, x))(2.0 * jnp.pi * f.reshape(-1))
    mean = jnp.einsum("bpn,bp->bn", e.reshape(f.shape + x.shape), w)  # band mean of |G|^2 over f
    ratio = mean / mean[:, :1]
    return (DECAY_CONSTANT_DB / (ratio @ dx)).reshape(bands.shape)


@_checks.public
def en15461_decay_rate(track, bands_hz, *, points_per_band: int = DEFAULT_POINTS_PER_BAND, positions=None):
    """Track decay rate [dB/m] per one-third-octave band as EN 15461 estimates it.

    Valid range: ``bands_hz`` [Hz] > 0 with the upper band edge ``bands_hz 2^(1/6)`` within
    ``max_frequency(track)``; ``points_per_band`` 1..8 or a multiple of 8.

    ``DR = 10 log10(e) / sum_n (<|G(x_0 + x_n|x_0)|^2> / <|G(x_0|x_0)|^2>) dx_n`` (EN
    15461:2008+A1:2010 clause 7, Formula 1, Annex A), response point ``x_0`` at mid-span (6.7),
    positions ``x_n`` those of 6.7 / Figure 2 (:data:`EN15461_POSITIONS_SPANS` times the sleeper
    spacing), ``dx_n`` as A.2 (:func:`en15461_weights`); by reciprocity the force and response
    points may be swapped, and receptance, mobility and accelerance give the same ratio.
    ``<.>`` is the band's energy mean over frequency, ``(1/(f_2 - f_1)) int |G|^2 df`` on the
    base-2 band ``f_c 2^(-+1/6)`` (the narrow-band responses reduced to band magnitudes):
    Gauss-Legendre (panels of 8 beyond 8 points) in a sinh-graded frequency that resolves the
    pinned-pinned peaks, only the rail loss factor wide.  Measured, bands 100-5000 Hz against
    256 points: Table 1 within 1e-4 at 32 points (7e-4 at 16); UIC 60 on 1000 MN/m pads within
    2.4e-3 at 32 (1.4e-2 at 16, in the 4 kHz band, whose second stop band's upper edge is left
    to the plain rule).

    Not the Floquet-wave decay :func:`railvib_jax.decay_rate`: the near field of the
    excitation adds to ``|G(x_0|x_0)|``, and the estimate exceeds the Floquet rate (twice it for
    a nearly free rail, 1.5 to 2.6 times on Table 1 at 1.25-5 kHz; docs/theory.md T27).

    Args:
        track: the track.
        bands_hz: nominal band centres ``f_c`` [Hz], a number or a 1-d array.
        points_per_band: frequencies per band (1..8, or a multiple of 8).
        positions: distances [m] from the response point, 1-d, ``0`` first, strictly
            increasing; default the standard's 29 positions.

    Returns:
        float64 array of ``bands_hz``'s shape [dB/m].
    """
    check_inputs(_NAME, track)
    _check_bands(track, bands_hz)
    nodes, weights = band_rule(points_per_band, _NAME)
    if positions is not None:
        _check_positions(positions)
    track = tracks.traced_track(_NAME, track)
    bands = jnp.asarray(bands_hz, dtype=jnp.float64)
    if not is_concrete(bands) or not is_concrete(track.rail_bending_stiffness):
        ok = jnp.all(bands > 0) & jnp.all(bands * HALF_BAND <= _inputs.frequency_limit(track))  # False for NaN
        bands = _checks.traced(
            bands,
            ok,
            f"{_NAME}: bands_hz is not finite and > 0 or has its upper band edge "
            "bands_hz 2^(1/6) above the validated range of the track (railvib_jax.max_frequency)",
        )
    if positions is None:
        offsets, in_spans = jnp.asarray(EN15461_POSITIONS_SPANS), True
    else:
        offsets, in_spans = jnp.asarray(positions, dtype=jnp.float64), False
        if not is_concrete(offsets):
            ok = (offsets[0] == 0.0) & jnp.all(jnp.diff(offsets) > 0.0)
            offsets = _checks.traced(
                offsets, ok, f"{_NAME}: positions must be finite, start at 0 m and increase strictly [m]"
            )
    return _en15461(track, bands, offsets, jnp.asarray(nodes), jnp.asarray(weights), in_spans)

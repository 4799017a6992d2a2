"""Band levels: the rail ESD and the contact-point PSDs integrated over bands of ``f0``.

Seed eqs. 24-26 (docs/theory.md section 9).  ``int S dw0`` over each band of the excitation
frequency ``f0 = w0 / 2 pi`` by composite Gauss-Legendre in ``log f0`` (panels of
:data:`PANEL_POINTS`), one point per Hz by default: the ESD has peaks about 1 Hz wide near f_pp
with stiff pads at 220 km/h.  Energies [m^2 s], mean squares [m^2, N^2] and their levels in dB
against the references below (one-sided, real signals).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _inputs, tracks
from ._batching import batched
from ._checks import traced_finite, traced_speed
from ._contact import check_contact_inputs
from ._inputs import check_roughness_range, traced_frequency, traced_roughness_range
from ._quadrature import MAX_PANELS, composite_rule
from ._spectra import check_energy_nodes, harmonic_shift, spectral_terms
from .roughness import base10_third_octaves

__all__ = [
    "ENERGY_REFERENCE",
    "DISPLACEMENT_REFERENCE",
    "FORCE_REFERENCE",
    "THIRD_OCTAVE_HALF_BAND",
    "PANEL_POINTS",
    "decibels",
    "third_octave_bands",
    "band_rule",
    "BandLevels",
    "BandLevelOptions",
    "check_band_level_inputs",
    "band_levels",
    "band_level",
]

# dB references (10 log10 of a mean square or an energy over its reference).
ENERGY_REFERENCE = 1e-18  # [m^2 s] rail energy for one passage: 1 nm^2 s
DISPLACEMENT_REFERENCE = 1e-18  # [m^2] displacement mean square: 1 nm^2
FORCE_REFERENCE = 1.0  # [N^2] force mean square: 1 N^2
#: Band edges of the base-10 third-octave bands: ``centre 10^(-+1/20)`` [-] (IEC 61260-1).
THIRD_OCTAVE_HALF_BAND = 10.0**0.05
#: Gauss-Legendre points per panel of the band rule.
PANEL_POINTS = 8


def decibels(value, reference):
    """``10 log10(value / reference)`` [dB]."""
    return 10.0 * jnp.log10(value / reference)


def third_octave_bands(f_low_hz, f_high_hz):
    """Edges [Hz] of the base-10 third-octave bands (centres ``10^(n/10)`` Hz) from ``f_low_hz``
    to ``f_high_hz``, both read as nominal centres; shape (bands, 2), float64 NumPy.

    Valid range: ``0 < f_low_hz <= f_high_hz`` [Hz], finite.

    The same series as :func:`railvib_jax.roughness.third_octave_wavelengths`.

    Example:
        >>> bands = third_octave_bands(100.0, 3150.0)  # 16 bands, the last centred on 10^3.5 Hz
        >>> bands.shape, round(float(np.sqrt(bands[-1, 0] * bands[-1, 1])), 1)
        ((16, 2), 3162.3)
    """
    for name, value in (("f_low_hz", f_low_hz), ("f_high_hz", f_high_hz)):
        _checks.scalar("third_octave_bands", name, value)
        _checks.positive("third_octave_bands", name, value, "Hz")
    if not float(f_low_hz) <= float(f_high_hz):
        raise _checks.InputError(
            "third_octave_bands",
            "f_low_hz",
            f"{float(f_low_hz):g} Hz must be <= f_high_hz={float(f_high_hz):g} Hz",
            separator="=",
        )
    centres = base10_third_octaves(f_low_hz, f_high_hz)
    return np.stack([centres / THIRD_OCTAVE_HALF_BAND, centres * THIRD_OCTAVE_HALF_BAND], axis=1)


def band_rule(points_per_band: int, function_name: str = "band_rule"):
    """``(nodes, weights)`` on [0, 1] with exactly ``points_per_band`` points: one Gauss-Legendre
    panel for 1..8 points, else ``points_per_band / 8`` panels of 8 (a multiple of 8 is needed;
    any other count is refused rather than rounded)."""
    p = _checks.integer(function_name, "points_per_band", points_per_band, 1, PANEL_POINTS * MAX_PANELS)
    if p <= PANEL_POINTS:
        return composite_rule(1, p)
    if p % PANEL_POINTS:
        lo = PANEL_POINTS * (p // PANEL_POINTS)
        raise _checks.InputError(
            function_name,
            "points_per_band",
            f"{p} cannot be split into Gauss-Legendre panels of {PANEL_POINTS}: "
            f"give 1..{PANEL_POINTS} or a multiple of {PANEL_POINTS} (e.g. {lo} or {lo + PANEL_POINTS})",
            separator="=",
        )
    return composite_rule(p // PANEL_POINTS, PANEL_POINTS)


class BandLevels(NamedTuple):
    """Integrals over frequency bands of the excitation frequency ``f0`` and their levels.

    Attributes:
        band_edges_hz: (bands, 2) lower and upper band edges [Hz].
        rail_energy: rail energy at ``x0`` for one wheel passage [m^2 s] (ESD integrated).
        rail_energy_db: ``10 log10(rail_energy / ENERGY_REFERENCE)`` [dB re 1 nm^2 s].
        contact_rail: rail contact-point mean square [m^2]; ``_db`` re 1 nm^2.
        contact_wheel: wheel mean square [m^2]; ``_db`` re 1 nm^2.
        contact_force: contact-force mean square [N^2]; ``_db`` re 1 N^2.
    """

    band_edges_hz: jax.Array
    rail_energy: jax.Array
    rail_energy_db: jax.Array
    contact_rail: jax.Array
    contact_rail_db: jax.Array
    contact_wheel: jax.Array
    contact_wheel_db: jax.Array
    contact_force: jax.Array
    contact_force_db: jax.Array


class BandLevelOptions(NamedTuple):
    """The resolved inputs of :func:`band_levels` (from :func:`check_band_level_inputs`)."""

    bands_hz: np.ndarray  # (bands, 2) [Hz]
    n_max: int
    n_panels: int
    n_nodes: int
    points_per_band: int
    doppler: bool = False


def check_band_level_inputs(
    track,
    vehicle,
    roughness,
    x0,
    speed,
    bands_hz=None,
    *,
    n_max=None,
    n_panels=None,
    n_nodes=None,
    points_per_band=None,
    doppler=False,
    function_name: str = "band_levels",
) -> BandLevelOptions:
    """The eager checks of :func:`band_levels` and :func:`band_level`, without any computation.

    Valid range: as :func:`band_levels` (these are its checks).

    Raises ``ValueError``/``TypeError`` (messages prefixed by ``function_name``) for what is
    wrong with the inputs as far as they are concrete (traced values are checked at run time by
    the kernel); call it before an optimisation with the bounds of the design space.

    Args: as :func:`band_levels`; ``bands_hz`` may be one band ``(lo, hi)`` or ``(bands, 2)``.

    Returns:
        :class:`BandLevelOptions` with the defaults resolved.
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        name = function_name
        bands = third_octave_bands(100.0, 3150.0) if bands_hz is None else bands_hz
        try:
            bands = np.asarray(bands)
        except (TypeError, jax.errors.ConcretizationTypeError):  # traced edges: the node layout needs numbers
            raise _checks.InputError(
                name, "bands_hz", "must be concrete numbers [Hz] (not traced)", separator=" "
            ) from None
        bands = _checks.real(name, "bands_hz", bands, "Hz")
        if bands.ndim == 1 and bands.shape == (2,):
            bands = bands[None, :]
        if bands.ndim != 2 or bands.shape[1] != 2 or bands.shape[0] < 1:
            raise _checks.InputError(
                name, "bands_hz", f"must have shape (bands, 2) [Hz], got {bands.shape}", separator=" "
            )
        if np.any(bands[:, 0] <= 0) or np.any(bands[:, 1] <= bands[:, 0]):
            raise _checks.InputError(name, "bands_hz", f"every band needs 0 < lower < upper [Hz], got {bands.tolist()}")
        tracks.check_track(name, track)
        if all(_checks.is_concrete(v) for v in jax.tree_util.tree_leaves(track)):
            f_max = _inputs.concrete_max_frequency(track)
            if float(bands.max()) > f_max:
                raise _checks.InputError(
                    name,
                    "bands_hz",
                    f"reach {float(bands.max()):.6g} Hz, above the validated range of this track, "
                    f"{f_max:.6g} Hz (railvib_jax.max_frequency)",
                    separator=" ",
                )
        if points_per_band is None:
            widest = float(np.max(bands[:, 1] - bands[:, 0]))
            points_per_band = max(16, PANEL_POINTS * int(np.ceil(widest / PANEL_POINTS)))  # one per Hz
        band_rule(points_per_band, name)
        doppler = _checks.boolean(name, "doppler", doppler)
        n_nodes = check_energy_nodes(name, n_nodes, doppler)
        for arg, value in (("x0", x0), ("speed", speed)):
            _checks.scalar(name, arg, value)
        omega_edges = 2 * np.pi * np.array([bands.min(), bands.max()])
        n_max, n_panels = check_contact_inputs(
            name, track, vehicle, omega_edges, speed=speed, n_max=n_max, n_panels=n_panels, x0=x0
        )
        check_roughness_range(name, roughness, omega_edges, speed)
    return BandLevelOptions(bands, n_max, n_panels, n_nodes, int(points_per_band), doppler)


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels", "n_nodes", "points_per_band", "doppler"))
def _band_levels(
    track, vehicle, roughness, x0, speed, edges_hz, n_max, n_panels, n_nodes, points_per_band, doppler=False
):
    name = "band_levels"
    u, w = band_rule(points_per_band)
    track = tracks.traced_track(name, track)
    speed = traced_speed(name, speed)
    x0 = traced_finite(name, "x0", x0, "m")
    log_lo, log_hi = jnp.log(edges_hz[:, 0]), jnp.log(edges_hz[:, 1])
    f = jnp.exp(log_lo[:, None] + (log_hi - log_lo)[:, None] * u[None, :])  # (bands, nodes) [Hz]
    jac = f * (log_hi - log_lo)[:, None] * w[None, :] * 2.0 * np.pi  # d omega0 per node [rad/s]
    omega0 = traced_frequency(
        name, track, 2.0 * np.pi * f.ravel(), name="omega0", shift=harmonic_shift(track, speed, n_max), vehicle=vehicle
    )
    omega0 = traced_roughness_range(name, roughness, omega0, speed)
    fn = lambda om: spectral_terms(track, vehicle, roughness, x0, om, speed, n_max, n_panels, n_nodes, doppler)  # noqa: E731
    terms = batched(fn, omega0)
    energy, force, rail, wheel = (jnp.sum(t.reshape(f.shape) * jac, axis=1) for t in terms)
    return BandLevels(
        edges_hz,
        energy,
        decibels(energy, ENERGY_REFERENCE),
        rail,
        decibels(rail, DISPLACEMENT_REFERENCE),
        wheel,
        decibels(wheel, DISPLACEMENT_REFERENCE),
        force,
        decibels(force, FORCE_REFERENCE),
    )


@_checks.public
def band_levels(
    track,
    vehicle,
    roughness,
    x0,
    speed,
    bands_hz=None,
    *,
    n_max: int | None = None,
    n_panels: int | None = None,
    n_nodes: int | None = None,
    points_per_band: int | None = None,
    doppler: bool = False,
) -> BandLevels:
    """Rail ESD at ``x0`` and contact-point PSDs integrated over frequency bands (seed eqs. 24-26;
    docs/theory.md section 9).

    Valid range: ``speed`` [m/s] finite and > 0; the band edges ``bands_hz`` > 0 with ``2 pi f +
    n_max 2 pi speed / sleeper_spacing <= 2 pi max_frequency(track)`` at the top edge; the
    roughness wavenumbers ``2 pi f / speed`` within ``roughness.wavenumber_range()``.

    Args:
        track, vehicle: the track and the vehicle (wheel receptance, contact spring).
        roughness: a :class:`~railvib_jax.roughness.RoughnessSpectrum`.
        x0: fixed point on the rail [m] (scalar).
        speed: [m/s] > 0 (scalar).
        bands_hz: (bands, 2) band edges [Hz] of the excitation frequency ``f0`` (concrete);
            default the third-octave bands 100 Hz - 3.15 kHz (:func:`third_octave_bands`).
        n_max: harmonics of the contact force (keyword, static; default 32).
        n_panels: panels of 16 nodes on the half bay for ``b_n`` (keyword, static; default 8).
        n_nodes: Gauss-Legendre nodes per bay interval of ``int |G|^2 dx`` (keyword, static;
            default 16); with ``doppler``, per panel of its rule (default 128; see
            :func:`~railvib_jax.passage_energy`).
        points_per_band: Gauss-Legendre points in ``log f`` per band (keyword, static; 1..8 or a
            multiple of 8).  Default: one per Hz of the widest band (at least 16).  Measured on
            800-1100 Hz (stiff pads, 220 km/h): 64 points 0.17 dB off, 128: 0.05 dB,
            256: 6e-4 dB, 512: 1e-5 dB.
        doppler: the rail energy from the exact spectrum with Doppler (eq. 23; keyword, static;
            :func:`~railvib_jax.passage_energy`, docs/theory.md T25) instead of the seed's
            low-velocity ESD (eq. 24, default).  Far costlier: for a few designs, not inside an
            optimisation loop.

    Returns:
        :class:`BandLevels`: energies [m^2 s], mean squares [m^2, N^2] and levels in dB.
        Differentiable with respect to the track, the vehicle and the spectrum, and usable under
        ``jax.jit`` and ``jax.vmap`` (the band edges and the options stay concrete).
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        opts = check_band_level_inputs(
            track,
            vehicle,
            roughness,
            x0,
            speed,
            bands_hz,
            n_max=n_max,
            n_panels=n_panels,
            n_nodes=n_nodes,
            points_per_band=points_per_band,
            doppler=doppler,
            function_name="band_levels",
        )
    return _band_levels(
        track,
        vehicle,
        roughness,
        x0,
        speed,
        jnp.asarray(opts.bands_hz),
        opts.n_max,
        opts.n_panels,
        opts.n_nodes,
        opts.points_per_band,
        opts.doppler,
    )


@_checks.public
def band_level(
    track,
    vehicle,
    roughness,
    x0,
    speed,
    band_hz=(700.0, 1400.0),
    *,
    n_max: int | None = None,
    n_panels: int | None = None,
    n_nodes: int | None = None,
    points_per_band: int | None = None,
    doppler: bool = False,
):
    """A single number: the rail energy at ``x0`` for one passage over ``band_hz`` ``(lo, hi)``
    [Hz] of ``f0``, in dB re 1 nm^2 s (:func:`band_levels` with one band; same options;
    differentiable, jit- and vmap-able).  Returns a float64 JAX scalar [dB].

    Valid range: as :func:`band_levels`.
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        opts = check_band_level_inputs(
            track,
            vehicle,
            roughness,
            x0,
            speed,
            band_hz,
            n_max=n_max,
            n_panels=n_panels,
            n_nodes=n_nodes,
            points_per_band=points_per_band,
            doppler=doppler,
            function_name="band_level",
        )
        if opts.bands_hz.shape[0] != 1:
            raise _checks.InputError(
                "band_level", "band_hz", f"must be one band (lo, hi) [Hz], got shape {np.shape(band_hz)}", separator=" "
            )
    return _band_levels(
        track,
        vehicle,
        roughness,
        x0,
        speed,
        jnp.asarray(opts.bands_hz),
        opts.n_max,
        opts.n_panels,
        opts.n_nodes,
        opts.points_per_band,
        opts.doppler,
    ).rail_energy_db[0]

"""Spectra at a fixed point of the rail: moving forces with Doppler and the modulated contact force.

Seed sections 2.1.2, 2.3 and 3.3 and Appendix A2 (docs/theory.md section 9).  Spectra of complex
signals as in the seed, ``y(t) = int Y(w) exp(-i w t) dw``; ``int |y|^2 dt = 2 pi int |Y|^2 dw``.

* A unit force ``exp(-i w0 t)`` moving at ``x = v t``:
  ``Y(x0, w) = G^_w((w0 - w)/v; x0) / (2 pi v)`` [m s/N]                               (eq. 3)
* The modulated contact force of a roughness ``r0 exp(i k0 x)``, ``w0 = v k0``:
  ``Y(x0, w) = (1/(2 pi v)) sum_n b_n G^_w((w0 - w)/v - k_n; x0)`` [m s]               (eq. 23)
* Its low-velocity received energy for one passage, the seed's ESD:
  ``S_yy(x0, w0) = (1/v) sum_n |b_n|^2 int |G_{w0 - W_n}(x|x0)|^2 dx``, ``W_n = 2 pi n v / l``
  [m^2 s]                                                                               (eq. 24)
* For a roughness spectrum ``Phi(k)`` [m^3], the one-sided ESD of the real rail displacement per
  rad/s of ``w0``, ``S_yy Phi(w0/v) / v``, and the contact-point PSDs (eqs. 25-26).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _green, _inputs, _kappa_rules, tracks
from ._batching import batched
from ._checks import traced_finite, traced_speed
from ._contact import MAX_HARMONICS, check_contact_inputs, contact_scalar, contact_values
from ._energy import DEFAULT_ENERGY_NODES, energy_on_rule, green_energy_scalar
from ._inputs import check_roughness_range, traced_frequency, traced_roughness_range
from ._quadrature import MAX_NODES, composite_rule
from ._velocity import transform_scalar

__all__ = [
    "spectrum_scalar",
    "received_energy_scalar",
    "cross_energy_scalar",
    "spectral_terms",
    "doppler_energy_scalar",
    "check_energy_nodes",
    "doppler_rule",
    "DEFAULT_DOPPLER_NODES",
    "harmonic_shift",
    "moving_force_spectrum",
    "modulation_spectrum",
    "passage_energy",
    "rail_esd",
    "ContactPSD",
    "contact_psd",
]


def spectrum_scalar(track, b, omega0, speed, x0, omega):
    """``(1/(2 pi v)) sum_n b_n G^_w((w0 - w)/v - k_n; x0)`` [m s per unit of ``b``] at one output
    ``omega`` [rad/s] (eq. 23; ``b = [1]`` gives eq. 3); ``x0`` [m] any bay, ``speed`` [m/s]."""
    l = track.sleeper_spacing
    n_max = (b.shape[0] - 1) // 2
    k_n = 2.0 * np.pi * np.arange(-n_max, n_max + 1) / l
    n0, y = _green.reduce_to_bay(x0, l)
    ops = _green.bay_operators(track, omega)
    kappa = (omega0 - omega) / speed - k_n
    g_hat = jax.vmap(lambda k: transform_scalar(track, ops, k, y))(kappa) * jnp.exp(-1j * kappa * n0 * l)
    return jnp.sum(b * g_hat) / (2.0 * np.pi * speed)


def received_energy_scalar(track, b, omega0, speed, x0, n_nodes: int):
    """``(1/v) sum_n |b_n|^2 int |G_{w0 - W_n}(x|x0)|^2 dx`` (eq. 24) [m^2 s for b in N]."""
    l = track.sleeper_spacing
    n_max = (b.shape[0] - 1) // 2
    omegas = omega0 - 2.0 * np.pi * speed * np.arange(-n_max, n_max + 1) / l
    energies = jax.vmap(lambda w: green_energy_scalar(track, w, x0, n_nodes))(omegas)
    return jnp.sum(jnp.abs(b) ** 2 * energies) / speed


def cross_energy_scalar(track, vehicle, x0, omega0, speed, n_panels, n_nodes):
    """``(1/v) int |F0(x)|^2 |G_w0(x|x0)|^2 dx`` [m^2 s per m^2 of roughness]: the exact ``v -> 0``
    limit of ``2 pi int |Y|^2 dw`` of eq. 23 (docs/theory.md section 9), T14 with the weight
    ``|F0(y)|^2``, each bay interval split into ``n_panels`` panels of ``n_nodes`` nodes."""
    l = track.sleeper_spacing
    ops = _green.bay_operators(track, omega0)
    _, x0r = _green.reduce_to_bay(x0, l)

    def weight(y):
        # |F0|^2 is even about mid-bay; evaluated at the energy rule's own nodes.
        return jnp.abs(contact_values(vehicle, ops, omega0, y)[0]) ** 2

    u, w = composite_rule(n_panels, n_nodes)  # the weight peaks inside the bay near f_pp
    return energy_on_rule(track, ops, x0r, weight, u, w) / speed


#: Gauss-Legendre nodes per panel of the Doppler energy rule (docs/theory.md T25): panels per bay
#: harmonic of wavenumber ``2 pi / l`` of the output frequency's Doppler shift, split at the
#: integrand's poles (the free waves, as narrow as their decay in Np/m) with the nodes clustered
#: there.  Measured at 220 km/h, n_max = 8, mid-span, against 256 nodes: at 900 and 940 Hz 16 nodes
#: within 0.002 dB and 32 within 1e-5 dB, for 60 MN/m pads (a pass band, 0.013 Np/m) and 500 MN/m
#: alike; at 975 Hz (the stiff pads' ESD peak, f_pp (1 + v / c_B); contact stiffness x 2) 32 nodes
#: 0.04 dB and 64 within 5e-4 dB.
DEFAULT_DOPPLER_NODES = 64
#: Bay harmonics of wavenumber kept beyond the last force harmonic ``n_max`` in the Doppler
#: energy: the output frequencies span ``omega0 +- v 2 pi (n_max + DOPPLER_TAIL + 1/2) / l``.
#: Beyond, ``|G^_w(kappa)|^2`` falls like ``kappa^-8``.
DOPPLER_TAIL = 4
#: Poles of the (T25) integrand given their own breakpoint, per bay harmonic (each harmonic holds
#: two waves, +-k, of the least-decaying type; the sharp peaks are theirs).
DOPPLER_POLES = 2
#: Newton starting points per bay harmonic in the (T25) pole search (0.04 1/m apart on a 0.65 m bay).
DOPPLER_SCAN = 250


def doppler_rule(track, omega0, speed, n_max: int, n_nodes: int):
    """Nodes ``s`` [1/m] and weights, shape ``(panels, n_nodes)``, of the (T25) integral over
    ``s = (omega0 - w)/v``: the bay harmonics ``|s - k_p| <= pi/l``, ``|p| <= n_max +
    DOPPLER_TAIL``, clipped to the track's validated frequency range, split where ``w = 0``
    (the hysteretic loss jumps there) and at the poles of ``G^_{w0 - v s}(s - k_n)``, the zeros
    of the dispersion polynomial at ``w0 - v s`` (:func:`railvib_jax._kappa_rules.dispersion_zeros`,
    ``DOPPLER_POLES`` per bay harmonic, nearest ``s = 0`` first); each panel has two halves of
    ``n_nodes / 2`` Gauss-Legendre nodes, clustered at a pole by a ``sinh`` map of its width."""
    l = track.sleeper_spacing
    c = 2.0 * np.pi / l
    p = n_max + DOPPLER_TAIL
    w_top = _inputs.max_omega(track)
    s_lo, s_hi = (omega0 - w_top) / speed, (omega0 + w_top) / speed
    edges = jnp.clip(jnp.asarray(c * (np.arange(-p, p + 2) - 0.5)), s_lo, s_hi)
    jump = jnp.clip(omega0 / speed, edges[0], edges[-1])[None]
    n_poles = DOPPLER_POLES * (2 * p + 1)
    centre, width, found = _kappa_rules.dispersion_zeros(
        *jax.lax.stop_gradient((track, omega0, -speed, edges[0], edges[-1])), DOPPLER_SCAN * (2 * p + 1), n_poles
    )
    points = jnp.concatenate([edges, jump, jnp.where(found, centre, edges[-1])])
    widths = jnp.concatenate([jnp.ones(edges.shape[0] + 1), width])
    is_pole = jnp.concatenate([jnp.zeros(edges.shape[0] + 1, dtype=bool), found])
    return _kappa_rules.split_rule(points, widths, is_pole, n_nodes)


def doppler_energy_scalar(track, b, omega0, speed, x0, n_nodes: int):
    """``2 pi int |Y(x0, w)|^2 dw`` of eq. 23 [m^2 s per unit of ``b`` squared] (T25): the exact
    energy at ``x0`` of one passage of the modulated force with coefficients ``b``, Doppler
    included, ``= (1/(2 pi v)) int |sum_n b_n G^_{w0 - v s}(s - k_n; x0)|^2 ds``.  The panels
    are summed in a scan (memory of one panel's transforms)."""
    l = track.sleeper_spacing
    n_max = (b.shape[0] - 1) // 2
    k_n = 2.0 * np.pi * np.arange(-n_max, n_max + 1) / l
    nodes, weights = doppler_rule(track, omega0, speed, n_max, n_nodes)
    n0, y = _green.reduce_to_bay(x0, l)

    def power(s):
        ops = _green.bay_operators(track, omega0 - speed * s)
        kappa = s - k_n
        g_hat = jax.vmap(lambda k: transform_scalar(track, ops, k, y))(kappa) * jnp.exp(-1j * kappa * n0 * l)
        return jnp.abs(jnp.sum(b * g_hat)) ** 2

    def panel(total, sw):
        s, w = sw
        return total + jnp.sum(w * jax.vmap(power)(s)), None

    total, _ = jax.lax.scan(panel, jnp.zeros((), jnp.float64), (nodes, weights))
    return total / (2.0 * np.pi * speed)


def spectral_terms(track, vehicle, roughness, x0, omega0, speed, n_max, n_panels, n_nodes, doppler: bool = False):
    """Per rad/s of ``w0`` for the roughness spectrum, one-sided, at scalar ``omega0``: the rail
    ESD at ``x0`` [m^2 s per rad/s] (eq. 24, or with ``doppler`` the exact energy of eq. 23,
    T25) and the contact-point force [N^2 per rad/s], rail and wheel [m^2 per rad/s] PSDs
    (eqs. 25-26)."""
    coeffs = contact_scalar(track, vehicle, omega0, n_max, n_panels)
    if doppler:
        energy = doppler_energy_scalar(track, coeffs.b, omega0, speed, x0, n_nodes)
    else:
        energy = received_energy_scalar(track, coeffs.b, omega0, speed, x0, n_nodes)
    density = roughness.psd(omega0 / speed) / speed  # roughness mean square per rad/s of w0 [m^2 s]
    return (
        energy * density,
        coeffs.force_mean_square * density,
        coeffs.rail_mean_square * density,
        coeffs.wheel_mean_square * density,
    )


def harmonic_shift(track, speed, n_max):
    """``n_max W_1 = 2 pi n_max v / l`` [rad/s] for each ``speed`` [m/s]: the largest
    sleeper-passing shift of the frequencies ``w0 - W_n`` of eq. 24."""
    return 2.0 * np.pi * n_max * jnp.asarray(speed) / track.sleeper_spacing


def check_energy_nodes(function_name, n_nodes, doppler=False):
    """``n_nodes`` of the energy quadrature, checked; ``None`` gives the default of the energy
    (eq. 24's bay intervals, or with ``doppler`` the panels of T25)."""
    default = DEFAULT_DOPPLER_NODES if doppler else DEFAULT_ENERGY_NODES
    return _checks.integer(function_name, "n_nodes", default if n_nodes is None else n_nodes, 2, MAX_NODES)


# --- eq. 3 -----------------------------------------------------------------------------------


@jax.jit
def _moving_force_spectrum(track, x0, omega, omega0, speed):
    name = "moving_force_spectrum"
    speed = traced_speed(name, speed)
    omega = traced_frequency(name, track, omega)
    omega0 = traced_finite(name, "omega0", omega0, "rad/s")
    fn = lambda x, w, w0, v: spectrum_scalar(track, jnp.ones(1, jnp.complex128), w0, v, x, w)  # noqa: E731
    return batched(fn, x0, omega, omega0, speed)


@_checks.public
def moving_force_spectrum(track, x0, omega, omega0, speed):
    """Fixed-point spectrum of a unit harmonic force moving along the rail (seed eq. 3;
    docs/theory.md section 9).

    The force ``exp(-i omega0 t)`` [N] at ``x = v t`` gives at ``x0`` the displacement
    ``y(t) = int Y(x0, w) exp(-i w t) dw`` with

        Y(x0, w) = G^_w((w0 - w)/v; x0) / (2 pi v)      [m s/N]

    (:func:`~railvib_jax.receptance_transform`): Doppler-shifted peaks near
    ``f0 (1 -+ v/c_B)^-1`` (:func:`~railvib_jax.bending_wave_speed`) growing as ``v`` approaches
    :func:`~railvib_jax.critical_speed`.  As ``v -> 0``, ``2 pi int |Y|^2 dw -> green_energy(x0, w0) / v``
    (Parseval; seed A2).

    Args:
        track: the track.
        x0: fixed point [m].
        omega: output angular frequency [rad/s], within the track's validated range.
        omega0: force angular frequency [rad/s].
        speed: v [m/s] > 0.  All four broadcast.

    Returns:
        complex128 array [m s/N] of the broadcast shape.
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        name = "moving_force_spectrum"
        tracks.check_track(name, track)
        _inputs.check_positions(name, x0=x0, speed=(speed, "m/s"))
        _checks.positive(name, "speed", speed, "m/s")
        _inputs.check_frequency(name, track, omega)
        _inputs.check_frequency(name, track, omega0, name="omega0")
    track = tracks.traced_track(name, track)
    return _moving_force_spectrum(track, x0, omega, omega0, speed)


# --- eq. 23 ----------------------------------------------------------------------------------


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels"))
def _modulation_spectrum(track, vehicle, x0, omega, omega0, speed, amplitude, n_max, n_panels):
    name = "modulation_spectrum"
    speed = traced_speed(name, speed)
    omega = traced_frequency(name, track, omega)
    omega0 = traced_frequency(name, track, omega0, name="omega0", vehicle=vehicle)
    amplitude = traced_finite(name, "amplitude", amplitude, "m")
    b = amplitude * contact_scalar(track, vehicle, omega0, n_max, n_panels).b
    return batched(lambda w: spectrum_scalar(track, b, omega0, speed, x0, w), omega)


@_checks.public
def modulation_spectrum(
    track, vehicle, x0, omega, omega0, speed, amplitude=1.0, *, n_max: int | None = None, n_panels: int | None = None
):
    """Exact fixed-point spectrum with Doppler of the modulated contact force (seed eq. 23;
    docs/theory.md section 9).

    Valid range: ``speed`` [m/s] finite and > 0; ``omega`` and ``omega0`` [rad/s] real, finite,
    ``|omega| <= 2 pi max_frequency(track)`` (the rail wavenumber ``|k| l <= 12``; 13.5 kHz for
    Table 1); ``amplitude`` [m] finite.

        Y(x0, w) = (1/(2 pi v)) sum_n b_n(w0) G^_w((w0 - w)/v - k_n; x0)     [m s]

    ``y(t) = int Y exp(-i w t) dw`` is the rail displacement at ``x0`` [m] while a wheel passes
    at ``speed`` v [m/s] over a roughness ``amplitude exp(i k0 x)`` [m], ``k0 = omega0 / v``
    (seed Fig. 14: ``|Y|^2``).

    Args:
        track, vehicle: the track and the vehicle.
        x0: fixed point [m] (scalar).
        omega: output angular frequencies [rad/s] (any shape).
        omega0: excitation angular frequency [rad/s] (scalar).
        speed: [m/s] > 0 (scalar).
        amplitude: complex roughness amplitude [m] (scalar; ``jax.vmap`` for more).
        n_max, n_panels: keyword, static: as :func:`~railvib_jax.contact_force_coefficients`.

    Returns:
        complex128 array [m s] of the shape of ``omega``.
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        name = "modulation_spectrum"
        for arg, value in (("x0", x0), ("omega0", omega0), ("speed", speed), ("amplitude", amplitude)):
            _checks.scalar(name, arg, value)
        n_max, n_panels = check_contact_inputs(
            name, track, vehicle, omega0, amplitude=amplitude, n_max=n_max, n_panels=n_panels, x0=x0
        )
        _checks.reject_low_precision(name, speed=speed)
        _checks.positive(name, "speed", speed, "m/s")
        _inputs.check_frequency(name, track, omega)
    track = tracks.traced_track(name, track)
    return _modulation_spectrum(track, vehicle, x0, omega, omega0, speed, amplitude, n_max, n_panels)


# --- eq. 24 ----------------------------------------------------------------------------------


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels", "n_nodes", "cross_terms", "doppler"))
def _passage_energy(track, vehicle, x0, omega0, speed, amplitude, n_max, n_panels, n_nodes, cross_terms, doppler):
    name = "passage_energy"
    speed = traced_speed(name, speed)
    shift = None if cross_terms else harmonic_shift(track, speed, n_max)
    omega0 = traced_frequency(name, track, omega0, name="omega0", shift=shift, vehicle=vehicle)
    amplitude = traced_finite(name, "amplitude", amplitude, "m")

    def one(x, w, v, r):
        if cross_terms:
            return jnp.abs(r) ** 2 * cross_energy_scalar(track, vehicle, x, w, v, n_panels, n_nodes)
        b = contact_scalar(track, vehicle, w, n_max, n_panels).b
        if doppler:
            return jnp.abs(r) ** 2 * doppler_energy_scalar(track, b, w, v, x, n_nodes)
        return jnp.abs(r) ** 2 * received_energy_scalar(track, b, w, v, x, n_nodes)

    return batched(one, x0, omega0, speed, amplitude)


@_checks.public
def passage_energy(
    track,
    vehicle,
    x0,
    omega0,
    speed,
    amplitude=1.0,
    *,
    n_max: int | None = None,
    cross_terms: bool = False,
    doppler: bool = False,
    n_panels: int | None = None,
    n_nodes: int | None = None,
):
    """Energy ``int |y(x0, t)|^2 dt`` [m^2 s] received at ``x0`` in one wheel passage (seed eq. 24;
    docs/theory.md section 9).

    For a roughness ``amplitude exp(i k0 x)`` [m] (complex signals, as in the seed; a real
    profile ``amplitude cos(k0 x)`` gives half) met at ``omega0 = v k0`` [rad/s]:

        S_yy(x0, w0) = (1/v) sum_n |b_n(w0)|^2 int |G_{w0 - W_n}(x|x0)|^2 dx,   W_n = 2 pi n v / l.

    This is the seed's low-velocity ESD: it keeps each harmonic's frequency ``w0 - W_n`` but
    drops the cross terms between harmonics.  ``cross_terms=True`` returns instead the exact
    ``v -> 0`` limit of ``2 pi int |Y|^2 dw`` of eq. 23, ``(1/v) int |F0(x)|^2 |G_w0(x|x0)|^2 dx``
    (the two differ where ``|G(x|x0)|^2`` varies through the bay, e.g. near f_pp).

    ``doppler=True`` returns the exact energy of the spectrum with Doppler (eq. 23), at any
    speed: ``2 pi int |Y(x0, w)|^2 dw = (1/(2 pi v)) int |sum_n b_n G^_{w0 - v s}(s - k_n; x0)|^2 ds``
    (docs/theory.md T25).  Both limits above assume ``v -> 0``; near f_pp with stiff pads at
    220 km/h eq. 24 lies 17 dB above this energy.  The cost is that of ``2 n_max + 10`` panels of
    ``n_nodes`` output frequencies, each with ``2 n_max + 1`` transforms: lower ``n_max`` where ``b_n``
    decays fast (``|n| <= 8`` holds the energy at f_pp to 1 %).

    Args:
        track, vehicle: the track and the vehicle.
        x0: fixed point [m]; omega0: [rad/s]; speed: [m/s] > 0; amplitude: [m]; all broadcast.
        n_max: harmonics (keyword, static; default 32); with ``|omega0| + n_max 2 pi v / l``
            within the track's validated range.
        cross_terms, doppler: see above (keyword; at most one of them).
        n_panels: panels of the bay quadratures (keyword, static; default 8).
        n_nodes: Gauss-Legendre nodes per bay interval (per panel with ``cross_terms``) of
            ``int |G|^2 dx`` (keyword, static; default 16); with ``doppler``, per panel of the
            ``s`` rule (default 128; its peaks are as narrow as the free waves' decay: at 220 km/h
            near f_pp, within 1e-4 dB for 500 MN/m pads and 0.15 dB for 60 MN/m pads in a pass
            band, where 256 nodes give 0.03 dB; measured against 1024).

    Returns:
        float64 array [m^2 s] of the broadcast shape.
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        name = "passage_energy"
        cross_terms = _checks.boolean(name, "cross_terms", cross_terms)
        doppler = _checks.boolean(name, "doppler", doppler)
        if cross_terms and doppler:
            raise _checks.InputError(
                name, "cross_terms", "True and doppler=True are two different energies: choose one", separator="="
            )
        n_nodes = check_energy_nodes(name, n_nodes, doppler)
        if cross_terms:  # eq. 23's exact limit has no harmonics: n_max is checked, not used
            _checks.integer(name, "n_max", 0 if n_max is None else n_max, 0, MAX_HARMONICS)
            n_max = 0
        n_max, n_panels = check_contact_inputs(
            name, track, vehicle, omega0, speed=speed, amplitude=amplitude, n_max=n_max, n_panels=n_panels, x0=x0
        )
    track = tracks.traced_track(name, track)
    return _passage_energy(track, vehicle, x0, omega0, speed, amplitude, n_max, n_panels, n_nodes, cross_terms, doppler)


# --- rail ESD and contact PSDs (eqs. 24-26) --------------------------------------------------


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels", "n_nodes", "doppler"))
def _rail_esd(track, vehicle, roughness, x0, omega0, speed, n_max, n_panels, n_nodes, doppler):
    name = "rail_esd"
    speed = traced_speed(name, speed)
    omega0 = traced_frequency(
        name, track, omega0, name="omega0", shift=harmonic_shift(track, speed, n_max), vehicle=vehicle
    )
    omega0 = traced_roughness_range(name, roughness, omega0, speed)
    fn = lambda x, w, v: spectral_terms(track, vehicle, roughness, x, w, v, n_max, n_panels, n_nodes, doppler)[0]  # noqa: E731
    return batched(fn, x0, omega0, speed)


@_checks.public
def rail_esd(
    track,
    vehicle,
    roughness,
    x0,
    omega0,
    speed,
    *,
    n_max: int | None = None,
    n_panels: int | None = None,
    n_nodes: int | None = None,
    doppler: bool = False,
):
    """Energy spectral density of the rail at ``x0`` for one wheel passage [m^2 s per rad/s]
    (seed eq. 24, Fig. 15; docs/theory.md section 9).

    One-sided, real signals, with respect to the excitation frequency ``omega0``:
    ``S(w0) = passage_energy(amplitude=1) * Phi(w0/v) / v`` for the roughness spectrum ``Phi``
    [m^3]; ``int_0^inf S dw0`` is the energy of the real displacement at ``x0`` [m^2 s].

    Args:
        track, vehicle: the track and the vehicle.
        roughness: a :class:`~railvib_jax.roughness.RoughnessSpectrum`; ``omega0 / speed`` within
            its ``wavenumber_range()``.
        x0: fixed point [m]; omega0: [rad/s] > 0; speed: [m/s] > 0; all broadcast.
        n_max, n_panels, n_nodes, doppler: keyword, static: as :func:`passage_energy`
            (``doppler=True``: the exact energy of eq. 23 per rad/s of ``omega0``, T25).

    Returns:
        float64 array [m^2 s per rad/s] of the broadcast shape.
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        name = "rail_esd"
        doppler = _checks.boolean(name, "doppler", doppler)
        n_nodes = check_energy_nodes(name, n_nodes, doppler)
        n_max, n_panels = check_contact_inputs(
            name, track, vehicle, omega0, speed=speed, n_max=n_max, n_panels=n_panels, x0=x0
        )
        check_roughness_range(name, roughness, omega0, speed)
    track = tracks.traced_track(name, track)
    return _rail_esd(track, vehicle, roughness, x0, omega0, speed, n_max, n_panels, n_nodes, doppler)


class ContactPSD(NamedTuple):
    """One-sided power spectral densities at the contact point, real signals [per rad/s].

    Attributes:
        force: contact force [N^2 s/rad] (= ``sum |b_n|^2 Phi(k0) / v`` per unit roughness).
        rail: rail contact-point displacement [m^2 s/rad] (eq. 25).
        wheel: wheel displacement [m^2 s/rad] (eq. 26).
    """

    force: jax.Array
    rail: jax.Array
    wheel: jax.Array


@functools.partial(jax.jit, static_argnames=("n_panels",))
def _contact_psd(track, vehicle, roughness, omega0, speed, n_panels):
    name = "contact_psd"
    speed = traced_speed(name, speed)
    omega0 = traced_frequency(name, track, omega0, name="omega0", vehicle=vehicle)
    omega0 = traced_roughness_range(name, roughness, omega0, speed)

    def one(w, v):
        co = contact_scalar(track, vehicle, w, 0, n_panels)
        density = roughness.psd(w / v) / v
        return ContactPSD(co.force_mean_square * density, co.rail_mean_square * density, co.wheel_mean_square * density)

    return batched(one, omega0, speed)


@_checks.public
def contact_psd(track, vehicle, roughness, omega0, speed, *, n_panels: int | None = None) -> ContactPSD:
    """One-sided PSDs at the moving contact point [per rad/s of ``omega0``] (seed eqs. 25-26;
    docs/theory.md section 9).

    Valid range: ``speed`` [m/s] finite and > 0; ``omega0`` [rad/s] > 0 within the track's range
    (and a tabulated vehicle's); the roughness wavenumbers ``omega0 / speed`` within
    ``roughness.wavenumber_range()``.

    ``PSD(w0) = (bay mean square per unit roughness) * Phi(w0/v) / v``: the bay means are
    ``sum_n |c_n|^2`` (rail), ``sum_n |d_n|^2`` (wheel) and ``sum_n |b_n|^2`` (force) over all
    harmonics, evaluated by Parseval as the quadrature of ``|alpha_r F0|^2`` etc. through the bay.

    Args:
        track, vehicle, roughness: as :func:`rail_esd`.
        omega0: [rad/s] > 0; speed: [m/s] > 0; broadcast.
        n_panels: panels of 16 nodes on the half bay (keyword, static; default 8).

    Returns:
        :class:`ContactPSD` [N^2 s/rad, m^2 s/rad, m^2 s/rad].
    """
    with jax.ensure_compile_time_eval():  # eager checks, also inside an outer jit
        name = "contact_psd"
        _, n_panels = check_contact_inputs(name, track, vehicle, omega0, speed=speed, n_max=0, n_panels=n_panels)
        check_roughness_range(name, roughness, omega0, speed)
    track = tracks.traced_track(name, track)
    return _contact_psd(track, vehicle, roughness, omega0, speed, n_panels)

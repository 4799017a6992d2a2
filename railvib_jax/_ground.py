"""The roughness-excited force into the ground, in bands, and levels robust to the geometry.

**Transfer** (docs/theory.md T28).  A roughness that the leading wheel meets as
``r0 e^{-i w t}`` (wavenumber ``k = w / v``) meets wheel j, at ``x = v t - p_j``, with the delay
``p_j / v``: as ``r0 e^{i k p_j} e^{-i w t}``.  On the
bay-averaged rail (the low-velocity model of seed 3.1, every wheel pair coupled through the
bay mean ``c_0(w; p_j - p_i)`` of the transfer receptance, T15) the compressive contact
forces solve

    sum_j [c_0(w; p_j - p_i) + (alpha_w,i + 1/k_H,i) delta_ij] F_j = r0 e^{i k p_i},

and the bay mean of the force that all sleepers pass to the bed is (T13 at ``p = 0``; checked against a time-domain wheel in tests/test_ground_force_timedomain.py)

    B = -T(w) G^_w(0; 0) / (l alpha_s(w)) sum_j F_j,

``G^_w(0; 0) = int G_w(x | 0) dx``, ``T`` the sleeper's transmissibility; ``B`` has the sign of a
force on the rail (``-P`` statically, as :func:`railvib_jax.ballast_force`).  So ``B = r0
sum_j u_j e^{i k p_j}`` with per-wheel terms ``u_j``.  The modulation through the bay puts a
few per cent of the force into sidebands ``w +- n W_1``; they are left out here.

**Geometry variation** (T29).  The wheels' positions vary from train to train (the fleet) and
the laid spacing from its nominal value.  A train's level is the expected energy over the
fleet's geometry (many passages), at the worst laid spacing within its tolerance (one track is
built: :func:`laid_spacing_energy`).  The expected energy is ``E|sum_j u_j e^{i k p_j}|^2 = sum_jk u_j conj(u_k) e^{i k (p_j - p_k)} chi_jk(k)``
with the coherence ``chi_jk(k) = E[e^{i k (e_j - e_k)}]`` of the position errors ``e``.  For
positions ``p = D s`` linear in independent spacings ``s_g`` each uniform within ``+- h_g``,
``chi_jk(k) = prod_g sinc(k (D_jg - D_kg) h_g)``, ``sinc(x) = sin(x)/x``.  The wheels'
responses are held at the nominal geometry; only their phases vary (the change of the coupling
through the rail is second order).  At the sleeper-passing frequency the wavenumber is
``k_1 = 2 pi / l``; a laid spacing ``l + e`` turns wheel j by ``-2 pi p_j e / l^2``, and the level
is the largest over ``|e| <= h_l`` (averaged instead, it would add ``sinc(2 pi (p_j - p_k) h_l /
l^2)`` to ``chi``: :func:`coherence` offers both).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _coefficients, _inputs, tracks
from ._parametric import train_offset_classes
from ._precision import is_concrete
from ._supports import sleeper_transmissibility, support_receptance_scalar
from ._transfer import offset_coefficients_scalar
from ._velocity import support_harmonic_transforms
from .trains import Train, single

__all__ = [
    "GroundTransfer",
    "PositionSpread",
    "GroundForceBands",
    "ground_transfer",
    "coherence",
    "expected_energy",
    "filon",
    "laid_spacing_energy",
    "spacing_samples",
    "contact_filter",
    "ground_force_bands",
    "train_spread",
]


class GroundTransfer(NamedTuple):
    """Per metre of roughness amplitude at ``w`` (complex, SI).

    Attributes:
        contact_force: (W,) compressive contact forces ``F_j`` [N/m].
        per_wheel: (W,) ``u_j``, each wheel's part of the ballast force without its roughness
            phase ``e^{i k p_j}`` [N/m].
        ballast_force: ``B = sum_j u_j e^{i k p_j}`` [N/m], the bay mean of the total bed force.
    """

    contact_force: jax.Array
    per_wheel: jax.Array
    ballast_force: jax.Array


class PositionSpread(NamedTuple):
    """How the wheels' positions vary: ``positions = matrix @ spacings`` [m], each spacing
    uniform within ``+- half_width`` [m] of its nominal value, independently.

    Attributes:
        matrix: (W, G) how many times each spacing enters each wheel's position [-].
        half_width: (G,) the spacings' half ranges [m] (0: exact).
    """

    matrix: jax.Array
    half_width: jax.Array


def _ballast_per_rail_force(track, omega):
    """Bay mean of the total bed force per unit force on the rail moving through the bay [-]."""
    g_hat = support_harmonic_transforms(track, omega, 0.0)  # G^(0; 0)
    return (
        sleeper_transmissibility(track, omega)
        * g_hat
        / (track.sleeper_spacing * support_receptance_scalar(track, omega))
    )


def ground_transfer(track, vehicle, omega, speed) -> GroundTransfer:
    """The contact and ballast forces per metre of roughness at ``omega`` [rad/s] > 0 for wheels
    rolling at ``speed`` [m/s] (module docstring, T28).  Pure and jit/vmap/grad-able; no eager
    checks (the callers validate).  ``vehicle``: a wheel or a :class:`Train`."""
    train = vehicle if isinstance(vehicle, Train) else single(vehicle)
    p = jnp.asarray(train.positions, dtype=jnp.float64)
    w = len(train.wheels)
    d_w = jnp.stack([wh.wheel_dynamic_stiffness(omega) + 0j for wh in train.wheels])  # 1/alpha_w [N/m]
    compliance = train.contact_compliance
    if w == 1:
        c0 = _coefficients.coefficients_scalar(track, omega, 0)[0][None, None]
    else:
        offsets = p[None, :] - p[:, None]  # receiver i, source j: p_j - p_i
        c0 = jax.vmap(jax.vmap(lambda d: offset_coefficients_scalar(track, omega, d, 0)[0]))(offsets)
    # Rows scaled by D_w (finite where a mass-like wheel's 1/alpha_w -> 0).
    matrix = d_w[:, None] * c0 + jnp.diag(1.0 + d_w * compliance)
    k = omega / speed
    phase = jnp.exp(1j * k * p)
    forces = jnp.linalg.solve(matrix, d_w * phase)
    per_force = -_ballast_per_rail_force(track, omega)
    per_wheel = per_force * d_w * jnp.linalg.solve(matrix.T, jnp.ones(w, dtype=matrix.dtype))  # B = sum_j u_j phase_j
    return GroundTransfer(forces, per_wheel, per_force * jnp.sum(forces))


def coherence(
    spread: PositionSpread | None, wavenumber, positions=None, spacing=None, spacing_half_width=0.0, harmonic=1
):
    """``chi_jk`` (W, W) [-] of the wheels' position errors at ``wavenumber`` [rad/m] (T29).
    With ``spacing`` [m] (the sleeper-passing harmonic ``harmonic``, ``wavenumber = 2 pi
    harmonic / spacing``) a laid spacing within ``+- spacing_half_width`` [m] adds
    ``sinc(2 pi harmonic (p_j - p_k) h_l / l^2)`` for wheels at ``positions`` [m]."""
    out = jnp.ones(())
    if spread is not None:
        m = jnp.asarray(spread.matrix, dtype=jnp.float64)
        diff = m[:, None, :] - m[None, :, :]  # (W, W, G)
        half = jnp.asarray(spread.half_width, dtype=jnp.float64)[None, None, :]
        out = jnp.prod(jnp.sinc(wavenumber * diff * half / jnp.pi), axis=-1)
    if spacing is not None:
        p = jnp.asarray(positions, dtype=jnp.float64)
        out = out * jnp.sinc(2.0 * harmonic * (p[:, None] - p[None, :]) * spacing_half_width / spacing**2)
    return out


def expected_energy(terms, chi):
    """``E|sum_j terms_j|^2 = sum_jk terms_j conj(terms_k) chi_jk`` [terms' unit^2] (T29)."""
    return jnp.real(jnp.einsum("...j,...k,...jk->...", terms, jnp.conj(terms), chi + 0j))


def spacing_samples(positions, spacing, spacing_half_width, harmonic: int = 1, step=0.4) -> int:
    """Laid spacings sampled in ``+- spacing_half_width`` by :func:`laid_spacing_energy`: the
    phase ``2 pi q p_j e / l^2`` between the farthest wheels moves by at most ``step`` [rad]
    between samples (an error below 2 % in energy); 33 where the inputs are traced."""
    values = (positions, spacing, spacing_half_width)
    if not all(is_concrete(v) for v in values):
        return 33
    p = np.asarray(positions, dtype=np.float64)
    span = 2.0 * np.pi * harmonic * (p.max() - p.min()) * 2.0 * float(spacing_half_width) / float(spacing) ** 2
    n = int(np.ceil(span / step)) + 1
    return max(3, n + (n + 1) % 2)  # odd: the nominal spacing is a sample


def laid_spacing_energy(
    terms, positions, spacing, spacing_half_width, chi, harmonic: int = 1, n_samples: int | None = None
):
    """The largest expected energy over the fleet (``chi``, T29) of the wheel terms at the
    ``harmonic``-th sleeper-passing frequency for any laid mean spacing ``l + e``, ``|e| <=
    spacing_half_width`` [m]: one track is built and its level must hold for whatever spacing it
    was laid at, while the fleet's geometry varies from passage to passage.  A spacing error
    turns wheel j's phase by ``-2 pi q p_j e / l^2`` (first order in ``e / l``).  ``terms``
    (..., W) [N], ``chi`` (W, W); returns ``terms``' unit squared, shape (...)."""
    n = spacing_samples(positions, spacing, spacing_half_width, harmonic) if n_samples is None else n_samples
    e = jnp.linspace(-1.0, 1.0, n) * spacing_half_width
    p = jnp.asarray(positions, dtype=jnp.float64)
    turn = jnp.exp(-2j * jnp.pi * harmonic * e[:, None] * p[None, :] / spacing**2)  # (n, W)
    terms = jnp.asarray(terms)
    turn = turn.reshape((1,) * (terms.ndim - 1) + turn.shape)
    energies = expected_energy(terms[..., None, :] * turn, chi)  # (..., n)
    return jnp.max(energies, axis=-1)


def _series(theta, exact, coefficients):
    """``exact(theta)``, or its power series where ``|theta| < 1e-2`` (error < 1e-10; the
    double ``where`` keeps gradients finite at 0)."""
    small = jnp.abs(theta) < 1e-2
    safe = jnp.where(small, 1.0, theta)
    series = sum(c * (1j * theta) ** n for n, c in enumerate(coefficients))
    return jnp.where(small, series, exact(safe))


def filon(g, omega, tau):
    """``int g(w) e^{i tau w} dw`` over the nodes ``omega`` (N,) [rad/s] with ``g`` (..., N)
    linear between them and the exponential exact (Filon's idea; the trapezoid rule at
    ``tau = 0``): second order in the node spacing for the smooth ``g``, whatever ``tau h``."""
    tau = jnp.asarray(tau)
    lead = (1,) * tau.ndim
    h = jnp.diff(omega).reshape(lead + (-1,))
    start = omega[:-1].reshape(lead + (-1,))
    theta = tau[..., None] * h
    e1 = _series(theta, lambda t: (jnp.exp(1j * t) - 1.0) / (1j * t), (1.0, 1 / 2, 1 / 6, 1 / 24, 1 / 120))
    e2 = _series(
        theta,
        lambda t: jnp.exp(1j * t) / (1j * t) - (jnp.exp(1j * t) - 1.0) / (1j * t) ** 2,
        (1 / 2, 1 / 3, 1 / 8, 1 / 30, 1 / 144),
    )
    ga, gb = g[..., :-1], g[..., 1:]
    return jnp.sum(jnp.exp(1j * tau[..., None] * start) * h * (ga * e1 + (gb - ga) * e2), axis=-1)


def contact_filter(wavenumber, radius):
    """``|H(k a)|^2 = (2 J_1(k a) / (k a))^2`` [-]: a roughness averaged over a circular contact
    patch of radius ``a`` [m] (Remington 1987, JASA 81(6); Thompson, Railway Noise and
    Vibration, 2009, section 5.5).  By its power series (|x| <= 6: 1e-12)."""
    x = wavenumber * radius
    # 2 J_1(x)/x = sum_m (-1)^m (x/2)^(2m) / (m! (m+1)!)
    q = -(x * x) / 4.0
    term, total = jnp.ones_like(x), jnp.ones_like(x)
    for m in range(1, 30):
        term = term * q / (m * (m + 1))
        total = total + term
    return total * total


class GroundForceBands(NamedTuple):
    """Band mean squares of the bay-mean force into the ground [N^2] (one-sided, real signal).

    Attributes:
        band_edges_hz: (B, 2) band edges [Hz].
        roughness: (..., B) the roughness-excited part [N^2].
        lines: (..., B) the sleeper-passing lines ``p f_s`` (p = 1..n_harmonics) in each band [N^2].
        total: (..., B) their sum [N^2]; ``total_db``: dB re 1 N.
        line_frequency_hz: (..., P) ``p f_s`` [Hz]; ``line_mean_square``: (..., P) [N^2].
    """

    band_edges_hz: jax.Array
    roughness: jax.Array
    lines: jax.Array
    total: jax.Array
    total_db: jax.Array
    line_frequency_hz: jax.Array
    line_mean_square: jax.Array


def band_nodes(edges_hz, points_per_band: int):
    """(B, points_per_band + 1) frequencies [Hz] evenly across each band, both edges included."""
    edges = jnp.asarray(edges_hz, dtype=jnp.float64)
    t = jnp.linspace(0.0, 1.0, points_per_band + 1)
    return edges[:, :1] + (edges[:, 1:] - edges[:, :1]) * t[None, :]


@functools.partial(jax.jit, static_argnames=("n_harmonics", "points_per_band", "offset_classes"))
def _ground_force_bands(
    track,
    vehicle,
    roughness,
    speeds,
    edges_hz,
    spread,
    spacing_half_width,
    contact_radius,
    n_harmonics,
    points_per_band,
    offset_classes=None,
):
    from ._ballast import ballast_force_harmonics

    train = vehicle if isinstance(vehicle, Train) else single(vehicle)
    p = jnp.asarray(train.positions, dtype=jnp.float64)
    w = p.size
    omega = 2.0 * jnp.pi * band_nodes(edges_hz, points_per_band)  # (B, N)
    u = jax.vmap(jax.vmap(lambda x: ground_transfer(track, train, x, 1.0).per_wheel))(omega)  # (B, N, W): speed-free
    l = track.sleeper_spacing
    harmonics = tuple(range(1, n_harmonics + 1))
    lo, hi = edges_hz[:, 0], edges_hz[:, 1]

    def at_speed(v):
        k = omega / v  # (B, N)
        chi = jax.vmap(jax.vmap(lambda kk: coherence(spread, kk) * jnp.ones((w, w))))(k)  # (B, N, W, W)
        density = roughness.psd(k) * contact_filter(k, contact_radius) / v  # roughness PSD per rad/s
        smooth = u[..., :, None] * jnp.conj(u[..., None, :]) * chi * density[..., None, None]
        tau = (p[:, None] - p[None, :]) / v  # (W, W) delays [s]
        g = jnp.moveaxis(smooth, 1, -1)  # (B, W, W, N)
        band = jnp.real(jnp.sum(jax.vmap(lambda gb, wb: filon(gb, wb, tau))(g, omega), axis=(-2, -1)))  # (B,)
        terms = ballast_force_harmonics(
            track, train, v, n_harmonics, harmonics=harmonics, per_wheel=True, offset_classes=offset_classes
        )  # (P, W)
        # peak 2|B_p|: mean square 2|B_p|^2, the fleet's expected energy at the worst laid spacing
        line_ms = 2.0 * jnp.stack(
            [
                laid_spacing_energy(
                    terms[i], p, l, spacing_half_width, coherence(spread, 2.0 * jnp.pi * q / l) * jnp.ones((w, w)), q
                )
                for i, q in enumerate(harmonics)
            ]
        )
        f_line = jnp.asarray(harmonics, dtype=jnp.float64) * v / l
        inside = (f_line[None, :] >= lo[:, None]) & (f_line[None, :] < hi[:, None])  # (B, P)
        lines = jnp.sum(jnp.where(inside, line_ms[None, :], 0.0), axis=-1)
        total = band + lines
        return band, lines, total, 10.0 * jnp.log10(total), f_line, line_ms

    return GroundForceBands(edges_hz, *jax.vmap(at_speed)(speeds))


@_checks.public
def ground_force_bands(
    track,
    vehicle,
    roughness,
    speeds,
    bands_hz,
    *,
    spread: PositionSpread | None = None,
    spacing_half_width=0.0,
    contact_radius=0.0,
    n_harmonics: int = 3,
    points_per_band: int = 8,
) -> GroundForceBands:
    """The force into the ground in frequency bands: the roughness-excited part and the
    sleeper-passing lines (docs/theory.md T28-T29).

    Valid range: ``speeds`` [m/s] finite, > 0; band edges ``0 < lo < hi`` [Hz] with ``hi`` and
    ``n_harmonics * speed / sleeper_spacing`` within ``max_frequency(track)``; every roughness
    wavenumber ``2 pi f / v`` within ``roughness.wavenumber_range()``.

    The bay mean of the total force that all sleepers pass to the bed, for wheels rolling on the
    rail's roughness ``Phi(k)`` [m^3] (contact-filtered over a circular patch of radius
    ``contact_radius`` [m], Remington 1987), through :func:`railvib_jax.ground_transfer`'s
    coupled wheels; and the lines ``p f_s`` of :func:`railvib_jax.ballast_force`'s harmonics.
    A train's wheels are summed as the expected energy over the variation of their positions
    (``spread``, the fleet), the lines at the worst laid spacing within ``+-
    spacing_half_width`` [m] (the built track): no geometry that happens to put wheels in
    antiphase can lower the level below what the fleet and the built track keep (T29).

    Args:
        track, vehicle: the track; a wheel or a :class:`railvib_jax.trains.Train`.
        roughness: a :class:`railvib_jax.roughness.RoughnessSpectrum` (combined rail + wheel).
        speeds: (S,) speeds [m/s].
        bands_hz: (B, 2) band edges [Hz] (e.g. :func:`railvib_jax.third_octave_bands`).
        spread: how the wheels' positions vary (:class:`PositionSpread`), or None (exact).
        spacing_half_width: half range of the laid sleeper spacing [m] (>= 0).
        contact_radius: contact patch radius [m] (>= 0; 0: no contact filter).
        n_harmonics: sleeper-passing harmonics in the lines and in the parametric solve.
        points_per_band: intervals of the Filon rule per band (second order).

    Returns:
        :class:`GroundForceBands` [N^2, dB re 1 N, Hz], leading axis the speeds.
    """
    name = "ground_force_bands"
    with jax.ensure_compile_time_eval():
        tracks.check_track(name, track)
        _inputs.check_vehicle(name, vehicle)
        _inputs.check_roughness(name, roughness)
        n_harmonics = _checks.integer(name, "n_harmonics", n_harmonics, 1, 20)
        points_per_band = _checks.integer(name, "points_per_band", points_per_band, 1, 256)
        v = _checks.real(name, "speeds", speeds, "m/s")
        if v is not None and (v.ndim > 1 or v.size == 0 or np.any(v <= 0)):
            raise _checks.InputError(
                name,
                "speeds",
                f"must be a non-empty 1-d array of speeds > 0 m/s, got {np.ravel(v)[:4].tolist()}",
                separator=" ",
            )
        edges = _checks.real(name, "bands_hz", bands_hz, "Hz")
        if edges is not None:
            if edges.ndim != 2 or edges.shape[1] != 2 or not np.all((0 < edges[:, 0]) & (edges[:, 0] < edges[:, 1])):
                raise _checks.InputError(
                    name,
                    "bands_hz",
                    f"must be (bands, 2) edges [Hz] with 0 < low < high, got shape {edges.shape}",
                    separator=" ",
                )
            _inputs.check_frequency(
                name, track, 2 * np.pi * edges[:, 1], name="2 pi bands_hz", limit_hz=_inputs.vehicle_limit_hz(vehicle)
            )
            if v is not None and is_concrete(track.sleeper_spacing):
                _inputs.check_frequency(
                    name,
                    track,
                    2 * np.pi * n_harmonics * v / np.asarray(track.sleeper_spacing),
                    name="2 pi n_harmonics speeds / sleeper_spacing",
                )
                _inputs.check_roughness_range(name, roughness, 2 * np.pi * edges.ravel()[None, :], v[:, None])
        for arg, value in (("spacing_half_width", spacing_half_width), ("contact_radius", contact_radius)):
            x = _checks.real(name, arg, value, "m")
            if x is not None and not (np.ndim(x) == 0 and 0.0 <= x <= 1.0):
                detail = f"{np.ravel(x)[:1].tolist()} m must be a scalar in [0, 1] m"
                raise _checks.InputError(name, arg, detail, separator="=")
        if spread is not None:
            if not isinstance(spread, PositionSpread):
                raise TypeError(f"{name}: spread must be a PositionSpread or None, got {type(spread).__name__}")
            n_wheels = vehicle.n_wheels if isinstance(vehicle, Train) else 1
            m, h = np.shape(spread.matrix), np.shape(spread.half_width)
            if len(m) != 2 or m[0] != n_wheels or h != (m[1],):
                raise _checks.InputError(
                    name,
                    "spread.matrix",
                    f"must be ({n_wheels}, G) and spread.half_width (G,), got {m} and {h}",
                    separator=" ",
                )
            hw = _checks.real(name, "spread.half_width", spread.half_width, "m")
            if hw is not None and np.any(hw < 0):
                raise _checks.InputError(name, "spread.half_width", f"must be >= 0 m, got {hw.tolist()}", separator=" ")
    track = tracks.traced_track(name, track)
    return _ground_force_bands(
        track,
        vehicle,
        roughness,
        jnp.asarray(speeds, dtype=jnp.float64),
        jnp.asarray(bands_hz, dtype=jnp.float64),
        spread,
        jnp.asarray(spacing_half_width, dtype=jnp.float64),
        jnp.asarray(contact_radius, dtype=jnp.float64),
        n_harmonics,
        points_per_band,
        train_offset_classes(vehicle),  # while the positions are concrete
    )


def train_spread(
    train: Train, axle_tolerance: float, bogie_tolerance: float, wheelbase_max: float = 4.0
) -> PositionSpread:
    """The spread of a train's positions from relative tolerances of its gaps: each gap between
    consecutive wheels varies independently within ``+- tolerance x gap``, a gap of at most
    ``wheelbase_max`` [m] with ``axle_tolerance`` (a bogie's wheelbase), a longer one with
    ``bogie_tolerance`` (bogie centres, couplings) [-]."""
    p = np.asarray(train.positions, dtype=np.float64)
    gaps = np.diff(p)
    matrix = np.tril(np.ones((p.size, p.size - 1)), -1) if gaps.size else np.zeros((1, 0))
    half = np.where(gaps <= wheelbase_max, axle_tolerance, bogie_tolerance) * gaps
    return PositionSpread(matrix, half)

"""Moving harmonic loads with Doppler, and the modulation of the roughness-excited contact force.

Seed sections 2.1.2, 2.3 and 3.3 and its Appendix A2 (docs/theory.md, section 9).  Conventions:
``exp(-i w t)``, y upwards, the contact force ``F0`` compressive (pushing wheel and rail
apart), spectra of complex signals as in the seed, ``y(t) = int Y(w) exp(-i w t) dw``.

* A unit force ``exp(-i w0 t)`` moving at ``x = v t``: at a fixed point
  ``Y(x0, w) = G^_w((w0 - w)/v; x0) / (2 pi v)`` [m s/N] (seed eq. 3).
* A roughness ``r0 exp(i k0 x)``, ``w0 = v k0``: contact force through the bay
  ``F0(x) = r0 / (alpha_r(x, w0) + alpha_w(w0) + 1/k_H)`` (eq. 19), its coefficients ``b_n``
  (eq. 20), the rail and wheel contact-point coefficients ``c_n``, ``d_n`` (eq. 21), the exact
  fixed-point spectrum ``Y(x0, w) = sum_n b_n G^_w((w0 - w)/v - k_n; x0) / (2 pi v)`` (eq. 23)
  and the low-velocity received energy ``(1/v) sum_n |b_n|^2 int |G_{w0 - W_n}(x|x0)|^2 dx``
  (eq. 24).

``int |G_w(x|x0)|^2 dx`` is exact but for a Gauss-Legendre rule inside a bay: with the Floquet
form (T9) the rail beyond the load's bay is a geometric series per pair of waves,
``sum_N (mu_j conj(mu_k))^N``, of bay integrals of an entire function (T14).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _green
from ._velocity import transform_scalar

__all__ = [
    "ContactCoefficients",
    "DEFAULT_MODULATION_HARMONICS",
    "DEFAULT_BAY_PANELS",
    "DEFAULT_ENERGY_NODES",
    "green_energy_scalar",
    "weighted_energy_scalar",
    "contact_scalar",
    "spectrum_scalar",
    "received_energy_scalar",
]

#: Harmonics n = -N..N of the contact-force modulation kept by default.  Near the pinned-pinned
#: frequency the contact force peaks sharply inside the bay and ``b_n`` decays slowly (about
#: 0.78 per harmonic at 937 Hz with 60 MN/m pads).  Measured worst case over 850-1100 Hz in
#: 0.25 Hz steps (rigid 600 kg wheel, Hertz contact at 100 kN) of the fraction of the bay-mean
#: ``|F0|^2`` outside ``|n| <= N``: 500 MN/m pads N = 8: 1.2e-2, 16: 1.9e-4, 32: 4.7e-8;
#: 60 MN/m pads N = 8: 4.5e-2, 16: 2.5e-3, 24: 1.4e-4, 32: 7.6e-6.
#: ``ContactCoefficients.truncation`` reports the fraction left out in every case.
DEFAULT_MODULATION_HARMONICS = 32

#: Composite Gauss-Legendre panels (16 nodes each) on the half bay for b_n, c_n, d_n.  Measured
#: worst change of ``b_n`` (|n| <= 15, relative to the rms force) against 16 panels over
#: 850-1100 Hz: 4 panels 9e-7, 6 panels 3e-9, 8 panels 6e-12 (60 MN/m pads; 500 MN/m: 1e-8,
#: 5e-12, 5e-15).
DEFAULT_BAY_PANELS = 8
_PANEL_NODES = 16

#: Gauss-Legendre nodes for each bay interval of ``int |G|^2 dx``: against 40 nodes, 12 nodes
#: are within 1e-11 and 16 within 5e-15 up to 6 kHz on Table 1 with 500 and 60 MN/m pads.
DEFAULT_ENERGY_NODES = 16


@functools.lru_cache(maxsize=None)
def _rule(n_panels: int, n_nodes: int):
    """Composite Gauss-Legendre rule on [0, 1] (nodes, weights)."""
    u, w = np.polynomial.legendre.leggauss(n_nodes)
    u, w = 0.5 * (u + 1.0), 0.5 * w
    nodes = (np.arange(n_panels)[:, None] + u[None, :]).ravel() / n_panels
    weights = np.tile(w, n_panels) / n_panels
    return nodes, weights


def weighted_energy_scalar(track, ops, x0r, weight, n_nodes: int):
    """``int w(x) |G_w(x|x0r)|^2 dx`` over the whole rail [m^3/N^2] for ``0 <= x0r < l``.

    ``weight(y)`` is a nonnegative l-periodic function of the position in the bay
    (``None``: 1).  Bay 0 is split at the load; every other bay is a geometric series (T14).
    """
    u, w = _rule(1, n_nodes)
    return _energy_on_rule(track, ops, x0r, weight, u, w)


def _energy_on_rule(track, ops, x0r, weight, u, w):
    """T14 with the rule ``(u, w)`` on [0, 1] mapped onto ``[0, x0r]`` and ``[x0r, l]``; the
    other bays reuse the same nodes (their union covers the bay), so the Krylov functions are
    evaluated at ``2 len(u)`` points only."""
    l = track.sleeper_spacing
    phi3 = _green._col3_of_inverse(ops.lam, x0r) / ops.bending
    vecs = jnp.concatenate(
        [jnp.einsum("jab,b->ja", ops.decaying, phi3), jnp.einsum("jab,b->ja", ops.growing, phi3)]
    )  # (4, 4): two right-decaying waves (right of the load), two left-decaying ones
    y_l, y_r = x0r * u, x0r + (l - x0r) * u
    w_l, w_r = x0r * w, (l - x0r) * w
    if weight is not None:
        w_l, w_r = w_l * weight(y_l), w_r * weight(y_r)
    vals_l = vecs @ _green._row0(ops.lam, y_l)  # (4, n)
    vals_r = vecs @ _green._row0(ops.lam, y_r)
    gram_l = (vals_l * w_l[None, :]) @ jnp.conj(vals_l).T  # (4, 4)
    gram_r = (vals_r * w_r[None, :]) @ jnp.conj(vals_r).T
    mu = ops.waves.multiplier
    q = mu[:, None] * jnp.conj(mu)[None, :]
    geo = q / (1.0 - q)  # sum_{N >= 1} q^N
    full = gram_l + gram_r
    right = gram_r[:2, :2] + geo * full[:2, :2]
    left = gram_l[2:, 2:] + geo * full[2:, 2:]
    return jnp.sum(right + left).real


def green_energy_scalar(track, omega, x0, n_nodes: int):
    """``int |G_w(x|x0)|^2 dx`` [m^3/N^2] for any ``x0`` (the track is periodic)."""
    _, x0r = _green.reduce_to_bay(x0, track.sleeper_spacing)
    ops = _green.bay_operators(track, omega)
    return weighted_energy_scalar(track, ops, x0r, None, n_nodes)


class ContactCoefficients(NamedTuple):
    """Bay Fourier coefficients of the contact force and contact-point displacements.

    For a roughness ``r0 exp(i k0 x)`` passed at ``w0 = v k0`` (low-velocity limit: the bay
    position enters only through ``alpha_r(x, w0)``).  Index ``N + n`` holds harmonic ``n``;
    ``X(x) = sum_n X_n exp(i k_n x)``, ``k_n = 2 pi n / l``.

    Attributes:
        b: contact force ``b_n`` [N] (eq. 20; compressive positive).
        c: rail ``c_n = (1/l) int alpha_r F0 exp(-i k_n x) dx`` [m] (eq. 21); the rail moves
            ``-sum c_n exp(i k_n x)`` (y upwards).
        d: wheel ``d_n = alpha_w b_n`` [m]; the wheel moves ``+sum d_n exp(i k_n x)``.
        force_mean_square: bay mean of ``|F0|^2`` [N^2] (= ``sum |b_n|^2`` over all n).
        rail_mean_square: bay mean of ``|alpha_r F0|^2`` [m^2] (= ``sum |c_n|^2``, eq. 25).
        wheel_mean_square: bay mean of ``|alpha_w F0|^2`` [m^2] (= ``sum |d_n|^2``, eq. 26).
        truncation: ``1 - sum_{|n|<=N} |b_n|^2 / force_mean_square`` [-], the fraction of the
            force's bay-mean square outside the kept harmonics.
    """

    b: jax.Array
    c: jax.Array
    d: jax.Array
    force_mean_square: jax.Array
    rail_mean_square: jax.Array
    wheel_mean_square: jax.Array
    truncation: jax.Array


def _contact_values(track, vehicle, ops, omega0, y):
    """Unit-roughness contact force, rail and wheel contact displacement factors at ``y``."""
    alpha_r = jax.vmap(lambda yi: _green.point_receptance_scalar(ops, yi))(y)
    d_w = vehicle.wheel_dynamic_stiffness(omega0)  # 1/alpha_w, 0 at w0 = 0 for a mass-like wheel
    den = 1.0 + d_w * (alpha_r + vehicle.contact_compliance)
    force = d_w / den  # = 1 / (alpha_r + alpha_w + 1/k_H), finite at w0 = 0
    wheel = 1.0 / den  # alpha_w F0
    return force, alpha_r * force, wheel


def contact_scalar(track, vehicle, omega0, n_max: int, n_panels: int) -> ContactCoefficients:
    """:class:`ContactCoefficients` for a unit roughness amplitude [m] at ``omega0`` [rad/s]."""
    half = 0.5 * track.sleeper_spacing
    u, w = _rule(n_panels, _PANEL_NODES)
    ops = _green.bay_operators(track, omega0)
    force, rail, wheel = _contact_values(track, vehicle, ops, omega0, half * u)
    # Bay symmetry alpha_r(x) = alpha_r(l - x): (1/l) int_0^l f e^{-i k_n x} = int_0^1 f(ul/2) cos(pi n u) du.
    n = np.arange(-n_max, n_max + 1)
    cos = jnp.asarray(np.cos(np.pi * n[:, None] * u[None, :]) * w[None, :])
    b, c, d = cos @ force, cos @ rail, cos @ wheel
    ms = lambda f: jnp.sum(w * jnp.abs(f) ** 2)  # noqa: E731
    f_ms = ms(force)
    kept = jnp.sum(jnp.abs(b) ** 2)
    truncation = jnp.where(f_ms > 0, 1.0 - kept / jnp.where(f_ms > 0, f_ms, 1.0), 0.0)
    return ContactCoefficients(b, c, d, f_ms, ms(rail), ms(wheel), truncation)


def spectrum_scalar(track, b, omega0, speed, x0, omega):
    """``(1/(2 pi v)) sum_n b_n G^_w((w0 - w)/v - k_n; x0)`` at one output ``omega`` (eq. 23)."""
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


# --------------------------------------------------------------------------------------------
# Public API: input checks in Python, then one jitted, vectorised kernel each.
# --------------------------------------------------------------------------------------------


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


class BandLevels(NamedTuple):
    """Integrals over frequency bands of the excitation frequency ``f0`` and their levels.

    Attributes:
        band_edges_hz: (bands, 2) lower and upper band edges [Hz].
        rail_energy: rail energy at ``x0`` for one wheel passage [m^2 s] (ESD integrated).
        rail_energy_db: ``10 log10(rail_energy / 1e-18 m^2 s)`` [dB re 1 nm^2 s].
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


#: References of the dB levels: energy 1 nm^2 s [m^2 s], mean square 1 nm^2 [m^2], force 1 N^2.
ENERGY_REFERENCE = 1e-18
DISPLACEMENT_REFERENCE = 1e-18


#: Evaluations per step of the batched map over frequencies (bounds the memory of the
#: per-harmonic intermediates; a plain vmap of 2000 frequencies x 65 harmonics needs GBs).
_BATCH = 64


def _batched(fn, *args):
    """``fn`` over the broadcast elements of ``args`` (``jax.lax.map`` in batches), reshaped."""
    args = jnp.broadcast_arrays(*[jnp.asarray(a) for a in args])
    shape = args[0].shape
    flat = tuple(a.ravel() for a in args)
    out = jax.lax.map(lambda a: fn(*a), flat, batch_size=_BATCH)
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), out)


def _db(value, reference):
    return 10.0 * jnp.log10(value / reference)


def _positive(function_name, name, value, unit, allow_zero=False):
    from ._precision import is_concrete

    if is_concrete(value):
        arr = np.asarray(value, dtype=np.float64)
        bad = (arr < 0) if allow_zero else (arr <= 0)
        if np.any(bad | ~np.isfinite(arr)):
            shown = arr.ravel()[np.argmax((bad | ~np.isfinite(arr)).ravel())]
            interval = "[0, inf)" if allow_zero else "(0, inf)"
            raise ValueError(f"{function_name}: {name}={shown:g} {unit} is outside the allowed range {interval} {unit}")


def _check_int(function_name, name, value, low, high=None):
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low or (high is not None and value > high):
        top = "inf" if high is None else str(high)
        raise ValueError(f"{function_name}: {name}={value!r} must be an integer in [{low}, {top}]")


def _check_vehicle(function_name, vehicle):
    if not hasattr(vehicle, "wheel_dynamic_stiffness") or not hasattr(vehicle, "contact_compliance"):
        raise TypeError(f"{function_name}: vehicle must be a railvib_jax.vehicles model, got {type(vehicle).__name__}")


def _check_band(function_name, track, vehicle, omega0, speed, n_max):
    """Every frequency ``|w0| + n_max W_1`` within the track's and the vehicle's valid range."""
    from ._checks import max_frequency
    from ._precision import is_concrete

    leaves = jax.tree_util.tree_leaves(track)
    if not (is_concrete(omega0) and is_concrete(speed) and all(is_concrete(v) and np.ndim(v) == 0 for v in leaves)):
        return
    w_top = float(np.max(np.abs(np.asarray(omega0)))) if np.size(omega0) else 0.0
    shift = 2.0 * np.pi * n_max * float(np.max(np.asarray(speed))) / float(track.sleeper_spacing)
    f_track = max_frequency(track)
    if (w_top + shift) / (2 * np.pi) > f_track:
        raise ValueError(
            f"{function_name}: the excitation frequency {w_top / (2 * np.pi):.6g} Hz plus n_max={n_max} "
            f"sleeper-passing harmonics ({shift / (2 * np.pi):.6g} Hz) exceeds the track's valid range "
            f"{f_track:.6g} Hz: lower n_max, the speed or the frequency"
        )
    if vehicle is not None and w_top / (2 * np.pi) > vehicle.max_frequency_hz():
        raise ValueError(
            f"{function_name}: omega0={w_top:.6g} rad/s ({w_top / (2 * np.pi):.6g} Hz) is above the vehicle's "
            f"tabulated range {vehicle.max_frequency_hz():.6g} Hz"
        )


def _check_common(function_name, track, vehicle, omega0, speed, n_max, n_panels=None, **positions):
    from ._checks import check_inputs

    if vehicle is not None:
        _check_vehicle(function_name, vehicle)
    _check_int(function_name, "n_max", n_max, 0, 200)
    if n_panels is not None:
        _check_int(function_name, "n_panels", n_panels, 1, 256)
    check_inputs(function_name, track, omega0, **({"speed": speed} if speed is not None else {}), **positions)
    if speed is not None:
        _positive(function_name, "speed", speed, "m/s")
    _check_band(function_name, track, vehicle, omega0, 0.0 if speed is None else speed, n_max)


def _resolve(n_max, n_panels):
    return (DEFAULT_MODULATION_HARMONICS if n_max is None else n_max, DEFAULT_BAY_PANELS if n_panels is None else n_panels)


@functools.partial(jax.jit, static_argnames=("n_nodes",))
def _green_energy(track, x0, omega, n_nodes):
    return _batched(lambda x, w: green_energy_scalar(track, w, x, n_nodes), x0, omega)


def green_energy(track, x0, omega, n_nodes: int | None = None):
    """``int |G_w(x|x0)|^2 dx`` over the whole rail [m^3/N^2] (seed Appendix A2; T14).

    The received energy of a slowly moving unit harmonic force at the fixed point ``x0``:
    ``lim_{v -> 0} 2 pi v int |Y(x0, w)|^2 dw = int |G_w0(x|x0)|^2 dx``.

    Args:
        track: the track.
        x0: fixed (observation) point [m], any bay; broadcasts with ``omega``.
        omega: angular frequency [rad/s].
        n_nodes: Gauss-Legendre nodes per bay interval (static; default
            :data:`DEFAULT_ENERGY_NODES`).
    """
    n_nodes = DEFAULT_ENERGY_NODES if n_nodes is None else n_nodes
    from ._checks import check_inputs

    _check_int("green_energy", "n_nodes", n_nodes, 2, 512)
    check_inputs("green_energy", track, omega, x0=x0)
    return _green_energy(track, x0, omega, int(n_nodes))


@jax.jit
def _moving_force_spectrum(track, x0, omega, omega0, speed):
    fn = lambda x, w, w0, v: spectrum_scalar(track, jnp.ones(1, jnp.complex128), w0, v, x, w)  # noqa: E731
    return _batched(fn, x0, omega, omega0, speed)


def moving_force_spectrum(track, x0, omega, omega0, speed):
    """Fixed-point spectrum of a unit harmonic force moving along the rail (seed eq. 3).

    The force ``exp(-i omega0 t)`` [N] at ``x = v t`` gives at ``x0`` the displacement
    ``y(t) = int Y(x0, w) exp(-i w t) dw`` with

        Y(x0, w) = G^_w((w0 - w)/v; x0) / (2 pi v)      [m s/N]

    (:func:`receptance_transform`): Doppler-shifted peaks near ``f0 (1 -+ v/c_B)^-1``
    (:func:`bending_wave_speed`) growing as ``v`` approaches :func:`critical_speed`.  As
    ``v -> 0``, ``2 pi int |Y|^2 dw -> green_energy(x0, w0) / v`` (Parseval; seed A2).

    Args: ``x0`` [m], ``omega`` output angular frequency [rad/s], ``omega0`` force angular
    frequency [rad/s], ``speed`` v [m/s] > 0; all broadcast.
    """
    from ._checks import check_inputs

    check_inputs("moving_force_spectrum", track, omega, x0=x0, speed=speed)
    check_inputs("moving_force_spectrum", track, omega0)
    _positive("moving_force_spectrum", "speed", speed, "m/s")
    return _moving_force_spectrum(track, x0, omega, omega0, speed)


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels"))
def _contact(track, vehicle, omega0, amplitude, n_max, n_panels):
    def one(w, r):
        co = contact_scalar(track, vehicle, w, n_max, n_panels)
        r2 = jnp.abs(r) ** 2
        return co._replace(b=r * co.b, c=r * co.c, d=r * co.d, force_mean_square=r2 * co.force_mean_square,
                           rail_mean_square=r2 * co.rail_mean_square, wheel_mean_square=r2 * co.wheel_mean_square)

    return _batched(one, omega0, amplitude)


def contact_force_coefficients(track, vehicle, omega0, amplitude=1.0, n_max: int | None = None, n_panels: int | None = None):
    """Bay Fourier coefficients of the contact force and contact-point displacements (eqs. 20-21).

    For a rail roughness ``amplitude exp(i k0 x)`` [m] met at ``omega0 = v k0`` [rad/s] the
    compressive contact force through the bay is (eq. 19, low-velocity limit)

        F0(x, w0) = amplitude / (alpha_r(x, w0) + alpha_w(w0) + 1/k_H)

    with the rail point receptance ``alpha_r(x) = G(x|x)``, the wheel receptance
    ``alpha_w = 1 / vehicle.wheel_dynamic_stiffness`` and ``1/k_H =
    vehicle.contact_compliance``.  Bay quadrature: ``n_panels`` x 16 Gauss-Legendre nodes on
    the half bay (:data:`DEFAULT_BAY_PANELS`); harmonics ``-n_max..n_max``
    (:data:`DEFAULT_MODULATION_HARMONICS`; check ``truncation``).

    Returns:
        :class:`ContactCoefficients` [N, m, N^2, m^2]; leading axes the broadcast shape of
        ``omega0`` and ``amplitude``.
    """
    n_max, n_panels = _resolve(n_max, n_panels)
    _check_common("contact_force_coefficients", track, vehicle, omega0, None, n_max, n_panels, amplitude=amplitude)
    return _contact(track, vehicle, omega0, amplitude, int(n_max), int(n_panels))


@jax.jit
def _contact_force(track, vehicle, x, omega0, amplitude):
    def one(xi, w, r):
        ops = _green.bay_operators(track, w)
        _, y = _green.reduce_to_bay(xi, track.sleeper_spacing)
        return r * _contact_values(track, vehicle, ops, w, y[None])[0][0]

    return jnp.vectorize(one)(x, omega0, amplitude)


def contact_force(track, vehicle, x, omega0, amplitude=1.0):
    """The compressive contact force ``F0(x, w0)`` [N] at contact position ``x`` [m] (eq. 19),
    for a roughness of complex amplitude ``amplitude`` [m] at ``omega0`` [rad/s]; broadcasts."""
    _check_common("contact_force", track, vehicle, omega0, None, 0, x=x, amplitude=amplitude)
    return _contact_force(track, vehicle, x, omega0, amplitude)


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels"))
def _modulation_spectrum(track, vehicle, x0, omega, omega0, speed, amplitude, n_max, n_panels):
    b = amplitude * contact_scalar(track, vehicle, omega0, n_max, n_panels).b
    return _batched(lambda w: spectrum_scalar(track, b, omega0, speed, x0, w), omega)


def modulation_spectrum(
    track, vehicle, x0, omega, omega0, speed, amplitude=1.0, n_max: int | None = None, n_panels: int | None = None
):
    """Exact fixed-point spectrum with Doppler of the modulated contact force (seed eq. 23).

        Y(x0, w) = (1/(2 pi v)) sum_n b_n(w0) G^_w((w0 - w)/v - k_n; x0)     [m s]

    ``y(t) = int Y exp(-i w t) dw`` is the rail displacement at ``x0`` [m] while a wheel passes
    at ``speed`` v [m/s] over a roughness ``amplitude exp(i k0 x)`` [m], ``k0 = omega0 / v``.
    ``omega`` [rad/s]: output frequencies (any shape); ``x0``, ``omega0``, ``speed``,
    ``amplitude``: scalars (``jax.vmap`` for more).  Seed Fig. 14: ``|Y|^2``.
    """
    n_max, n_panels = _resolve(n_max, n_panels)
    _check_common("modulation_spectrum", track, vehicle, omega0, speed, n_max, n_panels, x0=x0, amplitude=amplitude)
    from ._checks import check_inputs

    check_inputs("modulation_spectrum", track, omega)
    for name, value in (("x0", x0), ("omega0", omega0), ("speed", speed)):
        if np.ndim(value) != 0:
            raise ValueError(f"modulation_spectrum: {name} must be a scalar (jax.vmap over several), got shape {np.shape(value)}")
    return _modulation_spectrum(track, vehicle, x0, omega, omega0, speed, amplitude, int(n_max), int(n_panels))


def _energy_terms(track, vehicle, x0, omega0, speed, n_max, n_panels, n_nodes):
    coeffs = contact_scalar(track, vehicle, omega0, n_max, n_panels)
    return received_energy_scalar(track, coeffs.b, omega0, speed, x0, n_nodes), coeffs


def cross_energy_scalar(track, vehicle, x0, omega0, speed, n_panels, n_nodes):
    """``(1/v) int |F0(x)|^2 |G_w0(x|x0)|^2 dx``: the exact ``v -> 0`` limit of ``2 pi int |Y|^2 dw``."""
    l = track.sleeper_spacing
    ops = _green.bay_operators(track, omega0)
    _, x0r = _green.reduce_to_bay(x0, l)

    def weight(y):
        # |F0|^2 is even about mid-bay; evaluated at the energy rule's own nodes.
        return jnp.abs(_contact_values(track, vehicle, ops, omega0, y)[0]) ** 2

    # The weight peaks inside the bay near f_pp: split each bay interval into n_panels panels.
    u, w = _rule(n_panels, n_nodes)
    return _energy_on_rule(track, ops, x0r, weight, u, w) / speed


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels", "n_nodes", "cross_terms"))
def _passage_energy(track, vehicle, x0, omega0, speed, amplitude, n_max, n_panels, n_nodes, cross_terms):
    def one(x, w, v, r):
        if cross_terms:
            return jnp.abs(r) ** 2 * cross_energy_scalar(track, vehicle, x, w, v, n_panels, n_nodes)
        return jnp.abs(r) ** 2 * _energy_terms(track, vehicle, x, w, v, n_max, n_panels, n_nodes)[0]

    return _batched(one, x0, omega0, speed, amplitude)


def passage_energy(
    track,
    vehicle,
    x0,
    omega0,
    speed,
    amplitude=1.0,
    n_max: int | None = None,
    *,
    cross_terms: bool = False,
    n_panels: int | None = None,
    n_nodes: int | None = None,
):
    """Energy ``int |y(x0, t)|^2 dt`` [m^2 s] received at ``x0`` in one wheel passage (seed eq. 24).

    For a roughness ``amplitude exp(i k0 x)`` [m] (complex signals, as in the seed; a real
    profile ``amplitude cos(k0 x)`` gives half) met at ``omega0 = v k0`` [rad/s]:

        S_yy(x0, w0) = (1/v) sum_n |b_n(w0)|^2 int |G_{w0 - W_n}(x|x0)|^2 dx,   W_n = 2 pi n v / l.

    This is the seed's low-velocity ESD: it keeps each harmonic's frequency ``w0 - W_n`` but
    drops the cross terms between harmonics.  ``cross_terms=True`` returns instead the exact
    ``v -> 0`` limit of ``2 pi int |Y|^2 dw`` of eq. 23, ``(1/v) int |F0(x)|^2 |G_w0(x|x0)|^2 dx``
    (docs/theory.md section 9: the two differ where ``|G(x|x0)|^2`` varies through the bay,
    e.g. near f_pp).  All of ``x0`` [m], ``omega0``, ``speed`` [m/s], ``amplitude`` broadcast.
    """
    n_max, n_panels = _resolve(n_max, n_panels)
    n_nodes = DEFAULT_ENERGY_NODES if n_nodes is None else n_nodes
    _check_int("passage_energy", "n_nodes", n_nodes, 2, 512)
    if not isinstance(cross_terms, bool):
        raise ValueError(f"passage_energy: cross_terms={cross_terms!r} must be True or False")
    _check_common("passage_energy", track, vehicle, omega0, speed, n_max, n_panels, x0=x0, amplitude=amplitude)
    return _passage_energy(track, vehicle, x0, omega0, speed, amplitude, int(n_max), int(n_panels), int(n_nodes), cross_terms)


def _check_roughness(function_name, roughness, omega0, speed):
    from ._precision import is_concrete

    if not hasattr(roughness, "psd"):
        raise TypeError(f"{function_name}: roughness must be a railvib_jax.roughness spectrum, got {type(roughness).__name__}")
    if is_concrete(omega0) and is_concrete(speed):
        w = np.asarray(omega0, dtype=np.float64)
        if np.any(w <= 0):
            raise ValueError(f"{function_name}: omega0={w.ravel()[np.argmax(w.ravel() <= 0)]:g} rad/s must be > 0 (one-sided spectra)")
        k = w / np.asarray(speed, dtype=np.float64)
        lo, hi = roughness.wavenumber_range()
        if np.any(k < lo * (1 - 1e-12)) or np.any(k > hi * (1 + 1e-12)):
            raise ValueError(
                f"{function_name}: roughness wavenumbers omega0/speed = {k.min():.6g}..{k.max():.6g} rad/m leave the "
                f"spectrum's range {lo:.6g}..{hi:.6g} rad/m (wavelengths {2 * np.pi / hi:.4g}..{2 * np.pi / lo:.4g} m)"
            )


def _spectral_terms(track, vehicle, roughness, x0, omega0, speed, n_max, n_panels, n_nodes):
    energy, coeffs = _energy_terms(track, vehicle, x0, omega0, speed, n_max, n_panels, n_nodes)
    density = roughness.psd(omega0 / speed) / speed  # roughness mean square per rad/s of w0 [m^2 s]
    return energy * density, coeffs.force_mean_square * density, coeffs.rail_mean_square * density, coeffs.wheel_mean_square * density


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels", "n_nodes"))
def _rail_esd(track, vehicle, roughness, x0, omega0, speed, n_max, n_panels, n_nodes):
    fn = lambda x, w, v: _spectral_terms(track, vehicle, roughness, x, w, v, n_max, n_panels, n_nodes)  # noqa: E731
    return _batched(fn, x0, omega0, speed)


def rail_esd(track, vehicle, roughness, x0, omega0, speed, n_max: int | None = None, *, n_panels=None, n_nodes=None):
    """Energy spectral density of the rail at ``x0`` for one wheel passage [m^2 s per rad/s].

    One-sided, real signals, with respect to the excitation frequency ``omega0`` [rad/s] (seed
    eq. 24, Fig. 15): ``S(w0) = passage_energy(amplitude=1) * Phi(w0/v) / v`` for the roughness
    spectrum ``Phi`` (:mod:`railvib_jax.roughness`); ``int_0^inf S dw0`` is the energy of the
    real displacement at ``x0`` [m^2 s].  ``x0`` [m], ``omega0`` > 0, ``speed`` [m/s] broadcast.
    """
    n_max, n_panels = _resolve(n_max, n_panels)
    n_nodes = DEFAULT_ENERGY_NODES if n_nodes is None else n_nodes
    _check_common("rail_esd", track, vehicle, omega0, speed, n_max, n_panels, x0=x0)
    _check_roughness("rail_esd", roughness, omega0, speed)
    return _rail_esd(track, vehicle, roughness, x0, omega0, speed, int(n_max), int(n_panels), int(n_nodes))[0]


def contact_psd(track, vehicle, roughness, omega0, speed, *, n_panels=None) -> ContactPSD:
    """One-sided PSDs at the moving contact point [per rad/s of ``omega0``] (seed eqs. 25-26).

    ``PSD(w0) = (bay mean square per unit roughness) * Phi(w0/v) / v``: the bay means are
    ``sum_n |c_n|^2`` (rail), ``sum_n |d_n|^2`` (wheel) and ``sum_n |b_n|^2`` (force) over all
    harmonics, evaluated by Parseval as the quadrature of ``|alpha_r F0|^2`` etc. through the bay.
    """
    _, n_panels = _resolve(None, n_panels)
    _check_common("contact_psd", track, vehicle, omega0, speed, 0, n_panels)
    _check_roughness("contact_psd", roughness, omega0, speed)
    return _contact_psd(track, vehicle, roughness, omega0, speed, int(n_panels))


@functools.partial(jax.jit, static_argnames=("n_panels",))
def _contact_psd(track, vehicle, roughness, omega0, speed, n_panels):
    def one(w, v):
        co = contact_scalar(track, vehicle, w, 0, n_panels)
        density = roughness.psd(w / v) / v
        return ContactPSD(co.force_mean_square * density, co.rail_mean_square * density, co.wheel_mean_square * density)

    return _batched(one, omega0, speed)


@functools.lru_cache(maxsize=None)
def _band_rule(points_per_band: int):
    # Composite Gauss-Legendre in log f over each band: panels of 8 nodes.
    n_panels = max(1, points_per_band // 8)
    return _rule(n_panels, 8 if points_per_band >= 8 else points_per_band)


@functools.partial(jax.jit, static_argnames=("n_max", "n_panels", "n_nodes", "points_per_band"))
def _band_levels(track, vehicle, roughness, x0, speed, edges_hz, n_max, n_panels, n_nodes, points_per_band):
    u, w = _band_rule(points_per_band)
    log_lo, log_hi = jnp.log(edges_hz[:, 0]), jnp.log(edges_hz[:, 1])
    f = jnp.exp(log_lo[:, None] + (log_hi - log_lo)[:, None] * u[None, :])  # (bands, nodes)
    jac = f * (log_hi - log_lo)[:, None] * w[None, :] * 2.0 * np.pi  # d omega0
    fn = lambda om: _spectral_terms(track, vehicle, roughness, x0, om, speed, n_max, n_panels, n_nodes)  # noqa: E731
    terms = _batched(fn, 2.0 * np.pi * f.ravel())
    energy, force, rail, wheel = (jnp.sum(t.reshape(f.shape) * jac, axis=1) for t in terms)
    return BandLevels(
        edges_hz,
        energy,
        _db(energy, ENERGY_REFERENCE),
        rail,
        _db(rail, DISPLACEMENT_REFERENCE),
        wheel,
        _db(wheel, DISPLACEMENT_REFERENCE),
        force,
        _db(force, 1.0),
    )


def third_octave_bands(f_low_hz, f_high_hz):
    """Edges [Hz] of the base-10 third-octave bands (centres ``10^(n/10)`` Hz) whose centres lie
    in ``[f_low_hz, f_high_hz]``; shape (bands, 2)."""
    n = np.arange(np.ceil(10 * np.log10(f_low_hz) - 1e-9), np.floor(10 * np.log10(f_high_hz) + 1e-9) + 1)
    centres = 10.0 ** (n / 10.0)
    return np.stack([centres * 10 ** (-0.05), centres * 10 ** 0.05], axis=1)


def band_levels(
    track,
    vehicle,
    roughness,
    x0,
    speed,
    bands_hz=None,
    *,
    n_max: int | None = None,
    points_per_band: int | None = None,
    n_panels=None,
    n_nodes=None,
) -> BandLevels:
    """Rail ESD at ``x0`` and contact-point PSDs integrated over frequency bands (seed eqs. 24-26).

    Args:
        track, vehicle: the track and the vehicle (wheel receptance, contact spring).
        roughness: a spectrum from :mod:`railvib_jax.roughness`.
        x0: fixed point on the rail [m] (scalar); speed: [m/s] (scalar).
        bands_hz: (bands, 2) band edges [Hz] of the excitation frequency ``f0``; default the
            third-octave bands 100 Hz - 3.15 kHz (:func:`third_octave_bands`).
        points_per_band: Gauss-Legendre points in ``log f`` per band (panels of 8; static).
            Default: one per Hz of the widest band (at least 16).  The ESD has peaks about 1 Hz
            wide near f_pp (stiff pads, 220 km/h); measured on 800-1100 Hz: 64 points 0.17 dB
            off, 128: 0.05 dB, 256: 6e-4 dB, 512: 1e-5 dB.

    Returns:
        :class:`BandLevels`: energies [m^2 s], mean squares [m^2, N^2] and levels in dB (one-sided,
        real signals).  Differentiable with respect to the track, vehicle and spectrum.
    """
    n_max, n_panels = _resolve(n_max, n_panels)
    n_nodes = DEFAULT_ENERGY_NODES if n_nodes is None else n_nodes
    bands = third_octave_bands(100.0, 3150.0) if bands_hz is None else np.asarray(bands_hz, dtype=np.float64)
    if bands.ndim != 2 or bands.shape[1] != 2 or bands.shape[0] < 1:
        raise ValueError(f"band_levels: bands_hz must have shape (bands, 2) [Hz], got {bands.shape}")
    if np.any(~np.isfinite(bands)) or np.any(bands[:, 0] <= 0) or np.any(bands[:, 1] <= bands[:, 0]):
        raise ValueError(f"band_levels: every band needs 0 < lower < upper [Hz], got {bands.tolist()}")
    if points_per_band is None:
        points_per_band = max(16, 8 * int(np.ceil(float(np.max(bands[:, 1] - bands[:, 0])) / 8.0)))
    _check_int("band_levels", "points_per_band", points_per_band, 1, 1 << 16)
    for name, value in (("x0", x0), ("speed", speed)):
        if np.ndim(value) != 0:
            raise ValueError(f"band_levels: {name} must be a scalar, got shape {np.shape(value)}")
    omega_top = 2 * np.pi * bands.max()
    _check_common("band_levels", track, vehicle, omega_top, speed, n_max, n_panels, x0=x0)
    _check_roughness("band_levels", roughness, 2 * np.pi * np.array([bands.min(), bands.max()]), speed)
    return _band_levels(track, vehicle, roughness, x0, speed, jnp.asarray(bands), int(n_max), int(n_panels), int(n_nodes), int(points_per_band))


def band_level(track, vehicle, roughness, x0, speed, band_hz=(700.0, 1400.0), **kwargs):
    """A single number: the rail energy at ``x0`` for one passage over ``band_hz`` of ``f0``,
    in dB re 1 nm^2 s (:func:`band_levels` with one band; differentiable)."""
    return band_levels(track, vehicle, roughness, x0, speed, np.asarray([band_hz], dtype=np.float64), **kwargs).rail_energy_db[0]


@jax.jit
def _bending_wavenumber(track, omega):
    def one(w):
        gamma = _green.bay_operators(track, w).waves.gamma[0]
        l = track.sleeper_spacing
        theta = jnp.abs(gamma.imag)  # phase per bay in [0, pi]
        k_free = (track.rail_mass_per_length * w**2 / track.rail_bending_stiffness) ** 0.25
        m0 = jnp.floor(k_free * l / (2.0 * np.pi))
        cands = 2.0 * np.pi * jnp.stack([m0, m0 + 1.0, m0]) + jnp.stack([theta, -theta, -theta])
        cands = jnp.where(cands >= 0.0, cands, jnp.inf)
        kl = cands[jnp.argmin(jnp.abs(cands - k_free * l))]
        return kl / l, -gamma.real

    return jnp.vectorize(one)(omega)


def bending_wavenumber(track, omega):
    """Real wavenumber ``kappa_B`` [rad/m] of the least-decaying free wave, unfolded from its
    phase per bay ``Im gamma`` onto the space harmonic nearest the free rail's ``(m w^2/EI)^(1/4)``,
    and its attenuation per bay ``-Re gamma`` [Np]; ``omega`` [rad/s] any shape."""
    from ._checks import check_inputs

    check_inputs("bending_wavenumber", track, omega)
    return _bending_wavenumber(track, omega)


def bending_wave_speed(track, omega):
    """Phase speed ``c_B = omega / kappa_B`` [m/s] of the least-decaying free wave
    (:func:`bending_wavenumber`): the Doppler peaks of a moving harmonic force lie near
    ``f0 (1 -+ v / c_B)^-1``."""
    kappa, _ = bending_wavenumber(track, omega)
    return jnp.asarray(omega) / kappa


def critical_speed(track, n_frequencies: int = 4000):
    """Critical speed [m/s] and the frequency [Hz] where it occurs: the least phase speed of a
    propagating free wave (:func:`bending_wave_speed`) on ``n_frequencies`` log-spaced
    frequencies from 1 Hz to the valid range (propagating: its amplitude decays by less than a
    factor ``e`` over ten radians of phase, 5.5 dB per wavelength: ``-Re gamma < 0.1 kappa_B l``;
    below the track's cut-on the decaying static bowl has ``-Re gamma`` about ``kappa_B l``).  A load moving at this speed
    travels with a free wave and its response grows without bound but for damping."""
    from ._checks import max_frequency

    from ._checks import check_inputs

    check_inputs("critical_speed", track)
    _check_int("critical_speed", "n_frequencies", n_frequencies, 16, 10**6)
    f = np.geomspace(1.0, max_frequency(track), n_frequencies)
    omega = 2.0 * np.pi * f
    kappa, attenuation = (np.asarray(a) for a in bending_wavenumber(track, omega))
    propagating = (attenuation < 0.1 * kappa * float(track.sleeper_spacing)) & (kappa > 0)
    speed = np.where(propagating, omega / kappa, np.inf)
    i = int(np.argmin(speed))
    return float(speed[i]), float(f[i])

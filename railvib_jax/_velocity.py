"""Spatial Fourier transform of G and the velocity-dependent moving-point coefficients.

    G^_w(kappa; x0) = int G_w(x|x0) exp(-i kappa x) dx                     (seed Appendix A1)

in closed form: the bay integrals of the Floquet representation (docs/theory.md, T9) are

    int_a^b phi0(y) exp(-s y) dy = [s^3, s^2, s, 1] (Phi(b) e^{-sb} - Phi(a) e^{-sa}) / (lam - kappa^4),
    s = i kappa,                                                           (T11)

(``Phi' = B Phi`` with the companion matrix ``B``), and the sum over bays is a geometric
series per wave, ``sum_N (mu_j e^{-i kappa l})^N``.  Where ``lam - kappa^4`` is small the
0/0 of (T11) is avoided by Gauss-Legendre quadrature of the same (entire) integrand.

The moving-point coefficients at finite speed (seed eqs. 4, 6):

    a_n(w0; v) = (1/2pi) int dkappa  g_n(w0 + v kappa, kappa),
    g_n(w, kappa) = (1/l) int_0^l exp(-i (kappa - k_n) xi) G^_w(-kappa; xi) dxi,        (T12)

which tend to the low-velocity ``a_n(w0)`` as ``v -> 0`` (Fourier inversion at zero offset).
The kappa-integral is evaluated with composite Gauss-Legendre panels in ``theta``, ``kappa = c tan
theta``, over ``|kappa| <= K``, ``K = min(1000/m, 0.9 (w_max - |w0|) / v)`` so that every frequency
``w0 + v kappa`` stays in the validated range; the Euler integrand decays like ``1/(EI kappa^4)``,
so the omitted tail is below ``2 / (3 EI K^3)`` (1e-15 m/N for Table 1 at 500 km/h).  The
integrand's poles and the rules split at them are in railvib_jax._kappa_rules (docs/theory.md
section 4).

Writing ``G`` as the free rail's Green's function less that of the support forces
``G(l p|x0) / alpha_s`` gives the support form of the integrand, with no quadrature over the bay:

    g_n(w, kappa) = W(kappa, w) [delta_n0 - G^_w(kappa - k_n; 0) / (l alpha_s(w))],       (T12b)

``W`` the free rail's transform (:func:`free_rail_transform`).  It loses digits to
cancellation where ``W`` grows (``kappa`` and the frequency tending to 0 together).  With the
support's transform itself summed over the lattice of bay harmonics,
``G^_w(q; 0) = W(q) alpha_s / (alpha_s + (1/l) sum_j W(q - k_j))``, it becomes the lattice form

    g_0 = c / (1 + c / W(kappa)),   g_n = -W(kappa - k_n) / (1 + c / W(kappa))  (n != 0),
    c = l alpha_s(w) + sum_(j != 0) W(kappa - k_j),                                       (T12c)

rational in ``W`` with no cancellation anywhere: (T12) and the (T16) correction of both rails
use it at every node (:func:`_lattice_transforms`); (T12) and (T12b) are kept as independent
checks (tests).  Beyond the correction rule's reach the free rail's part of the (T16) bracket is
added along contours in the complex ``kappa``-plane (:func:`offset_tail`).  The Timoshenko
rail's integrand decays like ``W ~ 1 / ((kGA - m v^2) kappa^2)``, so the tail beyond ``K`` is
0.05-1.6 % of ``max |a_n|`` (Table 1's supports, 300-2000 Hz, 100-300 km/h); beyond ``K`` the
support part of the integrand is below 1e-4 of ``W``, and the free rail's part is added
(:func:`free_rail_tail`).  For that rail the 2 x 24-node bay quadrature of (T12) aliases beyond
``|kappa| ~ 180/m`` (2 % of ``W`` at 300/m); (T12c) has no quadrature over the bay.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _green, _inputs, _rail, tracks
from ._kappa_rules import (
    CORRECTION_NODES,
    VELOCITY_TRANSFER_RANGE,
    correction_rule,
    default_kappa_nodes,
    kappa_rule,
    timoshenko_rule,
)
from ._quadrature import gauss_legendre
from ._supports import support_receptance_scalar

__all__ = [
    "transform_scalar",
    "support_harmonic_transforms",
    "moving_coefficients_scalar",
    "receptance_transform",
    "moving_receptance_coefficients",
    "moving_transfer_coefficients",
    "free_rail_transform",
    "free_rail_tail",
    "free_rail_pole_bound",
    "offset_tail",
]

_SMALL = 1e-3  # |lam - kappa^4| l^4 below this: quadrature instead of (T11)
_FALLBACK_NODES = 16


_gl = gauss_legendre


def _resolvent_row(rail, kappa):
    """``(r, den)`` with ``e0^T (A - s I)^-1 = r / den``, ``s = i kappa``: by Cayley-Hamilton
    ``r = e0^T (A^3 + s A^2 + (s^2 - sigma) A + (s^3 - sigma s) I)`` and
    ``den = -(s^4 - sigma s^2 - tau) = tau - sigma kappa^2 - kappa^4`` (T11); for the Euler rail
    ``r = (s^3, s^2, s, 1)`` and ``den = lam - kappa^4``."""
    s = 1j * kappa
    if rail.model == "euler":
        return jnp.stack([s**3, s**2, s, jnp.ones_like(s)]), rail.lam - kappa**4
    rows = _rail.row_powers(rail, 4)
    coef = jnp.stack([s**3 - rail.sigma * s, s**2 - rail.sigma, s, jnp.ones_like(s)])
    return coef @ rows, rail.lam - rail.sigma * kappa**2 - kappa**4


def _static_zero(x) -> bool:
    """Whether ``x`` is the Python number 0 (known while tracing)."""
    return isinstance(x, (int, float)) and x == 0


def _bay_integral(rail, kappa, a, b):
    """``int_a^b phi0(y) exp(-i kappa y) dy`` (4-vector), closed form with a quadrature fallback."""
    s = 1j * kappa
    row, den = _resolvent_row(rail, kappa)
    u, w = _gl(_FALLBACK_NODES)
    scale = jnp.maximum(jnp.abs(b - a), 1e-300)
    small = jnp.abs(den) * scale**4 < _SMALL
    safe_den = jnp.where(small, 1.0, den)
    # Phi(0) = I: a static lower limit 0 (the usual case) needs no second transfer matrix.
    start = jnp.eye(4) if _static_zero(a) else _rail.transfer_matrix(rail, a) * jnp.exp(-s * a)
    closed = row @ (_rail.transfer_matrix(rail, b) * jnp.exp(-s * b) - start) / safe_den
    y = a + (b - a) * u
    quad = (b - a) * (_rail.row0(rail, y).T * (w * jnp.exp(-s * y))[:, None]).sum(axis=0)
    return jnp.where(small, quad, closed)


def transform_scalar(track, ops, kappa, xi):
    """``G^_w(kappa; xi)`` [m^2/N] for ``0 <= xi < l`` from precomputed bay operators.

    ``xi`` the Python number 0 (a load at a support: the ballast and ground forces) is the
    same formula with the two partial bay integrals known (the whole bay and nothing) and
    ``Phi(0) e3 = e3``: one bay integral instead of three."""
    l = track.sleeper_spacing
    psi_full = _bay_integral(ops.rail, kappa, 0.0, l)
    mu = ops.waves.multiplier
    q = mu * jnp.exp(-1j * kappa * l)
    r = mu * jnp.exp(1j * kappa * l)
    e_d = ops.decaying[0] + ops.decaying[1]
    later = jnp.einsum("j,jab->ab", q / (1.0 - q), ops.decaying)  # the bays beyond, geometric series
    earlier = jnp.einsum("j,jab->ab", r / (1.0 - r), ops.growing)
    if _static_zero(xi):
        return (psi_full @ (e_d + later - earlier))[3] / ops.bending
    psi_right = _bay_integral(ops.rail, kappa, xi, l)
    psi_left = _bay_integral(ops.rail, kappa, 0.0, xi)
    e_g = ops.growing[0] + ops.growing[1]
    right = psi_right @ e_d + psi_full @ later
    left = psi_left @ e_g + psi_full @ earlier
    return (right - left) @ _rail.load_column_inverse(ops.rail, xi) / ops.bending


def transform_any_scalar(track, kappa, x0, omega):
    """``G^_w(kappa; x0)`` for any ``x0``: ``G^(kappa; y + p l) = exp(-i kappa p l) G^(kappa; y)``."""
    n0, y = _green.reduce_to_bay(x0, track.sleeper_spacing)
    ops = _green.bay_operators(track, omega)
    return jnp.exp(-1j * kappa * n0 * track.sleeper_spacing) * transform_scalar(track, ops, kappa, y)


def _bay_transforms(track, omega, speed, kappa, n_max: int, frozen: bool = False):
    """``g_n(w0 + v kappa, kappa)`` (T12) for every node ``kappa``: shape (n_kappa, 2 n_max + 1).

    With ``frozen`` the frequency is ``w0`` at every node: the low-velocity integrand, whose
    ``kappa``-integral against ``exp(i kappa d)`` is known in closed form (T15, T16).
    """
    l = track.sleeper_spacing
    u_x, w_x = _gl(24)
    u_x = np.concatenate([0.5 * u_x, 0.5 + 0.5 * u_x])  # two panels on the bay
    w_x = np.concatenate([0.5 * w_x, 0.5 * w_x])
    xi = l * u_x
    k_n = 2.0 * np.pi * np.arange(-n_max, n_max + 1) / l
    fixed = _green.bay_operators(track, omega) if frozen else None

    def per_kappa(kap):
        ops = fixed if frozen else _green.bay_operators(track, omega + speed * kap)
        g_hat = jax.vmap(lambda x: transform_scalar(track, ops, -kap, x))(xi)  # (n_xi,)
        phase = jnp.exp(-1j * (kap - k_n[:, None]) * xi[None, :])  # (2n+1, n_xi)
        return (phase * (w_x * g_hat)[None, :]).sum(axis=1)  # (1/l) int dxi -> mean over u

    return jax.lax.map(per_kappa, kappa, batch_size=64)


def _free_rail_stiffnesses(track, branch):
    """``(EI*, kGA*)`` [N m^2, N] of the rail with hysteretic loss on the ``branch`` (the sign of
    the frequency: ``K (1 - i eta branch)``); ``kGA*`` is None for the Euler rail."""
    eta = _rail._loss(track)
    bending = track.rail_bending_stiffness * (1.0 - 1j * eta * branch)
    if track.rail_model == "euler":
        return bending, None
    shear = track.rail_shear_coefficient * track.rail_shear_modulus * track.rail_mass_per_length / track.rail_density
    return bending, shear * (1.0 - 1j * eta * branch)


def _free_rail_parts(track, omega, branch=None):
    """``(n1, n0, d2, d1, d0)``: the free rail's transform at ``omega`` [rad/s] as a rational
    function of ``Q = kappa^2``, ``W = (n1 Q + n0) / (d2 Q^2 + d1 Q + d0)`` (:func:`free_rail_transform`;
    the Euler rail: ``n1 = d1 = 0``, ``n0 = 1``).  ``branch`` as there."""
    bending, shear = _free_rail_stiffnesses(track, jnp.sign(omega) if branch is None else branch)
    m_w2 = track.rail_mass_per_length * omega**2
    if shear is None:
        return 0.0, 1.0, bending, 0.0, -m_w2
    rot_w2 = track.rail_density * track.rail_second_moment * omega**2
    n1, n0 = bending / shear, 1.0 - rot_w2 / shear
    return n1, n0, bending, -rot_w2 - m_w2 * n1, -m_w2 * n0


def _rational(parts, kappa, inverse=False):
    """``W`` (or ``1 / W`` with ``inverse``) from :func:`_free_rail_parts` at ``kappa``."""
    n1, n0, d2, d1, d0 = parts
    q = kappa**2
    num, den = n1 * q + n0, (d2 * q + d1) * q + d0
    return den / num if inverse else num / den


def free_rail_transform(track, omega, kappa, branch=None):
    """``W(kappa, w) = int G_free(x) exp(-i kappa x) dx`` [m^2/N] of the unsupported rail at ``omega``
    [rad/s] (even in ``kappa`` [1/m]): ``1 / (EI* kappa^4 - m w^2)`` for the Euler rail; for the
    Timoshenko rail (T22), with ``b = EI* kappa^2 - rho I w^2``,
    ``W = (1 + b / kGA*) / (kappa^2 b - m w^2 (1 + b / kGA*))``.

    ``branch`` (default ``sign(omega)``) is the sign of the frequency in the hysteretic
    stiffnesses: given, ``W`` is that branch's rational function of ``kappa`` and ``omega``,
    which may then be complex (the contours of :func:`offset_tail`)."""
    return _rational(_free_rail_parts(track, omega, branch), kappa)


def free_rail_pole_bound(track, omega, speed, branch):
    """An upper bound [1/m] of ``|kappa|`` at the poles of ``W(kappa, w0 + v kappa)``
    (:func:`free_rail_transform` on ``branch``; ``omega`` w0 [rad/s], ``speed`` v [m/s], 0 for
    the frozen ``W(kappa, w0)``): Fujiwara's bound ``2 max(|p3/p4|, |p2/p4|^(1/2), |p1/p4|^(1/3),
    |p0/(2 p4)|^(1/4))`` on the quartic ``P(kappa) = kappa^2 b - m w^2 (1 + b / kGA*)``, ``b =
    EI* kappa^2 - rho I w^2``, ``w = w0 + v kappa``, whose coefficients are

        p4 = (EI* - rho I v^2)(1 - m v^2 / kGA*)
        p3 = -2 rho I w0 v - 2 (m / kGA*) w0 v (EI* - 2 rho I v^2)
        p2 = -rho I w0^2 - m v^2 - (m / kGA*) w0^2 (EI* - 6 rho I v^2)
        p1 = -2 m w0 v + 4 (m / kGA*) rho I w0^3 v
        p0 = -m w0^2 + (m / kGA*) rho I w0^4

    (the Euler rail: ``rho I = 0``, ``1 / kGA* = 0``)."""
    bending, shear = _free_rail_stiffnesses(track, branch)
    m, w0, v = track.rail_mass_per_length, omega, speed
    if shear is None:
        rot, flex = 0.0, 0.0
    else:
        rot, flex = track.rail_density * track.rail_second_moment, m / shear
    p4 = (bending - rot * v**2) * (1.0 - flex * v**2)
    p3 = -2.0 * rot * w0 * v - 2.0 * flex * w0 * v * (bending - 2.0 * rot * v**2)
    p2 = -rot * w0**2 - m * v**2 - flex * w0**2 * (bending - 6.0 * rot * v**2)
    p1 = -2.0 * m * w0 * v + 4.0 * flex * rot * w0**3 * v
    p0 = -m * w0**2 + flex * rot * w0**4
    terms = jnp.stack(
        [jnp.abs(p3 / p4), jnp.abs(p2 / p4) ** 0.5, jnp.abs(p1 / p4) ** (1 / 3), jnp.abs(p0 / (2.0 * p4)) ** 0.25]
    )
    return 2.0 * jnp.max(terms, axis=0)


#: Gauss-Legendre nodes on each line of the contours of :func:`offset_tail`.
CONTOUR_NODES = 32


def offset_tail(track, omega, speed, k_top, offsets):
    """``(1/2pi) int_{|kappa| > K} exp(i kappa d) [W(kappa, w0 + v kappa) - W(kappa, w0)] dkappa``
    [m/N] for each offset ``d`` in ``offsets`` [m] (``W``: :func:`free_rail_transform`; ``K =
    k_top`` [1/m], ``omega`` w0 [rad/s], ``speed`` v [m/s]): the free rail's part of the (T16)
    correction beyond its rule (docs/theory.md section 10).

    Each half-line is turned onto a vertical line, ``int_a^{+-inf} = int`` over ``kappa = a + i s
    tau``, ``tau >= 0``, ``s = sign d`` (+1 at ``d = 0``), where ``exp(i kappa d) = exp(i a d)
    exp(-tau |d|)`` decays instead of oscillating: exact by Cauchy's theorem where no pole of
    ``W`` lies beyond ``K`` (``W`` decays like ``kappa^-2`` or faster, so the arcs at infinity
    vanish, at ``d = 0`` too).  The moving term's hysteretic stiffnesses jump where ``w0 + v kappa``
    changes sign (``kappa_j = -w0 / v``): a half-line that holds ``kappa_j`` is two pieces, each
    with its own branch, turned at ``K`` and at ``kappa_j``.  On each line ``tau = c (1 - u) / u``,
    ``c = |a| / (1 + |a d|)`` (the scale of ``W`` or of ``exp(-tau |d|)``, the smaller), and
    ``CONTOUR_NODES``-point Gauss-Legendre in ``u`` on ``(0, 1]``: the integrand is smooth there,
    ``W c / u^2`` tending to a constant as ``u -> 0``.  Where a pole may lie beyond ``K``
    (:func:`free_rail_pole_bound` ``>= K``: within about a kilohertz of the top of the validated
    range at high speed) the tail is 0.
    """
    t, w = (a[None, :] for a in gauss_legendre(CONTOUR_NODES))  # (1, nodes) against the offsets
    d = jnp.asarray(offsets)[:, None]  # (offsets, 1)
    s = jnp.where(d < 0, -1.0, 1.0)

    def line(a, f):
        """``int_a^{+inf} exp(i kappa d) f(kappa) dkappa`` along ``kappa = a + i s tau``."""
        c = jnp.abs(a) / (1.0 + jnp.abs(a * d))
        tau = c * (1.0 - t) / t
        kappa = a + 1j * s * tau
        return jnp.sum(1j * s * w * c / t**2 * jnp.exp(1j * a * d - tau * jnp.abs(d)) * f(kappa), axis=-1)

    moving = lambda branch: lambda k: free_rail_transform(track, omega + speed * k, k, branch)  # noqa: E731
    frozen = lambda k: free_rail_transform(track, omega, k)  # noqa: E731
    k_jump = -omega / speed
    total = 0.0
    reach = free_rail_pole_bound(track, omega, 0.0, jnp.sign(omega))
    for side in (1.0, -1.0):
        a = side * k_top
        branch = jnp.where(omega + speed * a == 0, side, jnp.sign(omega + speed * a))
        jump = side * k_jump > k_top
        k_safe = jnp.where(jump, k_jump, 2.0 * a)
        beyond = jnp.where(jump, line(k_safe, moving(-branch)) - line(k_safe, moving(branch)), 0.0)
        total = total + side * (line(a, moving(branch)) + beyond - line(a, frozen))
        reach = jnp.maximum(reach, free_rail_pole_bound(track, omega, speed, branch))
        reach = jnp.maximum(reach, jnp.where(jump, free_rail_pole_bound(track, omega, speed, -branch), 0.0))
    return jnp.where(reach < k_top, total / (2.0 * np.pi), 0.0)


#: Gauss-Legendre nodes on each of the three panels per side of :func:`free_rail_tail`.
_TAIL_NODES = 16


def free_rail_tail(track, omega, speed, k_top):
    """``(1/2pi) int_{|kappa| > K} W(kappa, w0 + v kappa) dkappa`` [m/N] (``W``:
    :func:`free_rail_transform`; ``K = k_top`` [1/m], ``omega`` w0 [rad/s], ``speed`` v [m/s]).

    Gauss-Legendre in ``u = K / |kappa|`` on ``(0, 1]``, where ``K W / u^2`` is smooth (it tends
    to ``1 / (K (kGA - m v^2))``), split where the moving frequency changes sign (the hysteretic
    jump, on the side ``-sign w0`` at ``u = v K / |w0|``): three panels a side.  The poles of
    ``W`` lie at the free rail's wavenumbers of phase speed about ``v`` (``|kappa| < 30/m`` in the
    validated range), so for ``K`` of 100/m or more the rule is exact to rounding (1e-16 of the
    tail against adaptive quadrature); where ``K`` falls below those wavenumbers (within a few
    hundred Hz of the top of the validated range at 300 km/h and more) it is not resolved.
    """
    t, w = gauss_legendre(_TAIL_NODES)
    total = 0.0
    reach = speed * k_top
    for side in (1.0, -1.0):
        u_jump = jnp.where(side * omega < 0, reach / jnp.maximum(jnp.abs(omega), reach), 1.0)
        for lo, hi in ((0.0, 0.5 * u_jump), (0.5 * u_jump, u_jump), (u_jump, 1.0)):
            u = lo + (hi - lo) * t
            kappa = side * k_top / u
            total = total + jnp.sum(
                (hi - lo) * w * k_top / u**2 * free_rail_transform(track, omega + speed * kappa, kappa)
            )
    return total / (2.0 * np.pi)


def _support_transforms(track, omega, speed, kappa, n_max: int, frozen: bool = False):
    """``g_n(w0 + v kappa, kappa)`` in the support form (T12b) for every node ``kappa`` (an
    independent check of :func:`_lattice_transforms`, in the tests): shape
    (n_kappa, 2 n_max + 1); one transform at a support per harmonic, no bay quadrature.  With
    ``frozen`` the frequency is ``w0`` at every node (as in :func:`_bay_transforms`)."""
    l = track.sleeper_spacing
    k_n = 2.0 * np.pi * np.arange(-n_max, n_max + 1) / l
    delta = (k_n == 0).astype(float)

    def at(w, ops, alpha, kap):
        g_hat = jax.vmap(lambda q: transform_scalar(track, ops, q, 0.0))(kap - k_n)
        return free_rail_transform(track, w, kap) * (delta - g_hat / (l * alpha))

    if frozen:
        ops, alpha = _green.bay_operators(track, omega), support_receptance_scalar(track, omega)
        return jax.lax.map(lambda kap: at(omega, ops, alpha, kap), kappa, batch_size=64)

    def per_kappa(kap):
        w = omega + speed * kap
        return at(w, _green.bay_operators(track, w), support_receptance_scalar(track, w), kap)

    return jax.lax.map(per_kappa, kappa, batch_size=64)


#: Terms ``|i| <= LATTICE_TERMS`` of the lattice sum of (T12c) taken one by one; beyond them the
#: free rail's transform is summed through its expansion in ``1 / kappa^2`` (:func:`_lattice_rest`).
LATTICE_TERMS = 8
#: Terms of that expansion: at ``|kappa| >= (LATTICE_TERMS + 1/2) 2 pi / l`` the ratio of its terms is
#: ``(k l)^2 / (2 pi 8.5)^2 <= 0.05`` (``k`` the free rail's wavenumber) at every frequency of the
#: validated range (``k l <= 12``), to which the rules keep every node ``w0 + v kappa``, on a bay of
#: any length; eight terms leave below 1e-12 of the sum (tests/test_velocity.py: against a direct
#: sum, bays of 0.6-20 m, both rails).
LATTICE_SERIES = 8
#: A wavenumber [in units of 2 pi / l] at which ``W`` stands in for a term that is not used
#: (finite: 56.5 / l, beyond the free rail's wavenumbers, at most about 12 / l in the validated range).
LATTICE_STAND_IN = LATTICE_TERMS + 1.0
#: Bernoulli numbers ``B_2 .. B_10`` of the Euler-Maclaurin sums in :func:`_hurwitz_zeta`.
_BERNOULLI = (1.0 / 6.0, -1.0 / 30.0, 1.0 / 42.0, -1.0 / 30.0, 5.0 / 66.0)


def _hurwitz_zeta(s: int, a):
    """``zeta(s, a) = sum_(j >= 0) (a + j)^-s`` for an integer ``s >= 2`` and ``a >= 8.5``: the
    Euler-Maclaurin formula with five Bernoulli terms (remainder below 1e-11 of the sum)."""
    total = a ** (1 - s) / (s - 1) + 0.5 * a ** (-s)
    rising, factorial = float(s), 2.0  # s (s+1) .. (s+2k-2) and (2k)!
    for k, bernoulli in enumerate(_BERNOULLI, start=1):
        total = total + bernoulli / factorial * rising * a ** (-s - 2 * k + 1)
        rising *= (s + 2 * k - 1) * (s + 2 * k)
        factorial *= (2 * k + 1) * (2 * k + 2)
    return total


def _lattice_rest(track, parts, kappa):
    """``R(kappa) = sum_(j != 0) W(kappa - k_j)`` [m^2/N] (the free rail's transform ``W`` at the
    nodes' frequencies, ``parts`` from :func:`_free_rail_parts`, each of the shape of ``kappa``).

    ``R`` is periodic in ``kappa`` but for its missing term: with ``kappa = kappa_r + k_m``,
    ``|kappa_r| <= pi / l``, the terms ``W(kappa_r - k_i)``, ``|i| <= LATTICE_TERMS`` (less
    ``i = -m``, which is ``W(kappa)``), and beyond them ``W = sum_p c_p q^(-2p)`` summed term
    by term, ``sum_(|i| > J) (kappa_r - k_i)^(-2p) = (l / 2 pi)^(2p) [zeta(2p, J + 1 - x) +
    zeta(2p, J + 1 + x)]``, ``x = kappa_r l / 2 pi`` (Hurwitz zeta functions).  Where ``|m| > J``
    the missing term lies in that sum and is taken out of it (it is small there)."""
    l = track.sleeper_spacing
    cell = 2.0 * np.pi / l
    j = LATTICE_TERMS
    i = np.arange(-j, j + 1).reshape((1,) * jnp.ndim(kappa) + (-1,))
    m = jnp.round(kappa / cell)
    reduced = kappa - m * cell
    own = i == -m[..., None]
    # The own term's value is not used; a finite stand-in keeps its derivative finite.
    q = jnp.where(own, LATTICE_STAND_IN * cell, reduced[..., None] - cell * i)
    near = jnp.sum(jnp.where(own, 0.0, _rational(tuple(jnp.asarray(c)[..., None] for c in parts), q)), axis=-1)
    n1, n0, d2, d1, d0 = parts
    coef = [n1 / d2, (n0 - d1 * n1 / d2) / d2]  # c_p of W = sum_p c_p Q^-p, Q = q^2
    for _ in range(2, LATTICE_SERIES):
        coef.append(-(d1 * coef[-1] + d0 * coef[-2]) / d2)
    x = reduced / cell
    far = sum(
        c / cell ** (2 * p) * (_hurwitz_zeta(2 * p, j + 1.0 - x) + _hurwitz_zeta(2 * p, j + 1.0 + x))
        for p, c in enumerate(coef, start=1)
    )
    beyond = jnp.abs(m) > j
    return near + far - jnp.where(beyond, _rational(parts, jnp.where(beyond, kappa, LATTICE_STAND_IN * cell)), 0.0)


def support_harmonic_transforms(track, omega, harmonics):
    """``G^_w(k_m; 0)`` [m^2/N] at the bay harmonics ``k_m = 2 pi m / l`` for the integers ``m`` in
    ``harmonics`` (an array of integer values, which may be traced), at one ``omega`` [rad/s]: the
    transform of the receptance to a unit force on a support, by the lattice identity of (T12c)
    (docs/theory.md section 4; T13a in section 8),

        G^(q; 0) = W(q) alpha_s / (alpha_s + (1/l) sum_j W(q - k_j)),

    whose lattice sum is the same at every bay harmonic, ``sum_j W(k_j) = W(0) + R(0)``
    (:func:`_lattice_rest`).  Written with ``D_0 = 1 / W(0)`` (the free rail's dispersion
    polynomial at 0, finite everywhere) as ``G^(k_m; 0) = alpha_s e_m / (alpha_s D_0 + (1 + R(0)
    D_0) / l)``, ``e_0 = 1``, ``e_m = W(k_m) D_0``: at ``omega = 0`` it gives ``l alpha_s`` and 0,
    the equilibrium of the support reactions.  No bay operators and no quadrature."""
    l = track.sleeper_spacing
    m = jnp.asarray(harmonics, dtype=jnp.float64)
    parts = _free_rail_parts(track, omega)
    d_0 = _rational(parts, 0.0, inverse=True)
    rest = _lattice_rest(track, parts, jnp.zeros(()))
    alpha = support_receptance_scalar(track, omega)
    # W(k_0) = W(0) is not used (e_0 = 1) and may be infinite: a finite stand-in there.
    k_m = 2.0 * np.pi * jnp.where(m == 0.0, LATTICE_STAND_IN, m) / l
    e_m = jnp.where(m == 0.0, 1.0, _rational(parts, k_m) * d_0)
    return alpha * e_m / (alpha * d_0 + (1.0 + rest * d_0) / l)


def _lattice_transforms(track, omega, speed, kappa, n_max: int, frozen: bool = False):
    """``g_n(w0 + v kappa, kappa)`` [m^2/N] at every node ``kappa`` [1/m] in the lattice form
    (T12c): shape (n_kappa, 2 n_max + 1); with ``frozen`` the frequency is ``w0`` at every node.

    ``g_0 = c / (1 + c / W(kappa))`` and ``g_n = -W(kappa - k_n) / (1 + c / W(kappa))``, ``n != 0``,
    with ``c = l alpha_s(w) + R(kappa)`` (:func:`_lattice_rest`): the support form (T12b) with
    the support's transform summed over the lattice (docs/theory.md section 4).  No quadrature
    over the bay and no cancellation where ``W`` grows (``kappa`` and ``w`` tending to 0
    together), so it serves at every node."""
    l = track.sleeper_spacing
    k_n = 2.0 * np.pi * np.arange(-n_max, n_max + 1) / l
    kappa = jnp.asarray(kappa)
    if frozen:
        w = jnp.broadcast_to(omega, kappa.shape)
        alpha = support_receptance_scalar(track, omega)
    else:
        w = omega + speed * kappa
        alpha = jax.vmap(lambda f: support_receptance_scalar(track, f))(w)
    parts = tuple(jnp.broadcast_to(c, kappa.shape) for c in _free_rail_parts(track, w))
    c = l * alpha + _lattice_rest(track, parts, kappa)
    share = 1.0 / (1.0 + c * _rational(parts, kappa, inverse=True))  # W / (W + c)
    # W(kappa - k_0) = W(kappa) is not used (g_0 has its own form) and may be infinite.
    q = jnp.where((k_n == 0)[None, :], LATTICE_STAND_IN * 2.0 * np.pi / l, kappa[:, None] - k_n[None, :])
    shifted = _rational(tuple(p[:, None] for p in parts), q)
    return jnp.where((k_n == 0)[None, :], (c * share)[:, None], -shifted * share[:, None])


def moving_coefficients_scalar(track, omega, speed, n_max: int, n_kappa: int):
    """Velocity-dependent ``a_{-n_max..n_max}(w0; v)`` [m/N] (T12) at one ``omega`` [rad/s].

    The integrand in the lattice form (T12c) at every node.  For the Timoshenko rail: the
    central, inner and outer rules of :func:`railvib_jax._kappa_rules.timoshenko_rule`, and the
    free rail's tail beyond ``K`` (:func:`free_rail_tail`) added to ``a_0``."""
    if track.rail_model == "timoshenko":
        (k_c, w_c), (k_s, w_s), k_top = timoshenko_rule(track, omega, speed, n_kappa)
        a = w_c @ _lattice_transforms(track, omega, speed, k_c, n_max) + w_s @ _lattice_transforms(
            track, omega, speed, k_s, n_max
        )
        return a.at[n_max].add(free_rail_tail(track, omega, speed, k_top))
    kappa, weights = kappa_rule(track, omega, speed, n_kappa)
    return weights @ _lattice_transforms(track, omega, speed, kappa, n_max)


def moving_offset_coefficients_scalar(track, omega, speed, offsets, n_max: int, n_kappa: int):
    """Velocity-dependent transfer coefficients ``c_{-n_max..n_max}(w0; v; d)`` [m/N] (T16) for
    each offset ``d`` in ``offsets`` (receiver minus source position [m]): shape (len, 2 n_max + 1).

    ``c_n(w0; v; d) = c_n(w0; d) + exp(-i k_n d) int dkappa/2pi exp(i kappa d) [g_n(w0 + v kappa,
    kappa) - g_n(w0, kappa)]``: the low-velocity ``c_n`` (T15, closed form T15a) plus the velocity
    correction, whose integrand decays like ``kappa^-7`` instead of ``kappa^-4`` (so the
    oscillating factor ``exp(i kappa d)`` need only be resolved where the correction lives;
    the Timoshenko rail's like ``kappa^-2``), integrated by :func:`correction_rule` and, beyond
    its reach, for the free rail's part, by :func:`offset_tail`.  Beyond ``|d| >
    VELOCITY_TRANSFER_RANGE`` only the low-velocity part is kept.
    """
    from ._transfer import offset_coefficients_scalar

    l = track.sleeper_spacing
    kappa, weights, k_top = correction_rule(track, omega, speed, n_kappa)
    moving = _lattice_transforms(track, omega, speed, kappa, n_max)
    frozen = _lattice_transforms(track, omega, speed, kappa, n_max, frozen=True)
    k_n = 2.0 * np.pi * np.arange(-n_max, n_max + 1) / l
    offsets = jnp.asarray(offsets)
    correction = (weights[None, :] * jnp.exp(1j * offsets[:, None] * kappa[None, :])) @ (moving - frozen)
    correction = correction.at[:, n_max].add(offset_tail(track, omega, speed, k_top, offsets))
    correction = jnp.where(jnp.abs(offsets)[:, None] <= VELOCITY_TRANSFER_RANGE, correction, 0.0)
    low = jax.vmap(lambda d: offset_coefficients_scalar(track, omega, d, n_max))(offsets)
    return low + jnp.exp(-1j * offsets[:, None] * k_n[None, :]) * correction


@jax.jit
def _transform(track, kappa, x0, omega):
    ok = jnp.all(jnp.abs(omega) <= _inputs.max_omega(track)) & jnp.all(jnp.isfinite(kappa)) & jnp.all(jnp.isfinite(x0))
    omega = _checks.traced(
        jnp.asarray(omega),
        ok,
        "receptance_transform: omega above the validated range of the track, or a non-finite kappa, x0 or omega",
    )
    return jnp.vectorize(functools.partial(transform_any_scalar, track))(kappa, x0, omega)


@_checks.public
def receptance_transform(track, kappa, x0, omega):
    """Spatial Fourier transform ``G^_w(kappa; x0) = int G_w(x|x0) exp(-i kappa x) dx`` [m^2/N].

    Valid range: ``omega`` [rad/s] real, finite, ``|omega| <= 2 pi max_frequency(track)`` (the
    rail wavenumber ``|k| l <= 12``; 13.5 kHz for Table 1); ``kappa`` [1/m] and ``x0`` [m] real
    and finite.

    Closed form (seed Appendix A1; docs/theory.md T11).  ``kappa`` [1/m] real, ``x0`` [m]
    any position, ``omega`` [rad/s]; all broadcast.
    """
    _inputs.check_inputs("receptance_transform", track, omega, kappa=kappa, x0=x0)
    track = tracks.traced_track("receptance_transform", track)
    return _transform(track, kappa, x0, omega)


@functools.partial(jax.jit, static_argnames=("n_max", "n_kappa"))
def _moving(track, omega, speed, n_max, n_kappa):
    ok = jnp.all(jnp.abs(omega) <= _inputs.max_omega(track)) & jnp.all(jnp.isfinite(speed) & (speed > 0))
    speed = _checks.traced(
        jnp.asarray(speed),
        ok,
        "moving_receptance_coefficients: speed must be finite and > 0 m/s and omega within the validated range of the track",
    )
    fn = lambda w, v: moving_coefficients_scalar(track, w, v, n_max, n_kappa)  # noqa: E731
    return jnp.vectorize(fn, signature="(),()->(n)")(omega, speed)


@_checks.public
def moving_receptance_coefficients(track, omega, speed, n_max: int, *, n_kappa: int | None = None):
    """Velocity-dependent moving-point coefficients ``a_{-n_max..n_max}(omega; v)`` [m/N].

    Valid range: ``speed`` [m/s] finite and > 0; ``omega`` [rad/s] real, finite, ``|omega| <= 2
    pi max_frequency(track)`` (the rail wavenumber ``|k| l <= 12``; 13.5 kHz for Table 1).

    ``y_v(t) = sum_n a_n(w0; v) exp(-i (w0 + W_n) t)`` is the rail displacement under a unit
    force ``exp(-i w0 t)`` moving at ``speed`` v [m/s] (seed eqs. 4, 6; docs/theory.md T12);
    they tend to :func:`receptance_coefficients` as v -> 0 (for hysteretic losses at
    ``omega = 0``, to the static solution with complex stiffnesses: see docs/theory.md).
    """
    name = "moving_receptance_coefficients"
    n_max = _checks.integer(name, "n_max", n_max, 0, 1000)
    n_kappa = default_kappa_nodes() if n_kappa is None else _checks.integer(name, "n_kappa", n_kappa, 16, 1 << 16)
    _inputs.check_inputs(name, track, omega, speed=speed)
    track = tracks.traced_track(name, track)
    _checks.positive(name, "speed", speed, "m/s")  # eager on concrete speeds; traced ones are checked in _moving
    return _moving(track, omega, speed, n_max, n_kappa)


@functools.partial(jax.jit, static_argnames=("n_max", "n_kappa"))
def _moving_transfer(track, omega, speed, offsets, n_max, n_kappa):
    ok = (
        (jnp.abs(omega) <= _inputs.max_omega(track))
        & jnp.isfinite(speed)
        & (speed > 0)
        & jnp.all(jnp.isfinite(offsets))
    )
    speed = _checks.traced(
        jnp.asarray(speed),
        ok,
        "moving_transfer_coefficients: speed must be finite and > 0 m/s, omega within the validated range of the track and every offset finite",
    )
    return moving_offset_coefficients_scalar(track, omega, speed, offsets, n_max, n_kappa)


@_checks.public
def moving_transfer_coefficients(track, omega, speed, offsets, n_max: int, *, n_kappa: int | None = None):
    """Velocity-dependent transfer coefficients ``c_{-n_max..n_max}(omega; v; d)`` [m/N] (T16).

    Valid range: ``speed`` [m/s] finite and > 0; ``omega`` [rad/s] real, finite, ``|omega| <= 2
    pi max_frequency(track)`` (the rail wavenumber ``|k| l <= 12``; 13.5 kHz for Table 1);
    ``offsets`` [m] finite.

    The moving-source counterpart of :func:`railvib_jax.transfer_coefficients`: a unit force
    ``exp(-i omega t)`` at ``vt - p_j`` moving at ``speed`` v [m/s] and a receiver moving with it
    at offset ``d = p_j - p_i`` [m] ahead; the receiver's displacement is
    ``sum_n exp(i k_n p_j) c_n(omega; v; d) exp(-i (omega + W_n) t)``.  Tends to the low-velocity
    ``c_n(omega; d)`` as v -> 0.  For ``|d| > 25 m`` only the low-velocity part is kept
    (docs/theory.md section 10).

    Args:
        track: the track (unbatched).
        omega: angular frequency [rad/s], a scalar.
        speed: v [m/s], a scalar > 0.
        offsets: 1-d array of offsets ``d`` [m].
        n_max: highest harmonic (static int >= 0).
        n_kappa: nodes of the wavenumber rule of the velocity correction (keyword, static,
            32-65536; default ``CORRECTION_NODES`` = 3072, accuracy in docs/theory.md section 10;
            the Timoshenko rail's rule has twice as many).

    Returns:
        complex128 array (len(offsets), 2 n_max + 1) [m/N].
    """
    name = "moving_transfer_coefficients"
    n_max = _checks.integer(name, "n_max", n_max, 0, 1000)
    n_kappa = CORRECTION_NODES if n_kappa is None else _checks.integer(name, "n_kappa", n_kappa, 32, 1 << 16)
    _inputs.check_inputs(name, track, omega, speed=speed, offsets=offsets)
    track = tracks.traced_track(name, track)
    _checks.scalar(name, "omega", omega)
    _checks.scalar(name, "speed", speed)
    _checks.positive(name, "speed", speed, "m/s")
    if np.ndim(offsets) != 1:
        raise _checks.InputError(
            name, "offsets", f"must be a 1-d array of offsets [m], got shape {np.shape(offsets)}", separator=" "
        )
    return _moving_transfer(track, omega, speed, jnp.asarray(offsets, dtype=jnp.float64), n_max, n_kappa)

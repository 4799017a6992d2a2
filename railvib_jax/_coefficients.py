"""Fourier coefficients of the point receptance through a sleeper bay, in closed form.

    a_n(w) = (1/l) int_0^l G_w(x|x) exp(+i k_n x) dx,   k_n = 2 pi n / l      (T10)

(Nordborg, eqs. 4-7, low-velocity limit).  Inside the bay ``alpha(x) = G(x|x) =
phi0(x) . E_d . phi3(-x) / EI*`` is a sum of products of two solutions of ``w'''' = lam w``,
so it solves the constant-coefficient equation whose characteristic roots are the sums of
two of ``k, -k, ik, -ik``:

    Q(D) alpha = 0,   Q(s) = s (s^4 - 16 lam) (s^4 + 4 lam) = s^9 - 12 lam s^5 - 64 lam^2 s.

Integrating ``exp(-p x) Q(D) alpha`` by parts over the bay with ``p = -i k_n`` (so
``exp(-p l) = 1``) and using the bay symmetry ``alpha(l - x) = alpha(x)`` (odd derivatives
change sign between the two ends; ``alpha'(0+) = 0``) leaves only the odd derivatives of
``alpha`` at ``0+`` (docs/theory.md, T10a):

    a_n = (2/l) [P^2 alpha_3 + P alpha_5 + alpha_7 - 12 lam alpha_3] / ((P^2 - 16 lam)(P^2 + 4 lam)),
    P = -k_n^2,   n != 0,

and the derivatives are read off the projector: with ``Phi^(j)(0) = B^j`` (``B`` the companion
matrix, ``B^4 = lam I``),

    alpha_m = sum_j C(m, j) (-1)^(m-j) lam^(floor(j/4) + floor((m-j)/4)) E_d[j mod 4, 3 - (m-j) mod 4] / EI*.

The bay mean ``a_0`` follows from the Green (Lagrange) identity for ``w'''' = lam w``,
``int u w dx = -[u''' w_lam - u'' w_lam' + u' w_lam'' - u w_lam''']`` (``w_lam = dw/dlam``),
over the half bay:

    a_0 = (2 / (l EI*)) tr(E_d Phi(-l/2) dPhi(l/2)/dlam)                                   (T10b)

No quadrature, no root ``k``: both forms are entire in ``lam`` (``w = 0`` is an ordinary
point).  Rounding: ``a_0`` grows like ``eps exp(|k| l)`` (half bay), ``a_n`` like
``eps / |P^2 - 16 lam|`` relative to ``|16 lam|`` near ``k_n = 2k`` (``k l = n pi``, the
pinned-pinned condition), which the rail loss keeps above ``eta_r``: about 1e-13 relative for
Table 1 at f_pp.  ``method="quadrature"`` is the Gauss-Legendre quadrature of (T10), an
independent evaluation that checks the closed form in tests/test_coefficients.py.
"""

from __future__ import annotations

import functools
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _green, _inputs, _rail, tracks
from ._beam import krylov, krylov_derivative, lam_part, matrix_from_krylov
from ._quadrature import gauss_legendre

__all__ = [
    "receptance_coefficients",
    "default_nodes",
    "coefficients_scalar",
    "half_coefficients_scalar",
    "quadrature_coefficients_scalar",
    "METHODS",
]

METHODS = ("closed", "quadrature")


def default_nodes(n_max: int) -> int:
    """Gauss-Legendre nodes on the half bay for ``method="quadrature"`` up to ``n_max``.

    Measured (tests/test_coefficients.py): on Table 1 up to 2.5 kHz, 12 nodes give
    ``a_0..a_6`` to 1e-14 of ``|a_0|``, and ``a_0..a_10`` need 22 nodes (2e-15; 18 nodes:
    5e-10); the default is ``12 + n_max``.
    """
    return 12 + int(n_max)


def _derivative_weights(m: int):
    """Constant (4, 4) matrices ``(W0, W1)`` with ``EI* alpha^(m)(0+) = sum(E_d (W0 + lam W1))``
    (the gather formula in the module docstring; lam appears at most once for m <= 7)."""
    w = np.zeros((2, 4, 4))
    for j in range(m + 1):
        i = m - j
        w[j // 4 + i // 4, j % 4, 3 - i % 4] += comb(m, j) * (-1) ** i
    assert m <= 7
    return w


_WEIGHTS = {m: _derivative_weights(m) for m in (3, 5, 7)}


def _derivative_at_support(lam, e_d, m: int):
    """``EI* alpha^(m)(0+)`` from the projector ``E_d`` (4, 4)."""
    w0, w1 = _WEIGHTS[m]
    return jnp.sum(e_d * (w0 + lam * w1))


def _bay_mean(lam, e_d, half):
    """``EI* (1/half) int_0^half alpha dx`` by the Green identity (T10b)."""
    s, t, u, v = krylov(lam, half)
    ds, dt, du, dv = krylov_derivative(lam, half)
    # d/dlam of Phi(half): the Krylov derivatives, plus the explicit lam of the lower rows.
    d_phi = matrix_from_krylov(lam, ds, dt, du, dv) + lam_part(s, t, u, v)
    phi_minus = matrix_from_krylov(lam, s, -t, u, -v)  # Phi(-half) = Phi(half)^-1
    return jnp.sum(e_d * _green.matmul(phi_minus, d_phi).T) / half  # tr(E_d Phi(-h) dPhi(h))


def _timoshenko_half_coefficients(bay, l, n_max: int):
    """(T10c): the closed form of (T10a, T10b) for any rail with ``s^4 = sigma s^2 + tau``.

    ``alpha(x)`` solves ``Q(D) alpha = 0`` with ``Q(s) = s R(s^2)``,
    ``R(u) = (u^2 - 4 sigma u - 16 tau)(u^2 - 2 sigma u + sigma^2 + 4 tau)`` (roots: sums of two
    of ``+-s1, +-s2``), so by parts ``a_n = (2/l) N(P) / R(P)``, ``P = -k_n^2``,
    ``N(P) = sum_{j odd} q_j sum_{i odd < j} P^((j-1-i)/2) alpha_i`` (``q_j`` the coefficients
    of ``Q``; ``alpha_i`` the odd derivatives at ``0+``, read off ``E_d`` with the rows
    ``e0^T A^j`` and columns ``(-A)^i e3``).  The bay mean is the Green identity with the
    Frechet derivative of ``exp(A x)`` in the direction ``e3 e0^T`` (the ``A_30`` entry), taken
    by forward-mode differentiation of the series.
    """
    rail = bay.rail
    e_d = _green.decaying_projector(bay)
    m_js = _rail.row_powers(rail, 8) @ e_d @ _rail.column_powers(rail, 8).T  # [j, i]
    odd = {m: sum(comb(m, j) * m_js[j, m - j] for j in range(m + 1)) for m in (1, 3, 5, 7)}
    sig, tau = rail.sigma, rail.lam
    r3, r2, r1, r0 = (
        -6.0 * sig,
        9.0 * sig**2 - 12.0 * tau,
        -4.0 * sig**3 + 16.0 * sig * tau,
        -16.0 * tau * (sig**2 + 4.0 * tau),
    )
    q = {9: 1.0, 7: r3, 5: r2, 3: r1, 1: r0}
    p = -((2.0 * np.pi * np.arange(1, n_max + 1)) ** 2) / l**2  # P = -k_n^2
    num = 0.0
    for j, qj in q.items():
        for i in range(1, j, 2):
            num = num + qj * p ** ((j - 1 - i) // 2) * odd[i]
    den = (p * p - 4.0 * sig * p - 16.0 * tau) * (p * p - 2.0 * sig * p + sig**2 + 4.0 * tau)
    half = 0.5 * l
    bending, shear, rot = 1.0 / rail.a[1, 2], 1.0 / rail.a[0, 3], -rail.a[2, 1]

    def phi_of(a30):
        m_w2 = -a30
        sigma = -(rot / bending + m_w2 / shear)
        tau_ = (m_w2 / bending) * (1.0 - rot / shear)
        r = _rail.Rail(rail.model, tau_, sigma, rail.a.at[3, 0].set(a30), rail.load)
        return _rail.transfer_matrix(r, half)

    a30 = rail.a[3, 0]
    phi_h, d_phi = jax.jvp(phi_of, (a30,), (jnp.ones_like(a30),))
    phi_minus = _rail.phi_inverse_from(rail, _rail.fundamental(rail, half))
    a_0 = jnp.sum(e_d * _green.matmul(phi_minus, d_phi).T) / half
    return jnp.concatenate([a_0[None], (2.0 / l) * num / den]) / bay.bending


def half_coefficients_scalar(track, omega, n_max: int):
    """``a_0..a_n_max(omega)`` [m/N] at one scalar ``omega`` [rad/s] (``a_-n = a_n``), closed form."""
    bay = _green.one_bay(track, omega)
    if bay.rail.model != "euler":
        return _timoshenko_half_coefficients(bay, track.sleeper_spacing, n_max)
    lam = bay.lam
    l = track.sleeper_spacing
    e_d = _green.decaying_projector(bay)
    d3, d5, d7 = (_derivative_at_support(lam, e_d, m) for m in (3, 5, 7))
    p = -((2.0 * np.pi * np.arange(1, n_max + 1)) ** 2) / l**2  # P = -k_n^2, n = 1..n_max
    num = p * p * d3 + p * d5 + d7 - 12.0 * lam * d3
    den = (p * p - 16.0 * lam) * (p * p + 4.0 * lam)
    a_0 = _bay_mean(lam, e_d, 0.5 * l)
    return jnp.concatenate([a_0[None], (2.0 / l) * num / den]) / bay.bending


def coefficients_scalar(track, omega, n_max: int):
    """``a_{-n_max..n_max}(omega)`` [m/N] at one scalar ``omega`` [rad/s], closed form (T10a, T10b)."""
    half = half_coefficients_scalar(track, omega, n_max)
    return jnp.concatenate([half[:0:-1], half])


def quadrature_coefficients_scalar(track, omega, n_max: int, n_nodes: int):
    """(T10) by Gauss-Legendre quadrature of ``G(x|x)`` on the half bay (``n_nodes`` nodes)."""
    half = 0.5 * track.sleeper_spacing
    u, wts = gauss_legendre(n_nodes)
    ops = _green.bay_operators(track, omega)
    alpha = jax.vmap(lambda xi: _green.point_receptance_scalar(ops, xi))(half * u)
    n = np.arange(-n_max, n_max + 1)
    cos = np.cos(np.pi * n[:, None] * u[None, :]) * wts[None, :]  # k_n x = pi n u
    return jnp.asarray(cos) @ alpha


@functools.partial(jax.jit, static_argnames=("n_max", "method", "n_nodes"))
def _coefficients(track, omega, n_max, method, n_nodes):
    omega = _checks.traced(omega, jnp.abs(omega) <= _inputs.max_omega(track), _RANGE_MESSAGE)
    if method == "closed":
        fn = functools.partial(coefficients_scalar, track, n_max=n_max)
    else:
        fn = functools.partial(quadrature_coefficients_scalar, track, n_max=n_max, n_nodes=n_nodes)
    return jnp.vectorize(fn, signature="()->(n)")(omega)


_RANGE_MESSAGE = "receptance_coefficients: |omega| is above the validated range of the track (railvib_jax.max_frequency) or not finite"


@_checks.public
def receptance_coefficients(track, omega, n_max: int, *, method: str = "closed", n_nodes: int | None = None):
    """Fourier coefficients ``a_{-n_max..n_max}(omega)`` of the point receptance [m/N].

    Valid range: ``omega`` [rad/s] real, finite, ``|omega| <= 2 pi max_frequency(track)`` (the
    rail wavenumber ``|k| l <= 12``; 13.5 kHz for Table 1).

    ``G_w(x|x) = sum_n a_n exp(-i k_n x)`` (Nordborg eq. 4, low-velocity limit),
    ``a_n = a_{-n}``.  Index ``n_max + n`` holds ``a_n``.

    Args:
        track: the track.
        omega: angular frequency [rad/s], any shape.
        n_max: highest harmonic (static int >= 0).
        method: ``"closed"`` (default: exact closed form, docs/theory.md T10a-b) or
            ``"quadrature"`` (Gauss-Legendre on the half bay, the reference).
        n_nodes: quadrature nodes for ``method="quadrature"`` (default :func:`default_nodes`).

    Returns:
        complex128 array of shape ``omega.shape + (2 n_max + 1,)`` [m/N].

    Example:
        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> from railvib_jax import receptance_coefficients, tracks
        >>> a = receptance_coefficients(tracks.table1(), 0.0, n_max=1)
        >>> round(float(a[2].real) * 1e12, 2)  # a_1(0) [1e-12 m/N]; the paper: about -82.5
        -82.42
    """
    name = "receptance_coefficients"
    n_max = _checks.integer(name, "n_max", n_max, 0, 1000)
    _checks.one_of(name, "method", method, METHODS)
    n_nodes = default_nodes(n_max) if n_nodes is None else _checks.integer(name, "n_nodes", n_nodes, 1, 4096)
    tracks.check_track(name, track)
    track = tracks.traced_track(name, track)
    _inputs.check_frequency(name, track, omega)
    return _coefficients(track, omega, n_max, method, n_nodes if method == "quadrature" else 0)

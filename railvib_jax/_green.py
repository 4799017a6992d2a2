"""Green's function of the infinite, periodically supported rail (Euler-Bernoulli or Timoshenko).

Written here for the Euler rail; the Timoshenko rail (``track.rail_model = "timoshenko"``,
state ``(w, psi, M, Q)``, :mod:`railvib_jax._rail`, docs/theory.md T22) uses the same algebra
with its own ``Phi(x) = exp(A x)``, the load column ``e3 / load`` (``load = -1``: the shear
force jumps) and the dispersion quadratic from the traces of ``C = (P + P^-1) / 2``.

Construction (docs/theory.md, section 2).  With the state ``z = (w, w', w'', w''')``
the rail between supports obeys ``z(x) = Phi(x) z(0)`` (Krylov transfer matrix,
``lam = m w^2 / EI*``), and a support at ``x = n l`` makes ``w'''`` jump by
``-w / (alpha_s EI*)`` (matrix ``J``).  The one-bay map from just right of a
support to just right of the next is ``P = J Phi(l)``; its eigenvalues are the
Floquet multipliers ``mu = e^gamma`` in reciprocal pairs, with
``c = cosh gamma`` solving the dispersion quadratic (T7; written here
in Krylov functions, so it is entire in ``w^2``).

A unit force at ``x0`` makes ``w'''`` jump by ``1/EI*``.  The jump splits into
the part carried by the two right-decaying waves (``E_d``, |mu| < 1), which is
the state just right of the load, and minus the part carried by the two
left-decaying waves (``E_g = I - E_d``), which is the state just left of it.
The spectral projectors are polynomials in ``P``:

    F_j = (C - c_j' I) / (c_j - c_j'),        C = (P + P^-1) / 2,
    E_j = (P - mu_j^-1 I) F_j / (mu_j - mu_j^-1),      E_gj = F_j - E_j,

so for ``x0`` in bay 0 and ``x = N l + y`` (``0 <= y < l``)

    G(x|x0) = + phi0(y) . [sum_j mu_j^N  E_j ] . phi3(-x0) / EI*    (x >= x0),
    G(x|x0) = - phi0(y) . [sum_j mu_j^-N E_gj] . phi3(-x0) / EI*    (x <  x0),

with ``phi0(y)`` the first row of ``Phi(y)`` and ``phi3(-x0)`` the last column of
``Phi(-x0)``.  Everything is closed form; ``w = 0`` is an ordinary point of
every expression (the static receptance needs no separate limit), and no
root of ``k^4`` is ever chosen.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import _cmath as cmath
from . import _rail
from ._beam import krylov, matrix_from_krylov
from ._supports import hysteretic, support_receptance_scalar

__all__ = [
    "FloquetWaves",
    "OneBay",
    "one_bay",
    "decaying_projector",
    "matmul",
    "dispersion_polynomial",
    "bay_operators",
    "green_scalar",
    "green_from_operators",
    "point_receptance_scalar",
    "LIMITING_LOSS",
]

#: Rail loss factor used in place of an exact zero, so that a track with every loss set to zero
#: still has a unique outgoing (decaying) wave in its pass bands: the limiting-absorption
#: principle.  Any nonzero rail loss factor is used as given (the derivative with respect to
#: it is exact either way).
LIMITING_LOSS = 1e-10


class FloquetWaves(NamedTuple):
    """The two free (Floquet) wave types of the periodic rail at one frequency.

    ``y(x + l) = multiplier * y(x)`` for the wave decaying towards +x.  Ordered with
    the least-decaying (propagating) wave first.

    Attributes:
        gamma: propagation constants ``gamma = log(multiplier)`` [-] (per bay), Re < 0.
        multiplier: ``mu = exp(gamma)`` [-], |mu| < 1.
        cosh_gamma: ``cosh(gamma)`` [-], the roots of the dispersion quadratic.
    """

    gamma: jax.Array
    multiplier: jax.Array
    cosh_gamma: jax.Array


class BayOperators(NamedTuple):
    lam: jax.Array  # k^4 [1/m^4] (Timoshenko: tau)
    bending: jax.Array  # EI* [N m^2]: the load divisor (Timoshenko: -1)
    decaying: jax.Array  # (2, 4, 4) E_j
    growing: jax.Array  # (2, 4, 4) E_gj
    waves: FloquetWaves
    rail: _rail.Rail


def _stable_quadratic_roots(b, d):
    """Roots of ``c^2 - b c + d = 0`` without cancellation."""
    root = cmath.sqrt(b * b - 4.0 * d)
    root = jnp.where((jnp.conj(b) * root).real >= 0.0, root, -root)
    big = 0.5 * (b + root)
    return big, d / big


def _decaying_multiplier(c):
    """``mu`` with ``cosh(gamma) = c`` and |mu| <= 1 (the wave decaying towards +x)."""
    s = cmath.sqrt(c * c - 1.0)
    s = jnp.where((jnp.conj(c) * s).real >= 0.0, s, -s)
    return 1.0 / (c + s)


def rail_lambda(track, omega):
    """``k^4 = m w^2 / EI*`` [1/m^4] and ``EI*`` [N m^2] with the rail loss factor."""
    eta = track.rail_loss_factor
    eta = eta + jnp.where(eta == 0.0, LIMITING_LOSS, 0.0)
    bending = hysteretic(track.rail_bending_stiffness, eta, omega)
    return track.rail_mass_per_length * omega**2 / bending, bending


def matmul(a, b):
    """``a @ b`` for small matrices (last two axes) as a broadcast multiply-sum, which XLA fuses
    with its neighbours (a batched ``dot`` of 4x4 blocks is a slow library call on the CPU)."""
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


class OneBay(NamedTuple):
    """The one-bay map at one frequency (T7, T8)."""

    lam: jax.Array  # k^4 [1/m^4] (Timoshenko: tau)
    bending: jax.Array  # EI* [N m^2]: a unit force makes the state jump by e3 / bending (Timoshenko: -1)
    c: jax.Array  # (2,): cosh(gamma) of the two wave types, the roots of (T7)
    mu: jax.Array  # (2,): multipliers of the waves decaying towards +x, |mu| <= 1
    decaying: jax.Array  # (2, 4, 4): E_1, E_2, projectors on the right-decaying waves (T8)
    type_projector: jax.Array  # (4, 4): F_1 = E_1 + E_g1, both waves of type 1 (F_2 = I - F_1)
    rail: _rail.Rail


class _BayMap(NamedTuple):
    lam: jax.Array
    bending: jax.Array
    p: jax.Array  # (4, 4): P = J Phi(l)
    p_inv: jax.Array  # (4, 4): P^-1
    b: jax.Array  # c1 + c2
    d: jax.Array  # c1 c2
    rail: _rail.Rail


def _bay_map(track, omega) -> _BayMap:
    """The one-bay map ``P`` and its inverse, and the dispersion quadratic ``c^2 - b c + d`` (T7)."""
    rail = _rail.rail_at(track, omega)
    alpha = support_receptance_scalar(track, omega)
    row3 = jnp.asarray([0.0, 0.0, 0.0, 1.0])
    if rail.model == "euler":
        lam, bending = rail_lambda(track, omega)
        s, t, u, v = krylov(lam, track.sleeper_spacing)
        # Dispersion quadratic c^2 - b c + d = 0 (T7, in Krylov form).
        inv = 1.0 / (2.0 * bending * alpha)
        b = 2.0 * s - v * inv
        d = s * s - lam * u * u + (t * u - v * s) * inv
        g = 2.0 * inv  # 1 / (alpha EI*): the jump of w''' per unit w at a support
        phi, phi_inv = matrix_from_krylov(lam, s, t, u, v), matrix_from_krylov(lam, s, -t, u, -v)
    else:
        lam, bending = rail.lam, rail.load
        c = _rail.fundamental(rail, track.sleeper_spacing)
        phi, phi_inv = _rail.phi_from(rail, c), _rail.phi_inverse_from(rail, c)
        g = 1.0 / (alpha * bending)  # a support makes the state jump by -g w e3
    p = phi - g * row3[:, None] * phi[0][None, :]  # J Phi(l), J = I - g e3 e0^T
    p_inv = phi_inv + g * phi_inv[:, 3][:, None] * (1.0 - jnp.sign(jnp.arange(4.0)))[None, :]  # Phi(-l) J^-1
    if rail.model != "euler":
        # C = (P + P^-1) / 2 has the eigenvalues c_1, c_2, each twice: b = c1 + c2, d = c1 c2.
        cc = 0.5 * (p + p_inv)
        b = 0.5 * jnp.trace(cc)
        d = 0.5 * (b * b - 0.5 * jnp.sum(cc * cc.T))
    return _BayMap(lam, bending, p, p_inv, b, d, rail)


def dispersion_polynomial(track, omega, kappa):
    """``D(kappa) = (cos kappa l - c_1)(cos kappa l - c_2) = cos^2 kappa l - b cos kappa l + d`` [-]
    at ``omega`` [rad/s]: zero exactly where a free Floquet wave of the track has the (complex)
    wavenumber ``kappa`` [1/m] modulo ``2 pi / l`` (T7).  Written with the coefficients of the
    dispersion quadratic, so no root is chosen and it is analytic in ``kappa``."""
    bay = _bay_map(track, omega)
    c = jnp.cos(kappa * track.sleeper_spacing)
    return c * (c - bay.b) + bay.d


def one_bay(track, omega) -> OneBay:
    """The Floquet waves and their right-decaying projectors at one frequency (T7, T8).

    One Krylov evaluation at ``x = l`` gives ``Phi(l)`` and ``Phi(-l)``; ``P = J Phi(l)`` and
    ``P^-1 = Phi(-l) J^-1`` are a row and a column update, and the projectors need a single
    4x4 product ``P F_1`` (``F_2 = I - F_1``).
    """
    lam, bending, p, p_inv, b, d, rail = _bay_map(track, omega)
    c1, c2 = _stable_quadratic_roots(b, d)
    mu1, mu2 = _decaying_multiplier(c1), _decaying_multiplier(c2)
    eye = jnp.eye(4, dtype=p.dtype)
    f1 = (0.5 * (p + p_inv) - c2 * eye) / (c1 - c2)
    pf1 = matmul(p, f1)
    beta1, beta2 = 1.0 / (mu1 - 1.0 / mu1), 1.0 / (mu2 - 1.0 / mu2)
    e1 = beta1 * (pf1 - f1 / mu1)  # (P - I/mu1) F1 / (mu1 - 1/mu1)
    e2 = beta2 * ((p - pf1) - (eye - f1) / mu2)  # (P - I/mu2) F2 / (mu2 - 1/mu2)
    return OneBay(lam, bending, jnp.stack([c1, c2]), jnp.stack([mu1, mu2]), jnp.stack([e1, e2]), f1, rail)


def decaying_projector(bay: OneBay):
    """``E_d = E_1 + E_2`` (4, 4): the state just right of a unit load is ``E_d e3 / EI*``."""
    return bay.decaying[0] + bay.decaying[1]


def bay_operators(track, omega) -> BayOperators:
    """Floquet waves and spectral projectors of the one-bay map at one frequency, ordered
    least-decaying wave first (T7, T8; :func:`one_bay`)."""
    bay = one_bay(track, omega)
    f = jnp.stack([bay.type_projector, jnp.eye(4, dtype=bay.type_projector.dtype) - bay.type_projector])
    swap = jnp.abs(bay.mu[1]) > jnp.abs(bay.mu[0])
    order = lambda a: jnp.where(swap, a[::-1], a)  # noqa: E731  (least decaying first)
    waves = FloquetWaves(gamma=order(jnp.log(bay.mu)), multiplier=order(bay.mu), cosh_gamma=order(bay.c))
    return BayOperators(bay.lam, bay.bending, order(bay.decaying), order(f - bay.decaying), waves, bay.rail)


def _row0(rail, y):
    """``phi0(y)``, the first row of ``Phi(y)`` (Euler: the Krylov functions (S, T, U, V))."""
    return _rail.row0(rail, y)


def _col3_of_inverse(rail, x0):
    """The last column of ``Phi(-x0)`` (Euler: ``(V(-x0), U(-x0), T(-x0), S(-x0))``; T, V odd)."""
    return _rail.load_column_inverse(rail, x0)


def reduce_to_bay(x, l):
    """``x = n l + y`` [m], the bay index ``n`` and the in-bay position ``y`` (``0 <= y < l``,
    or within 1e-9 l of a support ``n l``, ``|y| <= 1e-9 l``).

    Within 1e-9 l of a support ``n = round(x / l)``, elsewhere ``floor(x / l)``: XLA may compute
    a position (``x0 + s l``, say) again in each fusion that uses it, some copies with a fused
    multiply-add, and on a support those copies fall on either side of it; ``floor`` would put
    them a bay apart, so that a bay index from one copy and an in-bay position from another
    describe a point a bay away.  Rounded, every copy names the same support and ``y`` is an
    ulp from 0: G and its first two derivatives are continuous there, so that ulp changes them
    by an ulp; the third derivative jumps at a support, where either side's value is one."""
    q = x / l
    near = jnp.round(q)
    n = jnp.where(jnp.abs(q - near) <= 1e-9, near, jnp.floor(q))
    return n, x - n * l


def green_scalar(track, x, x0, omega):
    """``G_w(x|x0)`` [m/N] for scalar ``x``, ``x0`` [m] and ``omega`` [rad/s]."""
    return green_from_operators(bay_operators(track, omega), track.sleeper_spacing, x, x0)


def green_from_operators(ops: BayOperators, l, x, x0, derivative: int | str = 0):
    """``G_w(x|x0)`` [m/N] from precomputed bay operators (scalar ``x``, ``x0`` [m]); with
    ``derivative = d`` (0-3, static) its d-th derivative in the receiver position ``x``
    [m/N/m^d]: row d of ``Phi(y)`` in place of row 0 (``Phi`` maps the state
    ``(w, w', w'', w''')``; Euler rail), so the bending moment ``-EI* d^2 G / dx^2`` is
    exact too.  ``derivative="moment"`` (Timoshenko rail): the bending moment ``M = EI* psi'``
    per unit force [m], row 2 of its ``Phi(y)``."""
    n0, x0r = reduce_to_bay(x0, l)
    n1, y = reduce_to_bay(x, l)
    nx = jax.lax.stop_gradient(n1 - n0)  # the receiver's bay, the source's bay 0 (the track is periodic)
    right = (nx > 0) | ((nx == 0) & (y >= x0r))
    powers = jnp.exp(jnp.abs(nx) * jnp.log(ops.waves.multiplier))  # mu_j^|N|
    mat = jnp.where(
        right,
        jnp.einsum("j,jab->ab", powers, ops.decaying),
        -jnp.einsum("j,jab->ab", powers, ops.growing),
    )
    if derivative == "moment":  # Timoshenko: state 2 of (w, psi, M, Q) is the moment M [N m per N]
        row = _rail.transfer_matrix(ops.rail, y)[2]
    else:
        row = _row0(ops.rail, y) if derivative == 0 else _row(ops.rail, y, derivative)
    return row @ mat @ _col3_of_inverse(ops.rail, x0r) / ops.bending


def green_at_support(ops: BayOperators, l, k, x0):
    """``G_w(k l | x0)`` [m/N]: the receiver exactly on support ``k`` (an integer-valued
    array), the source anywhere.  The receiver's bay is the integer ``k - n0`` and ``y = 0``,
    so no ``floor`` of a position that lies on a bay boundary is taken (rounding could put such
    a point in either bay; G is continuous there, but a bay index and an in-bay position
    rounded apart would be one bay off)."""
    n0, x0r = reduce_to_bay(x0, l)
    nx = jax.lax.stop_gradient(k - n0)
    right = nx >= 1  # at nx = 0 the receiver is at the left end of the source's bay: left of it
    powers = jnp.exp(jnp.abs(nx) * jnp.log(ops.waves.multiplier))
    mat = jnp.where(right, jnp.einsum("j,jab->ab", powers, ops.decaying), -jnp.einsum("j,jab->ab", powers, ops.growing))
    return mat[0] @ _col3_of_inverse(ops.rail, x0r) / ops.bending


def _row(rail, y, d):
    """Row ``d`` of ``Phi(y)`` for Euler (``d^d w / dx^d``); ``e0^T A^d Phi(y)`` in general."""
    return _rail.derivative_row(rail, y, d)


def point_receptance_scalar(ops: BayOperators, x):
    """``G(x|x)`` [m/N] for ``0 <= x < l`` from precomputed bay operators."""
    e_d = ops.decaying[0] + ops.decaying[1]
    if ops.rail.model == "euler":
        s, t, u, v = krylov(ops.lam, x)  # one evaluation serves phi0(x) and phi3(-x)
        row, col = jnp.stack([s, t, u, v]), jnp.stack([-v, u, -t, s])
    else:
        row, col = _row0(ops.rail, x), _col3_of_inverse(ops.rail, x)
    return jnp.sum(row[:, None] * e_d * col[None, :]) / ops.bending

"""Euler-Bernoulli beam: Krylov functions and the field transfer matrix.

For ``w'''' = lam w`` (``lam = k^4``) the solution with initial state
``z(0) = (w, w', w'', w''')`` is ``z(x) = Phi(x) z(0)`` with (docs/theory.md, T6)

    Phi(x) = [[S,     T,     U,     V],
              [lam V, S,     T,     U],
              [lam U, lam V, S,     T],
              [lam T, lam U, lam V, S]]

and the (scaled) Krylov functions

    S = sum_j lam^j x^(4j)   / (4j)!      = (cosh kx + cos kx) / 2
    T = sum_j lam^j x^(4j+1) / (4j+1)!    = (sinh kx + sin kx) / (2k)
    U = sum_j lam^j x^(4j+2) / (4j+2)!    = (cosh kx - cos kx) / (2k^2)
    V = sum_j lam^j x^(4j+3) / (4j+3)!    = (sinh kx - sin kx) / (2k^3).

The power series are entire in ``lam``: no root ``k`` is chosen, ``lam = 0`` (the static
case) is an ordinary point, and for real ``lam >= 0`` every term is positive, so the sums have
no cancellation.  They are summed by Horner's rule (a rolled loop) with :data:`N_TERMS` terms, enough for
``|k x| <= K_X_MAX`` (one whole bay at the top of the validated range): the first omitted
term is below ``12^64 / 64! = 1.6e-20`` of the leading one there (tests/test_green.py checks
against the closed forms above).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "krylov",
    "krylov_derivative",
    "transfer_matrix",
    "krylov_rows",
    "matrix_from_krylov",
    "lam_part",
    "K_X_MAX",
    "N_TERMS",
]

#: The largest |k x| for which the series (and the transfer-matrix algebra built on it)
#: are used; the rounding error of the Floquet projectors grows like eps * exp(2 |k l|).
K_X_MAX = 12.0
#: Terms of each series: (K_X_MAX)^(4 N) / (4 N)! = 1.6e-20 for N = 16.
N_TERMS = 16

# Row r holds 1/(4j + r)! for j = 0..N_TERMS-1: the Horner coefficients of S, T, U, V.
_COEFFS = np.array([[1.0 / math.factorial(4 * j + r) for j in range(N_TERMS)] for r in range(4)], dtype=np.float64)
assert np.all(np.isfinite(_COEFFS)) and _COEFFS[0, 0] == 1.0
assert K_X_MAX ** (4 * N_TERMS) / math.factorial(4 * N_TERMS) < 1e-19
# d/dlam: row r holds (j + 1)/(4j + 4 + r)!, the series of x^-(r+4) dF_r/dlam.
_DCOEFFS = np.array(
    [[(j + 1.0) / math.factorial(4 * j + 4 + r) for j in range(N_TERMS)] for r in range(4)], dtype=np.float64
)
# d^2/dlam^2: row r holds (j + 1)(j + 2)/(4j + 8 + r)!, the series of x^-(r+8) d^2F_r/dlam^2.
_D2COEFFS = np.array(
    [[(j + 1.0) * (j + 2.0) / math.factorial(4 * j + 8 + r) for j in range(N_TERMS)] for r in range(4)],
    dtype=np.float64,
)


def _horner(coeffs, t):
    """The four series ``sum_j coeffs[r, j] t^j`` (r = 0..3) by Horner's rule.

    A rolled loop over the terms on a stacked (4, ...) accumulator: the same arithmetic as
    unrolled code at run time, a much smaller program to compile and differentiate.  The four
    results come out by ``split`` (whose transpose is one concatenate), not by indexing.
    """
    reversed_coeffs = jnp.asarray(coeffs[:, ::-1].T.copy())  # (N_TERMS, 4), highest power first
    shape = (4,) + (1,) * t.ndim
    acc = jnp.broadcast_to(reversed_coeffs[0].reshape(shape), (4,) + t.shape).astype(t.dtype)
    acc = jax.lax.fori_loop(1, N_TERMS, lambda j, a: a * t[None] + reversed_coeffs[j].reshape(shape), acc)
    return [part.reshape(t.shape) for part in jnp.split(acc, 4)]


def krylov(lam, x):
    """Scaled Krylov functions ``(S, T, U, V)`` of ``w'''' = lam w`` at ``x``.

    Differentiated by its own rule, not through the Horner loop: ``d/dlam`` is
    :func:`krylov_derivative` and ``d/dx`` is ``(S, T, U, V)' = (lam V, S, T, U)`` (term by term;
    the truncated series agree with it to the first omitted term), so reverse mode stores eight
    values per point instead of the loop's carries and needs no reverse loop.

    Args:
        lam: ``k^4`` [1/m^4], complex, any shape broadcasting with ``x``.
        x: position [m], real.

    Returns:
        Tuple of four complex arrays: S [-], T [m], U [m^2], V [m^3].
    """
    return _krylov(*_canonical(lam, x))


def _canonical(*args):
    """The arguments as results of a JAX operation: a value vmapped from a NumPy array stays a
    NumPy constant inside the batch tracer, which a custom derivative rule traced under ``jit`` and
    ``jvp`` refuses ("non-canonical constant")."""
    return tuple(jnp.asarray(a) + 0 for a in args)


def _series(coeffs, lam, x, power: int):
    """``x^power (s, x t, x^2 u, x^3 v)`` with ``(s, t, u, v)`` the four series of ``coeffs`` at
    ``lam x^4``: the Krylov functions (power 0) and their lam-derivatives (4, 8)."""
    s, t, u, v = _horner(coeffs, lam * x**4)
    scale = x**power
    return scale * s, scale * x * t, scale * x**2 * u, scale * x**3 * v


@jax.custom_jvp
def _krylov(lam, x):
    """:func:`krylov` on JAX arrays, with its derivative rule."""
    return _series(_COEFFS, lam, x, 0)


@_krylov.defjvp
def _krylov_jvp(primals, tangents):
    lam, x = primals
    d_lam, d_x = tangents
    s, t, u, v = _krylov(lam, x)
    ds, dt, du, dv = _krylov_derivative(lam, x)
    tangent = (ds * d_lam + lam * v * d_x, dt * d_lam + s * d_x, du * d_lam + t * d_x, dv * d_lam + u * d_x)
    return (s, t, u, v), tangent


def krylov_derivative(lam, x):
    """``d(S, T, U, V)/dlam`` at ``x`` [m^4, m^5, m^6, m^7]: the series differentiated term by term.

    Differentiated by its own rule as :func:`krylov` is: ``d/dlam`` the second derivative series,
    ``d/dx`` that of ``(lam V, S, T, U)``, i.e. ``(V + lam dV/dlam, dS/dlam, dT/dlam, dU/dlam)``.
    """
    return _krylov_derivative(*_canonical(lam, x))


@jax.custom_jvp
def _krylov_derivative(lam, x):
    """:func:`krylov_derivative` on JAX arrays, with its derivative rule."""
    return _series(_DCOEFFS, lam, x, 4)


@_krylov_derivative.defjvp
def _krylov_derivative_jvp(primals, tangents):
    lam, x = primals
    d_lam, d_x = tangents
    ds, dt, du, dv = _krylov_derivative(lam, x)
    v = _krylov(lam, x)[3]
    d2s, d2t, d2u, d2v = _series(_D2COEFFS, lam, x, 8)  # d^2/dlam^2 [m^8, m^9, m^10, m^11]
    tangent = (
        d2s * d_lam + (v + lam * dv) * d_x,
        d2t * d_lam + ds * d_x,
        d2u * d_lam + dt * d_x,
        d2v * d_lam + du * d_x,
    )
    return (ds, dt, du, dv), tangent


def krylov_rows(lam, s, t, u, v):
    """``Phi`` as a nested list of rows from the Krylov functions at ``x``.

    ``Phi(-x)`` is ``krylov_rows(lam, s, -t, u, -v)`` (S, U even and T, V odd in x).
    """
    lv, lu, lt = lam * v, lam * u, lam * t
    return [[s, t, u, v], [lv, s, t, u], [lu, lv, s, t], [lt, lu, lv, s]]


def matrix_from_krylov(lam, s, t, u, v):
    """``Phi`` (4x4 in the last two axes) from the Krylov functions at ``x``."""
    rows = krylov_rows(lam, s, t, u, v)
    return jnp.stack([jnp.stack(jnp.broadcast_arrays(*row), axis=-1) for row in rows], axis=-2)


def lam_part(s, t, u, v):
    """``d Phi / d lam`` at fixed Krylov values (4x4 in the last two axes): the entries of ``Phi``
    that carry an explicit factor lam (its lower rows), differentiated."""
    z = jnp.zeros_like(s)
    rows = [[z, z, z, z], [v, z, z, z], [u, v, z, z], [t, u, v, z]]
    return jnp.stack([jnp.stack(row, axis=-1) for row in rows], axis=-2)


def transfer_matrix(lam, x):
    """Field transfer matrix ``Phi(x)`` (4x4, last two axes) of the homogeneous beam.

    Maps ``(w, w', w'', w''')`` at 0 to the same at ``x``. ``Phi(-x) = Phi(x)^-1``.
    """
    return matrix_from_krylov(lam, *krylov(lam, x))

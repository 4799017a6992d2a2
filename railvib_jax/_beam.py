"""Euler-Bernoulli beam: Krylov functions and the field transfer matrix.

For ``w'''' = lam w`` (``lam = k^4``) the solution with initial state
``z(0) = (w, w', w'', w''')`` is ``z(x) = Phi(x) z(0)`` with

    Phi(x) = [[S,     T,     U,     V],
              [lam V, S,     T,     U],
              [lam U, lam V, S,     T],
              [lam T, lam U, lam V, S]]

and the (scaled) Krylov functions

    S = sum_j lam^j x^(4j)   / (4j)!      = (cosh kx + cos kx) / 2
    T = sum_j lam^j x^(4j+1) / (4j+1)!    = (sinh kx + sin kx) / (2k)
    U = sum_j lam^j x^(4j+2) / (4j+2)!    = (cosh kx - cos kx) / (2k^2)
    V = sum_j lam^j x^(4j+3) / (4j+3)!    = (sinh kx - sin kx) / (2k^3).

The power series are entire in ``lam``: no root ``k`` is chosen, ``lam = 0``
(the static case) is an ordinary point, and for real ``lam >= 0`` every term is
positive, so the sums have no cancellation.  With ``_N_TERMS`` terms the
truncation error is below 1e-30 relative for ``|k x| <= 15``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["krylov", "transfer_matrix", "K_X_MAX"]

_N_TERMS = 24
#: The largest |k x| for which the series (and the transfer-matrix algebra built on it)
#: are used; the rounding error of the Floquet projectors grows like eps * exp(2 |k l|).
K_X_MAX = 12.0

# Row r holds 1/(4j + r)! for j = 0.._N_TERMS-1: the Horner coefficients of S, T, U, V.
_COEFFS = np.array(
    [[1.0 / math.factorial(4 * j + r) for j in range(_N_TERMS)] for r in range(4)], dtype=np.float64
)
assert np.all(np.isfinite(_COEFFS)) and _COEFFS[0, 0] == 1.0


def krylov(lam, x):
    """Scaled Krylov functions ``(S, T, U, V)`` of ``w'''' = lam w`` at ``x``.

    Args:
        lam: ``k^4`` [1/m^4], complex, any shape broadcasting with ``x``.
        x: position [m], real.

    Returns:
        Tuple of four complex arrays: S [-], T [m], U [m^2], V [m^3].
    """
    x = jnp.asarray(x)
    t = (lam * x**4)[None, ...]  # leading axis for the four series, explicit ranks
    shape = (4,) + (1,) * (t.ndim - 1)
    coeffs = jnp.asarray(_COEFFS[:, ::-1].T.copy()).reshape((_N_TERMS,) + shape)  # highest power first
    # Horner as a rolled loop: the same arithmetic, a much smaller program to compile.
    acc = jax.lax.fori_loop(1, _N_TERMS, lambda j, acc: acc * t + coeffs[j], jnp.broadcast_to(coeffs[0], t.shape[:0] + shape) * jnp.ones_like(t))
    return acc[0], x * acc[1], x**2 * acc[2], x**3 * acc[3]


def transfer_matrix(lam, x):
    """Field transfer matrix ``Phi(x)`` (4x4, last two axes) of the homogeneous beam.

    Maps ``(w, w', w'', w''')`` at 0 to the same at ``x``. ``Phi(-x) = Phi(x)^-1``.
    """
    s, t, u, v = krylov(lam, x)
    lv, lu, lt = lam * v, lam * u, lam * t
    rows = [
        jnp.stack([s, t, u, v], axis=-1),
        jnp.stack([lv, s, t, u], axis=-1),
        jnp.stack([lu, lv, s, t], axis=-1),
        jnp.stack([lt, lu, lv, s], axis=-1),
    ]
    return jnp.stack(rows, axis=-2)

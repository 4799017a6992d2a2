"""Several wheels at once: the coupled parametric system (docs/theory.md section 10).

Wheel ``i`` rolls at ``x_i = v t - p_i`` with rail displacement ``sum_m x^(i)_m e^{-i W_m t}``
and force on the rail ``F^(j)_n = -D_j(W_n) x^(j)_n - P_j delta_n0``.  The transfer receptance
``G(x_i | x_j)`` is periodic in ``vt`` with coefficients ``a^(ij)_n`` (T15; ``a^(ii)_n = a_n``),
so eq. 15 of the seed becomes

    x^(i)_m = - sum_j sum_n a^(ij)_{m-n}(W_n) D_j(W_n) x^(j)_n  -  sum_j P_j a^(ij)_m(0),   (T17)

a system of size W (2N + 1), solved directly by Gaussian elimination with partial pivoting
(:func:`railvib_jax._linalg.solve_pivoted`: the wheel-to-wheel blocks are not small on soft
track, so the unpivoted conjugate-linear elimination of the one-wheel solver is not used).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._coefficients import half_coefficients_scalar
from ._kappa_rules import CORRECTION_NODES
from ._transfer import offset_coefficients_scalar
from ._velocity import moving_coefficients_scalar, moving_offset_coefficients_scalar

__all__ = ["coefficient_tensor", "train_system", "pairs"]


def pairs(n_wheels: int, symmetric: bool):
    """Index arrays ``(i, j)`` of the wheel pairs whose transfer coefficients are computed:
    ``i < j`` when ``a^(ij) = a^(ji)`` (low velocity, reciprocity), else every ``i != j``."""
    i, j = np.nonzero(np.triu(np.ones((n_wheels, n_wheels)), 1) if symmetric else 1 - np.eye(n_wheels))
    return i, j


def coefficient_tensor(track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0):
    """``T[i, j, N + n, 2N + k] = a^(ij)_k(W_n)`` [m/N] for n = -N..N, k = -2N..2N."""
    n = n_harmonics
    n_w = train.n_wheels
    l = track.sleeper_spacing
    w1 = 2.0 * jnp.pi * speed / l
    omegas = w1 * jnp.arange(0.0, n + 1.0)  # W_0..W_N
    p = jnp.asarray(train.positions, dtype=jnp.float64)
    k_j = 2.0 * jnp.pi * np.arange(-2 * n, 2 * n + 1) / l
    ii, jj = pairs(n_w, low_velocity)
    offsets = p[jj] - p[ii]  # receiver i, source j: d = x_i - x_j = p_j - p_i
    if low_velocity:
        point = jax.vmap(lambda w: half_coefficients_scalar(track, w, 2 * n))(omegas)
        point = jnp.concatenate([point[:, :0:-1], point], axis=-1)  # (N+1, 4N+1)
        cross = jax.vmap(lambda w: jax.vmap(lambda d: offset_coefficients_scalar(track, w, d, 2 * n))(offsets))(omegas)
    else:
        point = jax.vmap(lambda w: moving_coefficients_scalar(track, w, speed, 2 * n, n_kappa))(omegas)
        cross = jax.vmap(
            lambda w: moving_offset_coefficients_scalar(track, w, speed, offsets, 2 * n, CORRECTION_NODES)
        )(omegas)
    cross = cross * jnp.exp(1j * k_j[None, None, :] * p[jj][None, :, None])  # a^(ij)_k = e^{i k_k p_j} c_k
    cross = jnp.moveaxis(cross, 1, 0)  # (pairs, N+1, 4N+1)
    table = jnp.zeros((n_w, n_w, n + 1, 4 * n + 1), dtype=point.dtype)
    own = point[None] * jnp.exp(1j * k_j[None, None, :] * p[:, None, None])  # a^(ii)_k = e^{i k_k p_i} a_k
    table = table.at[np.arange(n_w), np.arange(n_w)].set(own)
    table = table.at[ii, jj].set(cross)
    if low_velocity:
        table = table.at[jj, ii].set(cross)
    # Negative frequencies: a_k(-W) = conj(a_{-k}(W)).
    negative = jnp.conj(table[:, :, :0:-1, ::-1])
    return jnp.concatenate([negative, table], axis=2)


def train_system(track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0):
    """``(A, b, D)`` of (T17) with unknowns ordered (wheel, harmonic): A (W(2N+1), W(2N+1)) [-],
    b [m], ``D[j, N + n] = D_j(W_n)`` [N/m]."""
    n = n_harmonics
    n_w = train.n_wheels
    tensor = coefficient_tensor(track, train, speed, n, low_velocity, n_kappa)
    w1 = 2.0 * jnp.pi * speed / track.sleeper_spacing
    m = np.arange(-n, n + 1)
    d = jax.vmap(train.dynamic_stiffness, out_axes=1)(w1 * m)  # (W, 2N+1)
    idx = (m[:, None] - m[None, :]) + 2 * n  # k = m - n
    cols = np.broadcast_to(np.arange(2 * n + 1)[None, :], idx.shape)  # frequency index of column n
    blocks = tensor[:, :, cols, idx]  # (W, W, 2N+1 rows m, 2N+1 cols n) = a^(ij)_{m-n}(W_n)
    amat = -blocks * d[None, :, None, :]
    amat = jnp.transpose(amat, (0, 2, 1, 3)).reshape(n_w * (2 * n + 1), n_w * (2 * n + 1))
    static = tensor[:, :, n, 2 * n - n : 2 * n + n + 1]  # a^(ij)_m(0), m = -N..N: (W, W, 2N+1)
    b = -jnp.einsum("j,ijm->im", train.static_load + 0j, static).reshape(-1)
    return amat, b, d

"""A small dense real system in harmonic blocks: block LU, partial pivoting inside each block.

Used for a train's coupled system in its real form (T17b, docs/theory.md section 10): the
unknowns are ordered (harmonic, wheel, real/imaginary part), so the matrix is ``N x N`` blocks of
size ``2 W``.  Within a harmonic the wheel-to-wheel entries are not small (soft track), so each
diagonal block (a Schur complement) is inverted by Gauss-Jordan elimination with partial
pivoting; across harmonics the entries are the parametric couplings ``a_k D``, ``k != 0``, a few
per cent of the diagonal's ``a_0 D`` (as for one wheel, section 6), so the block elimination
needs no exchanges there (block diagonal dominance: the growth of block LU is bounded).

Written for the CPU under ``vmap``: the block elimination is a static loop over the N harmonics
of a few broadcast multiply-sums (no batched ``dot`` of tiny matrices, no LAPACK custom call,
so the compiled program can be serialized), and the pivoted inverse of a block is one
``fori_loop`` of masked updates of a ``2W x 4W`` array.  Differentiated implicitly (the tangent is
one more substitution with the same factors), so reverse mode stores the factors, not the
elimination.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["solve_blocks", "inverse_pivoted"]


def _mm(a, b):
    """``a @ b`` over the last two axes as a broadcast multiply-sum."""
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def _mv(a, x):
    return jnp.sum(a * x[..., None, :], axis=-1)


def inverse_pivoted(a):
    """``a^-1`` of one small dense real matrix (s, s): Gauss-Jordan on ``[a | I]`` with partial
    pivoting (the row of largest modulus among those not yet used, as LAPACK's ``getrf``)."""
    s = a.shape[-1]
    rows = jnp.arange(s)
    aug = jnp.concatenate([a, jnp.eye(s, dtype=a.dtype)], axis=-1)

    def step(k, aug):
        col = jax.lax.dynamic_index_in_dim(aug, k, axis=1, keepdims=False)
        p = jnp.argmax(jnp.where(rows >= k, jnp.abs(col), -1.0))
        row_k = jax.lax.dynamic_index_in_dim(aug, k, axis=0, keepdims=False)
        row_p = jnp.sum(jnp.where((rows == p)[:, None], aug, 0.0), axis=0)
        pivot = row_p / jax.lax.dynamic_index_in_dim(row_p, k, keepdims=False)
        aug = jnp.where((rows == p)[:, None], row_k[None, :], aug)  # row p <- row k (a no-op if p = k)
        factor = jnp.where(rows == k, 0.0, jax.lax.dynamic_index_in_dim(aug, k, axis=1, keepdims=False))
        return jnp.where((rows == k)[:, None], pivot[None, :], aug - factor[:, None] * pivot[None, :])

    return jax.lax.fori_loop(0, s, step, aug)[:, s:]


def _factor(blocks):
    """Block LU of ``blocks`` (N, N, s, s): the inverted pivot blocks ``D_k^-1`` (N, s, s), and for
    each k the multipliers ``L_ik = A_ik D_k^-1`` (i > k) and the rows ``U_kj`` (j > k)."""
    nb = blocks.shape[0]
    rest = blocks
    inverses, lowers, uppers = [], [], []
    for k in range(nb):
        d_inv = inverse_pivoted(rest[0, 0])
        inverses.append(d_inv)
        if k == nb - 1:
            break
        lower = _mm(rest[1:, 0], d_inv[None])  # (N - k - 1, s, s)
        upper = rest[0, 1:]
        lowers.append(lower)
        uppers.append(upper)
        rest = rest[1:, 1:] - _mm(lower[:, None], upper[None, :])
    return jnp.stack(inverses), lowers, uppers


def _substitute(factors, rhs):
    """``x`` from the factors of :func:`_factor` and ``rhs`` (N, s): linear in ``rhs``, so JAX
    transposes it (reverse mode)."""
    inverses, lowers, uppers = factors
    nb = rhs.shape[0]
    y, r = [], rhs
    for k in range(nb):
        y.append(r[0])
        if k < nb - 1:
            r = r[1:] - _mv(lowers[k], r[0][None])
    x = [None] * nb
    for k in range(nb - 1, -1, -1):
        acc = y[k]
        if k < nb - 1:
            acc = acc - jnp.sum(_mv(uppers[k], jnp.stack(x[k + 1 :])), axis=0)
        x[k] = _mv(inverses[k], acc)
    return jnp.stack(x)


@jax.custom_jvp
def solve_blocks(blocks, rhs):
    """Solve ``sum_n A_mn x_n = b_m`` for real ``x`` (N, s): ``blocks`` (N, N, s, s), ``rhs`` (N, s).

    Block LU over the N block rows without exchanges, each pivot block inverted with partial
    pivoting (module docstring: valid where the matrix is block diagonally dominant).  The
    tangent is ``dx = A^-1 (db - dA x)`` with the same factors.
    """
    return _substitute(_factor(blocks), rhs)


@solve_blocks.defjvp
def _solve_blocks_jvp(primals, tangents):
    blocks, rhs = primals
    d_blocks, d_rhs = tangents
    factors = _factor(blocks)
    x = _substitute(factors, rhs)
    forcing = d_rhs - jnp.sum(_mv(d_blocks, x[None, :, :]), axis=1)
    return x, _substitute(factors, forcing)

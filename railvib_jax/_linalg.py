"""Small dense linear algebra for the parametric system, written for the CPU.

Batched by ``vmap`` over speeds and tracks, the systems are tiny (N = 4 complex unknowns), and
a LAPACK call per system costs several times the arithmetic.  The elimination below is a few
vectorised array updates (static slices over the N pivots): fused by XLA, and a small program
to compile and to differentiate (element-wise code unrolled to scalars compiled ten times
slower, and its gradient a hundred times slower, with no gain at run time; measured).
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["solve_conjugate_linear"]


def _mm2(a, b):
    """Batched 2x2 real block products ``a @ b`` over leading axes (broadcast multiply-sum)."""
    rank = max(a.ndim, b.ndim)
    a, b = a.reshape((1,) * (rank - a.ndim) + a.shape), b.reshape((1,) * (rank - b.ndim) + b.shape)
    return jnp.sum(a[..., :, :, None] * b[..., None, :, :], axis=-2)


def _inv2(a):
    det = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    rows = [jnp.stack([a[..., 1, 1], -a[..., 0, 1]], -1), jnp.stack([-a[..., 1, 0], a[..., 0, 0]], -1)]
    return jnp.stack(rows, -2) / det[..., None, None]


def solve_conjugate_linear(direct, mirrored, rhs):
    """Solve ``x_m - sum_n (A_mn x_n + B_mn conj(x_n)) = b_m`` for complex ``x`` (N,).

    ``direct = A`` and ``mirrored = B`` are (N, N) complex, ``rhs = b`` (N,) complex.  The
    equations are real-linear in ``(Re x, Im x)``: as 2x2 real blocks (``A x ->
    [[Re A, -Im A], [Im A, Re A]]``, ``B conj(x) -> [[Re B, Im B], [Im B, -Re B]]``) they are
    solved by block Gaussian elimination without pivoting, each diagonal block inverted
    exactly.  Valid for block diagonally dominant systems, where partial pivoting would swap
    nothing and the growth factor is at most 2 (docs/theory.md section 6).
    """
    n = rhs.shape[-1]
    a, b = direct, mirrored
    eye = jnp.eye(n)
    k = jnp.stack(
        [jnp.stack([eye - a.real - b.real, a.imag - b.imag], -1), jnp.stack([-a.imag - b.imag, eye - a.real + b.real], -1)], -2
    )  # (N, N, 2, 2): block (i, j) acting on (Re x_j, Im x_j)
    r = jnp.stack([rhs.real, rhs.imag], -1)  # (N, 2)
    for p in range(n - 1):
        f = _mm2(k[p + 1 :, p], _inv2(k[p, p]))  # (N - p - 1, 2, 2)
        k = k.at[p + 1 :, p + 1 :].add(-_mm2(f[:, None], k[p, p + 1 :][None]))
        r = r.at[p + 1 :].add(-jnp.sum(f * r[p][None, None, :], axis=-1))
    x = [None] * n
    for i in range(n - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, n):
            acc = acc - jnp.sum(k[i, j] * x[j][None, :], axis=-1)
        x[i] = jnp.sum(_inv2(k[i, i]) * acc[None, :], axis=-1)
    x = jnp.stack(x)
    return x[:, 0] + 1j * x[:, 1]

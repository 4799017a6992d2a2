"""Small dense linear algebra for the parametric system, written for the CPU.

Batched by ``vmap`` over speeds and tracks, the systems are tiny (N = 4 complex unknowns), and
a LAPACK call per system costs several times the arithmetic.  The elimination below is a few
vectorised array updates (static slices over the N pivots): fused by XLA, and a small program
to compile and to differentiate (element-wise code unrolled to scalars compiled ten times
slower, and its gradient a hundred times slower, with no gain at run time; measured).

The unknowns enter conjugate-linearly (``x_m`` and ``conj(x_n)``), so each "entry" of the
system is a real-linear map of the complex plane, ``z -> alpha z + beta conj(z)``, held as the
pair ``(alpha, beta)``.  Such maps compose as ``(a1, b1)(a2, b2) = (a1 a2 + b1 conj(b2),
a1 b2 + b1 conj(a2))`` and invert as ``(conj(a), -b) / (|a|^2 - |b|^2)``: complex arithmetic
throughout, no 2x2 real blocks to index.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["solve_conjugate_linear"]


def _compose(f, g):
    (a1, b1), (a2, b2) = f, g
    return a1 * a2 + b1 * jnp.conj(b2), a1 * b2 + b1 * jnp.conj(a2)


def _inverse(f):
    a, b = f
    det = (a * jnp.conj(a) - b * jnp.conj(b)).real
    return jnp.conj(a) / det, -b / det


def _apply(f, z):
    a, b = f
    return a * z + b * jnp.conj(z)


def solve_conjugate_linear(direct, mirrored, rhs):
    """Solve ``x_m - sum_n (A_mn x_n + B_mn conj(x_n)) = b_m`` for complex ``x`` (N,).

    ``direct = A`` and ``mirrored = B`` are (N, N) complex, ``rhs = b`` (N,) complex.  Gaussian
    elimination without pivoting on the conjugate-linear entries ``(delta - A, -B)``, each pivot
    inverted exactly.  Valid for diagonally dominant systems, where partial pivoting would swap
    nothing and the growth factor is at most 2 (docs/theory.md section 6).
    """
    n = rhs.shape[-1]
    alpha, beta = jnp.eye(n, dtype=direct.dtype) - direct, -mirrored
    r = rhs
    for p in range(n - 1):
        pivot = _inverse((alpha[p, p], beta[p, p]))
        f = _compose((alpha[p + 1 :, p], beta[p + 1 :, p]), pivot)  # (n - p - 1,) multipliers
        row = (alpha[p, p + 1 :][None, :], beta[p, p + 1 :][None, :])
        da, db = _compose((f[0][:, None], f[1][:, None]), row)
        alpha = alpha.at[p + 1 :, p + 1 :].add(-da)
        beta = beta.at[p + 1 :, p + 1 :].add(-db)
        r = r.at[p + 1 :].add(-_apply(f, r[p]))
    x = [None] * n
    for i in range(n - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, n):
            acc = acc - _apply((alpha[i, j], beta[i, j]), x[j])
        x[i] = _apply(_inverse((alpha[i, i], beta[i, i])), acc)
    return jnp.stack(x)

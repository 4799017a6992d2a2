"""Small dense linear algebra written for the CPU: matrices as nested lists of arrays.

The hot paths (the one-bay map, its projectors, the parametric system) use 4x4 and 9x9 complex
matrices, batched by ``vmap`` over frequencies, speeds and tracks.  As stacked arrays they
cost XLA a ``dot`` library call or a ``concatenate``/transpose per small block; as Python
lists of (batched) scalars every operation is element-wise and the whole computation fuses
into a few loops.  A matrix here is ``M[i][j]``, a list of rows of arrays that broadcast
together; ``to_array`` stacks one when an array is wanted.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["identity", "add", "scale", "matmul", "trace_product", "to_array", "solve_dominant"]


def identity(n, like):
    one, zero = jnp.ones_like(like), jnp.zeros_like(like)
    return [[one if i == j else zero for j in range(n)] for i in range(n)]


def add(a, b, alpha=1.0, beta=1.0):
    """``alpha a + beta b`` (alpha, beta scalars or arrays)."""
    return [[alpha * x + beta * y for x, y in zip(ra, rb)] for ra, rb in zip(a, b)]


def scale(a, alpha):
    return [[alpha * x for x in row] for row in a]


def matmul(a, b):
    """``a @ b``."""
    cols = list(zip(*b))
    return [[sum(x * y for x, y in zip(row, col)) for col in cols] for row in a]


def trace_product(*mats):
    """``tr(M1 M2 ... Mk)`` without forming the last product."""
    prod = mats[0]
    for m in mats[1:-1]:
        prod = matmul(prod, m)
    last = mats[-1]
    n = len(prod)
    return sum(prod[i][k] * last[k][i] for i in range(n) for k in range(n))


def to_array(a):
    """Stack to an array with the matrix in the last two axes."""
    return jnp.stack([jnp.stack(row, axis=-1) for row in a], axis=-2)


def solve_dominant(a, b):
    """``a^-1 b`` for a small column diagonally dominant matrix ``a`` (nested lists; ``b`` an
    array whose last axis is the vector).

    Gaussian elimination without pivoting, unrolled, as element-wise arithmetic (a batched
    LAPACK call per 9x9 matrix costs several times more on the CPU).  For a column
    diagonally dominant matrix partial pivoting would swap no rows and the growth factor is
    at most 2, so nothing is lost.  Returns an array of ``b``'s shape.
    """
    n = len(a)
    m = [list(row) for row in a]
    r = [b[..., i] for i in range(n)]
    for k in range(n - 1):
        inv = 1.0 / m[k][k]
        for i in range(k + 1, n):
            f = m[i][k] * inv
            m[i] = m[i][: k + 1] + [m[i][j] - f * m[k][j] for j in range(k + 1, n)]
            r[i] = r[i] - f * r[k]
    x = [None] * n
    for k in range(n - 1, -1, -1):
        acc = r[k]
        for j in range(k + 1, n):
            acc = acc - m[k][j] * x[j]
        x[k] = acc / m[k][k]
    return jnp.stack(x, axis=-1)


def _block_mul(a, b):
    """2x2 real blocks as 4-tuples (a11, a12, a21, a22)."""
    return (a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3], a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3])


def _block_inv(a):
    det = a[0] * a[3] - a[1] * a[2]
    return (a[3] / det, -a[1] / det, -a[2] / det, a[0] / det)


def _block_apply(a, v):
    return (a[0] * v[0] + a[1] * v[1], a[2] * v[0] + a[3] * v[1])


def solve_conjugate_linear(direct, mirrored, rhs):
    """Solve ``x_m - sum_n (A_mn x_n + B_mn conj(x_n)) = b_m`` for complex ``x_1..x_N``.

    ``direct[m][n] = A_mn`` and ``mirrored[m][n] = B_mn`` are nested lists of complex arrays,
    ``rhs[m]`` complex arrays.  The equations are real-linear in ``(Re x, Im x)``: written in
    2x2 real blocks (``A x -> [[Re A, -Im A], [Im A, Re A]]``, ``B conj(x) -> [[Re B, Im B],
    [Im B, -Re B]]``) they are solved by block Gaussian elimination without pivoting, each
    diagonal block inverted exactly (valid for block diagonally dominant systems; see
    :func:`solve_dominant`).  About a fifth of the flops of the complex system of size 2N+1.
    Returns the list ``x_1..x_N``.
    """
    n = len(rhs)
    k = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            a, b = direct[i][j], mirrored[i][j]
            one = 1.0 if i == j else 0.0
            k[i][j] = (one - a.real - b.real, a.imag - b.imag, -a.imag - b.imag, one - a.real + b.real)
    r = [(z.real, z.imag) for z in rhs]
    for p in range(n - 1):
        inv = _block_inv(k[p][p])
        for i in range(p + 1, n):
            f = _block_mul(k[i][p], inv)
            for j in range(p + 1, n):
                fk = _block_mul(f, k[p][j])
                k[i][j] = tuple(x - y for x, y in zip(k[i][j], fk))
            fr = _block_apply(f, r[p])
            r[i] = (r[i][0] - fr[0], r[i][1] - fr[1])
    x = [None] * n
    for i in range(n - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, n):
            kx = _block_apply(k[i][j], x[j])
            acc = (acc[0] - kx[0], acc[1] - kx[1])
        x[i] = _block_apply(_block_inv(k[i][i]), acc)
    return [re + 1j * im for re, im in x]

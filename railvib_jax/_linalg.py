"""Small dense linear algebra for the parametric system, written for the CPU.

Batched by ``vmap`` over speeds and tracks, the systems are tiny (N = 4 complex unknowns), and
a LAPACK call per system costs several times the arithmetic.  The elimination below is a few
vectorised array updates (static slices over the N pivots): fused by XLA, and a small program
to compile and to differentiate (element-wise code unrolled to scalars compiles and
differentiates far slower, with no gain at run time).

The unknowns enter conjugate-linearly (``x_m`` and ``conj(x_n)``), so each "entry" of the
system is a real-linear map of the complex plane, ``z -> alpha z + beta conj(z)``, held as the
pair ``(alpha, beta)``.  Such maps compose as ``(a1, b1)(a2, b2) = (a1 a2 + b1 conj(b2),
a1 b2 + b1 conj(a2))`` and invert as ``(conj(a), -b) / (|a|^2 - |b|^2)``: complex arithmetic
throughout, no 2x2 real blocks to index.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["solve_conjugate_linear", "solve_pivoted"]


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


def _eliminate(direct, mirrored):
    """The factors of ``z -> z - A z - B conj(z)`` (N, N): Gaussian elimination without
    pivoting on the conjugate-linear entries ``(delta - A, -B)``.  Returns ``((alpha, beta),
    multipliers)``: ``U`` on and above the diagonal of ``(alpha, beta)`` and, for each pivot
    ``p``, the multipliers ``(f_a, f_b)`` (N - p - 1,) of column ``p`` of the unit lower ``L``
    (``M = L U``, each entry a map ``z -> alpha z + beta conj(z)``)."""
    n = direct.shape[-1]
    alpha, beta = jnp.eye(n, dtype=direct.dtype) - direct, -jnp.asarray(mirrored)
    multipliers = []
    for p in range(n - 1):
        pivot = _inverse((alpha[p, p], beta[p, p]))
        f = _compose((alpha[p + 1 :, p], beta[p + 1 :, p]), pivot)  # (n - p - 1,) multipliers
        row = (alpha[p, p + 1 :][None, :], beta[p, p + 1 :][None, :])
        da, db = _compose((f[0][:, None], f[1][:, None]), row)
        alpha = alpha.at[p + 1 :, p + 1 :].add(-da)
        beta = beta.at[p + 1 :, p + 1 :].add(-db)
        multipliers.append(f)
    return (alpha, beta), multipliers


def _substitute(factors, rhs):
    """``M^-1 rhs`` from the factors of :func:`_eliminate`: ``L`` forwards, then ``U`` backwards.
    Linear in ``rhs`` (real-linear: it is conjugated on the way), so JAX transposes it."""
    (alpha, beta), multipliers = factors
    n = rhs.shape[-1]
    r = jnp.asarray(rhs)
    for p, f in enumerate(multipliers):
        r = r.at[p + 1 :].add(-_apply(f, r[p]))
    x = [None] * n
    for i in range(n - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, n):
            acc = acc - _apply((alpha[i, j], beta[i, j]), x[j])
        x[i] = _apply(_inverse((alpha[i, i], beta[i, i])), acc)
    return jnp.stack(x)


@jax.custom_jvp
def solve_conjugate_linear(direct, mirrored, rhs):
    """Solve ``x_m - sum_n (A_mn x_n + B_mn conj(x_n)) = b_m`` for complex ``x`` (N,).

    ``direct = A`` and ``mirrored = B`` are (N, N) complex, ``rhs = b`` (N,) complex.  Gaussian
    elimination without pivoting on the conjugate-linear entries ``(delta - A, -B)``, each pivot
    inverted exactly.  Valid for diagonally dominant systems, where partial pivoting would swap
    nothing and the growth factor is at most 2 (docs/theory.md section 6).

    Differentiated implicitly: with ``M x = b``, ``M = I - A - B conj``, the tangent is
    ``dx = M^-1 (db + dA x + dB conj(x))``, one more substitution with the same factors (and
    its transpose in reverse mode), not the derivative of the elimination itself: the same
    derivative to rounding, and a smaller program to compile (the optimiser's step: 15 % less
    compile time, README "Benchmarks").
    """
    return _substitute(_eliminate(direct, mirrored), rhs)


@solve_conjugate_linear.defjvp
def _solve_conjugate_linear_jvp(primals, tangents):
    direct, mirrored, rhs = primals
    d_direct, d_mirrored, d_rhs = tangents
    factors = _eliminate(direct, mirrored)
    x = _substitute(factors, rhs)
    forcing = d_rhs + jnp.sum(d_direct * x[None, :], axis=-1) + jnp.sum(d_mirrored * jnp.conj(x)[None, :], axis=-1)
    return x, _substitute(factors, forcing)


def solve_pivoted(matrix, rhs):
    """Solve ``matrix @ x = rhs`` for one small dense complex system (n, n), (n,).

    Gaussian elimination with partial pivoting (the row of largest modulus in each column, as
    LAPACK's ``getrf``), written as two ``fori_loop``\\ s of masked whole-matrix updates: a
    program of a few dozen operations whatever n is, with no library call (so it compiles in
    well under a second, batches under ``vmap``, differentiates in reverse mode, and the
    compiled program can be serialized; LAPACK's custom call cannot be reloaded).  Used for the
    coupled sidebands of the contact force (railvib_jax._sidebands), a complex system with no
    conjugate-linear structure.
    """
    n = rhs.shape[-1]
    rows = jnp.arange(n)

    def eliminate(k, state):
        a, b = state
        col = jnp.where(rows >= k, jnp.abs(a[:, k]), -1.0)
        p = jnp.argmax(col)
        swap = jnp.where(rows == k, p, jnp.where(rows == p, k, rows))  # exchange rows k and p
        a, b = a[swap], b[swap]
        factor = jnp.where(rows > k, a[:, k] / a[k, k], 0.0)
        return a - factor[:, None] * a[k][None, :], b - factor * b[k]

    a, b = jax.lax.fori_loop(0, n - 1, eliminate, (matrix, rhs))

    def substitute(j, x):
        i = n - 1 - j
        return x.at[i].set((b[i] - jnp.dot(a[i], x)) / a[i, i])  # x[i] is still 0 here

    return jax.lax.fori_loop(0, n, substitute, jnp.zeros_like(b))

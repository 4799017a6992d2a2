"""Several wheels at once: the coupled parametric system (docs/theory.md section 10).

Wheel ``i`` rolls at ``x_i = v t - p_i`` with rail displacement ``sum_m x^(i)_m e^{-i W_m t}``
and force on the rail ``F^(j)_n = -D_j(W_n) x^(j)_n - P_j delta_n0``.  The transfer receptance
``G(x_i | x_j)`` is periodic in ``vt`` with coefficients ``a^(ij)_n`` (T15; ``a^(ii)_n = a_n``),
so eq. 15 of the seed becomes

    x^(i)_m = - sum_j sum_n a^(ij)_{m-n}(W_n) D_j(W_n) x^(j)_n  -  sum_j P_j a^(ij)_m(0),   (T17)

a system of size W (2N + 1).  :func:`train_system` assembles it whole (for the eigenvalue
diagnostics and the iteration).  The direct solve (:func:`solve_train`) uses that ``D_j(0) = 0``
(a vehicle adds no static stiffness), so ``x^(j)_0`` drops out of the other rows, and
``x^(j)_{-m} = conj(x^(j)_m)``: rows m = 1..N are W N conjugate-linear equations in ``x^(j)_n``,
n = 1..N, i.e. a real system of size 2 W N (docs/theory.md section 10, T17b), ordered
(harmonic, wheel, real/imaginary).  It is solved by block LU over the harmonics with partial
pivoting inside each harmonic's ``2W x 2W`` block (:func:`railvib_jax._linalg_real.solve_blocks`:
the wheel-to-wheel blocks are not small on soft track, the couplings between harmonics are),
then ``x^(i)_0`` from its own row.

Only the coefficients the system needs are computed: at ``W_n`` (n = 1..N) the window
``k = -N - n..N - n`` of ``a^(ij)_k``, and the static row ``a^(ij)_m(0)``, m = 0..N, which depends on
the track alone (so under ``vmap`` over speeds it is computed once per track).  The transfer
coefficients of every wheel pair at one frequency come from one call of
:func:`railvib_jax._transfer.closed_cross_coefficients`, which shares the work that depends on
the frequency alone, once per distinct offset where ``classes`` (:func:`offset_classes`, a static
argument of every function below) says which pairs share one.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._coefficients import half_coefficients_scalar
from ._kappa_rules import CORRECTION_NODES
from ._linalg_real import solve_blocks
from ._precision import is_concrete
from ._transfer import closed_cross_coefficients, offset_coefficients_scalar
from ._velocity import moving_coefficients_scalar, moving_offset_coefficients_scalar

__all__ = ["coefficient_tensor", "train_system", "pairs", "harmonic_windows", "real_system", "solve_train"]


def pairs(n_wheels: int, symmetric: bool):
    """Index arrays ``(i, j)`` of the wheel pairs whose transfer coefficients are computed:
    ``i < j`` when ``a^(ij) = a^(ji)`` (low velocity, reciprocity), else every ``i != j``."""
    i, j = np.nonzero(np.triu(np.ones((n_wheels, n_wheels)), 1) if symmetric else 1 - np.eye(n_wheels))
    return i, j


def offset_classes(train):
    """A static tuple (hashable, for ``jax.jit``'s static arguments) numbering the offsets
    ``p_j - p_i`` of the ordered pairs ``pairs(W, False)`` so that equal offsets share a number, or
    None where the positions are traced.

    Computed where the positions are still concrete (at the public API, before its ``jit``): the
    coefficients depend on the offset alone (T15), so a coach's two bogies, whose six pairs have
    four offsets, need four.  Traced positions (``jax.grad`` with respect to a spacing, a ``vmap``
    over trains) give None: every pair is computed.
    """
    if not is_concrete(train.positions):
        return None
    p = np.asarray(train.positions, dtype=np.float64)
    ii, jj = pairs(train.n_wheels, False)
    return tuple(int(k) for k in np.unique(p[jj] - p[ii], return_inverse=True)[1].reshape(-1))


def pair_offsets(train, ii, jj, classes=None):
    """``(distinct, which)``: the offsets ``d = p_j - p_i`` [m] of the pairs ``(ii, jj)`` (receiver
    ``i``, source ``j``) and, with ``classes`` from :func:`offset_classes`, each value once:
    ``distinct`` (U,) and ``which`` (P,) the row of ``distinct`` for each pair (without
    ``classes``, every pair's offset and ``which = 0..P-1``)."""
    p = jnp.asarray(train.positions, dtype=jnp.float64)
    offsets = p[jj] - p[ii]
    if classes is None:
        return offsets, np.arange(len(ii))
    fi, fj = pairs(train.n_wheels, False)
    number = {(int(i), int(j)): c for i, j, c in zip(fi, fj, classes)}
    first = {}  # class -> the first pair that has it
    for k, (i, j) in enumerate(zip(ii, jj)):
        first.setdefault(number[int(i), int(j)], k)
    slot = {c: s for s, c in enumerate(first)}  # class -> its row of ``distinct``
    which = np.array([slot[number[int(i), int(j)]] for i, j in zip(ii, jj)])
    return _rows(offsets, np.array(list(first.values()))), which


def _rows(values, which):
    """``values[which]`` along the first axis, and ``values`` itself where ``which`` is every row in
    order.  A gather, which reads ``values`` once it is computed: a stack of static slices lets
    XLA fuse the computation of ``values`` into the stack and repeat it for every copy (measured:
    the coach's coefficients computed six times instead of four)."""
    if np.array_equal(which, np.arange(values.shape[0])):
        return values
    return jnp.take(values, jnp.asarray(which), axis=0)


def coefficient_tensor(
    track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0, classes=None
):
    """``T[i, j, N + n, 2N + k] = a^(ij)_k(W_n)`` [m/N] for n = -N..N, k = -2N..2N."""
    n = n_harmonics
    n_w = train.n_wheels
    l = track.sleeper_spacing
    w1 = 2.0 * jnp.pi * speed / l
    omegas = w1 * jnp.arange(0.0, n + 1.0)  # W_0..W_N
    p = jnp.asarray(train.positions, dtype=jnp.float64)
    k_j = 2.0 * jnp.pi * np.arange(-2 * n, 2 * n + 1) / l
    ii, jj = pairs(n_w, low_velocity)
    offsets, which = pair_offsets(train, ii, jj, classes)  # receiver i, source j: d = x_i - x_j = p_j - p_i
    if low_velocity:
        point = jax.vmap(lambda w: half_coefficients_scalar(track, w, 2 * n))(omegas)
        point = jnp.concatenate([point[:, :0:-1], point], axis=-1)  # (N+1, 4N+1)
        cross = jax.vmap(lambda w: jax.vmap(lambda d: offset_coefficients_scalar(track, w, d, 2 * n))(offsets))(omegas)
    else:
        point = jax.vmap(lambda w: moving_coefficients_scalar(track, w, speed, 2 * n, n_kappa))(omegas)
        cross = jax.vmap(
            lambda w: moving_offset_coefficients_scalar(track, w, speed, offsets, 2 * n, CORRECTION_NODES)
        )(omegas)
    cross = jnp.moveaxis(_rows(jnp.moveaxis(cross, 1, 0), which), 0, 1)  # (N+1, pairs, 4N+1)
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


def train_system(track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0, classes=None):
    """``(A, b, D)`` of (T17) with unknowns ordered (wheel, harmonic): A (W(2N+1), W(2N+1)) [-],
    b [m], ``D[j, N + n] = D_j(W_n)`` [N/m]."""
    n = n_harmonics
    n_w = train.n_wheels
    tensor = coefficient_tensor(track, train, speed, n, low_velocity, n_kappa, classes)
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


def _by_pair(n_w, own, cross, ii, jj, symmetric):
    """``(W, W, ...)`` from the diagonal ``own`` (W, ...) and the pairs ``cross`` (P, ...) by static
    slices (no scatter): entry (i, j) is ``own[i]`` for i = j, else the pair's (reciprocity:
    ``a^(ij) = a^(ji)`` when ``symmetric``)."""
    index = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(ii, jj))}
    if symmetric:
        index.update({(j, i): k for (i, j), k in list(index.items())})
    return jnp.stack([jnp.stack([own[i] if i == j else cross[index[i, j]] for j in range(n_w)]) for i in range(n_w)])


def harmonic_windows(track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0, classes=None):
    """``(static, window)`` [m/N]: ``static[i, j, m] = a^(ij)_m(0)``, m = 0..N, and
    ``window[i, j, n - 1, w] = a^(ij)_(w - N - n)(W_n)``, n = 1..N, w = 0..2N: the coefficients of
    (T17) that the real form (T17b) and ``x^(i)_0`` use."""
    n = n_harmonics
    n_w = train.n_wheels
    l = track.sleeper_spacing
    harm = np.arange(1, n + 1)
    k_win = np.arange(2 * n + 1)[None, :] - n - harm[:, None]  # (N, 2N+1): k = w - N - n
    if not low_velocity:
        tensor = coefficient_tensor(track, train, speed, n, low_velocity, n_kappa, classes)
        return tensor[:, :, n, 2 * n : 3 * n + 1], tensor[:, :, n + harm[:, None], 2 * n + k_win]
    w1 = 2.0 * jnp.pi * speed / l
    p = jnp.asarray(train.positions, dtype=jnp.float64)
    ii, jj = pairs(n_w, True)
    offsets, which = pair_offsets(train, ii, jj, classes)  # receiver i, source j: d = p_j - p_i > 0
    # Static row: the speed does not enter, so vmap over speeds computes it once per track.
    point0 = half_coefficients_scalar(track, 0.0, n)  # a_0..a_N (a_-m = a_m)
    cross0 = _rows(closed_cross_coefficients(track, 0.0, offsets, n)[:, n:], which)  # c_0..c_N, (P, N+1)
    k_static = 2.0 * jnp.pi * np.arange(n + 1) / l
    own0 = point0[None] * jnp.exp(1j * k_static[None] * p[:, None])  # a^(ii)_m = e^{i k_m p_i} a_m
    pair0 = cross0 * jnp.exp(1j * k_static[None] * p[jj][:, None])  # a^(ij)_m = e^{i k_m p_j} c_m
    static = _by_pair(n_w, own0, pair0, ii, jj, True)
    omegas = w1 * jnp.asarray(harm, dtype=jnp.float64)
    point = jax.vmap(lambda w: half_coefficients_scalar(track, w, 2 * n))(omegas)  # (N, 2N+1): a_0..a_2N
    # At W_n only the window k = -N - n..N - n (2N + 1 of the 4N + 1 coefficients).
    firsts = jnp.asarray(-n - harm, dtype=jnp.float64)
    cross = jax.vmap(lambda w, k0: closed_cross_coefficients(track, w, offsets, n, k0))(
        omegas, firsts
    )  # (N, distinct offsets, 2N+1)
    # a_k = a_|k|: row n - 1 is a_(N+n)..a_0 then a_1..a_(N-n), by static slices (no gather).
    point_win = jnp.stack([jnp.concatenate([point[i, n + i + 1 :: -1], point[i, 1 : n - i]]) for i in range(n)])
    cross_win = _rows(jnp.moveaxis(cross, 1, 0), which)  # (P, N, 2N+1)
    # exp(i k_k p) for the window's k = -2N..N-1 once per wheel; row n - 1 takes k = -N-n..N-n.
    k_all = 2.0 * jnp.pi * np.arange(-2 * n, n) / l
    phase = jnp.exp(1j * k_all[None, :] * p[:, None])  # (W, 3N)
    phase_win = jnp.stack([phase[:, n - i - 1 : 3 * n - i] for i in range(n)], axis=1)  # (W, N, 2N+1)
    own = point_win[None] * phase_win
    pair = cross_win * jnp.stack([phase_win[j] for j in jj]) if len(jj) else cross_win  # (P, N, 2N+1)
    return static, _by_pair(n_w, own, pair, ii, jj, True)


def real_system(track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0, classes=None):
    """The real form (T17b) of rows m = 1..N of (T17): ``(blocks, rhs, row0)``.

    ``blocks`` (N, N, 2W, 2W) [-] and ``rhs`` (N, 2W) [m] in the order (harmonic, wheel,
    real/imaginary part): ``x^(i)_m - sum_(j,n) (A_dir x^(j)_n + A_mir conj(x^(j)_n)) = b^(i)_m``
    with ``A_dir = -a^(ij)_(m-n)(W_n) D_j(W_n)``, ``A_mir = -a^(ij)_(m+n)(W_-n) D_j(W_-n) =
    -conj(a^(ij)_(-m-n)(W_n)) D_j(-W_n)``; the entry ``z -> alpha z + beta conj(z)`` (``alpha =
    delta - A_dir``, ``beta = -A_mir``) is the real 2x2 ``[[Re(alpha + beta), Im(beta - alpha)],
    [Im(alpha + beta), Re(alpha - beta)]]``.  ``row0 = (b_0, A0_dir, A0_mir, D(W_n))`` give
    ``x^(i)_0 = b^(i)_0 + sum_(j,n) (A0_dir x^(j)_n + A0_mir conj(x^(j)_n))`` and the stiffnesses
    ``D_j(W_n)`` (W, N)."""
    n = n_harmonics
    n_w = train.n_wheels
    static, window = harmonic_windows(track, train, speed, n, low_velocity, n_kappa, classes)
    w1 = 2.0 * jnp.pi * speed / track.sleeper_spacing
    harm = w1 * np.arange(1, n + 1)
    d_pos = jax.vmap(train.dynamic_stiffness, out_axes=1)(harm)  # D_j(W_n), (W, N)
    d_neg = jax.vmap(train.dynamic_stiffness, out_axes=1)(-harm)  # D_j(-W_n)
    # window[i, j, n-1, w]: w = N + m gives k = m - n, w = N - m gives k = -m - n.
    direct = -window[..., n + 1 :] * d_pos[None, :, :, None]  # (i, j, n, m)
    mirrored = -jnp.conj(window[..., n - 1 :: -1][..., :n]) * d_neg[None, :, :, None]
    eye = np.eye(n_w)[:, :, None, None] * np.eye(n)[None, None]  # delta_ij delta_mn at (i, j, n, m)
    alpha, beta = eye - direct, -mirrored
    plus, minus = alpha + beta, alpha - beta
    real = jnp.stack(
        [jnp.stack([plus.real, (beta - alpha).imag], -1), jnp.stack([plus.imag, minus.real], -1)], -2
    )  # (i, j, n, m, a, b): a the row's part, b the column's
    blocks = jnp.transpose(real, (3, 2, 0, 4, 1, 5)).reshape(n, n, 2 * n_w, 2 * n_w)
    load = train.static_load + 0j
    b = -jnp.sum(load[None, :, None] * static, axis=1)  # b^(i)_m, m = 0..N, (W, N+1)
    rhs = jnp.stack([b[:, 1:].real, b[:, 1:].imag], -1)  # (i, m, a)
    rhs = jnp.transpose(rhs, (1, 0, 2)).reshape(n, 2 * n_w)
    a0_dir = -window[..., n] * d_pos[None]  # (i, j, n)
    a0_mir = -jnp.conj(window[..., n]) * d_neg[None]
    return blocks, rhs, (b[:, 0], a0_dir, a0_mir, d_pos)


def solve_train(track, train, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0, classes=None):
    """``(x, D)``: ``x[i, N + m] = x^(i)_m`` [m] (W, 2N+1) of (T17) by the real form (T17b), and
    ``D[j, n - 1] = D_j(W_n)`` [N/m] (W, N)."""
    n = n_harmonics
    n_w = train.n_wheels
    blocks, rhs, (b0, a0_dir, a0_mir, d_pos) = real_system(track, train, speed, n, low_velocity, n_kappa, classes)
    parts = solve_blocks(blocks, rhs).reshape(n, n_w, 2)
    xs = jnp.transpose(parts[..., 0] + 1j * parts[..., 1])  # x^(j)_n, (W, N)
    x0 = b0 + jnp.sum(a0_dir * xs[None] + a0_mir * jnp.conj(xs)[None], axis=(1, 2))
    x = jnp.concatenate([jnp.conj(xs[:, ::-1]), x0[:, None], xs], axis=1)
    return x, d_pos

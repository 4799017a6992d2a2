"""Fourier coefficients of the transfer receptance between two points moving together.

Two wheels at ``x_i = v t - p_i`` and ``x_j = v t - p_j`` (``p`` measured backwards from the
leading wheel) see the transfer receptance ``g_ij(s) = G_w(s - p_i | s - p_j)``, ``s = v t``,
which is periodic in ``s`` with period ``l``.  Its coefficients through the bay
(docs/theory.md, T15)

    a^(ij)_n(w) = (1/l) int_0^l g_ij(s) exp(+i k_n s) ds = exp(i k_n p_j) c_n(w; p_j - p_i),
    c_n(w; d)   = (1/l) int_0^l G_w(u + d | u) exp(+i k_n u) du,                      (T15)

reduce to the bay integral ``c_n`` of the receptance at offset ``d`` (receiver ``d`` ahead of
the source).  Reciprocity gives ``c_n(d) = exp(-i k_n d) c_n(-d)`` (only ``d >= 0`` is
computed) and ``a^(ij)_n = a^(ji)_n``; ``c_n(0)`` is the point coefficient ``a_n``.

For ``d = K l + r`` (``0 <= r < l``) the receiver lies in bay ``K`` while the source runs over
``u < l - r`` and in bay ``K + 1`` after; on each of the two arcs ``G`` is an entire function of
``u`` (T9):

    G(u + d | u) = phi0(u) Phi(r - q l) Y_q phi3(-u) / EI*,   Y_q = sum_j mu_j^(K+q) E_j,   q = 0, 1,

using ``phi0(u + r - q l) = e0^T Phi(u) Phi(r - q l)``.

**Closed form (the default, docs/theory.md T15a).**  On each arc ``g(u) = G(u + d | u)`` is a
sum of products of two solutions of the rail's equation, so ``Q(D) g = 0`` with the ``Q`` of the
point coefficients (T10a, T10c: ``Q(s) = s R(s^2)``).  Integrating ``exp(-p u) Q(D) g`` by parts
(``p = -i k_n``) over both arcs of the periodic integrand leaves only the jumps of its
derivatives where the source (``u = 0``) or the receiver (``u = l - r``) crosses a support,
and a support makes the state jump by the rank-one ``J - I = -e3 e0^T / (alpha_s L)``, so each
jump is a product of a fixed sequence and one row of derivatives of ``G``:

    c_n = -[exp(-i k_n r) S_p(D_rcv) + S_p(D_src)] / (l L Q(p)),   n != 0,
    S_p(D) = sum_m q_m sum_(j<m) p^(m-1-j) D_j,
    D_rcv,j = (1/alpha_s L) sum_i C(j,i) (e0^T A^i e3) (e0^T Y_0 J Phi(r) (-A)^(j-i) e3),
    D_src,j = -(1/alpha_s L) sum_i C(j,i) (e0^T A^i Phi(r) Y_0 e3) (e0^T (-A)^(j-i) e3),

(``L`` the load divisor: ``EI*`` for Euler, ``-1`` for Timoshenko).  The bay mean is the
Lagrange identity of ``w'''' - sigma w'' - tau w = 0`` on each arc with the tau-derivative of
the scalar equation's jet propagator ``Psi(x)`` (its companion matrix's exponential):

    c_0 = [<R4 J^-1 Y_1, Omega dPsi(l - r) C4> - <R4 Y_0 J, Omega dPsi(-r) C4>] / (l L),

``R4 = (e0^T A^i)``, ``C4 = ((-A)^i e3)``, ``Omega`` the bilinear concomitant, ``<X, Y> =
sum(X * Y)``.  No quadrature nodes, no root ``k``, entire in ``sigma`` and ``tau``: ``w = 0`` is
an ordinary point.  Rounding (T15a): ``eps exp(|k| l)`` of the bay mean (as T10b), and for
``n != 0`` ``eps`` of the boundary terms over ``|Q(p)|``, which is small only near the
pinned-pinned condition ``k_n = 2k``, where the rail loss keeps it above about ``eta_r |16 tau|``.

``method="quadrature"``: Gauss-Legendre on each arc (``n_nodes`` nodes), which converges
exponentially; an independent evaluation that checks the closed form
(tests/test_transfer_closed.py).
"""

from __future__ import annotations

import functools
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _green, _inputs, _rail, tracks
from ._quadrature import gauss_legendre
from ._supports import support_receptance_scalar

__all__ = [
    "transfer_coefficients",
    "offset_coefficients_scalar",
    "closed_offset_coefficients_scalar",
    "quadrature_offset_coefficients_scalar",
    "default_transfer_nodes",
    "METHODS",
]

METHODS = ("closed", "quadrature")

#: Support stiffness relative to the rail's, ``l^3 / (|alpha_s| EI)``, below which the closed
#: form takes the jumps at the supports from the support law rather than from the mirror
#: symmetry (both exact; the choice only moves rounding, T15a).
SOFT_SUPPORT = 10.0

#: ``_BINOMIAL[j, i, k] = C(j, i)`` where ``i + k = j`` (Leibniz rule for ``d^j/du^j`` of a
#: product of a receiver factor and a source factor), ``j, i, k = 0..8``.
_BINOMIAL = np.zeros((9, 9, 9))
for _j in range(9):
    for _i in range(_j + 1):
        _BINOMIAL[_j, _i, _j - _i] = comb(_j, _i)
#: ``S_p(D) = sum_m q_m sum_(j<m) p^(m-1-j) D_j = sum_(e, j) p^e q_(e+j+1) D_j``:
#: ``_SHIFT[e, j, m] = 1`` where ``m = e + j + 1`` (m = 0..9; only odd m have ``q_m != 0``).
_SHIFT = np.zeros((9, 9, 10))
for _e in range(9):
    for _j in range(9 - _e):
        _SHIFT[_e, _j, _e + _j + 1] = 1.0


def default_transfer_nodes(n_max: int) -> int:
    """Gauss-Legendre nodes on each of the two arcs of the bay for ``method="quadrature"``.

    Measured (tests/test_trains.py, against 4x the nodes): ``16 + 2 n_max`` gives ``c_0..c_n_max``
    to about 1e-13 of ``|c_0(0)|`` on Table 1 and a soft track up to 2 kHz.
    """
    return 16 + 2 * int(n_max)


def _annihilator(rail):
    """``(q_0, ..., q_9)`` of ``Q(s) = s R(s^2) = sum_m q_m s^m`` (T10c; Euler, ``sigma = 0``: T10a)."""
    sig, tau = rail.sigma, rail.lam
    z = jnp.zeros_like(tau)
    r3, r2 = -6.0 * sig, 9.0 * sig**2 - 12.0 * tau
    r1, r0 = -4.0 * sig**3 + 16.0 * sig * tau, -16.0 * tau * (sig**2 + 4.0 * tau)
    return jnp.stack([z, r0, z, r1, z, r2, z, r3, z, z + 1.0])


def _transfer_and_jets(rail, x):
    """``Phi(x)``, ``Psi(x)`` and ``d Psi(x) / d tau`` (each (m, 4, 4)) at the points ``x`` (m,).

    ``Psi`` maps the jet ``(w, w', w'', w''')`` of a solution of ``w'''' = sigma w'' + tau w``
    (the exponential of that equation's companion matrix; Euler: ``Phi`` itself), so
    ``e0^T A^i Phi(x) = (Psi(x) R4)_i``.  Both are ``sum_k c_k M^k`` with the same Krylov
    functions ``c_k(sigma, tau, x)`` (T22), evaluated once, and the tau-derivative (at fixed
    ``sigma``) is forward-mode through that series.
    """

    def jets(tau):
        z, o = jnp.zeros_like(tau), jnp.ones_like(tau)
        comp = jnp.stack(
            [jnp.stack([z, o, z, z]), jnp.stack([z, z, o, z]), jnp.stack([z, z, z, o]), jnp.stack([tau, z, rail.sigma + z, z])]
        )
        companion = _rail.Rail(rail.model, tau, rail.sigma, comp, rail.load)
        c = jax.vmap(lambda xi: _rail.fundamental(companion, xi))(x)
        return c, jax.vmap(lambda *ck: _rail.phi_from(companion, ck))(*c)

    (c, psi), (_, d_psi) = jax.jvp(jets, (rail.lam,), (jnp.ones_like(rail.lam),))
    phi = jax.vmap(lambda *ck: _rail.phi_from(rail, ck))(*c)
    return phi, psi, d_psi


def closed_offset_coefficients_scalar(track, omega, offset, n_max: int):
    """``c_{-n_max..n_max}(omega; offset)`` [m/N] for ``offset >= 0`` [m] in closed form (T15a)."""
    l = track.sleeper_spacing
    bay = _green.one_bay(track, omega)
    rail, load = bay.rail, bay.bending
    k_bays, r = _green.reduce_to_bay(offset, l)
    k_bays = jax.lax.stop_gradient(k_bays)
    powers = jnp.exp((k_bays + jnp.arange(2.0))[:, None] * jnp.log(bay.mu)[None, :])  # (2 arcs, 2 waves)
    y0, y1 = jnp.einsum("qj,jab->qab", powers, bay.decaying)  # Y_0, Y_1
    half = 0.5 * jnp.stack([l - r, r])
    # Phi(r), Phi(r - l); Psi and dPsi/dtau at the half lengths of arc 0 and arc 1.
    phi, psi, d_psi = _transfer_and_jets(rail, jnp.stack([r, r - l, half[0], half[1]]))
    # N(u) = Phi(u + r - q l) Y_q Phi(-u) at the start of each arc: u = 0 (arc 0), u = l - r (arc 1).
    starts = jnp.stack([_green.matmul(phi[0], y0), _green.matmul(y1, phi[1])])
    rows = _rail.row_powers(rail, 9)  # e0^T A^i (9, 4)
    cols = _rail.column_powers(rail, 9)  # (-A)^k e3 (9, 4)
    # g^(j) at the arc starts (Leibniz: receiver derivatives i, source derivatives j - i).  Each
    # arc is symmetric about its middle (the track's mirror symmetry), so g^(j) at its end is
    # (-1)^j that, and the jumps where the receiver (u = l - r) and the source (u = 0 = l) cross
    # a support are differences of these.  Or, exactly, the support law: the state jumps by the
    # rank-one J - I = -g_s e3 e0^T, so each jump is g_s times a product of one row of G's
    # derivatives and a fixed sequence.  The difference loses digits on a soft support (a small
    # jump of large values), the product on a stiff one (a small support displacement times a
    # large g_s): the product is used where l^3 / (|alpha_s| EI) < SOFT_SUPPORT.
    binom = jnp.asarray(_BINOMIAL)
    mixed = _green.matmul(_green.matmul(rows[None], starts), cols.T[None])  # (arc, i, k)
    g_start = jnp.einsum("jik,qik->qj", binom, mixed)
    sign = (-1.0) ** np.arange(9)
    alpha_s = support_receptance_scalar(track, omega)
    soft = l**3 < SOFT_SUPPORT * jnp.abs(alpha_s) * track.rail_bending_stiffness
    g_s = jnp.where(soft, 1.0 / (jnp.where(soft, alpha_s, 1.0) * load), 0.0)  # J = I - g_s e3 e0^T
    d_rcv = jnp.where(
        soft,
        g_s * jnp.einsum("jik,i,k->j", binom, rows[:, 3], cols @ starts[1][0]),
        sign * g_start[0] - g_start[1],
    )
    d_src = jnp.where(
        soft,
        -g_s * jnp.einsum("jik,i,k->j", binom, rows @ starts[0][:, 3], cols[:, 0]),
        sign * g_start[1] - g_start[0],
    )
    # By parts (T15a): S_p(D) = sum_e p^e (T D)_e with T[e, j] = q_(e+j+1); Q(p) = p sum_e p^e q_(e+1).
    q = _annihilator(rail)
    n = np.concatenate([np.arange(-n_max, 0), np.arange(1, n_max + 1)])
    k_n = 2.0 * np.pi * n / l
    vander = (-1j * k_n[:, None]) ** np.arange(9.0)[None, :]  # p^e, p = -i k_n
    t_mat = jnp.einsum("ejm,m->ej", jnp.asarray(_SHIFT), q)
    q_p = -1j * k_n * (vander @ q[1:])
    boundary = vander @ (t_mat @ jnp.stack([d_rcv, d_src], axis=1))  # (2 n_max, 2)
    c_n = -(jnp.exp(-1j * k_n * r) * boundary[:, 0] + boundary[:, 1]) / (l * load * q_p)
    # Bay mean: the Lagrange identity on the first half of each arc, twice (T15a).
    sig = rail.sigma
    z, o = jnp.zeros_like(sig), jnp.ones_like(sig)
    concomitant = jnp.stack(
        [jnp.stack([z, -sig, z, o]), jnp.stack([sig, z, -o, z]), jnp.stack([z, o, z, z]), jnp.stack([-o, z, z, z])]
    )
    kernel = _green.matmul(concomitant[None], _green.matmul(d_psi[2:], cols[None, :4]))  # Omega dPsi(h) C4
    r4_phi = _green.matmul(psi[2:], rows[None, :4])  # R4 Phi(h) = Psi(h) R4
    c_0 = 2.0 * jnp.sum(_green.matmul(r4_phi, starts) * kernel) / (l * load)
    return jnp.concatenate([c_n[:n_max], c_0[None], c_n[n_max:]])


def quadrature_offset_coefficients_scalar(track, omega, offset, n_max: int, n_nodes: int):
    """``c_{-n_max..n_max}(omega; offset)`` [m/N] for ``offset >= 0`` [m] by Gauss-Legendre
    quadrature of (T15) on each arc (``n_nodes`` nodes per arc)."""
    l = track.sleeper_spacing
    bay = _green.one_bay(track, omega)
    d = offset
    k_bays = jax.lax.stop_gradient(jnp.floor(d / l))
    r = d - k_bays * l
    t, w = gauss_legendre(n_nodes)
    # Arc 0: u in [0, l - r) (receiver in bay K); arc 1: u in [l - r, l) (bay K + 1).
    lengths = jnp.stack([l - r, r])
    starts = jnp.stack([0.0 * r, l - r])
    u = starts[:, None] + lengths[:, None] * t[None, :]  # (2, n)
    weights = lengths[:, None] * w[None, :] / l
    rows = jnp.moveaxis(_rail.row0(bay.rail, u), 0, -1)  # phi0(u), (2, n, 4)
    cols = jnp.moveaxis(_rail.load_column_inverse(bay.rail, u), 0, -1)  # phi3(-u)
    shift = jax.vmap(lambda x: _rail.transfer_matrix(bay.rail, x))(jnp.stack([r, r - l]))  # Phi(r - q l)
    powers = jnp.exp((k_bays + jnp.arange(2.0))[:, None] * jnp.log(bay.mu)[None, :])  # (2 arcs, 2 waves)
    mats = jnp.einsum("qj,jab->qab", powers, bay.decaying)
    x = _green.matmul(shift, mats)  # (2, 4, 4)
    values = jnp.einsum("qna,qab,qnb->qn", rows, x, cols) / bay.bending  # G(u + d | u)
    # exp(+i k_n u) for n = 0..n_max as powers of exp(i k_1 u) (one complex exponential per node,
    # not one per node and harmonic: the exponentials were most of the cost), n < 0 by conjugation.
    weighted = weights * values
    step = jnp.exp(1j * (2.0 * np.pi / l) * u)
    power, positive = jnp.ones_like(step), []
    for _ in range(n_max + 1):
        positive.append(power)
        power = power * step
    positive = jnp.stack(positive)  # (n_max + 1, 2, n)
    c_pos = jnp.sum(positive * weighted[None], axis=(1, 2))
    c_neg = jnp.sum(jnp.conj(positive[1:]) * weighted[None], axis=(1, 2))
    return jnp.concatenate([c_neg[::-1], c_pos])


def offset_coefficients_scalar(track, omega, offset, n_max: int, n_nodes: int | None = None, method: str = "closed"):
    """``c_{-n_max..n_max}(omega; offset)`` [m/N] (T15) at scalar ``omega`` [rad/s], ``offset`` [m]
    (any sign): ``method="closed"`` (T15a; ``n_nodes`` unused) or ``"quadrature"`` (``n_nodes``
    per arc, default :func:`default_transfer_nodes`)."""
    l = track.sleeper_spacing
    d = jnp.abs(offset)
    if method == "closed":
        c = closed_offset_coefficients_scalar(track, omega, d, n_max)
    elif method == "quadrature":
        nodes = default_transfer_nodes(n_max) if n_nodes is None else n_nodes
        c = quadrature_offset_coefficients_scalar(track, omega, d, n_max, nodes)
    else:
        raise ValueError(f"offset_coefficients_scalar: method={method!r} must be one of {METHODS}")
    # Reciprocity: c_n(-d) = exp(+i k_n d) c_n(d).
    back = jnp.exp(1j * (2.0 * np.pi / l) * np.arange(-n_max, n_max + 1) * d)
    return jnp.where(offset < 0, back * c, c)


@functools.partial(jax.jit, static_argnames=("n_max", "method", "n_nodes"))
def _transfer(track, omega, offset, n_max, method, n_nodes):
    ok = jnp.all(jnp.abs(omega) <= _inputs.max_omega(track)) & jnp.all(jnp.isfinite(offset))
    omega = _checks.traced(
        jnp.asarray(omega),
        ok,
        "transfer_coefficients: |omega| above the validated range of the track (railvib_jax.max_frequency), or a non-finite omega or offset",
    )
    fn = lambda w, d: offset_coefficients_scalar(track, w, d, n_max, n_nodes, method)  # noqa: E731
    return jnp.vectorize(fn, signature="(),()->(n)")(omega, offset)


@_checks.public
def transfer_coefficients(
    track, omega, offset, n_max: int, *, method: str = "closed", n_nodes: int | None = None
):
    """Bay Fourier coefficients ``c_{-n_max..n_max}(omega; offset)`` of the transfer receptance [m/N].

    Valid range: ``omega`` [rad/s] real, finite, ``|omega| <= 2 pi max_frequency(track)`` (the
    rail wavenumber ``|k| l <= 12``; 13.5 kHz for Table 1); ``offset`` [m] real and finite.

    ``c_n = (1/l) int_0^l G_w(u + offset | u) exp(+i k_n u) du`` (docs/theory.md T15): the
    receptance at ``offset`` [m] from a unit force, both points moving together through the bay.
    For wheels ``i, j`` at distances ``p_i, p_j`` behind the leading wheel the coefficients of
    ``G(vt - p_i | vt - p_j)`` are ``exp(i k_n p_j) c_n(omega; p_j - p_i)``.  ``offset = 0``
    gives :func:`receptance_coefficients`.  Index ``n_max + n`` holds ``c_n``.

    Args:
        track: the track.
        omega: angular frequency [rad/s]; broadcasts with ``offset``.
        offset: receiver position minus source position [m], any real value.
        n_max: highest harmonic (static int >= 0).
        method: ``"closed"`` (default: exact closed form, docs/theory.md T15a) or
            ``"quadrature"`` (Gauss-Legendre on the two arcs of the bay, the reference).
        n_nodes: Gauss-Legendre nodes on each of the two arcs for ``method="quadrature"``
            (default :func:`default_transfer_nodes`).

    Returns:
        complex128 array of shape ``broadcast(omega, offset).shape + (2 n_max + 1,)`` [m/N].

    Example:
        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> from railvib_jax import receptance_coefficients, transfer_coefficients, tracks
        >>> c = transfer_coefficients(tracks.table1(), 0.0, 0.0, n_max=1)
        >>> a = receptance_coefficients(tracks.table1(), 0.0, n_max=1)
        >>> bool(abs(c[2] - a[2]) < 1e-12 * abs(a[1]))
        True
    """
    name = "transfer_coefficients"
    n_max = _checks.integer(name, "n_max", n_max, 0, 1000)
    _checks.one_of(name, "method", method, METHODS)
    n_nodes = default_transfer_nodes(n_max) if n_nodes is None else _checks.integer(name, "n_nodes", n_nodes, 1, 4096)
    tracks.check_track(name, track)
    track = tracks.traced_track(name, track)
    _inputs.check_frequency(name, track, omega)
    _inputs.check_positions(name, offset=(offset, "m"))
    return _transfer(track, omega, offset, n_max, method, n_nodes if method == "quadrature" else 0)

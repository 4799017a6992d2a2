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

**Closed form (the default, docs/theory.md T15a).**  On arc ``q`` the integrand is
``g(u) = e0^T N_q(u) e3 / L`` with the two-point matrix ``N_q(u) = Phi(u + r - q l) Y_q Phi(-u)``
(``L`` the load divisor: ``EI*`` for Euler, ``-1`` for Timoshenko), a sum of products of two
solutions of the rail's equation, so ``Q(D) g = 0`` with the ``Q`` of the point coefficients
(T10a, T10c: ``Q(s) = s R(s^2) = sum_m q_m s^m``).  Integrating ``exp(-p u) Q(D) g`` by parts
(``p = -i k_n``, ``exp(-p l) = 1``) over both arcs of the periodic integrand leaves only the
jumps ``D_j`` of ``g^(j)`` (j = 0..8) where the receiver (``u = l - r``) and the source
(``u = 0``) cross a support:

    c_n = -[exp(-i k_n r) S_p(D_rcv) + S_p(D_src)] / (l Q(p)),   S_p(D) = sum_m q_m sum_(j<m) p^(m-1-j) D_j

(``n != 0``).  The derivatives are read off ``N`` at the arc starts, ``N_0(0) = Phi(r) Y_0`` and
``N_1(l - r) = Y_1 Phi(r - l)``: ``N' = A N - N A``, so ``g^(j) = e0^T ad_A^j(N) e3 / L``
(``= sum_i C(j, i) e0^T A^i N (-A)^(j-i) e3 / L``).  The track's mirror symmetry with
reciprocity, ``G(x|x0) = G(-x0|-x)``, makes each arc symmetric about its middle, so ``g^(j)``
at an arc's end is ``(-1)^j`` times that at its start and the jumps are differences of the two
starts.  Exactly as well, a support makes the state jump by the rank-one ``J - I = -g_s e3
e0^T`` (``g_s = 1 / (alpha_s L)``), so the jumps are the derivatives of the rank-one
``(J^-1 - I) N_1(l - r)`` and ``N_0(0) (J - I)``.  The difference loses
digits on a soft support (a small jump between large values), the product on a stiff one (a
small support displacement times a large ``g_s``; unbounded at the antiresonance of a lossless
track, ``alpha_s -> 0``): the product is used where ``l^3 / (|alpha_s| EI) < SOFT_SUPPORT``.

The bay mean (T15b) is the Lagrange identity of ``w'''' - sigma w'' - tau w = 0`` on the first half
of each arc (the second by the symmetry), with the tau-derivative of the scalar equation's
jet propagator ``Psi(x)`` (the exponential of its companion matrix; Euler: ``Phi``):

    c_0 = (2 / (l L)) sum_q <Psi(h_q) R4 N_q(start), Omega dPsi(h_q)/dtau C4>,   h_0 = (l - r)/2, h_1 = r/2,

``R4 = (e0^T A^i)_i``, ``C4 = ((-A)^i e3)_i``, ``Omega`` the bilinear concomitant of the
equation, ``<X, Y> = sum(X * Y)``.  No quadrature nodes and no root ``k``: the forms are entire
in ``sigma`` and ``tau``, so ``w = 0`` is an ordinary point.  Rounding (T15a): ``eps
exp(|k| l)`` (each start and half arc spans at most a bay, as T10b), times ``B = 1 / |mu_j -
1/mu_j|`` of the projectors near a band edge; for ``n != 0`` the boundary terms lose ``eps``
of their size over ``|Q(p)|``, small only near the pinned-pinned condition ``k_n = 2k``, where
the rail loss keeps it above ``eta_r |16 tau|`` (a lossless rail, limiting loss 1e-10: 3e-5 of
``|c_0|`` at f_pp itself, 1e-8 at 1e-4 Hz from it, as T10a).

:func:`closed_cross_coefficients` evaluates this for several offsets at one frequency, sharing
what depends on the frequency alone (the bay, the projectors, the derivative forms, ``Q(p)``),
and works in jets, ``H = R4 N C4`` (``C4 = ((-A)^i e3)_i`` as columns):
``R4 Phi(x) = Psi(x) R4`` and ``Phi(x) C4 = C4 Psi(-x)^T`` make the arc starts ``Psi(r) R4 Y_0 C4``
and ``R4 Y_1 C4 Psi(l - r)^T`` (``Psi(r) = Psi(r/2)^2``, from the half arcs of T15b); the
derivatives are ``g^(j) = <G_j, H>``, ``G_j = sum_i C(j, i) T_i^T T_(j-i)`` with ``e0^T A^i = T_i R4``
(Cayley-Hamilton, ``T_i = sigma T_(i-2) + tau T_(i-4)``), and ``(-1)^j g^(j)(H) = g^(j)(S H S)``,
``S = diag(1, -1, 1, -1)``; the bay mean is ``(2 / (l L)) sum_q <Psi(h_q) H_q, Omega dPsi(h_q)/dtau>``.

``method="quadrature"``: Gauss-Legendre on each arc (``n_nodes`` nodes), which converges
exponentially but rounds like ``eps exp(2 |k| l)`` (the rows and columns at the arc ends); an
independent evaluation that checks the closed form (tests/test_transfer_closed.py).
"""

from __future__ import annotations

import functools
from math import comb

import jax
import jax.numpy as jnp
import numpy as np

from . import _beam, _checks, _green, _inputs, _rail, tracks
from ._quadrature import gauss_legendre
from ._supports import support_receptance_scalar

__all__ = [
    "transfer_coefficients",
    "offset_coefficients_scalar",
    "closed_offset_coefficients_scalar",
    "closed_cross_coefficients",
    "quadrature_offset_coefficients_scalar",
    "default_transfer_nodes",
    "METHODS",
    "SOFT_SUPPORT",
]

METHODS = ("closed", "quadrature")

#: Support stiffness relative to the rail's, ``l^3 / (|alpha_s| EI)``, below which the closed
#: form takes the jumps at the supports from the support law rather than from the mirror
#: symmetry (both exact; the choice only moves rounding, T15a).
SOFT_SUPPORT = 10.0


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


def _jets(rail, x):
    """``Psi(x)``, ``d Psi(x) / d tau`` and ``Psi(2 x)`` (each (m, 4, 4)) at the points ``x`` (m,).

    ``Psi`` maps the jet ``(w, w', w'', w''')`` of a solution of ``w'''' = sigma w'' + tau w``
    (the exponential of that equation's companion matrix ``B``; Euler: ``Phi``), so
    ``e0^T A^i Phi(x) = (Psi(x) R4)_i``.  It is ``sum_k c_k B^k`` with the rail's Krylov
    functions ``c_k(sigma, tau, x)`` (T22), and ``e0^T B^k = e_k^T`` (k < 4) makes ``c_k(2 x)``
    the first row of ``Psi(x)^2``, i.e. ``e0^T Psi(x) Psi(x)``.  The tau-derivative (at fixed
    ``sigma``): Euler, the series differentiated term by term (:func:`_euler_jets`); Timoshenko,
    forward-mode through the series.
    """
    if rail.model == "euler":
        psi, d_psi = _euler_jets(rail.lam, x)
        double = jnp.sum(psi[:, 0, :, None] * psi, axis=1)  # c_k(2 x), (m, 4)
        return psi, d_psi, _beam.matrix_from_krylov(rail.lam, *jnp.moveaxis(double, -1, 0))

    def psi_of(tau):
        z, o = jnp.zeros_like(tau), jnp.ones_like(tau)
        comp = jnp.stack(
            [
                jnp.stack([z, o, z, z]),
                jnp.stack([z, z, o, z]),
                jnp.stack([z, z, z, o]),
                jnp.stack([tau, z, rail.sigma + z, z]),
            ]
        )
        companion = _rail.Rail(rail.model, tau, rail.sigma, comp, rail.load)
        return jax.vmap(lambda xi: _rail.transfer_matrix(companion, xi))(x)

    psi, d_psi = jax.jvp(psi_of, (rail.lam,), (jnp.ones_like(rail.lam),))
    return psi, d_psi, _green.matmul(psi, psi)


#: Horner coefficients (highest power first, (N_TERMS, 8)) of the Euler Krylov series ``S, T, U,
#: V`` and of their lam-derivatives (:func:`railvib_jax._beam.krylov_derivative`), in one stack.
_EULER_SERIES = np.concatenate([_beam._COEFFS, _beam._DCOEFFS])[:, ::-1].T.copy()


def _euler_jets(lam, x):
    """``Phi(x)`` and ``d Phi(x) / d lam`` [m^4 per entry's unit] (each (m, 4, 4)) of the Euler
    rail at the points ``x`` (m,) [m]: the eight series of :func:`railvib_jax._beam.krylov` and
    :func:`railvib_jax._beam.krylov_derivative` by one Horner evaluation, and ``d Phi / d lam`` the
    matrix of the Krylov derivatives plus the explicit lam of ``Phi``'s lower rows (as T10b)."""
    x = jnp.asarray(x)
    coeffs = jnp.asarray(_EULER_SERIES)
    arg = (lam * x**4)[None]
    acc = jnp.broadcast_to(coeffs[0][:, None], (8,) + x.shape).astype(arg.dtype)
    acc = jax.lax.fori_loop(1, _beam.N_TERMS, lambda j, a: a * arg + coeffs[j][:, None], acc)
    x2 = x * x
    x_powers = jnp.stack([jnp.ones_like(x), x, x2, x2 * x])  # by products: finite derivatives at x = 0
    s, t, u, v = acc[:4] * x_powers
    ds, dt, du, dv = acc[4:] * ((x2 * x2)[None] * x_powers)
    phi = _beam.matrix_from_krylov(lam, s, t, u, v)
    return phi, _beam.matrix_from_krylov(lam, ds, dt, du, dv) + _beam.lam_part(s, t, u, v)


def _powers(a, n: int):
    """``e0^T A^i`` and ``(-A)^i e3`` for ``i = 0..n-1`` ((n, 4) each), as multiply-sums (a batched
    ``dot`` of 4-vectors is a slow library call on the CPU, cf. :func:`railvib_jax._green.matmul`)."""
    eye = jnp.eye(4, dtype=a.dtype)
    rows, cols = [eye[0]], [eye[:, 3]]
    for _ in range(n - 1):
        rows.append(jnp.sum(rows[-1][:, None] * a, axis=0))
        cols.append(-jnp.sum(a * cols[-1][None, :], axis=1))
    return jnp.stack(rows), jnp.stack(cols)


def _jet_coefficients(rail, n: int):
    """``T`` (n, 4) with ``e0^T A^i = T[i] R4`` and ``(-A)^i e3 = C4 T[i]^T`` (``R4 = (e0^T A^a)_a``,
    ``C4 = ((-A)^a e3)_a``, a = 0..3): Cayley-Hamilton, ``A^4 = (-A)^4 = sigma A^2 + tau``, so
    ``T[i] = sigma T[i-2] + tau T[i-4]``.  ``T[i, a] = 0`` unless ``a = i`` mod 2."""
    eye = jnp.eye(4, dtype=rail.a.dtype)
    t = [eye[0], eye[1], eye[2], eye[3]]
    for i in range(4, n):
        t.append(rail.sigma * t[i - 2] + rail.lam * t[i - 4])
    return jnp.stack(t[:n])


#: Jet parity S = diag(1, -1, 1, -1): ``(-1)^j g^(j)(H) = g^(j)(S H S)`` (``T[i] S = (-1)^i T[i]``).
_PARITY = np.array([1.0, -1.0, 1.0, -1.0])


def _derivative_forms(rail):
    """``G`` (9, 4, 4) with ``g^(j) = <G_j, H>`` for the jet matrix ``H = R4 N C4`` of a two-point
    matrix ``N`` (``g^(j) = e0^T ad_A^j(N) e3 = sum_i C(j, i) e0^T A^i N (-A)^(j-i) e3``)."""
    t = _jet_coefficients(rail, 9)
    # Static slices and element-wise products (a gather and a contraction with a constant
    # matrix are slow library calls under vmap on the CPU).
    return jnp.stack([sum(comb(j, i) * t[i][:, None] * t[j - i][None, :] for i in range(j + 1)) for j in range(9)])


def _euler_form_terms():
    """``(a, b, C, e)`` per j = 0..8 with ``G_j[a, b] = C lam^e`` for the Euler rail (``sigma = 0``,
    ``T[i] = lam^(i // 4) e_(i mod 4)``): ``G_j[a, b] = sum C(j, i) lam^(i // 4 + (j - i) // 4)``
    over ``i = a`` and ``j - i = b`` (mod 4), one power of lam per entry; entries that vanish are
    left out."""
    terms = []
    for j in range(9):
        row = []
        for a in range(4):
            b = (j - a) % 4
            powers = {i // 4 + (j - i) // 4 for i in range(a, j + 1, 4)}
            assert len(powers) <= 1
            c = sum(comb(j, i) for i in range(a, j + 1, 4))
            if c:
                row.append((a, b, float(c), powers.pop()))
        terms.append(tuple(row))
    return tuple(terms)


_EULER_FORM_TERMS = _euler_form_terms()


def _form_entries(rail):
    """``[(a, b, G_j[a, b]), ...]`` for j = 0..8: the entries of the derivative forms
    (:func:`_derivative_forms`) that can be nonzero.  Euler: ``C lam^e`` from static integers
    (:func:`_euler_form_terms`); Timoshenko: ``a + b = j`` mod 2 (``T[i, a] = 0`` unless
    ``a = i`` mod 2)."""
    if rail.model == "euler":
        lam_powers = (1.0, rail.lam, rail.lam * rail.lam)
        return [[(a, b, c * lam_powers[e]) for a, b, c, e in row] for row in _EULER_FORM_TERMS]
    forms = _derivative_forms(rail)
    return [[(a, b, forms[j, a, b]) for a in range(4) for b in range(4) if (a + b - j) % 2 == 0] for j in range(9)]


def closed_cross_coefficients(track, omega, offsets, n_max: int, first=None):
    """``c_k(omega; d)`` [m/N] (P, 2 n_max + 1) for ``k = first..first + 2 n_max`` (default
    ``first = -n_max``: ``c_{-n_max..n_max}``) and offsets ``d >= 0`` [m] (P,) at one scalar
    ``omega`` [rad/s], in closed form (T15a, T15b).  ``first`` may be traced (an integer-valued
    scalar): the harmonic windows of (T17b) differ from one frequency to the next.

    Everything that depends on ``omega`` alone (the bay, the projectors in jet form, the
    derivative forms ``G_j``, ``Q(p)``) is computed once and shared by the offsets; per offset there
    remain two jet propagators with their tau-derivatives, a few 4x4 products and the by-parts
    sums ``S_p`` by Horner.  In the jets ``H = R4 N C4`` (``R4 Phi(x) = Psi(x) R4``, ``Phi(x) C4 = C4
    Psi(-x)^T``) the arc starts are ``H_0 = Psi(r) Y^_0`` and ``H_1 = Y^_1 Psi(l - r)^T``,
    ``Y^_q = R4 Y_q C4``, with ``Psi(r) = Psi(r/2)^2`` and ``Psi(l - r) = Psi((l - r)/2)^2`` from the
    half arcs of (T15b); the bay mean is ``(2 / (l L)) sum_q <Psi(h_q) H_q, Omega dPsi(h_q)/dtau>``.
    """
    l = track.sleeper_spacing
    bay = _green.one_bay(track, omega)
    rail, load = bay.rail, bay.bending
    rows, cols = _powers(rail.a, 4)  # R4 = (e0^T A^i), C4^T = ((-A)^i e3), (4, 4) each
    e_hat = _green.matmul(_green.matmul(rows[None], bay.decaying), cols.T[None])  # R4 E_j C4, (2, 4, 4)
    z = _green.matmul(rows, cols.T)  # R4 C4: column 0 is R4 e3, row 0 is e0^T C4
    form_entries = _form_entries(rail)  # the nonzero entries of G_0..G_8
    # The jumps at the supports from the support law where it is soft (see the module docstring):
    # J - I = -g_s e3 e0^T makes them the derivatives of the rank-one (J^-1 - I) N_1 and N_0 (J - I),
    # in jets g_s (R4 e3) (row 0 of H_1) and -g_s (column 0 of H_0) (e0^T C4).
    alpha_s = support_receptance_scalar(track, omega)
    soft = l**3 < SOFT_SUPPORT * jnp.abs(alpha_s) * track.rail_bending_stiffness
    g_s = jnp.where(soft, 1.0 / (jnp.where(soft, alpha_s, 1.0) * load), 0.0)
    # By parts (T15a): S_p(D) = sum_m q_m P_m(p) with P_m = sum_(j<m) D_j p^(m-1-j) by Horner per
    # offset (P_1 = D_0, P_(m+1) = p P_m + D_m), over the m where q_m can be nonzero (odd m; Euler,
    # sigma = 0: m = 1, 5, 9), and Q(p) = sum_m q_m p^m.
    q = _annihilator(rail)
    terms = (1, 5, 9) if rail.model == "euler" else (1, 3, 5, 7, 9)
    first = -n_max if first is None else first
    harmonics = first + np.arange(2.0 * n_max + 1.0)
    mean = harmonics == 0.0  # where the bay mean (T15b) replaces the by-parts form
    # A stand-in p = 1 at k = 0 keeps the unused branch (and its gradient) finite.
    p = jnp.where(mean, 1.0, -1j * (2.0 * np.pi / l) * harmonics)
    q_of_p = sum(q[m] * p**m for m in terms)
    scale = -1.0 / (l * load * q_of_p)  # -1 / (l L Q(p))

    def by_parts(jumps):
        """``S_p(D)`` for the jumps ``D_0..D_8`` (a list of arrays (2,)): (2, 2 n_max + 1)."""
        row = p[None, :]
        acc = jumps[0][:, None] + 0.0 * row
        total = q[1] * acc
        for m in range(2, 10):
            acc = row * acc + jumps[m - 1][:, None]
            if m in terms:
                total = total + q[m] * acc
        return total

    sig = rail.sigma
    log_mu = jnp.log(bay.mu)

    def one_offset(d):
        k_bays, r = _green.reduce_to_bay(d, l)
        k_bays = jax.lax.stop_gradient(k_bays)
        powers = jnp.exp((k_bays + jnp.arange(2.0))[:, None] * log_mu[None, :])  # mu_j^(K+q), (2 arcs, 2 waves)
        y_hat = jnp.sum(powers[:, :, None, None] * e_hat[None], axis=1)  # Y^_0, Y^_1
        psi, d_psi, full = _jets(rail, 0.5 * jnp.stack([l - r, r]))  # at the half arcs h_0, h_1 (full: 2 h_q)
        h0 = _green.matmul(full[1], y_hat[0])  # Psi(r) Y^_0
        h1 = _green.matmul(y_hat[1], full[0].T)  # Y^_1 Psi(l - r)^T
        # Jumps where the receiver (rcv) and the source (src) cross a support: differences of the
        # arc starts by the mirror symmetry (g^(j) at an arc's end is (-1)^j that at its start), or
        # the support law on a soft support.
        flip = lambda h: _PARITY[:, None] * h * _PARITY[None, :]  # noqa: E731
        h_rcv = jnp.where(soft, g_s * z[:, 0][:, None] * h1[0][None, :], flip(h0) - h1)
        h_src = jnp.where(soft, -g_s * h0[:, 0][:, None] * z[0][None, :], flip(h1) - h0)
        hh = jnp.stack([h_rcv, h_src])
        # g^(j) over the entries where G_j can be nonzero, as sums of products (no stacked reduction).
        jumps = [sum(g * hh[:, a, b] for a, b, g in entries) for entries in form_entries]
        boundary = by_parts(jumps)  # S_p(D_rcv), S_p(D_src)
        # exp(-i k r) for the window as powers of exp(-i k_1 r) (one complex exponential, not one
        # per harmonic).
        step = jnp.exp(-1j * (2.0 * np.pi / l) * r)
        phase = [jnp.exp(-1j * (2.0 * np.pi / l) * first * r)]
        for _ in range(2 * n_max):
            phase.append(phase[-1] * step)
        c_n = (jnp.stack(phase) * boundary[0] + boundary[1]) * scale
        # Omega dPsi(h_q) by rows, Omega = [[0, -sigma, 0, 1], [sigma, 0, -1, 0], [0, 1, 0, 0], [-1, 0, 0, 0]]
        # the bilinear concomitant of the rail's equation.
        dp = [d_psi[:, i] for i in range(4)]
        kernel = jnp.stack([dp[3] - sig * dp[1], sig * dp[0] - dp[2], dp[1], -dp[0]], 1)
        c_0 = 2.0 * jnp.sum(_green.matmul(psi, jnp.stack([h0, h1])) * kernel) / (l * load)
        return jnp.where(mean, c_0, c_n)

    return jax.vmap(one_offset)(jnp.asarray(offsets, dtype=jnp.float64))


def closed_offset_coefficients_scalar(track, omega, offset, n_max: int):
    """``c_{-n_max..n_max}(omega; offset)`` [m/N] for ``offset >= 0`` [m] in closed form (T15a):
    :func:`closed_cross_coefficients` at one offset."""
    return closed_cross_coefficients(track, omega, jnp.reshape(offset, (1,)), n_max)[0]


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
        raise _checks.InputError(
            "offset_coefficients_scalar", "method", f"{method!r} must be one of {METHODS}", separator="="
        )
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
def transfer_coefficients(track, omega, offset, n_max: int, *, method: str = "closed", n_nodes: int | None = None):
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

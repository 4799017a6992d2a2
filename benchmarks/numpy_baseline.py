"""A straightforward NumPy implementation of the same closed-form formulas (benchmark baseline).

Vectorised over frequencies with batched 4x4 NumPy algebra; it mirrors
the library's beam, supports and Green's-function modules (the quadrature method of
``method="quadrature"``) line by line, without JAX.
"""

from __future__ import annotations

import math

import numpy as np

_N = 24
_C = np.array([[1.0 / math.factorial(4 * j + r) for j in range(_N)] for r in range(4)])


def krylov(lam, x):
    t = lam * x**4
    acc = [np.full_like(t, _C[r, -1]) for r in range(4)]
    for j in range(_N - 2, -1, -1):
        acc = [a * t + _C[r, j] for r, a in enumerate(acc)]
    return acc[0], x * acc[1], x**2 * acc[2], x**3 * acc[3]


def transfer(lam, x):
    s, t, u, v = krylov(lam, x)
    return np.stack(
        [
            np.stack([s, t, u, v], -1),
            np.stack([lam * v, s, t, u], -1),
            np.stack([lam * u, lam * v, s, t], -1),
            np.stack([lam * t, lam * u, lam * v, s], -1),
        ],
        -2,
    )


def support_receptance(tr, w):
    sgn = np.sign(w)
    pad = tr.pad_stiffness * (1 - 1j * tr.pad_loss_factor * sgn) - 1j * w * tr.pad_damping
    bend = tr.sleeper_bending_stiffness * (1 - 1j * tr.sleeper_loss_factor * sgn)
    bed = tr.ballast_stiffness - 1j * w * tr.ballast_damping
    lam = (tr.sleeper_mass_per_length * w**2 - bed) / bend
    q = lam.astype(complex) ** 0.25
    kap = np.stack([np.where(q.imag >= 0, q, -q), 1j * q], -1)  # (F, 2)
    amp = 1j / (4 * bend[:, None] * kap**3)
    half, z0 = tr.sleeper_length / 2, tr.rail_seat
    dec = np.exp(1j * kap * tr.sleeper_length)
    ik = 1j * kap
    rows, rhs = [], []
    for z_end, left in ((-half, True), (half, False)):
        sign = -1.0 if left else 1.0
        for p in (2, 3):
            rows.append(np.concatenate([ik**p * (1 if left else dec), (-ik) ** p * (dec if left else 1)], -1))
            rhs.append(-np.sum(amp * (sign * ik) ** p * np.exp(1j * kap * abs(z_end - z0)), -1))
    c = np.linalg.solve(np.stack(rows, -2), np.stack(rhs, -1)[..., None])[..., 0]
    free = c[:, :2] * np.exp(1j * kap * (z0 + half)) + c[:, 2:] * np.exp(1j * kap * (half - z0))
    sleeper = np.sum(amp, -1) + np.sum(free, -1)
    return 1 / pad + sleeper


def bay_projectors(tr, w):
    """lam, EI* and the right-decaying projector sum E_1 + E_2 (see bay_waves)."""
    lam, ei, _, e, _ = bay_waves(tr, w)
    return lam, ei, e.sum(1)


def point_receptance(tr, x, w):
    """G(x|x) [m/N] for positions x (P,) in [0, l) and frequencies w (F,): shape (P, F)."""
    lam, ei, e_d = bay_projectors(tr, w)
    s, t, u, v = krylov(lam[None, :], x[:, None])
    row = np.stack([s, t, u, v], -1)
    col = np.stack([-v, u, -t, s], -1)
    return np.einsum("pfa,fab,pfb->pf", row, e_d, col) / ei[None, :]


def coefficients(tr, w, n_max, n_nodes):
    u, wts = np.polynomial.legendre.leggauss(n_nodes)
    u, wts = 0.5 * (u + 1), 0.5 * wts
    alpha = point_receptance(tr, 0.5 * tr.sleeper_spacing * u, w)
    n = np.arange(-n_max, n_max + 1)
    return (np.cos(np.pi * n[:, None] * u[None, :]) * wts[None, :]) @ alpha  # (2n+1, F)


# --- modulation (issue 4): the same formulas as the library's energy, contact, spectra and transform modules


def bay_waves(tr, w):
    """lam, EI*, multipliers mu (F, 2) and projectors E_j, E_gj (F, 2, 4, 4)."""
    eta = tr.rail_loss_factor if tr.rail_loss_factor != 0 else 1e-10
    ei = tr.rail_youngs_modulus * tr.rail_second_moment * (1 - 1j * eta * np.sign(w))
    lam = tr.rail_mass_per_length * w**2 / ei
    alpha = support_receptance(tr, w)
    l = tr.sleeper_spacing
    s, t, u, v = krylov(lam, l)
    inv = 1 / (2 * ei * alpha)
    b = 2 * s - v * inv
    d = s * s - lam * u * u + (t * u - v * s) * inv
    r = np.sqrt(b * b - 4 * d)
    r = np.where((np.conj(b) * r).real >= 0, r, -r)
    c1 = 0.5 * (b + r)
    c = np.stack([c1, d / c1], -1)
    sq = np.sqrt(c * c - 1)
    sq = np.where((np.conj(c) * sq).real >= 0, sq, -sq)
    mu = 1 / (c + sq)
    eye = np.eye(4, dtype=complex)
    jump = np.broadcast_to(eye, lam.shape + (4, 4)).copy()
    jump_inv = jump.copy()
    jump[..., 3, 0] -= 1 / (alpha * ei)
    jump_inv[..., 3, 0] += 1 / (alpha * ei)
    p = jump @ transfer(lam, l)
    pinv = transfer(lam, -l) @ jump_inv
    cm = 0.5 * (p + pinv)
    e, g = [], []
    for j in range(2):
        other = c[:, 1 - j, None, None]
        f = (cm - other * eye) / (c[:, j, None, None] - other)
        m = mu[:, j, None, None]
        ej = (p - eye / m) @ f / (m - 1 / m)
        e.append(ej)
        g.append(f - ej)
    return lam, ei, mu, np.stack(e, 1), np.stack(g, 1)


def _col3(lam, x):
    s, t, u, v = krylov(lam, x)
    return np.stack([-v, u, -t, s], -1)


def green_energy(tr, x0r, w, n_nodes=16):
    """int |G_w(x|x0r)|^2 dx for 0 <= x0r < l, frequencies w (F,) (T14)."""
    lam, ei, mu, e, g = bay_waves(tr, w)
    l = tr.sleeper_spacing
    u, wt = np.polynomial.legendre.leggauss(n_nodes)
    u, wt = 0.5 * (u + 1), 0.5 * wt
    phi3 = _col3(lam, x0r) / ei[:, None]  # (F, 4)
    vd = np.einsum("fjab,fb->fja", e, phi3)
    vg = np.einsum("fjab,fb->fja", g, phi3)
    q = mu[:, :, None] * np.conj(mu)[:, None, :]
    geo = q / (1 - q)

    def gram(vecs, y, wts):
        rows = np.stack(krylov(lam[:, None], y[None, :]), -1)  # (F, n, 4)
        vals = np.einsum("fja,fna->fjn", vecs, rows)
        return np.einsum("fjn,fkn,n->fjk", vals, np.conj(vals), wts)

    # As railvib_jax: the other bays reuse the load bay's two node sets.
    y_l, y_r, w_l, w_r = x0r * u, x0r + (l - x0r) * u, x0r * wt, (l - x0r) * wt
    vecs = np.concatenate([vd, vg], axis=1)  # (F, 4, 4)
    g_l, g_r = gram(vecs, y_l, w_l), gram(vecs, y_r, w_r)
    full = g_l + g_r
    right = g_r[:, :2, :2] + geo * full[:, :2, :2]
    left = g_l[:, 2:, 2:] + geo * full[:, 2:, 2:]
    return np.sum(right + left, axis=(1, 2)).real


def contact_coefficients(tr, wheel_mass, contact_stiffness, w, n_max, n_panels=8, n_nodes=16):
    """b_n (F, 2 n_max + 1) for a rigid wheel on a contact spring, unit roughness."""
    u, wt = np.polynomial.legendre.leggauss(n_nodes)
    u, wt = 0.5 * (u + 1), 0.5 * wt
    u = ((np.arange(n_panels)[:, None] + u[None, :]).ravel()) / n_panels
    wt = np.tile(wt, n_panels) / n_panels
    alpha = point_receptance(tr, 0.5 * tr.sleeper_spacing * u, w)  # (P, F)
    d_w = -wheel_mass * w**2
    force = d_w[None, :] / (1 + d_w[None, :] * (alpha + 1 / contact_stiffness))
    n = np.arange(-n_max, n_max + 1)
    return ((np.cos(np.pi * n[:, None] * u[None, :]) * wt[None, :]) @ force).T


def passage_energy(tr, wheel_mass, contact_stiffness, x0r, w0, v, n_max):
    """Eq. 24 for unit roughness: (1/v) sum_n |b_n|^2 int |G_{w0 - W_n}|^2 dx, w0 (F,)."""
    b = contact_coefficients(tr, wheel_mass, contact_stiffness, w0, n_max)
    n = np.arange(-n_max, n_max + 1)
    shifted = (w0[:, None] - 2 * np.pi * v * n[None, :] / tr.sleeper_spacing).ravel()
    energy = green_energy(tr, x0r, shifted).reshape(b.shape)
    return np.sum(np.abs(b) ** 2 * energy, axis=1) / v


def _bay_integral(lam, kappa, a, b, n_fallback=16):
    s = 1j * kappa
    den = lam - kappa**4
    small = np.abs(den) * max(abs(b - a), 1e-300) ** 4 < 1e-3
    row = np.stack([s**3, s**2, s, np.ones_like(s)], -1)
    diff = transfer(lam, b) * np.exp(-s * b)[..., None, None] - transfer(lam, a) * np.exp(-s * a)[..., None, None]
    closed = np.einsum("...a,...ab->...b", row, diff) / np.where(small, 1.0, den)[..., None]
    u, wt = np.polynomial.legendre.leggauss(n_fallback)
    y = a + (b - a) * 0.5 * (u + 1)
    kr = np.stack(krylov(lam[..., None], y), -1)  # (..., n, 4)
    quad = (b - a) * np.einsum("...na,n,...n->...a", kr, 0.5 * wt, np.exp(-s[..., None] * y))
    return np.where(small[..., None], quad, closed)


def modulation_spectrum(tr, b, w0, v, x0r, w):
    """Eq. 23, (1/2 pi v) sum_n b_n G^_w((w0 - w)/v - k_n; x0r) on output frequencies w (F,)."""
    lam, ei, mu, e, g = bay_waves(tr, w)
    l = tr.sleeper_spacing
    n_max = (b.size - 1) // 2
    kn = 2 * np.pi * np.arange(-n_max, n_max + 1) / l
    kappa = (w0 - w)[:, None] / v - kn[None, :]  # (F, N)
    lam2 = np.broadcast_to(lam[:, None], kappa.shape)
    full = _bay_integral(lam2, kappa, 0.0, l)
    right_i = _bay_integral(lam2, kappa, x0r, l)
    left_i = _bay_integral(lam2, kappa, 0.0, x0r)
    q = mu[:, None, :] * np.exp(-1j * kappa * l)[..., None]
    r = mu[:, None, :] * np.exp(1j * kappa * l)[..., None]
    ed, eg = e.sum(1), g.sum(1)
    right = np.einsum("fna,fab->fnb", right_i, ed) + np.einsum("fna,fnj,fjab->fnb", full, q / (1 - q), e)
    left = np.einsum("fna,fab->fnb", left_i, eg) + np.einsum("fna,fnj,fjab->fnb", full, r / (1 - r), g)
    col = _col3(lam, x0r)  # (F, 4)
    g_hat = np.einsum("fnb,fb->fn", right - left, col) / ei[:, None]
    return (g_hat @ b) / (2 * np.pi * v)

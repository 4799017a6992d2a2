"""Independent time-domain model: a wheel rolling over a finite-element rail on discrete supports.

Uses neither the Green's function nor eq. 15 of the seed.  The rail is a string of
Hermite-cubic Euler-Bernoulli beam elements (``elements_per_bay`` per sleeper bay) with
pinned far ends; at every sleeper a pad (spring + viscous damper) connects it to a sleeper
mass on a ballast spring + damper (the ``mass`` sleeper model, one rail).  The wheel is a
mass coupled through a linear contact spring to the rail at the moving point ``x = x_start
+ v t`` (cubic Hermite interpolation of the rail displacement), loaded by its static load.
Newmark's average-acceleration rule integrates in time; the moving contact spring is a
rank-one update of the factorised effective stiffness (Sherman-Morrison), two sparse solves
per step.  The run starts from static equilibrium, lets the transient decay, and returns
the harmonic of the wheel and rail-contact displacement at the sleeper-passing frequency.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def _element_matrices(ei, m, h):
    k = ei / h**3 * np.array(
        [[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h], [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]
    )
    mm = m * h / 420 * np.array(
        [[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h], [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]
    )
    return k, mm


def _shape(xi, h):
    return np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (-(xi**2) + xi**3)])


def moving_wheel_harmonic(
    track,
    wheel_mass,
    static_load,
    contact_stiffness,
    speed,
    *,
    n_bays=80,
    elements_per_bay=8,
    steps_per_bay=128,
    start_bay=25,
    settle_bays=14,
    measure_bays=12,
    return_ballast=False,
):
    """Complex amplitudes x_1 [m] (seed eq. 12 convention, y = sum x_m e^{-i W_m t}) of the wheel
    and of the rail at the contact point, at W_1 = 2 pi v / l (and, with ``return_ballast``,
    of the total force of all sleepers on the ballast [N]).  Track fields used: rail E, I, m,
    l, pad stiffness and damping, sleeper mass (m_s L_s), ballast stiffness and damping times L_s
    (all loss factors must be zero: the time-domain model is viscous)."""
    assert track.sleeper_model == "mass" and track.sleeper_loading == "one-rail"
    assert track.rail_loss_factor == 0 and track.pad_loss_factor == 0
    l = float(track.sleeper_spacing)
    ei = float(track.rail_youngs_modulus * track.rail_second_moment)
    m = float(track.rail_mass_per_length)
    h = l / elements_per_bay
    n_el = n_bays * elements_per_bay
    n_nodes = n_el + 1
    n_rail = 2 * n_nodes
    n_sleepers = n_bays + 1
    ndof = n_rail + n_sleepers + 1  # rail, sleepers, wheel
    wheel = ndof - 1
    ke, me = _element_matrices(ei, m, h)
    rows, cols, kv, mv = [], [], [], []
    for e in range(n_el):
        idx = np.arange(2 * e, 2 * e + 4)
        rows.append(np.repeat(idx, 4))
        cols.append(np.tile(idx, 4))
        kv.append(ke.ravel())
        mv.append(me.ravel())
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    K = sp.coo_matrix((np.concatenate(kv), (rows, cols)), shape=(ndof, ndof)).tolil()
    M = sp.coo_matrix((np.concatenate(mv), (rows, cols)), shape=(ndof, ndof)).tolil()
    C = sp.lil_matrix((ndof, ndof))
    kp, cp = float(track.pad_stiffness), float(track.pad_damping)
    ms = float(track.sleeper_mass_per_length * track.sleeper_length)
    kb = float(track.ballast_stiffness * track.sleeper_length)
    cb = float(track.ballast_damping * track.sleeper_length)
    for j in range(n_sleepers):
        r, s = 2 * j * elements_per_bay, n_rail + j
        for mat, val in ((K, kp), (C, cp)):
            mat[r, r] += val
            mat[s, s] += val
            mat[r, s] -= val
            mat[s, r] -= val
        K[s, s] += kb
        C[s, s] += cb
        M[s, s] += ms
    M[wheel, wheel] = wheel_mass
    # Pinned far ends (rail displacement fixed): a large spring keeps the matrices nonsingular.
    for node in (0, n_nodes - 1):
        K[2 * node, 2 * node] += 1e6 * kp
    K, M, C = K.tocsc(), M.tocsc(), C.tocsc()

    def coupling(x):
        e = min(int(x // h), n_el - 1)
        g = np.zeros(ndof)
        g[2 * e : 2 * e + 4] = -_shape(x / h - e, h)
        g[wheel] = 1.0
        return g  # y_wheel - y_rail(x) = g . u

    force = np.zeros(ndof)
    force[wheel] = -static_load
    dt = l / speed / steps_per_bay
    a0, a1 = 4.0 / dt**2, 2.0 / dt
    k_eff = (K + a0 * M + a1 * C).tocsc()
    lu_eff = spla.splu(k_eff)

    def solve_rank1(lu, rhs, g):
        z = lu.solve(rhs)
        y = lu.solve(g)
        return z - y * (contact_stiffness * (g @ z) / (1.0 + contact_stiffness * (g @ y)))

    x = start_bay * l
    g = coupling(x)
    gs = sp.csc_matrix(g[:, None])
    u = spla.spsolve((K + contact_stiffness * (gs @ gs.T)).tocsc(), force)
    v = np.zeros(ndof)
    acc = np.zeros(ndof)
    n_steps = (settle_bays + measure_bays) * steps_per_bay
    record_w, record_r, record_b = [], [], []
    sleepers = slice(n_rail, n_rail + n_sleepers)
    for step in range(1, n_steps + 1):
        x = start_bay * l + speed * dt * step
        g = coupling(x)
        rhs = force + M @ (a0 * u + 4.0 / dt * v + acc) + C @ (a1 * u + v)
        u_new = solve_rank1(lu_eff, rhs, g)
        v_new = 2.0 / dt * (u_new - u) - v
        acc = a0 * (u_new - u) - 4.0 / dt * v - acc
        u, v = u_new, v_new
        if step > settle_bays * steps_per_bay:
            record_w.append(u[wheel])
            record_r.append(u[wheel] - g @ u)
            # Total force of the sleepers on the ballast (y upwards: a sleeper pressed down,
            # y < 0, loads the ballast with kb y + cb y' < 0, like the static load -P).
            record_b.append(np.sum(kb * u[sleepers] + cb * v[sleepers]))
    t = dt * np.arange(1, measure_bays * steps_per_bay + 1)
    w1 = 2 * np.pi * speed / l
    phase = np.exp(1j * w1 * t)
    if return_ballast:
        return np.mean(np.array(record_w) * phase), np.mean(np.array(record_r) * phase), np.mean(np.array(record_b) * phase)
    return np.mean(np.array(record_w) * phase), np.mean(np.array(record_r) * phase)

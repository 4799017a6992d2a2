"""Construction physics (frequency-dependent pads, under-sleeper pads, the ballast-mass layer,
``static_response``) against independent methods.

* ``static_response``: a finite rail (200 bays) of Hermite-cubic Euler-Bernoulli elements on
  discrete springs, solved directly (banded Cholesky; every support and every wheel is a node, so
  the elements are exact for statics); the spring stiffness from the static series chain.
* ``bed_impedance`` / ``support_receptance`` of the mass sleeper: a lumped spring/damper/mass
  network (the elastomers as standard linear solids, i.e. a spring in parallel with a Maxwell
  arm, with their own internal nodes), assembled as a complex dynamic-stiffness matrix and
  solved with ``numpy.linalg.solve``.
* The Zener factor's limits, and the plain-ballast model when the new fields are neutral.
* Gradients of ``static_response`` against central finite differences; ``jit`` and ``vmap``.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from conftest import assert_close

import railvib_jax as rv
from railvib_jax import tracks, trains, vehicles
from railvib_jax._design import TRAIN_DEFLECTION_POINTS
from railvib_jax._supports import pad_dynamic_stiffness

EPS = np.finfo(np.float64).eps

#: Relaxation time of the elastomers [s]: the transition frequency is 1 Hz (T19).
TAU = 1.0 / (2.0 * np.pi * 1.0)

#: A construction with every new field active: soft pads (dynamic 120 MN/m, static 60 MN/m),
#: an under-sleeper pad (static 30 MN/m^2 per metre of sleeper, stiffening 1.5x), a ballast
#: mass of 250 kg per metre of sleeper on a subgrade of 100 MN/m^2 per metre.
CONSTRUCTION = dict(
    pad_stiffness=120e6,
    pad_dynamic_ratio=2.0,
    pad_damping=3e3,
    usp_compliance=1.0 / 30e6,
    usp_loss_factor=0.12,
    usp_dynamic_ratio=1.5,
    ballast_mass_per_length=250.0,
    subgrade_compliance=1e-8,
    subgrade_loss_factor=0.08,
)

STATIC_TRACKS = {
    "design, mass sleeper": tracks.design(sleeper_model="mass"),
    "soft pads, USP, ballast mass": tracks.design(sleeper_model="mass", **CONSTRUCTION),
}

TRAINS = {
    "wheel": vehicles.seed_wheel(),
    "bogie": trains.bogie(vehicles.seed_wheel(), 2.5),
}


# --- 1. static_response against a finite-support direct solve --------------------------------


def _static_support_stiffness(track):
    """K_s [N/m] of the mass sleeper, written from the static series chain: pad (static stiffness
    K_p / r_p), then the sleeper on the bed, the bed being USP + ballast + subgrade compliances in
    series per metre (static: no loss factor, no Zener stiffening, no inertia).  Both-rails
    loading: the other rail seat loads the same heaving sleeper alike, doubling its compliance."""
    bed_static = 1.0 / (track.usp_compliance + 1.0 / track.ballast_stiffness + track.subgrade_compliance)  # [N/m^2]
    seats = 2.0 if track.sleeper_loading == "both-rails" else 1.0
    compliance = track.pad_dynamic_ratio / track.pad_stiffness + seats / (bed_static * track.sleeper_length)
    return 1.0 / compliance


def _fe_static(track, k_s, loads_x, loads_p, n_bays=200):
    """Static rail on springs k_s at x = n l, n = -n_bays/2 .. n_bays/2 (free ends), point loads
    ``loads_p`` [N] at ``loads_x`` [m] (in the load direction).  Returns a dict with the deflection
    and the bending moment -EI w'' at each load, the support reactions, the deflection at the two
    ends and the estimated forward error of the solve."""
    l, ei = float(track.sleeper_spacing), float(track.rail_bending_stiffness)
    half = n_bays // 2
    supports = np.arange(-half, half + 1) * l
    loads_x = np.asarray(loads_x, dtype=np.float64)
    # Loads that fall on a support (to within rounding of t l) share its node.
    snapped = np.where(np.abs(loads_x / l - np.round(loads_x / l)) < 1e-12, np.round(loads_x / l) * l, loads_x)
    x = np.unique(np.concatenate([supports, snapped]))
    n = x.size
    k = np.zeros((2 * n, 2 * n))
    for e, h in enumerate(np.diff(x)):
        ke = (ei / h**3) * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
        k[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += ke
    support_nodes = np.searchsorted(x, supports)
    assert np.array_equal(x[support_nodes], supports)
    k[2 * support_nodes, 2 * support_nodes] += k_s
    load_nodes = np.searchsorted(x, snapped)
    assert np.array_equal(x[load_nodes], snapped)
    f = np.zeros(2 * n)
    np.add.at(f, 2 * load_nodes, loads_p)
    # Symmetric Jacobi scaling (unit diagonal): the 2-norm condition number of the scaled matrix
    # bounds the forward error of the solve (|du|/|u| <~ kappa eps).
    # The matrix is symmetric positive definite with 3 super-diagonals: banded Cholesky (backward
    # stable like LU), and the extreme eigenvalues of the scaled matrix give kappa_2 exactly.
    scale = 1.0 / np.sqrt(np.diag(k))
    ks = k * scale[:, None] * scale[None, :]
    band = np.zeros((4, 2 * n))
    for d in range(4):
        band[3 - d, d:] = np.diagonal(ks, d)
    us = scipy.linalg.solveh_banded(band, f * scale)
    u = us * scale
    lo = scipy.linalg.eigvals_banded(band, select="i", select_range=(0, 0))[0]
    hi = scipy.linalg.eigvals_banded(band, select="i", select_range=(2 * n - 1, 2 * n - 1))[0]
    w, th = u[0::2], u[1::2]

    def curvature(node):  # w'' at a node, mean of the two adjacent elements (w'' is continuous)
        out = []
        if node > 0:  # right end of the element [node-1, node]
            h = x[node] - x[node - 1]
            out.append((6 * w[node - 1] + 2 * h * th[node - 1] - 6 * w[node] + 4 * h * th[node]) / h**2)
        if node < n - 1:  # left end of the element [node, node+1]
            h = x[node + 1] - x[node]
            out.append((-6 * w[node] - 4 * h * th[node] + 6 * w[node + 1] - 2 * h * th[node + 1]) / h**2)
        return np.array(out)

    curv = [curvature(j) for j in load_nodes]
    return dict(
        deflection=w[load_nodes],
        moment=np.array([-ei * c.mean() for c in curv]),
        moment_jump=np.array([ei * np.ptp(c) for c in curv]),  # left vs right element: rounding only
        seat_load=k_s * w[support_nodes],
        supports=supports,
        ends=w[[0, -1]],
        kappa=hi / lo,
    )


def _fe_static_response(track, train):
    """The maxima of static_response from the FE solve, taken as the library defines them: wheel
    i at fraction t of its bay (t in TRAIN_DEFLECTION_POINTS), all wheels loaded; the deflection
    and moment under wheel i, the rail-seat load over all sleepers; max over i and t."""
    if isinstance(train, trains.Train):
        p = np.asarray(train.positions, dtype=np.float64)
        loads = np.asarray(train.static_load)
    else:
        p, loads = np.zeros(1), np.array([float(train.static_load)])
    l = float(track.sleeper_spacing)
    k_s = _static_support_stiffness(track)
    under, moment, seat, jumps, kappas, ends, mirror = [], [], [], [], [], [], []
    for i in range(p.size):
        for t in TRAIN_DEFLECTION_POINTS:
            s = p[i] + t * l
            sol = _fe_static(track, k_s, s - p, loads)
            # The mirror image x -> -x: the same problem with other roundings (the supports are
            # symmetric about x = 0); the difference estimates the solve's actual rounding error.
            mir = _fe_static(track, k_s, p - s, loads)
            mirror.append(
                max(
                    abs(mir["deflection"][i] / sol["deflection"][i] - 1),
                    abs(mir["moment"][i] / sol["moment"][i] - 1),
                    abs(mir["seat_load"].max() / sol["seat_load"].max() - 1),
                )
            )
            under.append(sol["deflection"][i])
            moment.append(sol["moment"][i])
            seat.append(sol["seat_load"].max())
            jumps.append(sol["moment_jump"].max() / abs(sol["moment"][i]))
            kappas.append(sol["kappa"])
            ends.append(np.abs(sol["ends"]).max() / abs(sol["deflection"][i]))
    return dict(
        deflection=max(under),
        rail_seat_load=max(seat),
        rail_moment=max(moment),
        k_s=k_s,
        moment_jump=max(jumps),
        kappa=max(kappas),
        ends=max(ends),
        mirror=max(mirror),
    )


#: Tolerance of the static comparison.  The FE model is exact for statics (the exact solution is
#: cubic between nodes), so its error is rounding plus truncation at the free ends:
#: * truncation: the static wave decays like exp(-beta x), beta l = 0.75-1.2 for these tracks, so
#:   100 bays to each end leave exp(-70); the end deflections are asserted below 1e-15 of the load
#:   point's (no correction reaches the loads);
#: * rounding of the solve: |du|/|u| <= kappa_2(Jacobi-scaled K) eps (normwise; the loaded region
#:   dominates the norm).  Short elements (a bogie wheel 0.019 m from a sleeper) make kappa up to
#:   1e6, i.e. a bound of 2.2e-10, asserted below STATIC_RTOL / 2; the actual rounding, estimated
#:   by solving the mirror image x -> -x of each load case, is <= 1e-11 (asserted < STATIC_RTOL / 10).
#:   The curvature from nodal values loses at most |w| / (h^2 |w''|) more, measured as the
#:   difference of the moments from the two elements at the load node (<= 2e-12 relative);
#: * the library's static Floquet solve: rounding at omega = 0 (theory.md section 2), ~1e-13.
#: So 1e-9 relative bounds both errors with a margin of two or more (measured agreement: <= 1.2e-14
#: for deflection and moment, <= 5e-12 for the rail-seat load next to a short element).
STATIC_RTOL = 1e-9


@pytest.mark.parametrize("train_name", list(TRAINS))
@pytest.mark.parametrize("track_name", list(STATIC_TRACKS))
@pytest.mark.slow
def test_static_response_against_finite_support_solve(track_name, train_name):
    track, train = STATIC_TRACKS[track_name], TRAINS[train_name]
    ref = _fe_static_response(track, train)
    assert ref["ends"] < 1e-15, ref["ends"]  # truncation negligible
    assert ref["kappa"] * EPS < STATIC_RTOL / 2, ref["kappa"]  # the solve's rounding bound
    assert ref["mirror"] < STATIC_RTOL / 10, ref["mirror"]  # and its actual rounding
    assert ref["moment_jump"] < 1e-10, ref["moment_jump"]  # curvature rounding
    # The independent K_s equals the library's static support stiffness (to the rounding of a
    # few operations on both sides).
    assert_close(1.0 / rv.support_receptance(track, 0.0).real, ref["k_s"], rtol=1e-14)
    r = rv.static_response(track, train)
    assert_close(r.deflection, ref["deflection"], rtol=STATIC_RTOL, err_msg="deflection")
    assert_close(r.rail_seat_load, ref["rail_seat_load"], rtol=STATIC_RTOL, err_msg="rail-seat load")
    assert_close(r.rail_moment, ref["rail_moment"], rtol=STATIC_RTOL, err_msg="rail moment")
    # The derived fields, by their definitions (static pad stiffness K_p / r_p; two rail seats
    # per sleeper on the bearing area).
    k_pad_static = float(track.pad_stiffness) / float(track.pad_dynamic_ratio)
    assert_close(r.pad_compression, ref["rail_seat_load"] / k_pad_static, rtol=STATIC_RTOL)
    assert_close(r.ballast_pressure, 2.0 * ref["rail_seat_load"] / float(track.sleeper_bearing_area), rtol=STATIC_RTOL)
    # Equilibrium of the reference: the support reactions carry the whole train.
    loads = np.asarray(train.static_load) if isinstance(train, trains.Train) else np.array([float(train.static_load)])
    sol = _fe_static(track, ref["k_s"], np.asarray(getattr(train, "positions", [0.0])) * -1.0, loads)
    assert_close(sol["seat_load"].sum(), loads.sum(), rtol=1e-11)


# --- 2. bed impedance and support receptance: a lumped network --------------------------------

NETWORK_TRACK = tracks.table1(sleeper_model="mass", sleeper_loading="one-rail", **CONSTRUCTION)
NETWORK_FREQUENCIES_HZ = (0.0, 5.0, 50.0, 200.0, 1000.0, -50.0)


def _network_solve(track, omega, with_rail_seat):
    """Receptance at the top node of the network, unit force there [m/N].

    Nodes: (0 rail seat, 1 pad Maxwell node,) 2 sleeper, 3 USP Maxwell node, 4 USP/ballast
    interface, 5 ballast mass; ground below the subgrade.  Each elastomer is a standard linear
    solid: an equilibrium spring k_0 in parallel with a Maxwell arm (spring k_1 = (r - 1) k_0 in
    series with a dashpot c_1 = k_1 tau), both arms scaled by the hysteretic factor
    (1 - i eta sign w).  Without the rail seat, the sleeper node is massless (the bed alone)."""
    assert track.pad_dynamic_ratio > 1 and track.usp_dynamic_ratio > 1  # else a Maxwell node is free
    sgn = np.sign(omega)
    iw = -1j * omega  # d/dt under exp(-i w t)
    length = track.sleeper_length
    elements = []  # (node a, node b or None for ground, complex stiffness [N/m])
    if with_rail_seat:
        h_p = 1 - 1j * track.pad_loss_factor * sgn
        k0 = track.pad_stiffness / track.pad_dynamic_ratio
        k1 = (track.pad_dynamic_ratio - 1.0) * k0
        elements += [(0, 2, k0 * h_p), (0, 1, k1 * h_p), (1, 2, iw * TAU * k1 * h_p), (0, 2, iw * track.pad_damping)]
    h_u = 1 - 1j * track.usp_loss_factor * sgn
    k0 = length / track.usp_compliance
    k1 = (track.usp_dynamic_ratio - 1.0) * k0
    elements += [(2, 4, k0 * h_u), (2, 3, k1 * h_u), (3, 4, iw * TAU * k1 * h_u)]
    elements += [(4, 5, (track.ballast_stiffness + iw * track.ballast_damping) * length)]
    elements += [(5, None, (1 - 1j * track.subgrade_loss_factor * sgn) * length / track.subgrade_compliance)]
    masses = {
        2: track.sleeper_mass_per_length * length if with_rail_seat else 0.0,
        5: track.ballast_mass_per_length * length,
    }
    d = np.zeros((6, 6), dtype=np.complex128)
    for a, b, k in elements:
        d[a, a] += k
        if b is not None:
            d[b, b] += k
            d[a, b] -= k
            d[b, a] -= k
    for node, m in masses.items():
        d[node, node] -= m * omega**2
    nodes = [0, 1, 2, 3, 4, 5] if with_rail_seat else [2, 3, 4, 5]
    d = d[np.ix_(nodes, nodes)]
    f = np.zeros(len(nodes), dtype=np.complex128)
    f[0] = 1.0
    # Jacobi-scaled condition number: the forward-error bound of the solve.
    s = 1.0 / np.sqrt(np.abs(np.diag(d)))
    kappa = np.linalg.cond(d * s[:, None] * s[None, :])
    return np.linalg.solve(d, f)[0], kappa


@pytest.mark.parametrize("f_hz", NETWORK_FREQUENCIES_HZ)
def test_support_receptance_against_lumped_network(f_hz):
    """Tolerance: the 6x6 solve's forward error <~ kappa eps (Jacobi-scaled kappa, asserted <= 1e3)
    plus the library's few dozen operations (~1e-14): 1e-12 relative."""
    track, omega = NETWORK_TRACK, 2.0 * np.pi * f_hz
    alpha, kappa = _network_solve(track, omega, with_rail_seat=True)
    bed, kappa_bed = _network_solve(track, omega, with_rail_seat=False)
    assert kappa < 1e3 and kappa_bed < 1e3, (kappa, kappa_bed)
    assert_close(rv.support_receptance(track, omega), alpha, rtol=1e-12)
    assert_close(rv.bed_impedance(track, omega), 1.0 / (bed * track.sleeper_length), rtol=1e-12)
    # The beam and rigid sleeper models stand on the same bed.
    for model in ("beam", "rigid"):
        assert_close(
            rv.bed_impedance(dataclasses.replace(track, sleeper_model=model), omega),
            1.0 / (bed * track.sleeper_length),
            rtol=1e-12,
        )


def test_support_receptance_conjugate_symmetry():
    """alpha(-w) = conj(alpha(w)) (real-valued impulse response), with every new term active."""
    for f_hz in (5.0, 50.0, 1000.0):
        w = 2 * np.pi * f_hz
        assert_close(
            rv.support_receptance(NETWORK_TRACK, -w), np.conj(rv.support_receptance(NETWORK_TRACK, w)), rtol=1e-15
        )


# --- 3. Zener factor and neutral values -------------------------------------------------------


@pytest.mark.parametrize("r", [1.0, 1.5, 2.0, 4.0])
def test_zener_factor_limits(r):
    assert complex(rv.zener_factor(r, 0.0)) == 1.0  # static: exactly 1
    # The standard linear solid in its own form: (1 + r z) / (1 + z), z = -i w tau; the two
    # forms differ by a few roundings (~4 eps).
    for f_hz in (0.1, 1.0, 10.0, 1e3):
        z = -1j * 2 * np.pi * f_hz * TAU
        assert_close(rv.zener_factor(r, 2 * np.pi * f_hz), (1 + r * z) / (1 + z), rtol=1e-15)
    # High frequency: Z - r = -(r - 1) / (1 + z), |.| = (r - 1) / sqrt(1 + (f / 1 Hz)^2) at 1e5 Hz.
    f_hz = 1e5
    zf = complex(rv.zener_factor(r, 2 * np.pi * f_hz))
    bound = (r - 1.0) / np.hypot(1.0, f_hz)
    assert abs(zf - r) <= bound * (1 + 1e-10) + 4 * EPS * r, (zf, r, bound)
    if r > 1.0:
        assert abs(zf - r) >= bound * (1 - 1e-10) - 4 * EPS * r  # and not closer: the limit is approached as 1/f
    else:
        assert zf == 1.0  # exactly one stiffness


def test_static_support_uses_the_static_pad_stiffness():
    """At w = 0: 1/alpha_s = the pad's static K_p / r_p in series with the sleeper; K_p / r_p is
    exact in binary for these values, so the library must agree bit for bit with a track whose
    pad stiffness is K_p / r_p and r_p = 1 (Z(0) = 1 exactly, sign(0) = 0)."""
    for model in ("beam", "rigid", "mass"):
        for r in (2.0, 4.0):
            a = rv.support_receptance(tracks.table1(sleeper_model=model, pad_stiffness=500e6, pad_dynamic_ratio=r), 0.0)
            b = rv.support_receptance(tracks.table1(sleeper_model=model, pad_stiffness=500e6 / r), 0.0)
            assert complex(a) == complex(b), (model, r, a, b)
    # Hand formula for the mass sleeper: alpha(0) = r_p / K_p + 1 / (k_b L_s).
    t = tracks.table1(sleeper_model="mass", pad_dynamic_ratio=2.0)
    assert_close(rv.support_receptance(t, 0.0), 2.0 / 500e6 + 1.0 / (60e6 * 2.5), rtol=2 * EPS)
    # Above the transition the pad tends to K_p: K_p / r_p (1 + r_p z) / (1 + z) (1 - i eta_p),
    # z = -i w tau = -1000 i at 1 kHz (the SLS form, not the library's; ~4 eps apart).
    w = 2 * np.pi * 1e3
    z = -1j * w * TAU
    assert_close(pad_dynamic_stiffness(t, w), 250e6 * (1 + 2 * z) / (1 + z) * (1 - 0.15j), rtol=4 * EPS)
    assert abs(complex(pad_dynamic_stiffness(t, w)) / (1 - 0.15j) - 500e6) < 500e6 * 1.01e-3


@pytest.mark.parametrize("f_hz", [0.0, 5.0, 50.0, 200.0, 1000.0, -200.0])
def test_neutral_fields_are_the_plain_ballast_model(f_hz):
    """r = 1 and zero compliances: the bed is k_b - i w c_b exactly (k / (1 + k 0) = k), the pad
    K_p (1 - i eta_p sign w) - i w c_p, and the support receptance of the rigid/mass sleepers is
    the textbook formula (T3, T4).  The hand formulas evaluate the same expressions in another
    order (e.g. the roll inertia as m L^2 / 12 times L): a handful of roundings of <= 0.5 ulp
    each; measured <= 1.6 eps relative, so 4 eps."""
    w = 2 * np.pi * f_hz
    sgn = np.sign(w)
    default = tracks.table1()
    kb = 60e6 - 1j * w * 60e3
    assert complex(rv.bed_impedance(default, w)) == kb
    pad = 500e6 * (1 - 1j * 0.15 * sgn) - 1j * w * 0.0
    assert_close(pad_dynamic_stiffness(default, w), pad, rtol=EPS)
    m = 100.0 * 2.5
    heave = 1.0 / (kb * 2.5 - m * w**2)
    roll = 0.75**2 / (kb * 2.5**3 / 12.0 - m * 2.5**2 / 12.0 * w**2)
    assert_close(rv.support_receptance(tracks.table1(sleeper_model="mass"), w), 1.0 / pad + heave, rtol=4 * EPS)
    assert_close(rv.support_receptance(tracks.table1(sleeper_model="rigid"), w), 1.0 / pad + heave + roll, rtol=4 * EPS)
    assert_close(
        rv.support_receptance(tracks.table1(sleeper_model="mass", sleeper_loading="both-rails"), w),
        1.0 / pad + 2 * heave,
        rtol=4 * EPS,
    )
    # A non-default field at its neutral value changes nothing, bit for bit, in every model.
    for model in ("beam", "rigid", "mass"):
        base = tracks.table1(sleeper_model=model)
        neutral = dataclasses.replace(
            base, usp_loss_factor=0.3, usp_dynamic_ratio=3.0, ballast_mass_per_length=400.0, subgrade_loss_factor=0.3
        )
        assert complex(rv.support_receptance(base, w)) == complex(rv.support_receptance(neutral, w)), model


# --- 4. gradients against finite differences -------------------------------------------------

GRAD_FIELDS = ("pad_stiffness", "pad_dynamic_ratio", "usp_compliance", "sleeper_spacing")
GRAD_OUTPUTS = ("rail_seat_load", "rail_moment", "deflection")


def _response_vector(base, train, values):
    track = dataclasses.replace(base, **dict(zip(GRAD_FIELDS, values)))
    r = rv.static_response(track, train)
    return jnp.stack([getattr(r, name) for name in GRAD_OUTPUTS])


@pytest.mark.slow
@pytest.mark.parametrize("model, mode", [("mass", "reverse"), ("mass", "forward"), ("beam", "reverse")])
def test_static_response_gradients_against_finite_differences(model, mode):
    """Central differences with relative step h = 1e-5: truncation (h x)^2 |f'''| / 6 ~ 1e-10
    relative for these smooth functions of the fields; rounding of the differences
    delta |f| / (h x) with delta ~ 1e-14 (the static solve's rounding): ~1e-9 of |f| / x.  Both
    are well inside 1e-6 relative, plus an absolute floor 1e-8 |f| / x for a derivative that is
    small against |f| / x (rounding does not shrink with it).  Reverse mode (jacrev, what grad
    uses) and forward mode (jacfwd, jvp); the bogie (the seat loads of its second wheel lie on
    sleepers in other bays than the wheel's)."""
    base = tracks.design(sleeper_model=model, **CONSTRUCTION)
    train = TRAINS["bogie"]
    x0 = np.array([float(getattr(base, name)) for name in GRAD_FIELDS])
    f0 = np.asarray(_response_vector(base, train, x0))
    jacobian = jax.jacrev if mode == "reverse" else jax.jacfwd
    jac = np.asarray(jacobian(lambda v: _response_vector(base, train, v))(jnp.asarray(x0)))
    assert np.all(np.isfinite(jac))
    bad = []
    for j, name in enumerate(GRAD_FIELDS):
        h = 1e-5 * x0[j]
        up, down = x0.copy(), x0.copy()
        up[j] += h
        down[j] -= h
        fd = (np.asarray(_response_vector(base, train, up)) - np.asarray(_response_vector(base, train, down))) / (
            up[j] - down[j]
        )
        for i, out in enumerate(GRAD_OUTPUTS):
            if not abs(jac[i, j] - fd[i]) <= 1e-6 * abs(fd[i]) + 1e-8 * abs(f0[i]) / x0[j]:
                bad.append(f"d {out} / d {name}: {mode} {jac[i, j]:.10e}, central difference {fd[i]:.10e}")
    assert not bad, "\n".join(bad)


# --- 5. jit and vmap ---------------------------------------------------------------------------


@pytest.mark.slow
def test_static_response_under_jit_and_vmap():
    """The same operations traced once (jit) or batched (vmap): only XLA's fusion and batching
    may reorder floating-point operations, so they agree with the eager calls to the rounding of
    the static solve (~1e-14); 1e-12 relative.  (Eager values are checked against the FE solve
    above for the first two tracks.)"""
    train = TRAINS["bogie"]
    batch = [
        tracks.design(sleeper_model="mass"),
        tracks.design(sleeper_model="mass", **CONSTRUCTION),
        tracks.design(
            sleeper_model="mass", sleeper_spacing=0.6, pad_stiffness=200e6, pad_dynamic_ratio=3.0, usp_compliance=2e-8
        ),
    ]
    eager = [rv.static_response(t, train) for t in batch]
    jitted = jax.jit(rv.static_response)
    batched = jax.vmap(lambda t: rv.static_response(t, train))(tracks.stack(batch))
    bad = []
    for k, track in enumerate(batch):
        one = jitted(track, train)
        for name in rv.StaticResponse._fields:
            want = float(getattr(eager[k], name))
            for how, got in (("jit", float(getattr(one, name))), ("vmap", float(getattr(batched, name)[k]))):
                if not abs(got - want) <= 1e-12 * abs(want):
                    bad.append(f"track {k} {name}: {how} {got:.12e}, eager {want:.12e} ({got / want - 1:+.2e})")
    assert not bad, "\n".join(bad)

"""The parametric solver x = A x + b (Nordborg eq. 15) and the vehicle models."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ZERO_FIELD_SCALES, assert_close, at_lower_bound

import railvib_jax as rv
from optimise.tables import read_vehicle_csv
from railvib_jax import vehicles
from railvib_jax.tracks import FLOAT_FIELDS

SEED = vehicles.seed_wheel()


def _all_figure_tracks():
    out = {"table1": rv.tracks.table1()}
    for fig in range(6, 14):
        for label, track in rv.tracks.figure_variants(fig).items():
            out[f"fig{fig}: {label}"] = track
    return out


@pytest.mark.slow
def test_default_truncation_meets_stated_accuracy():
    """The stated default accuracy (DEFAULT_ACCURACY = 1e-5, relative, on 2|x_1|) against the
    converged N = 8 on every figure track at f_s = 5-150 Hz, and the truncation error falling
    with N (measured worst against N = 12: N = 2: 6e-4, 3: 3.4e-5, 4: 2.0e-6, 5: 4.3e-7, so N = 8
    is converged to ~1e-9, far below the 1e-5 checked)."""
    tracks = list(_all_figure_tracks().values())
    batch = rv.tracks.stack(tracks)
    fs = np.linspace(5.0, 150.0, 30)
    spacing = np.array([float(t.sleeper_spacing) for t in tracks])

    def amplitudes(n):
        f = lambda t, sp: jax.vmap(lambda v: rv.parametric_response(t, SEED, v, n_harmonics=n).rail_amplitude[0])(sp)  # noqa: E731
        return np.asarray(jax.jit(jax.vmap(f))(batch, spacing[:, None] * fs[None, :]))

    ref = amplitudes(8)
    worst = {n: float(np.max(np.abs(amplitudes(n) / ref - 1))) for n in (3, rv.DEFAULT_HARMONICS)}
    assert worst[rv.DEFAULT_HARMONICS] < rv._parametric.DEFAULT_ACCURACY, worst
    assert worst[3] > worst[rv.DEFAULT_HARMONICS], worst


@pytest.mark.slow
def test_keyword_options_and_opt_in_diagnostics(table1):
    with pytest.raises(TypeError):
        rv.parametric_response(table1, SEED, 10.0, 4)  # numerical options are keyword-only
    plain = rv.parametric_response(table1, SEED, 30.0)
    assert plain.spectral_radius is None and plain.near_singular is None
    diag = rv.parametric_response(table1, SEED, 30.0, diagnostics=True)
    assert 0 < float(diag.singularity_margin) and not bool(diag.near_singular)
    # diagnostics=True solves with LAPACK's pivoted LU of the full complex system: the same x.
    assert_close(plain.x, diag.x, rtol=1e-12)


@pytest.mark.slow
def test_implicit_derivative_of_the_conjugate_linear_solve():
    """The solve's custom derivative (one more substitution, railvib_jax/_linalg.py) against
    central finite differences of the solve itself, in forward mode (jvp) along a random
    complex direction of (A, B, b), and in reverse mode (grad of a real objective) along the
    same direction.  Step h = 1e-6 on O(1) data: truncation h^2 ~ 1e-12, rounding eps/h ~
    1e-10, so agreement to 1e-8 relative is required."""
    from railvib_jax._linalg import solve_conjugate_linear

    solve = jax.jit(solve_conjugate_linear)
    rng = np.random.default_rng(7)
    n = 4
    cplx = lambda *shape: rng.normal(size=shape) + 1j * rng.normal(size=shape)  # noqa: E731
    a, b, r = 0.25 * cplx(n, n), 0.2 * cplx(n, n), cplx(n)  # diagonally dominant: |A| + |B| < 1 per row
    da, db, dr = cplx(n, n), cplx(n, n), cplx(n)
    h = 1e-6
    fd = (
        np.asarray(solve(a + h * da, b + h * db, r + h * dr)) - np.asarray(solve(a - h * da, b - h * db, r - h * dr))
    ) / (2 * h)
    _, tangent = jax.jvp(solve, (a, b, r), (da, db, dr))
    assert_close(tangent, fd, rtol=1e-8)
    weights = cplx(n)
    objective = lambda a, b, r: jnp.sum(jnp.abs(solve(a, b, r) * weights) ** 2)  # noqa: E731
    ga, gb, gr = jax.jit(jax.grad(objective, argnums=(0, 1, 2)))(a, b, r)
    # jax.grad of a real L of complex z: the change for a step z + h dz is h Re(sum(g dz)).
    directional = sum(float(np.real(np.sum(np.asarray(g) * d))) for g, d in ((ga, da), (gb, db), (gr, dr)))
    fd_obj = (
        float(objective(a + h * da, b + h * db, r + h * dr)) - float(objective(a - h * da, b - h * db, r - h * dr))
    ) / (2 * h)
    assert abs(directional - fd_obj) < 1e-8 * abs(fd_obj)


@pytest.mark.slow
def test_element_wise_solve_against_lapack():
    """The unrolled block elimination without pivoting (default) against LAPACK's pivoted LU
    (the ``diagnostics=True`` path) on an undamped track under a 50 t wheel, whose wheel/track
    resonance makes the diagonal 1 + a_0 D pass through zero: equal to 1e-9 wherever the
    system's singularity margin is above 0.05 (then cond(I - A) < ~100 and the pivots stay
    well away from zero); near the singular speed both are large and differ more."""
    undamped = rv.Track(
        rail_loss_factor=0.0, pad_loss_factor=0.0, sleeper_loss_factor=0.0, ballast_damping=0.0, sleeper_model="mass"
    )
    heavy = vehicles.rigid_wheel(5e4, 100e3)
    speeds = np.linspace(1.0, 100.0, 400)
    plain = jax.jit(jax.vmap(lambda v: rv.parametric_response(undamped, heavy, v).x))(speeds)
    diag = jax.jit(jax.vmap(lambda v: rv.parametric_response(undamped, heavy, v, diagnostics=True)))(speeds)
    rel = np.max(np.abs(np.asarray(plain) - np.asarray(diag.x)), axis=1) / np.max(np.abs(np.asarray(diag.x)), axis=1)
    safe = np.asarray(diag.singularity_margin) > 0.05
    assert safe.sum() > 300
    assert np.max(rel[safe]) < 1e-9, np.max(rel[safe])


@pytest.mark.slow
def test_traced_checks_survive_jit_and_vmap(table1):
    """A speed that is negative, NaN, or so high that N f_s leaves the validated range raises
    inside jit/vmap too (it gave numbers silently before)."""
    f = jax.jit(jax.vmap(lambda v: rv.sleeper_passing_amplitude(table1, SEED, v)))
    assert np.all(np.isfinite(np.asarray(f(np.array([5.0, 50.0])))))
    for bad in (-3.0, np.nan, 5000.0):
        with pytest.raises(Exception, match="speed must be finite and > 0"):
            jax.block_until_ready(f(np.array([5.0, bad])))
    g = jax.jit(jax.grad(lambda v: rv.sleeper_passing_amplitude(table1, SEED, v)))
    assert np.isfinite(float(g(30.0)))
    with pytest.raises(Exception, match="speed must be finite"):
        jax.block_until_ready(g(-1.0))
    with pytest.raises(ValueError, match="use jax.vmap"):
        rv.sleeper_passing_amplitude(rv.tracks.stack([table1, table1]), SEED, 10.0)


@pytest.mark.slow
def test_low_speed_limit(table1):
    """2|x_1| -> 2 P |a_1(0)| as v -> 0; the dynamic correction is O(v^2) (a_0 M W^2 terms)."""
    a1 = complex(rv.receptance_coefficients(table1, 0.0, 1)[2])
    target = 2 * SEED.static_load * abs(a1)
    dev = [abs(float(rv.sleeper_passing_amplitude(table1, SEED, v)) - target) / target for v in (0.05, 0.5)]
    assert dev[0] < 1e-5
    assert 50 < dev[1] / dev[0] < 150  # a factor 10 in speed: ~100 in the deviation


@pytest.mark.slow
def test_iteration_matches_direct_below_resonance(table1):
    """The seed's iteration converges when every kept harmonic N f_s is below the wheel/track
    resonance (about 60 Hz): with N = 5, f_s <= 6 Hz."""
    for v in (2.0, 4.0):
        it = rv.parametric_response(table1, SEED, v, solver="iteration")
        direct = rv.parametric_response(table1, SEED, v)
        assert bool(it.converged) and float(it.spectral_radius) < 1
        # Stopped when |x_k - x_k-1| <= tol |x|: the remaining error is at most
        # rho / (1 - rho) tol |x| <= tol |x| for rho <= 1/2.
        rho = float(it.spectral_radius)
        bound = max(rho / (1 - rho), 1.0) * 1e-12 * float(np.linalg.norm(direct.x))
        assert np.max(np.abs(np.asarray(it.x) - np.asarray(direct.x))) <= bound
    # Above the resonance it diverges: refused eagerly and, with the same rule, under jit.
    with pytest.raises(ValueError, match="did not converge"):
        rv.parametric_response(table1, SEED, 45.0, solver="iteration")
    with pytest.raises(Exception, match="did not converge"):
        jax.block_until_ready(jax.jit(lambda v: rv.parametric_response(table1, SEED, v, solver="iteration").x)(45.0))


@pytest.mark.slow
def test_three_term_close_to_full_at_low_speed(table1):
    """Eq. 17 neglects a_{+-2} and the harmonics; at f_s <= 15 Hz it is within 0.1 %."""
    for v in (1.0, 5.0, 10.0):
        full = rv.parametric_response(table1, SEED, v)
        three = rv.parametric_response(table1, SEED, v, solver="three-term")
        assert abs(float(three.rail_amplitude[0] / full.rail_amplitude[0]) - 1) < 1e-3


@pytest.mark.slow
def test_conjugate_structure_and_outputs(table1):
    r = rv.parametric_response(table1, SEED, 30.0)
    n = rv.DEFAULT_HARMONICS
    x = np.asarray(r.x)
    assert_close(x[::-1], np.conj(x), rtol=1e-10)
    assert abs(x[n].imag) < 1e-12 * abs(x[n])
    assert_close(r.frequencies_hz, 30.0 / 0.65 * np.arange(1, n + 1), rtol=1e-14)
    # Rigid contact: the wheel moves with the rail; the force is the wheel's inertia M W^2 x.
    assert_close(r.wheel_amplitude, r.rail_amplitude, rtol=1e-14)
    w = 2 * np.pi * np.asarray(r.frequencies_hz)
    assert_close(r.contact_force, SEED.mass * w**2 * x[n + 1 :], rtol=1e-12)


@pytest.mark.slow
def test_contact_spring_wheel_displacement(table1):
    k_h = float(vehicles.hertz_contact_stiffness(100e3))
    veh = vehicles.seed_wheel(contact_stiffness=k_h)
    r = rv.parametric_response(table1, veh, 30.0)
    n = rv.DEFAULT_HARMONICS
    w = 2 * np.pi * np.asarray(r.frequencies_hz)
    x = np.asarray(r.x)[n + 1 :]
    y_wheel = x + np.asarray(r.contact_force) / k_h
    # The wheel (a free mass) obeys -M w^2 y_w = -F (force on the wheel is minus the force on the rail).
    assert_close(-SEED.mass * w**2 * y_wheel, -np.asarray(r.contact_force), rtol=1e-10)
    assert_close(r.wheel_amplitude, 2 * np.abs(y_wheel), rtol=1e-12)


@pytest.mark.slow
def test_vmap_over_speeds_equals_loop(table1):
    speeds = np.linspace(2.0, 90.0, 100)
    batched = jax.jit(jax.vmap(lambda v: rv.parametric_response(table1, SEED, v).rail_amplitude))(speeds)
    for i in (0, 37, 99):
        assert_close(batched[i], rv.parametric_response(table1, SEED, speeds[i]).rail_amplitude, rtol=1e-12)
    loop = np.array([rv.parametric_response(table1, SEED, v).rail_amplitude for v in speeds])
    assert_close(batched, loop, rtol=1e-12)


@pytest.mark.slow
def test_vmap_over_tracks(table1):
    pads = [20e6, 60e6, 500e6]
    batch = rv.tracks.stack([dataclasses.replace(table1, pad_stiffness=k) for k in pads])
    out = jax.vmap(lambda t: rv.parametric_response(t, SEED, 40.0).rail_amplitude[0])(batch)
    for i, k in enumerate(pads):
        assert float(out[i]) == pytest.approx(
            float(rv.sleeper_passing_amplitude(dataclasses.replace(table1, pad_stiffness=k), SEED, 40.0)), rel=1e-12
        )


@pytest.mark.slow
def test_instability_flag():
    """Clear for every figure track and both seed vehicles at f_s = 5-150 Hz (smallest margin
    measured: 0.15); set for an unphysically heavy wheel (50 t) on an undamped track, whose
    wheel/track resonance makes I - A singular."""
    for track in _all_figure_tracks().values():
        speeds = np.linspace(5.0, 150.0, 8) * float(track.sleeper_spacing)
        for veh in (SEED, vehicles.light_traffic_wheel()):
            r = jax.vmap(lambda v: rv.parametric_response(track, veh, v, diagnostics=True))(speeds)
            assert not np.any(np.asarray(r.near_singular)) and float(np.min(r.singularity_margin)) > 0.1
    undamped = rv.Track(
        rail_loss_factor=0.0, pad_loss_factor=0.0, sleeper_loss_factor=0.0, ballast_damping=0.0, sleeper_model="mass"
    )
    heavy = vehicles.rigid_wheel(5e4, 100e3)
    margin = jax.jit(
        jax.vmap(lambda v: rv.parametric_response(undamped, heavy, v, diagnostics=True).singularity_margin)
    )
    speeds = np.linspace(1.0, 100.0, 2000)
    coarse = np.asarray(margin(speeds))
    v0 = speeds[np.argmin(coarse)]
    fine_speeds = np.linspace(v0 - 0.1, v0 + 0.1, 4001)
    fine = np.asarray(margin(fine_speeds))
    assert fine.min() < rv._parametric.NEAR_SINGULAR_MARGIN
    flagged = rv.parametric_response(undamped, heavy, fine_speeds[np.argmin(fine)], diagnostics=True)
    assert bool(flagged.near_singular)


def _q(track, vehicle, v):
    r = rv.parametric_response(track, vehicle, v)
    return jnp.concatenate([r.rail_amplitude[:2], jnp.real(r.contact_force[:1]), jnp.imag(r.contact_force[:1])])


_qj = jax.jit(_q)
_jac = jax.jit(jax.jacrev(_q, argnums=(0, 1)))


def _with_leaf(tree, index, value):
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    leaves[index] = value
    return jax.tree_util.tree_unflatten(treedef, leaves)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [10.0, 39.0, 80.0])  # below, at (~60 Hz) and above the resonance
def test_gradients_track_and_vehicle_against_finite_differences(table1, speed):
    """Every float leaf of track and vehicle (mass, load, contact stiffness); error model as in
    test_gradients.py: step chosen among 1e-3..1e-5 by estimated truncation + measured noise."""
    veh = vehicles.seed_wheel(contact_stiffness=1.4e9)
    jt, jv = _jac(table1, veh, speed)
    f0 = np.asarray(_qj(table1, veh, speed))
    fscale = np.max(np.abs(f0))
    for tree, grads, names in ((table1, jt, FLOAT_FIELDS), (veh, jv, ("mass", "static_load", "contact_stiffness"))):
        leaves = jax.tree_util.tree_leaves(tree)
        gleaves = jax.tree_util.tree_leaves(grads)
        for i, (p, name) in enumerate(zip(leaves, names)):
            p = float(p)
            s = abs(p) if p != 0 else ZERO_FIELD_SCALES.get(name, 1e4)

            def ev(step, tree=tree, i=i, p=p, s=s):
                args = (
                    (_with_leaf(tree, i, p + step * s), veh)
                    if tree is table1
                    else (table1, _with_leaf(tree, i, p + step * s))
                )
                return np.asarray(_qj(*args, speed))

            at_bound = tree is table1 and at_lower_bound(name, p)  # the library refuses values below: one-sided
            diff = (
                (lambda h: (-3 * f0 + 4 * ev(h) - ev(2 * h)) / (2 * h))
                if at_bound
                else (lambda h: (ev(h) - ev(-h)) / (2 * h))
            )
            ad = np.asarray(gleaves[i]) * s
            # Rounding noise of f: its scatter about the tangent at steps of 1e-10 (curvature
            # terms ~1e-20 there).  Steps of 1e-14 can vanish against p (a zero field's scale
            # added to a large stiffness), and near the resonance f carries ~1e3 ulps of noise.
            steps = np.arange(1, 9) * 1e-10 * (1 if at_bound else (-1) ** np.arange(8))
            noise = max(np.max(np.abs(ev(k) - f0 - k * ad)) for k in steps.tolist())  # floats: no retrace
            noise = max(noise, 1e-16 * fscale)
            amplification = 4.0 if at_bound else 1.0  # (3 + 4 + 1) / 2 and (1 + 1) / 2 noise units per h
            best = None
            for h in (1e-3, 1e-4, 1e-5):
                d1, d2 = diff(h), diff(2 * h)
                # |d2 - d1| estimates 3 c h^2; the factor 2 covers the next-order terms and the noise.
                tol = 2 * np.max(np.abs(d2 - d1)) + 2 * amplification * noise / h
                if best is None or tol < best[0]:
                    best = (tol, d1)
            tol, d1 = best
            assert np.max(np.abs(ad - d1)) <= tol, (name, speed, ad, d1, tol)


def test_bad_inputs(table1):
    with pytest.raises(ValueError, match=r"speed=-3 m/s is outside the allowed range \(0, inf\) m/s"):
        rv.parametric_response(table1, SEED, -3.0)
    with pytest.raises(ValueError, match="n_harmonics"):
        rv.parametric_response(table1, SEED, 10.0, n_harmonics=0)
    with pytest.raises(ValueError, match="solver"):
        rv.parametric_response(table1, SEED, 10.0, solver="magic")
    with pytest.raises(ValueError, match="above the valid range"):
        rv.parametric_response(table1, SEED, 3000.0)  # 4 f_s = 18 kHz > 13.5 kHz
    with pytest.raises(TypeError, match="vehicle"):
        rv.parametric_response(table1, "wheel", 10.0)
    with pytest.raises(ValueError, match="mass=-1 kg"):
        vehicles.rigid_wheel(-1.0, 1e5)
    with pytest.raises(ValueError, match="static_load"):
        vehicles.rigid_wheel(600.0, 0.0)


# --- vehicles -------------------------------------------------------------------------------


def test_hertz_stiffness_against_force_law():
    """k_H = dP/d(delta) of P = (4/3) E* sqrt(R_e) delta^(3/2), by central differences."""
    e_star = 2.1e11 / (2 * (1 - 0.3**2))
    r_e = np.sqrt(0.46 * 0.30)
    force = lambda d: 4 / 3 * e_star * np.sqrt(r_e) * d**1.5  # noqa: E731
    delta = (3 * 100e3 / (4 * e_star * np.sqrt(r_e))) ** (2 / 3)
    assert force(delta) == pytest.approx(100e3, rel=1e-12)
    h = 1e-6 * delta
    fd = (force(delta + h) - force(delta - h)) / (2 * h)
    assert float(vehicles.hertz_contact_stiffness(100e3)) == pytest.approx(fd, rel=1e-9)


def test_wheel_bogie_limits():
    """Stiff primary: wheel and bogie move together (mass M_w + M_b); soft primary: wheel alone."""
    w = 2 * np.pi * 80.0
    stiff = vehicles.wheel_with_bogie(600.0, 1e13, 0.0, 1500.0, 1e5)
    soft = vehicles.wheel_with_bogie(600.0, 1.0, 0.0, 1500.0, 1e5)
    assert complex(stiff.dynamic_stiffness(w)) == pytest.approx(-2100.0 * w**2, rel=1e-4)  # M_b w^2 / k_1 = 4e-5
    assert complex(soft.dynamic_stiffness(w)) == pytest.approx(-600.0 * w**2, rel=1e-6)
    assert complex(stiff.dynamic_stiffness(0.0)) == 0


@pytest.mark.slow
def test_tabulated_vehicle_interpolation_and_csv(tmp_path, table1):
    """A table sampled from the 2-DOF model reproduces it between the samples (C1 cubic:
    error O(h^3) in the slopes), and a CSV round trip gives the same parametric response."""
    model = vehicles.wheel_with_bogie(600.0, 1.2e6, 8e3, 1500.0, 1e5)
    f = np.linspace(1.0, 1500.0, 600)
    rec = 1 / np.asarray(jax.vmap(model.dynamic_stiffness)(2 * np.pi * f))
    table = vehicles.tabulated(f, rec, 1e5)
    fq = np.array([33.3, 61.7, 247.1, 901.3])
    exact = np.asarray(jax.vmap(model.dynamic_stiffness)(2 * np.pi * fq))
    assert_close(jax.vmap(table.dynamic_stiffness)(2 * np.pi * fq), exact, rtol=1e-4)
    assert complex(table.dynamic_stiffness(0.0)) == 0
    path = tmp_path / "wheel.csv"
    with path.open("w") as fh:
        fh.write("frequency_hz,receptance_real_m_per_N,receptance_imag_m_per_N\n")
        for fi, ri in zip(f, rec):
            fh.write(f"{float(fi)!r},{float(ri.real)!r},{float(ri.imag)!r}\n")
    loaded = read_vehicle_csv(path, 1e5)
    a = rv.parametric_response(table1, loaded, 30.0).rail_amplitude
    b = rv.parametric_response(table1, table, 30.0).rail_amplitude
    assert_close(a, b, rtol=1e-14)
    with pytest.raises(ValueError, match="above the valid range"):
        rv.parametric_response(table1, loaded, 260.0)  # 4 f_s = 1600 Hz > 1500 Hz
    bad = tmp_path / "bad.csv"
    bad.write_text("f,re\n1,2\n")
    with pytest.raises(ValueError, match="header"):
        read_vehicle_csv(bad, 1e5)


@pytest.mark.slow
def test_gradient_with_respect_to_a_tabulated_vehicle(table1):
    """Bug fix: max_frequency_hz converted the table with NumPy, so jax.grad with respect to a
    TabulatedVehicle failed.  The gradient against central differences of one table value
    (relative step 1e-6; error model: truncation O(h^2) plus rounding eps/h, well below 1e-6)."""
    f = np.array([1.0, 50.0, 120.0, 400.0, 2000.0])
    rec = 1 / np.asarray(jax.vmap(SEED.dynamic_stiffness)(2 * np.pi * f))
    table = vehicles.tabulated(f, rec, 1e5)
    amp = jax.jit(lambda veh: rv.sleeper_passing_amplitude(table1, veh, 30.0))
    g = jax.grad(lambda veh: rv.sleeper_passing_amplitude(table1, veh, 30.0))(table)
    h = 1e-6 * abs(rec[1].real)
    shifted = lambda d: dataclasses.replace(table, receptance_real=table.receptance_real + d * np.eye(5)[1])  # noqa: E731
    fd = (float(amp(shifted(h))) - float(amp(shifted(-h)))) / (2 * h)
    assert float(g.receptance_real[1]) == pytest.approx(fd, rel=1e-6)
    assert np.isfinite(float(jax.jit(rv.max_frequency)(table1)))  # a JAX scalar now, jit-able


def test_band_forms_agree_and_transpose():
    """``A[m, n] = full[N + n, m - n + 2N]``: the gather (forward pass) and the slice-and-reshape
    form (its tangent) are the same entries exactly, and reverse mode (the slices transposed, a pad)
    equals forward mode's transpose: ``<ct, J t> = <J^T ct, t>`` for random ``t``, ``ct``."""
    from railvib_jax import _parametric

    rng = np.random.default_rng(1)
    for n in range(6):
        full = rng.normal(size=(2 * n + 1, 4 * n + 1)) + 1j * rng.normal(size=(2 * n + 1, 4 * n + 1))
        m = np.arange(-n, n + 1)
        want = np.array([[full[n + c, r - c + 2 * n] for c in m] for r in m])
        assert np.array_equal(np.asarray(_parametric._band(full, n)), want)
        assert np.array_equal(np.asarray(_parametric._band_by_slices(full, n)), want)
        t = rng.normal(size=full.shape) + 1j * rng.normal(size=full.shape)
        ct = rng.normal(size=want.shape) + 1j * rng.normal(size=want.shape)
        jt = jax.jvp(lambda f, n=n: _parametric._band(f, n), (full,), (t,))[1]
        jct = jax.vjp(lambda f, n=n: _parametric._band(f, n), full)[1](ct)[0]
        lhs, rhs = np.sum(np.conj(ct) * np.asarray(jt)), np.sum(np.conj(np.asarray(jct)) * t)
        assert abs(lhs - rhs) <= 1e-13 * abs(lhs), n

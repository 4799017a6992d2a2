"""Several wheels: transfer coefficients (T15, T16), the coupled system (T17), the ballast sum (T18).

Independent checks: dense quadrature of the Green's function, the mirror symmetry of the
track, far-apart wheels against one wheel, whole-bay spacings, finite differences for the
gradient with respect to an axle spacing.  The time-domain comparison is in
tests/test_train_timedomain.py.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railvib_jax import (
    _green,
    ballast_force,
    parametric_response,
    receptance_coefficients,
    sleeper_passing_amplitude,
    tracks,
    trains,
    transfer_coefficients,
    vehicles,
)

TABLE1 = tracks.table1()
SOFT = tracks.table1(pad_stiffness=60e6, ballast_stiffness=40e6)
WHEEL = vehicles.seed_wheel()
L = float(TABLE1.sleeper_spacing)


@jax.jit
def _dense_green(track, u, offset, omega):
    return jax.vmap(lambda x: _green.green_scalar(track, x + offset, x, omega))(u)


def _dense_offset_coefficients(track, omega, offset, n_max, points=4000):
    """Midpoint rule of (T15) on ``points`` nodes.  ``G(u + d | u)`` is periodic in u and C^2
    with jumps of the third derivative where either point crosses a support, so the rule's error
    is O(points^-4) of the jump terms: below 1e-13 of |c_0(0)| at 4000 points."""
    l = float(track.sleeper_spacing)
    u = (np.arange(points) + 0.5) / points * l
    g = np.asarray(_dense_green(track, u, offset, omega))
    n = np.arange(-n_max, n_max + 1)
    return (np.exp(2j * np.pi / l * n[:, None] * u[None]) * g[None]).mean(axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("track", [TABLE1, SOFT], ids=["table1", "soft"])
def test_transfer_coefficients_against_dense_quadrature(track):
    offsets = np.array([0.0, 0.3, 1.2, 2.5, -2.5, 4 * L, 17.5])
    for f_hz in (0.0, 80.0, 900.0):
        omega = 2 * np.pi * f_hz
        scale = abs(receptance_coefficients(track, omega, 0)[0])
        c = np.asarray(transfer_coefficients(track, omega, offsets, 8))
        for k, d in enumerate(offsets):
            ref = _dense_offset_coefficients(track, omega, d, 8)
            assert np.max(np.abs(c[k] - ref)) < 1e-12 * scale, (f_hz, d)


@pytest.mark.slow
def test_transfer_at_zero_offset_is_the_point_coefficient():
    omega = 2 * np.pi * np.array([0.0, 75.0, 928.7, 2000.0])
    a = receptance_coefficients(TABLE1, omega, 6)
    c = transfer_coefficients(TABLE1, omega, 0.0, 6)
    assert np.max(np.abs(c - a)) < 1e-12 * np.max(np.abs(a))


@pytest.mark.slow
def test_transfer_nodes_converged():
    """The quadrature's default node count against four times as many."""
    omega = 2 * np.pi * np.array([0.0, 150.0, 2000.0])
    for track in (TABLE1, SOFT):
        scale = float(np.max(np.abs(receptance_coefficients(track, omega, 0))))
        for d in (0.4, 2.5, 20.0):
            c = transfer_coefficients(track, omega, d, 8, method="quadrature")
            c4 = transfer_coefficients(track, omega, d, 8, method="quadrature", n_nodes=4 * (16 + 16))
            assert np.max(np.abs(c - c4)) < 1e-13 * scale


@pytest.mark.slow
def test_mirror_symmetry_of_the_train_coefficients():
    """The track is symmetric about a support, so ``g_ij(s) = g_ij(p_i + p_j - s)`` and
    ``a^(ij)_n = exp(i k_n (p_i + p_j)) a^(ij)_-n`` (with reciprocity, an identity the code does
    not use)."""
    from railvib_jax._train import coefficient_tensor

    train = trains.Train((WHEEL,) * 3, np.array([0.0, 2.5, 7.1]))
    t = np.asarray(jax.jit(coefficient_tensor, static_argnums=3)(TABLE1, train, 40.0, 3))  # (W, W, 2N+1, 4N+1)
    k = 2 * np.pi * np.arange(-6, 7) / L
    p = train.positions
    for i in range(3):
        for j in range(3):
            phase = np.exp(1j * k * (p[i] + p[j]))
            assert np.allclose(t[i, j], phase[None, :] * t[i, j, :, ::-1], rtol=0, atol=1e-12 * np.abs(t).max())
            assert np.allclose(t[i, j], t[j, i], rtol=0, atol=1e-15 * np.abs(t).max())


@pytest.mark.slow
@pytest.mark.parametrize(
    "low_velocity", [True, pytest.param(False, marks=pytest.mark.slow)], ids=["low-velocity", "velocity-dependent"]
)
def test_far_apart_wheels_are_single_wheels(low_velocity):
    """100 m apart the rail couples nothing (|mu|^154 underflows): each wheel is the lone wheel,
    the trailing one delayed by ``p / v`` (``x^(2)_m = exp(i k_m p) x^(1)_m``)."""
    train = trains.Train((WHEEL, WHEEL), np.array([0.0, 100.0]))
    for v in (30.0, 70.0) if low_velocity else (70.0,):
        one = parametric_response(TABLE1, WHEEL, v, low_velocity=low_velocity)
        both = parametric_response(TABLE1, train, v, low_velocity=low_velocity)
        n = one.x.shape[0] // 2
        phase = np.exp(2j * np.pi * np.arange(-n, n + 1) * 100.0 / L)
        # The velocity-dependent off-diagonal blocks carry the kappa-rule's error (1e-8 of |a_0|).
        tol = 1e-12 if low_velocity else 1e-7
        assert np.max(np.abs(both.x[0] - one.x)) < tol * np.max(np.abs(one.x))
        assert np.max(np.abs(both.x[1] - phase * one.x)) < tol * np.max(np.abs(one.x))


@pytest.mark.slow
def test_one_wheel_train_is_the_wheel():
    for v in (20.0, 60.0):
        one = parametric_response(TABLE1, WHEEL, v)
        train = parametric_response(TABLE1, trains.single(WHEEL), v)
        assert train.x.shape == (1,) + one.x.shape
        assert np.max(np.abs(train.x[0] - one.x)) < 1e-13 * np.max(np.abs(one.x))
        assert abs(ballast_force(TABLE1, trains.single(WHEEL), v) - ballast_force(TABLE1, WHEEL, v)) < 1e-9


@pytest.mark.slow
def test_whole_number_of_bays_moves_the_wheels_in_step():
    """Axles a whole number of bays apart stand at the same place in their bays at all times:
    identical wheels respond identically (the system is symmetric under exchanging them)."""
    for bays in (3, 4):
        train = trains.bogie(WHEEL, axle_spacing=bays * L)
        for v in (25.0, 55.0):
            r = parametric_response(SOFT, train, v)
            assert np.max(np.abs(r.x[0] - r.x[1])) < 1e-12 * np.max(np.abs(r.x))
            one = parametric_response(SOFT, WHEEL, v)
            assert abs(r.rail_amplitude[0, 0] / one.rail_amplitude[0] - 1) > 1e-4  # the coupling is felt


@pytest.mark.slow
def test_ballast_force_of_far_apart_axles_adds_with_the_bay_phase():
    """Uncoupled axles: ``B = B_1 (1 + exp(i k_1 a))`` exactly (the issue's rule of thumb)."""
    for a in (100.0, 100.3):
        train = trains.Train((WHEEL, WHEEL), np.array([0.0, a]))
        b1 = ballast_force(TABLE1, WHEEL, 30.0)
        b2 = ballast_force(TABLE1, train, 30.0)
        assert abs(b2 - b1 * (1 + np.exp(2j * np.pi * a / L))) < 1e-10 * abs(b1)


@pytest.mark.slow
def test_static_ballast_force_of_a_train_is_its_weight():
    from railvib_jax._ballast import ballast_force_harmonics

    train = trains.Train((WHEEL, vehicles.light_traffic_wheel(), WHEEL), np.array([0.0, 2.5, 5.3]))
    b = jax.jit(ballast_force_harmonics)(TABLE1, train, 35.0)  # one program, not op by op
    assert abs(b[0] + float(train.total_static_load)) < 1e-9 * float(train.total_static_load)


@pytest.mark.slow
def test_ballast_force_from_a_given_response_is_the_ballast_force():
    """``ballast_force(..., response=r)`` uses ``r.x`` instead of solving eq. 15 again: the same
    solution, so the same force (eagerly, under jit/vmap, and its gradient through ``r``) to
    rounding: 1e-12 relative (a few ulp through the sums over harmonics and wheels).  One
    harmonic: the identity does not depend on the truncation, and the programs stay small."""
    n, train = 1, trains.bogie(WHEEL, 2.5)
    speeds = jnp.array([20.0, 60.0])
    r = parametric_response(SOFT, train, 40.0, n_harmonics=n)  # eagerly
    given, plain = (
        ballast_force(SOFT, train, 40.0, n_harmonics=n, response=r),
        ballast_force(SOFT, train, 40.0, n_harmonics=n),
    )
    assert abs(given - plain) <= 1e-12 * abs(plain)
    given = jax.jit(
        jax.vmap(
            lambda v: ballast_force(
                SOFT, train, v, n_harmonics=n, response=parametric_response(SOFT, train, v, n_harmonics=n)
            )
        )
    )(speeds)
    plain = jax.jit(jax.vmap(lambda v: ballast_force(SOFT, train, v, n_harmonics=n)))(speeds)
    np.testing.assert_allclose(given, plain, rtol=1e-12)

    def grad(with_response):  # d|B_1|/dv [N s/m]: through x and through the ballast sum's own v
        def f(v):
            response = parametric_response(SOFT, WHEEL, v, n_harmonics=n) if with_response else None
            return jnp.abs(ballast_force(SOFT, WHEEL, v, n_harmonics=n, response=response))

        return jax.jit(jax.grad(f))(40.0)

    given_grad, plain_grad = grad(True), grad(False)
    assert abs(given_grad - plain_grad) <= 1e-12 * abs(plain_grad)


@pytest.mark.slow
def test_ballast_force_refuses_a_response_that_does_not_fit():
    """Refused before any work: a response of the wrong type, or whose ``x`` does not fit the
    vehicle and ``n_harmonics``.  The checks look at the type and shapes only, so the response
    here is one of the right structure with zeros (no solve to compile: the inner loop); the
    identity with a solved response is the slow test above."""
    shapes = jax.eval_shape(lambda: parametric_response(TABLE1, WHEEL, 20.0, n_harmonics=2))
    r = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
    assert isinstance(r, type(shapes)) and r.x.shape == (5,)
    with pytest.raises(TypeError, match="response"):
        ballast_force(TABLE1, WHEEL, 20.0, response=r.x)
    with pytest.raises(ValueError, match=r"response.x has shape \(5,\).*needs \(9,\)"):
        ballast_force(TABLE1, WHEEL, 20.0, response=r)  # n_harmonics 4 (the default) against 2
    with pytest.raises(ValueError, match=r"needs \(2, 5\)"):
        ballast_force(
            TABLE1, trains.bogie(WHEEL, 2.5), 20.0, n_harmonics=2, response=r
        )  # one wheel's response for a bogie
    # Inside jit the speed is checked as when the system is solved here: a bad one raises.
    with pytest.raises(Exception, match="speed must be finite and > 0"):
        jax.block_until_ready(jax.jit(lambda v: ballast_force(TABLE1, WHEEL, v, n_harmonics=2, response=r))(-1.0))


@pytest.mark.slow
def test_gradient_with_respect_to_axle_spacing_matches_finite_differences():
    def objective(a):
        return jnp.sum(sleeper_passing_amplitude(SOFT, trains.bogie(WHEEL, a), 50.0))

    a0, h = 2.5, 1e-4
    grad = jax.grad(objective)(a0)
    fd = (objective(a0 + h) - objective(a0 - h)) / (2 * h)
    # Central differences: error h^2 f'''/6; f''' ~ f' (2 pi / l)^2 bounds it by 1e-6 of f'.
    assert abs(grad - fd) < 1e-5 * abs(fd) + 1e-18
    assert abs(fd) > 1e-9  # the spacing matters


def test_train_validation():
    with pytest.raises(ValueError, match="positions"):
        trains.Train((WHEEL, WHEEL), np.array([0.0, 0.0]))
    with pytest.raises(ValueError, match="positions"):
        trains.Train((WHEEL, WHEEL), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="positions"):
        trains.Train((WHEEL, WHEEL), np.array([0.0]))
    with pytest.raises(ValueError, match="axle_spacing"):
        trains.bogie(WHEEL, axle_spacing=-1.0)
    with pytest.raises(ValueError, match="three-term"):
        parametric_response(TABLE1, trains.bogie(WHEEL), 30.0, solver="three-term")
    coach = trains.coach(WHEEL)
    assert np.allclose(coach.positions, [0.0, 2.5, 17.5, 20.0])
    assert trains.train(WHEEL, 2).positions.shape == (8,)


@pytest.mark.slow
def test_train_under_vmap_and_jit():
    speeds = jnp.array([30.0, 45.0, 60.0])
    train = trains.bogie(WHEEL)
    batched = jax.jit(jax.vmap(lambda v: sleeper_passing_amplitude(TABLE1, train, v)))(speeds)
    eager = np.stack([sleeper_passing_amplitude(TABLE1, train, float(v)) for v in speeds])
    assert batched.shape == (3, 2)
    assert np.max(np.abs(batched - eager)) < 1e-15 * np.max(eager)


def test_offset_classes_name_equal_offsets():
    """A coach's six wheel pairs have four offsets (the two bogies repeat theirs); traced positions
    have no classes."""
    from railvib_jax import _train

    coach = trains.coach(WHEEL)
    classes = _train.offset_classes(coach)
    ii, jj = _train.pairs(4, True)
    distinct, which = _train.pair_offsets(coach, ii, jj, classes)
    p = np.asarray(coach.positions)
    assert len(classes) == 12 and len(set(classes)) == 8  # +-2.5, +-15, +-17.5, +-20 m
    assert distinct.shape == (4,)
    np.testing.assert_array_equal(np.asarray(distinct)[which], p[jj] - p[ii])
    seen = []
    jax.jit(lambda t: seen.append(_train.offset_classes(t)) or t.positions)(coach)
    assert seen == [None]


@pytest.mark.slow
def test_equal_offsets_computed_once_give_every_pair_s_answer():
    """The coach with its equal offsets computed once (concrete positions) against every pair
    computed (positions traced: the train an argument of ``jit``): the same arithmetic per pair, so
    equal to rounding; and the coefficient tensor (whose expansion the moving coefficients, T16,
    share) with and without classes."""
    from railvib_jax import _train

    coach = trains.coach(WHEEL)
    for v in (30.0, 80.0):
        once = parametric_response(TABLE1, coach, v).rail_amplitude
        every = jax.jit(lambda t, s: parametric_response(TABLE1, t, s).rail_amplitude)(coach, v)
        assert np.max(np.abs(once - every)) < 1e-13 * np.max(np.abs(every)), v
    tensor = jax.jit(_train.coefficient_tensor, static_argnums=(3, 4, 5, 6))
    classes = _train.offset_classes(coach)
    once = tensor(TABLE1, coach, 60.0, 2, True, 0, classes)
    every = tensor(TABLE1, coach, 60.0, 2, True, 0, None)
    assert np.max(np.abs(once - every)) < 1e-13 * np.max(np.abs(every))


def test_train_from_toml(tmp_path):
    from optimise.tracks_io import load_train

    good = tmp_path / "bogie.toml"
    good.write_text(
        "[[wheel]]\nposition = 0.0\nmass = 600.0\nstatic_load = 100e3\n"
        "[[wheel]]\nposition = 2.5\nmass = 650.0\nstatic_load = 90e3\ncontact_stiffness = 'hertz'\n"
    )
    train = load_train(good)
    assert train.n_wheels == 2 and np.allclose(train.positions, [0.0, 2.5])
    assert float(train.wheels[1].mass) == 650.0 and not train.wheels[1].rigid_contact
    for text, match in (
        ("[[wheel]]\nposition = 0.0\nmass = 600.0\n", "static_load"),
        ("[[wheel]]\nposition = 1.0\nmass = 600.0\nstatic_load = 1e5\n", "start at 0"),
        ("[[wheel]]\nposition = 0.0\nmass = -1.0\nstatic_load = 1e5\n", "mass"),
        ("[[wheel]]\nposition = 0.0\nmass = 600.0\nstatic_load = 1e5\nspeed = 3\n", "unknown"),
        ("wheels = 3\n", "unknown"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ValueError, match=match):
            load_train(bad)


@pytest.mark.slow
def test_moving_transfer_coefficients_limits():
    """At offset 0 the velocity-dependent transfer is the moving point coefficient (T12, an
    independent rule: tan-mapped, no subtraction; both converged to about 1e-6 of |a_0|, and the
    correction's truncation at 80 /m is worth 3e-6); as v -> 0 it is the low-velocity transfer
    (the correction is O(v))."""
    from railvib_jax import moving_receptance_coefficients, moving_transfer_coefficients

    omega = 2 * np.pi * 60.0
    a0 = abs(receptance_coefficients(TABLE1, omega, 0)[0])
    c = moving_transfer_coefficients(TABLE1, omega, 40.0, np.array([0.0, 2.5]), 3)
    point = moving_receptance_coefficients(TABLE1, omega, 40.0, 3)
    assert np.max(np.abs(c[0] - point)) < 2e-5 * a0
    low = transfer_coefficients(TABLE1, omega, 2.5, 3)
    slow = moving_transfer_coefficients(TABLE1, omega, 0.05, np.array([0.0, 2.5]), 3)[1]  # same shapes: one compile
    fast = c[1]
    assert np.max(np.abs(slow - low)) < 1e-3 * np.max(np.abs(fast - low))  # O(v): 0.05 / 40 of the effect
    assert np.max(np.abs(fast - low)) > 1e-3 * np.max(np.abs(low))  # the speed matters at 40 m/s


@pytest.mark.slow
def test_moving_transfer_resolves_the_poles_of_a_lightly_damped_track():
    """Soft viscous pads on a lossless rail at 940 Hz, 220 km/h: the (T16) integrand has poles
    0.007 /m from the real line (the moving and the frozen waves).  At offset 0 the transfer is
    the moving point coefficient (T12, an independent rule: tan-mapped, no subtraction, 3e-6
    against a dense trapezoid, tests/test_velocity.py); the (T16) rule's own error there is
    1e-6 (against 6144 nodes): together within 1e-5 of max |a_n|.  The former fixed rule was
    35 % off."""
    from railvib_jax import moving_receptance_coefficients, moving_transfer_coefficients

    w0 = 2 * np.pi * 940.0
    track = tracks.table1(
        sleeper_model="mass",
        pad_stiffness=60e6,
        pad_loss_factor=0.0,
        pad_damping=0.15 * 60e6 / w0,
        rail_loss_factor=0.0,
    )
    v = 220 / 3.6
    point = np.asarray(moving_receptance_coefficients(track, w0, v, 3))
    c = np.asarray(moving_transfer_coefficients(track, w0, v, np.array([0.0]), 3))[0]
    assert np.max(np.abs(c - point)) < 1e-5 * np.max(np.abs(point))


@pytest.mark.slow
def test_static_deflection_of_a_train_against_the_lattice_method():
    """One wheel through the Floquet Green's function at 8 positions in the bay (superposition
    path) against the exact-static-stiffness lattice sum of the one-wheel method (independent):
    the maximum is at mid-span, so they agree to rounding; uncoupled axles add nothing."""
    from railvib_jax import static_deflection

    for track in (TABLE1, SOFT):
        one = float(static_deflection(track, 100e3))
        assert abs(float(static_deflection(track, trains.single(WHEEL))) / one - 1) < 1e-12
        far = trains.Train((WHEEL, WHEEL), np.array([0.0, 100.0]))
        assert abs(float(static_deflection(track, far)) / one - 1) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 9, 18, 36])
def test_pivoted_elimination_against_lapack(n):
    """The train's solver (partial pivoting in two loops) against LAPACK's LU (numpy), on random
    complex systems whose first pivot is 1e-14 (fails without the row exchanges), under vmap; and
    its reverse gradient against central differences (step 1e-6: truncation ~1e-12 relative)."""
    from railvib_jax._linalg import solve_pivoted

    rng = np.random.default_rng(n)
    a = rng.normal(size=(3, n, n)) + 1j * rng.normal(size=(3, n, n))
    a[:, 0, 0] = 1e-14
    b = rng.normal(size=(3, n)) + 1j * rng.normal(size=(3, n))
    want = np.linalg.solve(a, b[..., None])[..., 0]
    got = np.asarray(jax.jit(jax.vmap(solve_pivoted))(jnp.asarray(a), jnp.asarray(b)))
    # Backward error of pivoted LU: ~ n eps cond(A); these random systems have cond < 1e4.
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))

    f = jax.jit(
        lambda s: jnp.sum(jnp.abs(solve_pivoted(jnp.asarray(a[0]) + s * jnp.eye(n), jnp.asarray(b[0]))) ** 2)
    )  # one program, not op by op
    fd = (f(0.3 + 1e-6) - f(0.3 - 1e-6)) / 2e-6
    np.testing.assert_allclose(float(jax.jit(jax.grad(f))(0.3)), float(fd), rtol=1e-6)


EPS = np.finfo(float).eps


@pytest.mark.parametrize(
    "track",
    [TABLE1, tracks.table1(pad_stiffness=20e6, rail_loss_factor=1e-4)],
    ids=["table1", "soft-pads-low-rail-loss"],
)
@pytest.mark.slow
def test_real_form_solve_against_the_full_complex_system(track):
    """The direct solve of a train (the real form T17b: x_0 and x_-m eliminated, block LU with
    pivoting inside each harmonic) against LAPACK's LU of the whole complex system ``(I - A) x = b``
    of (T17) (numpy; independent assembly, train_system), for a bogie and a coach from 5 m/s to
    past the wheel/track resonance.  Both solves are backward stable, so they differ by at most
    ``c n eps cond(I - A)`` relative; c = 10."""
    from railvib_jax import _train

    solve = jax.jit(_train.solve_train, static_argnums=(3,))
    system = jax.jit(_train.train_system, static_argnums=(3,))
    for vehicle in (trains.bogie(WHEEL), trains.coach(WHEEL)):
        for speed in (5.0, 30.0, 60.0, 100.0):
            amat, b, _ = (np.asarray(a) for a in system(track, vehicle, speed, 4))
            matrix = np.eye(amat.shape[0]) - amat
            want = np.linalg.solve(matrix, b).reshape(vehicle.n_wheels, -1)
            got = np.asarray(solve(track, vehicle, speed, 4)[0])
            tol = 10 * amat.shape[0] * EPS * np.linalg.cond(matrix)
            err = np.max(np.abs(got - want)) / np.max(np.abs(want))
            assert err < tol, (vehicle.n_wheels, speed, err, tol)


@pytest.mark.slow
def test_block_solver_pivots_inside_a_block_and_differentiates():
    """The train's real solver against numpy's LU on random block diagonally dominant systems
    (4 x 4 blocks of 8) whose first pivot is 1e-14 (fails without the exchanges inside a block),
    under vmap; and its reverse gradient against central differences (step 1e-6: truncation
    ~1e-12 relative)."""
    from railvib_jax._linalg_real import solve_blocks

    rng = np.random.default_rng(3)
    nb, s = 4, 8
    blocks = 0.02 * rng.normal(size=(3, nb, nb, s, s))
    for k in range(nb):
        blocks[:, k, k] = rng.normal(size=(3, s, s))
    blocks[:, 0, 0, 0, 0] = 1e-14
    rhs = rng.normal(size=(3, nb, s))
    full = np.transpose(blocks, (0, 1, 3, 2, 4)).reshape(3, nb * s, nb * s)
    want = np.linalg.solve(full, rhs.reshape(3, -1, 1))[..., 0]
    got = np.asarray(jax.jit(jax.vmap(solve_blocks))(blocks, rhs)).reshape(3, -1)
    tol = 10 * nb * s * EPS * np.max(np.linalg.cond(full))
    np.testing.assert_allclose(got, want, rtol=0, atol=tol * np.max(np.abs(want)))

    f = jax.jit(lambda t: jnp.sum(solve_blocks(jnp.asarray(blocks[0]) * (1.0 + t), jnp.asarray(rhs[0])) ** 3))
    fd = (f(0.3 + 1e-6) - f(0.3 - 1e-6)) / 2e-6
    np.testing.assert_allclose(float(jax.jit(jax.grad(f))(0.3)), float(fd), rtol=1e-6)


@pytest.mark.slow
def test_offsets_shared_where_a_train_is_an_argument_of_a_jit(monkeypatch):
    """ballast_force, ground_force_bands and the optimiser's construction programs take the train
    as an argument of their jit, where its positions are traced; each names the offset classes
    while they are concrete, so a three-wheel train at 0, 2.5 and 5 m (pair offsets 2.5, 5 and
    2.5 m) computes two offsets in every transfer-coefficient call, not three."""
    import railvib_jax as rv
    from optimise import construction, problem
    from railvib_jax import _train

    seen = []
    original = _train.closed_cross_coefficients

    def spy(track, omega, offsets, n_max, first=None):
        seen.append(offsets.shape[0])
        return original(track, omega, offsets, n_max, first)

    monkeypatch.setattr(_train, "closed_cross_coefficients", spy)
    train = trains.Train((WHEEL,) * 3, np.array([0.0, 2.5, 5.0]))
    calls = {
        "ballast_force": lambda: ballast_force(TABLE1, train, 30.0, n_harmonics=1),
        "ground_force_bands": lambda: (
            rv.ground_force_bands(
                TABLE1,
                train,
                rv.roughness.seed_spectrum(),
                np.array([30.0]),
                rv.third_octave_bands(40, 40),
                n_harmonics=1,
                points_per_band=1,
            ).total
        ),
        "construction": lambda: construction._amplitudes(
            jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None, None], TABLE1),
            train.wheels,
            jnp.array([30.0]),
            n_harmonics=1,
            positions=problem.positions_key(train),
        )[0],
    }
    for name, call in calls.items():
        seen.clear()
        assert np.all(np.isfinite(np.asarray(call()))), name
        assert seen and set(seen) == {2}, (name, seen)

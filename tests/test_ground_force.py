"""The force into the ground (railvib_jax/_ground.py, docs/theory.md T27-T29), each piece against
an independent method:

* the one-wheel contact force against :func:`railvib_jax.roughness_response` (eq. 19), and the
  bay-mean ballast force per unit rail force at omega -> 0 against static equilibrium (1);
* the coupled wheels against a dense direct sum: wheels far apart act alone (their coupling
  decays with the track's decay rate), and the per-wheel terms sum to the ballast force;
* Filon's rule against a dense trapezoid of the same integrand (its error is second order in
  the node spacing, measured by halving it);
* the expected energy over the geometry against a Monte Carlo average of the coherent sum at
  sampled positions (its standard error sets the tolerance);
* gradients against central finite differences; jit and vmap against eager.
The time-domain check of the transfer is tests/test_ground_force_timedomain.py.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railvib_jax as rv
from railvib_jax import _ground

WHEEL = rv.vehicles.rigid_wheel(600.0, 100e3, contact_stiffness=1.4e9)
transfer = jax.jit(_ground.ground_transfer)


@pytest.fixture(scope="module")
def track():
    return rv.tracks.table1()


@pytest.mark.slow
def test_one_wheel_contact_force_is_the_averaged_rail_roughness_response(track):
    for f in (4.0, 31.5, 80.0, 250.0):
        t = transfer(track, WHEEL, 2 * np.pi * f, 30.0)
        ref = rv.roughness_response(track, WHEEL, 1.0, 30.0 / f, 30.0).contact_force
        assert abs(t.contact_force[0] - ref) <= 1e-12 * abs(ref)
        assert abs(t.per_wheel[0] - t.ballast_force) <= 1e-12 * abs(t.ballast_force)


@pytest.mark.slow
def test_ballast_force_per_rail_force_is_one_statically(track):
    """At omega -> 0 every sleeper's bed force carries its pad force, and the pads carry the load:
    the bay mean of the bed force equals the force on the rail (T13 with p = 0)."""
    ratio = _ground._ballast_per_rail_force(track, 2 * np.pi * 1e-3)
    assert abs(ratio - 1.0) < 1e-6


@pytest.mark.slow
def test_far_apart_wheels_act_alone_and_their_terms_sum_to_the_ballast_force(track):
    f = 63.0
    omega = 2 * np.pi * f
    one = transfer(track, WHEEL, omega, 30.0)
    far = rv.trains.Train((WHEEL, WHEEL), np.array([0.0, 400.0]))
    two = transfer(track, far, omega, 30.0)
    # 400 m apart: the coupling is the transfer receptance there, below 1e-12 of the point one
    # on Table 1 at 63 Hz (decay rate > 3 dB/m).
    assert np.allclose(two.per_wheel, one.per_wheel[0], rtol=1e-9)
    phase = np.exp(1j * omega / 30.0 * np.array([0.0, 400.0]))
    assert abs(np.sum(two.per_wheel * phase) - two.ballast_force) <= 1e-12 * abs(two.ballast_force)
    near = rv.trains.bogie(WHEEL, 2.5)
    b = transfer(track, near, omega, 30.0)
    assert abs(b.per_wheel[0] - one.per_wheel[0]) > 1e-3 * abs(one.per_wheel[0]), "a bogie's wheels are coupled"


@pytest.mark.slow
def test_filon_rule_against_a_dense_trapezoid():
    """A smooth amplitude times e^{i tau w}: Filon against the trapezoid on 20001 nodes (its own
    error ~(tau h)^2 / 12 < 1e-6 relative); Filon's error falls by at least 4 (second order, faster
    while tau h is large) each time the nodes double."""
    g = lambda w: 1.0 / (1.0 + ((w - 400.0) / 150.0) ** 2) + 0.2j * np.sin(w / 300.0)  # noqa: E731
    lo, hi = 2 * np.pi * 56.2, 2 * np.pi * 70.8
    dense = np.linspace(lo, hi, 20001)
    for tau in (0.0, 0.05, 0.5):
        exact = np.trapezoid(g(dense) * np.exp(1j * tau * dense), dense)
        errors = []
        for n in (8, 16, 32):
            w = np.linspace(lo, hi, n + 1)
            errors.append(
                abs(complex(_ground.filon(jnp.asarray(g(w)), jnp.asarray(w), jnp.asarray(tau))) - exact) / abs(exact)
            )
        assert errors[-1] < 1e-4, (tau, errors)
        assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0, (tau, errors)  # at least second order


@pytest.mark.slow
def test_expected_energy_against_monte_carlo(track):
    """A coach: E|sum_j u_j e^{i k p_j}|^2 over positions with uniform gap errors, against the
    mean over 20000 sampled geometries (the terms held, only the phases move: T28 as stated).
    Tolerance: 5 standard errors of the Monte Carlo mean."""
    coach = rv.trains.coach(WHEEL, 2.1, 12.6)
    omega, v = 2 * np.pi * 40.0, 25.0
    t = transfer(track, coach, omega, v)
    spread = rv.train_spread(coach, 0.03, 0.03)
    k = omega / v
    p = np.asarray(coach.positions)
    terms = np.asarray(t.per_wheel) * np.exp(1j * k * p)
    expected = float(rv.expected_energy(terms, rv.position_coherence(spread, k)))
    rng = np.random.default_rng(1)
    eps = rng.uniform(-1.0, 1.0, (20000, spread.half_width.size)) * spread.half_width
    dp = eps @ np.asarray(spread.matrix).T  # (samples, W)
    samples = np.abs(np.sum(terms * np.exp(1j * k * dp), axis=1)) ** 2
    assert abs(samples.mean() - expected) < 5 * samples.std() / np.sqrt(samples.size), (samples.mean(), expected)
    coherent = abs(np.sum(terms)) ** 2
    incoherent = np.sum(np.abs(terms) ** 2)
    assert min(coherent, incoherent) <= expected * (1 + 1e-12) or expected <= max(coherent, incoherent) * (1 + 1e-12)


def test_laid_spacing_coherence_against_monte_carlo():
    """The sleeper-passing factor sinc(2 pi (p_j - p_k) h / l^2) against sampled spacings l + e,
    e uniform in +-h (first order in e/l: the positions' phases 2 pi p / (l + e))."""
    p = np.array([0.0, 2.1, 12.6, 14.7])
    l, h = 0.6, 0.01
    chi = np.asarray(rv.position_coherence(None, 2 * np.pi / l, p, l, h, 1))
    e = np.random.default_rng(2).uniform(-h, h, 200000)
    phases = np.exp(1j * 2 * np.pi * p[None, :] / (l + e[:, None]))
    mc = np.mean(phases[:, :, None] * np.conj(phases[:, None, :]), axis=0) / (
        np.exp(1j * 2 * np.pi * p / l)[:, None] * np.exp(-1j * 2 * np.pi * p / l)[None, :]
    )
    # second-order terms of the expansion: (2 pi p h / l^2)(h / l) ~ 0.06 at p = 14.7 m
    assert np.max(np.abs(mc.real - chi)) < 0.02 + 4 / np.sqrt(e.size), np.max(np.abs(mc.real - chi))


@pytest.mark.slow
def test_worst_laid_spacing_against_a_dense_search():
    """The largest expected energy over laid spacings l + e, |e| <= h, on the sampled rule against
    a dense search of 20001 spacings with the exact phases 2 pi p / (l + e): the rule's step
    (0.4 rad at most, error < 2 % in energy) plus the first-order phase (second order
    (2 pi p e / l^2)(e / l) ~ 0.05 rad at p = 14.7 m, 5 % in energy near a cancellation) bound it."""
    p = np.array([0.0, 2.1, 12.6, 14.7])
    l, h = 0.6, 0.01
    rng = np.random.default_rng(3)
    terms = (1.0 + 0.3 * rng.standard_normal(4)) * np.exp(1j * 2 * np.pi * p / l)
    chi = np.ones((4, 4))
    rule = float(_ground.laid_spacing_energy(jnp.asarray(terms), p, l, h, chi))
    e = np.linspace(-h, h, 20001)
    phases = np.exp(1j * 2 * np.pi * p[None, :] * (1.0 / (l + e[:, None]) - 1.0 / l))
    dense = np.max(np.abs(np.sum(terms[None, :] * phases, axis=1)) ** 2)
    assert abs(rule - dense) <= 0.07 * dense, (rule, dense)
    assert rule >= float(rv.expected_energy(terms, chi)) - 1e-9  # never below the nominal spacing's


@pytest.mark.slow  # the reverse-mode program of ground_force_bands compiles for tens of seconds
def test_bands_gradient_against_finite_differences(track):
    edges = rv.third_octave_bands(50, 63)
    rough = rv.roughness.seed_spectrum()

    def level(k):
        t = dataclasses.replace(track, pad_stiffness=k)
        return jnp.sum(
            rv.ground_force_bands(
                t, WHEEL, rough, np.array([30.0]), edges, contact_radius=6e-3, n_harmonics=1, points_per_band=4
            ).total_db
        )

    k0, h = 500e6, 500e6 * 1e-5
    fd = (level(k0 + h) - level(k0 - h)) / (2 * h)
    g = jax.grad(level)(k0)
    assert abs(g - fd) < 1e-5 * abs(fd) + 1e-12, (g, fd)


@pytest.mark.slow
def test_bands_jit_vmap_and_eager_agree(track):
    edges = rv.third_octave_bands(50, 80)
    rough = rv.roughness.seed_spectrum()
    bogie = rv.trains.bogie(WHEEL, 2.5)
    spread = rv.train_spread(bogie, 0.03, 0.03)
    eager = rv.ground_force_bands(track, bogie, rough, np.array([25.0]), edges, spread=spread, spacing_half_width=0.01)
    tracks = jax.tree_util.tree_map(lambda a: jnp.stack([a, a]), track)
    batched = jax.jit(
        jax.vmap(
            lambda t: (
                rv.ground_force_bands(
                    t, bogie, rough, np.array([25.0]), edges, spread=spread, spacing_half_width=0.01
                ).total
            )
        )
    )(tracks)
    np.testing.assert_allclose(batched, np.stack([eager.total, eager.total]), rtol=1e-12)
    # the lines are the train's ballast force harmonics: the fleet's expected energy at the worst laid spacing
    b1 = rv.ballast_force(track, bogie, 25.0, n_harmonics=3, per_wheel=True)
    chi = rv.position_coherence(spread, 2 * np.pi / track.sleeper_spacing) * np.ones((2, 2))
    line = _ground.laid_spacing_energy(b1, bogie.positions, track.sleeper_spacing, 0.01, chi)
    assert abs(eager.line_mean_square[0, 0] - 2 * line) < 1e-10 * eager.line_mean_square[0, 0]
    assert abs(np.sum(b1) - rv.ballast_force(track, bogie, 25.0, n_harmonics=3)) < 1e-12 * abs(np.sum(b1))


def test_bands_refuse_bad_inputs(track):
    edges = rv.third_octave_bands(4, 250)
    rough = rv.roughness.seed_spectrum()
    with pytest.raises(ValueError, match="speeds"):
        rv.ground_force_bands(track, WHEEL, rough, np.array([-1.0]), edges)
    with pytest.raises(ValueError, match="bands_hz"):
        rv.ground_force_bands(track, WHEEL, rough, np.array([30.0]), np.array([[10.0, 5.0]]))
    with pytest.raises(ValueError, match="contact_radius"):
        rv.ground_force_bands(track, WHEEL, rough, np.array([30.0]), edges, contact_radius=-1.0)
    with pytest.raises(ValueError, match="spread"):
        rv.ground_force_bands(
            track, WHEEL, rough, np.array([30.0]), edges, spread=rv.PositionSpread(np.ones((2, 1)), np.ones(1))
        )


def test_contact_filter_series_against_bessel():
    from scipy.special import j1

    x = np.linspace(1e-6, 6.0, 50)
    np.testing.assert_allclose(_ground.contact_filter(jnp.asarray(x), 1.0), (2 * j1(x) / x) ** 2, rtol=0, atol=1e-11)


@pytest.mark.parametrize(
    "change, parameter",
    [
        ({"speeds": np.array([30.0, -1.0])}, "speeds"),
        ({"speeds": np.zeros(0)}, "speeds"),
        ({"bands_hz": np.array([[40.0, 20.0]])}, "bands_hz"),
        ({"bands_hz": np.array([20.0, 40.0])}, "bands_hz"),
        ({"spacing_half_width": 2.0}, "spacing_half_width"),
        ({"contact_radius": -0.01}, "contact_radius"),
        ({"spread": rv.PositionSpread(np.ones((2, 1)), np.array([0.01]))}, "spread.matrix"),
        ({"spread": rv.PositionSpread(np.ones((1, 1)), np.array([-0.01]))}, "spread.half_width"),
    ],
    ids=lambda x: x if isinstance(x, str) else "",
)
def test_bad_arguments_are_refused_by_name(change, parameter):
    """Each bad argument is refused eagerly, before any work, by an InputError that names it
    (the command line reports library refusals under their parameter's name)."""
    args = {"speeds": np.array([30.0]), "bands_hz": np.array([[20.0, 40.0]])}
    kwargs = {k: v for k, v in change.items() if k not in args}
    args.update({k: v for k, v in change.items() if k in args})
    with pytest.raises(rv.InputError) as info:
        rv.ground_force_bands(
            rv.tracks.table1(), WHEEL, rv.roughness.seed_spectrum(), args["speeds"], args["bands_hz"], **kwargs
        )
    assert info.value.function == "ground_force_bands" and info.value.parameter == parameter
    assert str(info.value).startswith(f"ground_force_bands: {parameter}")

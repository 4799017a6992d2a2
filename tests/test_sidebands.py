"""The coupled contact-force sidebands (sideband_contact_force, docs/theory.md section 13, T24):
the frozen limit against the library's eq. 19 coefficients, the low-speed limit, convergence in
the truncation, and (tests/test_timedomain_roughness.py) a time-domain wheel on a rough rail."""

import numpy as np
import pytest

import railvib_jax as rv

TRACK = rv.tracks.table1()
WHEEL = rv.vehicles.seed_wheel(1.4e9)  # 600 kg, Hertz contact
V = 220 / 3.6
W0 = 2 * np.pi * 940.0  # near f_pp = 929 Hz


@pytest.mark.slow
def test_frozen_model_is_the_seeds_eq19():
    """The frozen solution of the truncated system (T24 with every a and alpha_w at w0) is the
    Galerkin truncation of F0(x) = r0 / (alpha_r(x) + alpha_w + 1/k_H), so it converges to the
    library's b_n (dense quadrature of eq. 20) as N grows; near f_pp b_n decays like 0.7^n, so the
    error must fall at least 10x per 8 more sidebands and be below 1e-6 at N = 32."""
    ref = np.asarray(rv.contact_force_coefficients(TRACK, WHEEL, W0, n_max=40).b)
    errors = []
    for n in (8, 16, 24, 32):
        got = np.asarray(rv.sideband_contact_force(TRACK, WHEEL, W0, V, n_max=n).frozen_force)
        errors.append(np.max(np.abs(got - ref[40 - n : 40 + n + 1])) / np.max(np.abs(ref)))
    assert all(b < a / 10 for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 1e-6, errors


@pytest.mark.slow
def test_low_speed_limit_is_the_frozen_model():
    """As v -> 0 the sidebands collapse onto w0: the coupled force tends to the frozen one,
    linearly in v (the receptance's derivative times W_n)."""
    d = []
    for v in (0.1, 0.01):
        s = rv.sideband_contact_force(TRACK, WHEEL, W0, v, n_max=8)
        d.append(np.max(np.abs(np.asarray(s.force) - np.asarray(s.frozen_force))) / np.max(np.abs(s.frozen_force)))
    assert d[1] == pytest.approx(d[0] / 10, rel=0.1), d


@pytest.mark.slow
def test_coupled_model_converges_and_balances():
    """The coupled sidebands converge in N: at N = 16 against N = 24 the sidebands |n| <= 8 agree
    to 1e-10 of the largest and all of them to 1e-7 (the truncation acts at the ends), and every
    row of (T24) balances: rail + wheel + F / k_H = r0 delta_m0."""
    a = rv.sideband_contact_force(TRACK, WHEEL, W0, V, n_max=16)
    b = rv.sideband_contact_force(TRACK, WHEEL, W0, V, n_max=24)
    fa, fb = np.asarray(a.force), np.asarray(b.force)[8:-8]
    err = np.abs(fa - fb) / np.max(np.abs(fb))
    assert err[8:-8].max() < 1e-10 and err.max() < 1e-7, (err[8:-8].max(), err.max())
    r0 = np.where(np.arange(-16, 17) == 0, 1.0, 0.0)
    balance = np.asarray(a.rail) + np.asarray(a.wheel) + np.asarray(a.force) * float(WHEEL.contact_compliance)
    np.testing.assert_allclose(balance, r0, atol=1e-12)
    np.testing.assert_allclose(
        np.asarray(a.frequency_hz), (W0 + 2 * np.pi * V / 0.65 * np.arange(-16, 17)) / (2 * np.pi)
    )


@pytest.mark.slow
def test_departs_from_the_frozen_model_near_pinned_pinned_only():
    """At 220 km/h the frozen model is close away from f_pp (300 Hz: the receptance changes
    little within +-f_s) but not at f_pp with stiff pads, where the receptance changes by about
    10 dB within +-f_s (the reason for the coupled model)."""

    def departure(w0):
        s = rv.sideband_contact_force(TRACK, WHEEL, w0, V, n_max=24)
        f, g = np.asarray(s.force), np.asarray(s.frozen_force)
        return np.sqrt(np.sum(np.abs(f - g) ** 2) / np.sum(np.abs(g) ** 2))

    assert departure(2 * np.pi * 300.0) < 0.1
    assert departure(W0) > 0.3


@pytest.mark.slow
def test_velocity_dependent_coefficients_at_low_speed():
    """With the velocity-dependent coefficients (T12) the coupled force tends to the
    low-velocity one as v -> 0 (at 5 m/s the coefficients differ by about v / c of the bending
    wave, < 1 %)."""
    lo = rv.sideband_contact_force(TRACK, WHEEL, 2 * np.pi * 400.0, 5.0, n_max=4)
    hi = rv.sideband_contact_force(
        TRACK, WHEEL, 2 * np.pi * 400.0, 5.0, n_max=4, coefficients="velocity-dependent", n_kappa=256
    )
    np.testing.assert_allclose(np.asarray(hi.force), np.asarray(lo.force), rtol=0, atol=2e-2 * np.max(np.abs(lo.force)))


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="coefficients"):
        rv.sideband_contact_force(TRACK, WHEEL, W0, V, coefficients="exact")
    with pytest.raises(ValueError, match="speed"):
        rv.sideband_contact_force(TRACK, WHEEL, W0, -1.0)
    with pytest.raises(ValueError, match="n_max"):
        rv.sideband_contact_force(TRACK, WHEEL, W0, V, n_max=-1)
    with pytest.raises(ValueError, match="validated range"):
        rv.sideband_contact_force(TRACK, WHEEL, W0, 300.0, n_max=200)


@pytest.mark.slow
def test_against_a_time_domain_wheel_on_a_rough_rail():
    """A time-domain wheel on a Hertz spring rolling over a sinusoidally rough rail on discrete
    mass sleepers (tests/references/timedomain_roughness.py: finite elements, Newmark, no Green's function)
    at 220 km/h over a 65 mm roughness (940 Hz, near f_pp = 929 Hz), 500 MN/m pads with viscous
    damping and a lossless rail, so that both models have the same losses.  The coupled model
    with velocity-dependent coefficients agrees within the time-domain run's own error (80 steps
    per period without Richardson extrapolation: 1.5 % of |b_0|, tolerance 3 % of the largest
    sideband); the low-velocity coupled model and the frozen model are far off (> 20 %).  The
    absorbing zones are 100 bays long, 30 bays clear of the wheel (the module's converged
    default is 300 and 100; with these stiff pads the shorter ones change the b_n by 1.3e-6 of
    the largest, measured, at 40 % of the run time)."""
    from references import timedomain_roughness as tdr

    v, l = 220 / 3.6, 0.65
    lam0 = l / 10
    w0 = 2 * np.pi * v / lam0
    track = rv.tracks.table1(
        sleeper_model="mass", pad_loss_factor=0.0, pad_damping=0.15 * 500e6 / w0, rail_loss_factor=0.0
    )
    wheel = rv.vehicles.rigid_wheel(600.0, 100e3, 1.4e9)
    r0, n = 1e-6, 3
    td = tdr.rolling_over_roughness(
        track,
        600.0,
        100e3,
        1.4e9,
        v,
        r0,
        lam0,
        n_harmonics=n,
        steps_per_period=80,
        richardson=False,
        absorber_bays=100,
        margin_bays=30,
    )
    fast = rv.sideband_contact_force(track, wheel, w0, v, r0, n_max=8)
    moving = rv.sideband_contact_force(track, wheel, w0, v, r0, n_max=8, coefficients="velocity-dependent")
    pick = lambda f: np.asarray(f)[8 - n : 8 + n + 1]  # noqa: E731
    scale = np.max(np.abs(td))
    err = {
        name: np.max(np.abs(pick(f) - td)) / scale
        for name, f in (
            ("velocity-dependent", moving.force),
            ("low-velocity", fast.force),
            ("frozen", fast.frozen_force),
        )
    }
    assert err["velocity-dependent"] < 0.03, err
    assert err["low-velocity"] > 0.2 and err["frozen"] > 0.2, err


#: Converged time-domain b_n [N], n = -3..3, of tests/timedomain_roughness.rolling_over_roughness at
#: its defaults (16 elements per bay, Newmark 80 + 160 steps per period with Richardson, 300-bay
#: absorbers; about 3 minutes each on one core; converged to 3e-4 of |b_0|) for the track of the
#: test below: ``rolling_over_roughness(track, 600.0, 100e3, 1.4e9, 220 / 3.6, 1e-6, 0.065,
#: n_harmonics=3)``.  Stored because a converged run takes minutes; no library result enters them.
TIME_DOMAIN_B = {
    60e6: [
        -0.655 - 0.358j,
        -11.944 - 12.736j,
        -84.266 - 253.030j,
        -45.598 - 1435.383j,
        147.962 + 562.874j,
        -8.408 - 58.064j,
        -0.379 + 3.453j,
    ],
    500e6: [
        -4.616 - 1.100j,
        -47.974 - 16.173j,
        -214.370 - 224.984j,
        -292.313 - 784.568j,
        344.558 - 597.926j,
        789.738 + 257.944j,
        -554.518 + 208.273j,
    ],
}


@pytest.mark.slow
@pytest.mark.parametrize("pad", [60e6, 500e6], ids=["60MN/m", "500MN/m"])
def test_against_the_converged_time_domain_wheel(pad):
    """The coupled model with velocity-dependent coefficients against the converged time-domain
    wheel (TIME_DOMAIN_B) at 220 km/h, 940 Hz, viscous pads, lossless rail.  With 60 MN/m pads
    940 Hz lies in a pass band and the (T12) integrand has poles 0.007 1/m from the real axis
    (the former fixed wavenumber rule was 49 % off here at 1024 nodes).  Measured 0.27 % (60 MN/m)
    and 0.44 % (500 MN/m) of the largest sideband, the same at 512 and 2048 nodes; the time-domain
    reference is converged to 0.03 %, and the rest is not attributed: tolerance 1 %."""
    v, l = 220 / 3.6, 0.65
    w0 = 2 * np.pi * v / (l / 10)
    track = rv.tracks.table1(
        sleeper_model="mass", pad_stiffness=pad, pad_loss_factor=0.0, pad_damping=0.15 * pad / w0, rail_loss_factor=0.0
    )
    wheel = rv.vehicles.rigid_wheel(600.0, 100e3, 1.4e9)
    force = np.asarray(
        rv.sideband_contact_force(track, wheel, w0, v, 1e-6, n_max=8, coefficients="velocity-dependent").force
    )[5:12]
    td = np.asarray(TIME_DOMAIN_B[pad])
    assert np.max(np.abs(force - td)) < 0.01 * np.max(np.abs(td))

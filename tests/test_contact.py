"""The modulated contact force (railvib_jax._contact): b_0 against the averaged rail, the
coefficients against the FFT of the force sampled through the bay, eq. 19, the truncation, a
tabulated wheel. Tolerances are the reference method's error estimates, stated next to them."""

import dataclasses

import numpy as np
import pytest
from conftest import assert_close
from references.bay_fft import BayFFT

import railvib_jax as rv

L = 0.65


EPS = np.finfo(np.float64).eps


TABLE1 = rv.tracks.table1()


SOFT = dataclasses.replace(TABLE1, pad_stiffness=60e6)


WHEEL = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))


@pytest.mark.slow
@pytest.mark.parametrize("f_hz", [50.0, 150.0, 400.0])
def test_b0_against_averaged_rail(f_hz):
    """b_0 = <1/(D + delta(x))> with D = a_0 + alpha_w + 1/k_H and delta = alpha_r - a_0 of zero
    mean: b_0 = 1/D + <delta^2>/D^3 + O(delta^3/D^4).  1/D is the averaged-rail force of
    `roughness_response`; <delta^2> = sum_{n != 0} |a_n|^2 from `receptance_coefficients`."""
    w = 2 * np.pi * f_hz
    lam0 = 2 * np.pi * 30.0 / w
    averaged = complex(rv.roughness_response(TABLE1, WHEEL, 1.0, lam0, 30.0).contact_force)
    co = rv.contact_force_coefficients(TABLE1, WHEEL, w, n_max=8)
    b0 = complex(np.asarray(co.b)[8])
    a = np.asarray(rv.receptance_coefficients(TABLE1, w, 8))
    d = 1.0 / averaged
    var = np.sum(a[9:] ** 2) * 2  # a_n = a_-n; <delta^2> = sum_{n != 0} a_n a_-n
    x = np.linspace(0, L, 2001)
    dmax = np.max(np.abs(np.asarray(rv.point_receptance(TABLE1, x, w)) - a[8]))
    assert abs(b0 - averaged) <= 1.01 * (dmax / abs(d)) ** 2 * abs(averaged)
    assert abs(b0 - averaged - var / d**3) <= 2 * dmax**3 / abs(d) ** 4


@pytest.mark.slow
@pytest.mark.parametrize(
    "track,f_hz", [(TABLE1, 930.0), (SOFT, 937.0), (TABLE1, 300.0)], ids=["stiff-fpp", "soft-fpp", "stiff-300"]
)
def test_contact_coefficients_against_fft(track, f_hz):
    """b_n (eq. 20), c_n (eq. 21), the truncation and the bay mean squares (eqs. 25-26) against
    the FFT of F0 and of alpha_r F0 sampled through the bay (public `contact_force` and
    `point_receptance`; see BayFFT for the reference's error estimates).  The code's own error
    is estimated by its bay rule, 8 against 16 panels; the tolerance is twice the sum.  Near f_pp
    |b_n| decays slowly (soft pads: 0.78 per harmonic), so n_max = 8 leaves a truncation of
    1e-3..5e-2, compared with the brute-force tail sum; to first order its error is
    2 sqrt(2 n_max + 1) (relative error of one b_n)."""
    w = 2 * np.pi * f_hz
    n_max = 8
    force = BayFFT(lambda x: rv.contact_force(track, WHEEL, x, w), L)
    rail = BayFFT(
        lambda x: np.asarray(rv.point_receptance(track, x, w)) * np.asarray(rv.contact_force(track, WHEEL, x, w)), L
    )
    co = rv.contact_force_coefficients(track, WHEEL, w, n_max=n_max)
    fine_rule = rv.contact_force_coefficients(track, WHEEL, w, n_max=n_max, n_panels=16)
    for ours, ours_fine, ref, ms, ms_fine in (
        (co.b, fine_rule.b, force, co.force_mean_square, fine_rule.force_mean_square),
        (co.c, fine_rule.c, rail, co.rail_mean_square, fine_rule.rail_mean_square),
    ):
        ours, ours_fine = np.asarray(ours), np.asarray(ours_fine)
        coeffs, error = ref.coefficients(n_max)
        error += np.max(np.abs(ours - ours_fine))
        assert np.max(np.abs(ours - coeffs)) <= 2 * error + 64 * EPS * ref.max_abs
        ms_error = ref.mean_square_error + abs(float(ms) - float(ms_fine))
        assert abs(float(ms) - ref.mean_square) <= 2 * ms_error + 64 * EPS * ref.mean_square
    _, error = force.coefficients(n_max)
    relative = 2 * (error + np.max(np.abs(np.asarray(co.b) - np.asarray(fine_rule.b)))) / np.sqrt(force.mean_square)
    assert abs(float(co.truncation) - force.tail(n_max)) <= 2 * np.sqrt(2 * n_max + 1) * relative + 64 * EPS
    alpha_w = 1.0 / complex(WHEEL.wheel_dynamic_stiffness(w))
    d = alpha_w * np.asarray(co.b)  # d_n = alpha_w b_n (eq. 21), to rounding of the largest
    assert_close(np.asarray(co.d), d, rtol=0, atol=64 * EPS * np.max(np.abs(d)))


@pytest.mark.slow
def test_contact_force_is_eq19():
    """contact_force (written in the form finite at w0 = 0) = amplitude / (alpha_r + alpha_w +
    1/k_H) with the public point receptance, in any bay.  Rounding: |dF/F| = |F| |d alpha_r|,
    |d alpha_r| ~ 16 eps |alpha_r|."""
    w, r0 = 2 * np.pi * 930.0, 2e-6
    x = np.linspace(0.0, 3 * L, 13)
    alpha_r = np.asarray(rv.point_receptance(SOFT, x, w))
    alpha_w = 1.0 / complex(WHEEL.wheel_dynamic_stiffness(w))
    ours = np.asarray(rv.contact_force(SOFT, WHEEL, x, w, r0))
    rounding = 16 * EPS * np.max(np.abs(alpha_r * ours / r0))
    assert_close(ours, r0 / (alpha_r + alpha_w + WHEEL.contact_compliance), rtol=rounding + 4 * EPS)


@pytest.mark.slow
def test_truncation_default_near_fpp():
    """The default harmonics and panels near f_pp, where b_n decays slowest: the measured table
    of DEFAULT_MODULATION_HARMONICS (truncation; its computation is checked against the FFT in
    test_contact_coefficients_against_fft) and of DEFAULT_BAY_PANELS (against 16 panels)."""
    f = np.arange(900.0, 1000.0, 1.0)
    for track, bound in ((TABLE1, 1e-6), (SOFT, 1e-5)):
        co = rv.contact_force_coefficients(track, WHEEL, 2 * np.pi * f)
        assert float(np.max(np.asarray(co.truncation))) < bound
        fine = rv.contact_force_coefficients(track, WHEEL, 2 * np.pi * f, n_panels=16)
        assert np.max(np.abs(np.asarray(co.b) - np.asarray(fine.b))) < 1e-9 * np.sqrt(
            np.max(np.asarray(fine.force_mean_square))
        )


@pytest.mark.slow
def test_tabulated_wheel_receptance():
    """A measured (tabulated) radial receptance drives the modulation like the model it samples:
    a table of the rigid wheel's -1/(M w^2) every 10 Hz (the Hermite interpolation of D = -M w^2
    is exact for a quadratic in the interior) gives the same b_n (and so the same spectra, which
    see the vehicle only through b_n); the table's range is enforced."""
    f = np.arange(10.0, 3010.0, 10.0)
    w = 2 * np.pi * f
    table = rv.vehicles.tabulated(
        f, -1.0 / (600.0 * w**2) + 0j, 100e3, float(rv.vehicles.hertz_contact_stiffness(100e3))
    )
    w0 = 2 * np.pi * np.array([455.0, 931.0])
    a = rv.contact_force_coefficients(TABLE1, WHEEL, w0, n_max=8)
    b = rv.contact_force_coefficients(TABLE1, table, w0, n_max=8)
    assert_close(np.asarray(b.b), np.asarray(a.b), rtol=1e-9, atol=1e-9 * float(np.max(np.abs(np.asarray(a.b)))))
    with pytest.raises(ValueError, match="tabulated range"):
        rv.contact_force_coefficients(TABLE1, table, 2 * np.pi * 3500.0)

"""The EN 15461 track decay rate (docs/theory.md T27) against independent evaluations."""

import dataclasses
import functools
import math

import jax
import numpy as np
import pytest
from conftest import EN15461_FIGURE2_SPANS, assert_close

import railvib_jax as rv
from railvib_jax._decay import EN15461_POSITIONS_SPANS, en15461_decay_rate

C = 10.0 / math.log(10.0)  # 10 log10(e)
EDGE = 2.0 ** (1.0 / 6.0)


def _weights(x):
    """EN 15461 A.2, written out: [0, (x0+x1)/2], [(x_{n-1}+x_n)/2, (x_n+x_{n+1})/2], last symmetric."""
    w = np.empty_like(x)
    w[0] = 0.5 * (x[1] - x[0])
    w[1:-1] = 0.5 * (x[2:] - x[:-2])
    w[-1] = x[-1] - x[-2]
    return w


def _dr_from_band_means(mean_sq, x):
    """T27 from the band means of |G(x_n)|^2 (N,)."""
    return C / np.sum(mean_sq / mean_sq[0] * _weights(x))


#: Trapezoid intervals per band (a 4000-interval grid; every other point gives 2000): one
#: compiled ``receptance`` shape, (29, 1) x (1, 4001), serves every dense evaluation here.
M = 4000


def _band_receptance_sq(track, fc, x):
    """|G(l/2 + x_n | l/2, f)|^2 (29, M + 1) on the uniform grid f (M + 1,) over the band [Hz]."""
    l = float(track.sleeper_spacing)
    f = np.linspace(fc / EDGE, fc * EDGE, M + 1)
    g = np.asarray(rv.receptance(track, l / 2 + x[:, None], np.full((1, 1), l / 2), 2 * np.pi * f[None, :]))
    return np.abs(g) ** 2, f


def _trapezoid_means(e, f, stride):
    """Band means by the trapezoid on every ``stride``-th point of the grid."""
    return np.trapezoid(e[:, ::stride], f[::stride], axis=1) / (f[-1] - f[0])


def test_positions_and_weights():
    """The 29 positions of EN 15461 Figure 2; A.2's weights sum to x_N plus half the last gap."""
    assert_close(EN15461_POSITIONS_SPANS, EN15461_FIGURE2_SPANS, rtol=0)
    w = np.asarray(rv._decay.en15461_weights(EN15461_FIGURE2_SPANS))
    assert_close(w, _weights(EN15461_FIGURE2_SPANS), rtol=1e-15)
    assert w.sum() == pytest.approx(66.0 + 6.0, rel=1e-15)  # 0..66, plus half of the 54-66 gap beyond 66


@pytest.mark.parametrize("fc", [250.0, 1000.0, 4000.0])
@pytest.mark.slow
def test_against_dense_trapezoid(table1, fc):
    """T27 with the band means by a dense trapezoid of ``receptance`` (plain NumPy ratio and sum).

    1000 Hz holds the pinned-pinned peak (half width eta_r f_pp / 2 = 1.9 Hz), 4000 Hz the
    second (at mid-span a node, at the quarter spans an antinode).  The trapezoid on m and 2m
    intervals (0.12 and 0.06 Hz at 1 kHz): error O(h^2), Richardson-extrapolated, with the
    remaining error bounded by |T_m - T_2m| / 3.  Ours at 32 points is compared with the
    extrapolation; its own error is estimated against 256 points.
    """
    x = EN15461_FIGURE2_SPANS * float(table1.sleeper_spacing)
    e, f = _band_receptance_sq(table1, fc, x)
    t_m, t_2m = (_dr_from_band_means(_trapezoid_means(e, f, stride), x) for stride in (2, 1))
    reference = t_2m + (t_2m - t_m) / 3.0
    ours, fine = (float(en15461_decay_rate(table1, fc, points_per_band=p)) for p in (32, 256))
    tol = abs(t_m - t_2m) / 3.0 + abs(ours - fine) + 1e-12 * abs(fine)
    assert abs(ours - reference) <= tol, (fc, ours, reference, tol)
    assert abs(fine - reference) <= abs(t_m - t_2m) / 3.0 + 1e-9 * abs(fine), (fc, fine, reference)


def _near_field_prediction(track, fc):
    """DR_Floquet |G(x0|x0)|^2 / <P> in band-mean form: for slow decay the sum is
    int |G|^2 dx = <P> / (2 beta) (docs/theory.md T27), P the far field's bay mean of
    |G(x)|^2 |mu|^(-2x/l), taken 10 to 11 spans out (28 midpoints) where the evanescent wave
    has died.  Band means by the trapezoid on the 4000-interval grid."""
    l = float(track.sleeper_spacing)
    xb = 10 * l + l * (np.arange(28) + 0.5) / 28
    e, f = _band_receptance_sq(track, fc, np.concatenate([[0.0], xb]))
    mu = np.abs(np.asarray(rv.floquet_waves(track, 2 * np.pi * f).multiplier[..., 0]))
    beta = -np.log(mu) / l  # [1/m]
    p_mean = np.mean(e[1:] * mu[None, :] ** (-2 * xb[:, None] / l), axis=0)
    band = lambda v: np.trapezoid(v, f)  # noqa: E731
    return C * band(e[0]) / band(p_mean / (2 * beta)), float(np.max(beta * l)), float(np.mean(beta))


@pytest.mark.slow
def test_floquet_rate_with_near_field():
    """Nearly free rail (pads 1 MN/m, eta_r = 0.01), 2 kHz band, positions every quarter span.

    EN 15461 does not tend to the Floquet rate -20 log10|mu|/l: far from the load |G|^2 tends
    to P(x)|mu|^(2x/l), so the sum tends to <P>/(2 beta) and DR_EN to DR_F |G(0)|^2 / <P> (the
    near field at the load).  Expected error: the near field and P's bay variation weigh
    O(beta l) of the sum, the quarter-span sum O((beta l / 4)^2), the truncation at X
    exp(-2 beta X) (1e-3 here): bounded by 2 beta l (2.3 %).  8 points per band: the free rail's
    band integrand is smooth (their error is below 1e-6 of the result, far inside the bound).  For the nearly free rail the factor is the
    free beam's 2 (|i - 1|^2 / |i|^2), to the same order.
    """
    track = rv.tracks.table1(pad_stiffness=1e6, rail_loss_factor=0.01)
    fc, l = 2000.0, float(track.sleeper_spacing)
    predicted, beta_l, beta = _near_field_prediction(track, fc)
    spans = math.ceil(-math.log(1e-3) / (2 * beta_l))  # exp(-2 beta X) <= 1e-3
    dense = np.arange(4 * spans + 1) * (l / 4)
    en = float(en15461_decay_rate(track, fc, positions=dense, points_per_band=8))
    floquet = 20 * math.log10(math.e) * beta  # the band mean of -20 log10|mu| / l
    assert abs(en / predicted - 1) <= 2 * beta_l, (en, predicted, beta_l)
    assert abs(en / floquet - 2.0) <= 2 * 2 * beta_l + 0.02, (en, floquet)  # + the band's spread of beta


def _free_beam_green(track, w, x):
    """Free Euler beam: G = (i e^{ik|x|} - e^{-k|x|}) / (4 EI* k^3), EI* = EI (1 - i eta)."""
    ei = float(track.rail_youngs_modulus) * float(track.rail_second_moment) * (1 - 1j * float(track.rail_loss_factor))
    k = (float(track.rail_mass_per_length) * w**2 / ei) ** 0.25  # principal root: Re k > 0, Im k > 0
    return (1j * np.exp(1j * k * np.abs(x)) - np.exp(-k * np.abs(x))) / (4 * ei * k**3)


@pytest.mark.parametrize("eta", [0.02, 0.2])
@pytest.mark.slow
def test_free_beam_closed_form(eta):
    """Pads of 1 N/m make the rail free (support coupling ~ K_p |G| / (beta l) ~ 1e-8): T27 on the
    standard's positions against the closed-form free beam, band means by the trapezoid (m and
    2m intervals, Richardson as above); the geometric far field e^{-2 Im(k) x} makes the sum's
    discretisation exact in the reference.  Ours at 32 points, its error estimated against 256."""
    track = rv.tracks.table1(pad_stiffness=1.0, rail_loss_factor=eta)
    fc, l = 1000.0, float(track.sleeper_spacing)
    x = EN15461_FIGURE2_SPANS * l

    def reference(m):
        f = np.linspace(fc / EDGE, fc * EDGE, m + 1)
        g = _free_beam_green(track, 2 * np.pi * f[None, :], x[:, None])
        return _dr_from_band_means(np.trapezoid(np.abs(g) ** 2, f, axis=1), x)

    t_m, t_2m = reference(200), reference(400)
    ref = t_2m + (t_2m - t_m) / 3
    ours, fine = (float(en15461_decay_rate(track, fc, points_per_band=p)) for p in (32, 256))
    assert abs(ours - ref) <= abs(t_m - t_2m) / 3 + abs(ours - fine) + 1e-7 * abs(ref), (ours, ref)


@functools.cache
def _gradient_630(track):
    return jax.grad(lambda t: en15461_decay_rate(t, np.array([630.0]), points_per_band=16)[0])(track)


@pytest.mark.slow  # the gradient of the Green's function compiles in about 13 s
@pytest.mark.parametrize("field", ["pad_stiffness", "rail_loss_factor"])
def test_gradient_against_finite_differences(table1, field):
    """d DR(630 Hz) / d field against central differences with relative step 1e-6; tolerance
    from the differences' truncation (|D(h) - D(2h)|, three times D(h)'s h^2 error) and their
    rounding (1e-12 relative noise of DR divided by the relative step)."""
    bands = np.array([630.0])
    value = lambda t: en15461_decay_rate(t, bands, points_per_band=16)[0]  # noqa: E731
    grad = float(getattr(_gradient_630(table1), field))
    v0 = float(getattr(table1, field))

    def central(h):
        up, down = (float(value(dataclasses.replace(table1, **{field: v0 + s * h}))) for s in (1, -1))
        return (up - down) / (2 * h)

    h = 1e-6 * v0
    d_h, d_2h = central(h), central(2 * h)
    dr = float(value(table1))
    tol = abs(d_h - d_2h) + 1e-12 * dr / h
    assert abs(grad - d_h) <= tol, (grad, d_h, tol)


@pytest.mark.slow
def test_jit_and_vmap_match_eager(table1):
    """Same numbers to the kernel's rounding (1e-11 relative at 2.5 kHz, docs/theory.md section 2:
    batched and single reductions round differently)."""
    bands = 1000.0
    eager = np.asarray(en15461_decay_rate(table1, bands))
    jitted = np.asarray(jax.jit(lambda t: en15461_decay_rate(t, bands))(table1))
    assert_close(jitted, eager, rtol=1e-11)
    tracks = [dataclasses.replace(table1, pad_stiffness=k) for k in (60e6, 250e6, 1000e6)]
    batched = np.asarray(jax.vmap(lambda t: en15461_decay_rate(t, bands))(rv.tracks.stack(tracks)))
    assert batched.shape == (3,)
    for row, t in zip(batched, tracks):
        assert_close(row, np.asarray(en15461_decay_rate(t, bands)), rtol=1e-11)


@pytest.mark.parametrize("bands", [0.0, -250.0, np.nan, np.inf, [250.0, 0.0], 14000.0, np.ones((2, 2)), [], "250"])
def test_bad_bands(table1, bands):
    with pytest.raises(ValueError, match="bands_hz"):
        en15461_decay_rate(table1, bands)


def test_bad_bands_traced(table1):
    """Above the validated range inside jit: stopped at run time, the message naming bands_hz."""
    top = float(rv.max_frequency(table1))
    with pytest.raises(Exception, match="bands_hz"):  # equinox's run-time error
        jax.block_until_ready(jax.jit(lambda b: en15461_decay_rate(table1, b, points_per_band=1))(np.array([top])))


@pytest.mark.parametrize("positions", [[0.0], [0.1, 0.2], [0.0, 0.5, 0.5], [0.0, np.nan], np.zeros((2, 2))])
def test_bad_positions(table1, positions):
    with pytest.raises(ValueError, match="positions"):
        en15461_decay_rate(table1, 1000.0, positions=positions)


def test_iso3095_csv_reads_with_the_min_decay_reader():
    """optimise/catalogue/iso3095_min_decay.csv through the reader of ``--min-decay``: ISO 3095:2013
    Figure 3, vertical limit (phonometry and an independent measurement script agree)."""
    import pathlib

    from optimise.inputs import read_min_decay

    path = pathlib.Path(__file__).resolve().parents[1] / "optimise" / "catalogue" / "iso3095_min_decay.csv"
    bands, minima = read_min_decay(str(path))
    assert_close(bands, [250, 315, 400, 500, 630, 800, 1000, 1250, 1600, 2000, 2500, 3150, 4000, 5000], rtol=0)
    assert_close(minima, [2, 2, 6, 6, 6, 2.19, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 0.8], rtol=0)

"""Moving harmonic loads with Doppler and the modulated contact force (issue 4) against
independent methods: dense spatial quadrature, Parseval through the closed-form transform,
a time-domain synthesis and its FFT, the averaged rail, and finite differences."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv
from railvib_jax import _modulation

L = 0.65
TABLE1 = rv.tracks.table1()
SOFT = dataclasses.replace(TABLE1, pad_stiffness=60e6)
WHEEL = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))


@pytest.mark.parametrize("f_hz", [0.0, 100.0, 500.0, 927.0])
@pytest.mark.parametrize("x0", [0.0, 0.3, 0.3 + 2 * L])
def test_green_energy_against_spatial_quadrature(f_hz, x0):
    """int |G|^2 dx (T14) against the trapezoid rule on |G|^2 from `receptance` over +-M bays.
    The omitted tails are below |G(M l)|^2 / (2 beta) (beta: decay in Np/m); the trapezoid
    error (kinks of G' at supports and the load: O(h^2)) is estimated by halving h; 1e-10
    relative allows for the rounding of G far out (mu^N as exp(N log mu), N up to 300)."""
    omega = 2 * np.pi * f_hz
    ours = float(rv.green_energy(TABLE1, x0, omega))
    beta = float(rv.decay_rate(TABLE1, omega)) * np.log(10) / 20
    span = 300 * L if f_hz > 800 else 80 * L

    def quad(n):
        x = np.linspace(x0 - span, x0 + span, n)
        return np.trapezoid(np.abs(np.asarray(rv.receptance(TABLE1, x, x0, omega))) ** 2, x)

    coarse, fine = quad(200_001), quad(400_001)
    edge = np.abs(np.asarray(rv.receptance(TABLE1, np.array([x0 - span, x0 + span]), x0, omega))) ** 2
    tail = edge.sum() / (2 * beta)
    assert abs(ours - fine) <= abs(fine - coarse) + tail + 1e-10 * ours


@pytest.mark.parametrize("track", [TABLE1, SOFT], ids=["stiff", "soft"])
def test_green_energy_parseval_through_transform(track):
    """int |G|^2 dx = (1/2 pi) int |G^(kappa)|^2 dkappa with the closed-form transform (T11):
    independent algebra (no bay Gram sums).  Trapezoid in kappa on +-60/m (the integrand falls
    like kappa^-8 beyond), step 3e-4/m resolving the narrowest peak (half-width = the decay
    rate, >= 0.01 Np/m here)."""
    omega = 2 * np.pi * 927.0
    k = np.linspace(-60.0, 60.0, 400_001)
    g = np.asarray(rv.receptance_transform(track, k, 0.5 * L, omega))
    numeric = np.trapezoid(np.abs(g) ** 2, k) / (2 * np.pi)
    assert_close(float(rv.green_energy(track, 0.5 * L, omega)), numeric, rtol=1e-8)


def test_energy_node_convergence():
    """The Gauss-Legendre rule of each bay interval: the default against 40 nodes up to 6 kHz."""
    for track in (TABLE1, SOFT):
        f = np.array([50.0, 927.0, 3000.0, 6000.0])
        a = np.asarray(rv.green_energy(track, 0.1, 2 * np.pi * f))
        b = np.asarray(rv.green_energy(track, 0.1, 2 * np.pi * f, n_nodes=40))
        assert_close(a, b, rtol=1e-13)


def _time_domain_spectrum(track, x0, f0, v, n=2048, df=2.0):
    """A moving force exp(-i w0 t) synthesised in the time domain: the impulse response
    h(x0|x, t) = (1/2 pi) int G_w(x0|x) exp(-i w t) dw by inverse FFT at every source position,
    superposed along the path x = x0 + v (t - T/2); then the FFT of y(t).  Uses `receptance`
    (G itself), not the transform."""
    dt = 1.0 / (n * df)
    tau = dt * np.arange(n)
    x = x0 + v * (tau - 0.5 * n * dt)
    omega = 2 * np.pi * df * np.fft.fftfreq(n, 1.0 / n)  # FFT ordering
    g = np.asarray(rv.receptance(track, x[:, None], x0, omega[None, :]))  # (source i, freq k)
    dw = 2 * np.pi * df
    h = np.fft.fft(g, axis=1) * dw / (2 * np.pi)  # h_i(t_j) = (1/2pi) sum_k G exp(-i w_k t_j) dw
    force = np.exp(-1j * 2 * np.pi * f0 * tau) * dt
    j = np.arange(n)
    lag = (j[None, :] - j[:, None]) % n  # t_j - tau_i on the periodic window
    y = np.sum(h[np.arange(n)[:, None], lag] * force[:, None], axis=0)
    spec = np.fft.ifft(y) * n * dt / (2 * np.pi)  # Y(w_k) = (1/2pi) int y exp(+i w t) dt
    return omega, spec


@pytest.mark.slow
def test_moving_force_spectrum_against_time_domain_synthesis():
    """Y(x0, w) = G^_w((w0 - w)/v; x0) / (2 pi v) (eq. 3) against the FFT of the time signal of
    a force of 300 Hz moving at 60 m/s, on 100-500 Hz.  Error model of the synthesis: the path
    covers +-15 m only (omitted: at most (|G(start)| + |G(end)|) / (2 pi v beta) per frequency,
    beta the decay [Np/m]) and sums source positions 2.9 cm apart (O(h^2), kinks of G at the
    supports: estimated by halving the step)."""
    v, f0, x0, df = 60.0, 300.0, 0.4, 2.0
    w_c, y_c = _time_domain_spectrum(TABLE1, x0, f0, v, n=1024, df=df)  # time step 1/2048 s
    w_f, y_f = _time_domain_spectrum(TABLE1, x0, f0, v, n=2048, df=df)  # 1/4096 s, same window
    keep_c = np.abs(w_c / (2 * np.pi) - f0) <= 200
    keep_f = np.abs(w_f / (2 * np.pi) - f0) <= 200
    w = w_f[keep_f]
    assert_close(w_c[keep_c], w, rtol=1e-12)
    # The synthesised force passes x = 0 at t0 = T/2 - x0/v, ours at t = 0: Y shifts by a phase.
    half = 0.5 / df
    ours = np.asarray(rv.moving_force_spectrum(TABLE1, x0, w, 2 * np.pi * f0, v))
    ours = ours * np.exp(1j * (w - 2 * np.pi * f0) * (half - x0 / v))
    scale = np.max(np.abs(ours))
    step = np.abs(y_f[keep_f] - y_c[keep_c])
    ends = np.abs(np.asarray(rv.receptance(TABLE1, np.array([x0 - v * half, x0 + v * half])[:, None], x0, w[None, :]))).sum(axis=0)
    beta = np.asarray(rv.decay_rate(TABLE1, w)) * np.log(10) / 20
    tail = ends / (2 * np.pi * v * beta)
    assert np.max(step) < 1e-2 * scale  # the synthesis is converging
    assert np.all(np.abs(ours - y_f[keep_f]) <= step + tail + 1e-6 * scale)


def _doppler_prediction(track, f0, v, sign):
    f = f0
    for _ in range(50):  # f = f0 / (1 + sign v / c_B(f)), fixed point (c_B varies slowly)
        f = f0 / (1 + sign * v / float(rv.bending_wave_speed(track, 2 * np.pi * f)))
    return f


@pytest.mark.parametrize("f0", [600.0, 1500.0])
def test_doppler_peak_positions(f0):
    """The two main peaks of |Y| for a moving harmonic force lie at f0 (1 +- v/c_B)^-1 with the
    phase speed of the free wave at the peak frequency.  Tolerance: the peak's half-width,
    v beta / (2 pi) with the decay beta [Np/m], plus the grid step."""
    v = 60.0
    track = SOFT
    f = np.arange(f0 - 120, f0 + 120, 0.01)
    y = np.abs(np.asarray(rv.moving_force_spectrum(track, 0.5 * L, 2 * np.pi * f, 2 * np.pi * f0, v)))
    for sign, side in ((+1, f < f0), (-1, f > f0)):
        predicted = _doppler_prediction(track, f0, v, sign)
        peak = f[side][np.argmax(y[side])]
        beta = float(rv.decay_rate(track, 2 * np.pi * peak)) * np.log(10) / 20
        assert abs(peak - predicted) <= v * beta / (2 * np.pi) + 0.01, (sign, peak, predicted)


def _exact_energy_kappa(track, b, f0, v, x0, k_span=200.0, n=200_001):
    """2 pi int |Y|^2 dw of eq. 23 by the trapezoid rule in kappa = (w0 - w)/v."""
    kappa = np.linspace(-k_span, k_span, n)
    w0 = 2 * np.pi * f0
    y = jax.jit(jax.vmap(lambda k: _modulation.spectrum_scalar(track, jnp.asarray(b), w0, v, x0, w0 - v * k)))(kappa)
    return 2 * np.pi * v * np.trapezoid(np.abs(np.asarray(y)) ** 2, kappa)


def test_parseval_moving_force_low_velocity():
    """Seed A2: 2 pi int |Y|^2 dw -> int |G_w0(x|x0)|^2 dx / v as v -> 0 (the difference is O(v):
    the Doppler-shifted frequencies see a different track; at 0.05 m/s it is below 1e-4 at
    300 Hz).  At 220 km/h near f_pp it is not: the low-velocity energy is then far too high."""
    x0 = 0.5 * L
    v = 0.05
    exact = _exact_energy_kappa(TABLE1, np.ones(1), 300.0, v, x0, k_span=60.0, n=120_001)
    limit = float(rv.green_energy(TABLE1, x0, 2 * np.pi * 300.0)) / v
    assert abs(exact / limit - 1) < 1e-4
    fast = _exact_energy_kappa(TABLE1, np.ones(1), 927.0, 220 / 3.6, x0, k_span=60.0, n=400_001)
    assert fast < 0.1 * float(rv.green_energy(TABLE1, x0, 2 * np.pi * 927.0)) / (220 / 3.6)


def test_parseval_modulated_low_velocity():
    """Eq. 23 integrated over frequency (kappa-trapezoid, step 2e-3/m, the peaks' half-width is
    the decay, 1.5 Np/m at 300 Hz) against the low-velocity energies at v = 0.05 m/s:
    * the exact limit (1/v) int |F0|^2 |G|^2 dx (`cross_terms=True`) to 1e-4 (O(v));
    * the seed's eq. 24 (no cross terms between harmonics) differs from it by the cross terms,
      which are computed here independently from the b_n and int |G|^2 exp(i (k_n - k_m) x).
    Truncation: n_max = 8 holds all but 1e-11 of the bay-mean |F0|^2 at 300 Hz."""
    v, f0, x0 = 0.05, 300.0, 0.5 * L
    w0 = 2 * np.pi * f0
    co = rv.contact_force_coefficients(TABLE1, WHEEL, w0, n_max=8)
    assert float(co.truncation[()]) < 1e-9
    b = np.asarray(co.b)
    exact = _exact_energy_kappa(TABLE1, b, f0, v, x0, k_span=120.0, n=120_001)
    cross = float(rv.passage_energy(TABLE1, WHEEL, x0, w0, v, cross_terms=True))
    seed = float(rv.passage_energy(TABLE1, WHEEL, x0, w0, v, n_max=8))
    assert abs(exact / cross - 1) < 1e-4
    # Cross terms: sum_{n != m} b_n conj(b_m) int |G|^2 e^{i (k_n - k_m) x} dx / v (spatial quadrature).
    x = np.linspace(x0 - 40 * L, x0 + 40 * L, 400_001)
    g2 = np.abs(np.asarray(rv.receptance(TABLE1, x, x0, w0))) ** 2
    n = np.arange(-8, 9)
    k = 2 * np.pi * n / L
    phase = np.exp(1j * (k[:, None, None] - k[None, :, None]) * x[None, None, :])
    m = np.trapezoid(g2[None, None, :] * phase, x, axis=-1)
    total = np.real(np.einsum("n,m,nm->", b, np.conj(b), m)) / v
    diag = np.real(np.sum(np.abs(b) ** 2 * np.diag(m))) / v
    assert_close(total, cross, rtol=1e-6)
    assert_close(diag, seed, rtol=1e-3)  # eq. 24 keeps w0 - W_n: O(v) from the v -> 0 diagonal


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


def test_contact_coefficients_parseval_and_reconstruction():
    """sum |b_n|^2 -> the bay mean of |F0|^2 (the reported truncation is this difference), and the
    Fourier series rebuilds F0(x) from `contact_force`; c, d likewise."""
    w = 2 * np.pi * 930.0
    co = rv.contact_force_coefficients(SOFT, WHEEL, w)
    b, c, d = (np.asarray(a) for a in (co.b, co.c, co.d))
    n_max = (b.size - 1) // 2
    assert float(co.truncation) < 3e-4
    assert_close(np.sum(np.abs(b) ** 2), float(co.force_mean_square), rtol=float(co.truncation) + 1e-12)
    x = np.linspace(0.0, L, 13)
    f0 = np.asarray(rv.contact_force(SOFT, WHEEL, x, w))
    series = np.exp(1j * 2 * np.pi * np.outer(x, np.arange(-n_max, n_max + 1)) / L) @ b
    assert np.max(np.abs(series - f0)) < 3 * np.sqrt(float(co.truncation) * float(co.force_mean_square))
    alpha_r = np.asarray(rv.point_receptance(SOFT, x, w))
    alpha_w = 1.0 / complex(WHEEL.wheel_dynamic_stiffness(w))
    assert_close(f0, 1.0 / (alpha_r + alpha_w + WHEEL.contact_compliance), rtol=1e-12)
    assert_close(d, alpha_w * b, rtol=1e-10)
    assert np.sum(np.abs(c) ** 2) <= float(co.rail_mean_square) * (1 + 1e-12)


def test_truncation_default_near_fpp():
    """The default harmonics and panels near f_pp, where b_n decays slowest (the measured table
    of DEFAULT_MODULATION_HARMONICS, checked on a coarser grid)."""
    f = np.arange(900.0, 1000.0, 1.0)
    for track, bound in ((TABLE1, 1e-6), (SOFT, 1e-5)):
        co = rv.contact_force_coefficients(track, WHEEL, 2 * np.pi * f)
        assert float(np.max(np.asarray(co.truncation))) < bound
        fine = rv.contact_force_coefficients(track, WHEEL, 2 * np.pi * f, n_panels=16)
        assert np.max(np.abs(np.asarray(co.b) - np.asarray(fine.b))) < 1e-9 * np.sqrt(np.max(np.asarray(fine.force_mean_square)))


def test_roughness_conversions(tmp_path):
    """Third-octave levels <-> spectral density: a table made from a power law returns its own
    levels (log-log interpolation is exact for a power law), the seed spectrum's 66 mm band
    holds the mean square of a 10 um sinusoid, and the CSV reader."""
    law = rv.roughness.seed_spectrum()
    assert abs(float(rv.roughness.third_octave_levels(law, np.array([0.066]))[0]) - 10 * np.log10(0.5 * 10.0**2)) < 1e-9
    lam = rv.roughness.third_octave_wavelengths(0.2, 0.01)
    levels = np.asarray(rv.roughness.third_octave_levels(law, lam))
    table = rv.roughness.ThirdOctaveSpectrum(lam, levels)
    assert_close(np.asarray(rv.roughness.third_octave_levels(table, lam[1:-1])), levels[1:-1], rtol=0, atol=1e-9)
    k = 2 * np.pi / 0.05
    ratio = float(table.psd(k)) / float(law.psd(k))
    assert abs(ratio / float(table.psd(2 * k)) * float(law.psd(2 * k)) - 1) < 1e-9  # same slope
    path = tmp_path / "rough.csv"
    path.write_text("wavelength_m,level_dB_re_1um\n" + "".join(f"{a},{b}\n" for a, b in zip(lam, levels)))
    read = rv.roughness.from_csv(path)
    assert_close(np.asarray(read.psd(k)), np.asarray(table.psd(k)), rtol=1e-12)
    with pytest.raises(ValueError, match="wavelength_m"):
        (tmp_path / "bad.csv").write_text("lambda,level\n0.1,3\n")
        rv.roughness.from_csv(tmp_path / "bad.csv")


def test_esd_and_contact_psd_definitions():
    """rail_esd = passage_energy(1) Phi(k0)/v and the contact PSDs = bay mean squares Phi/v."""
    law = rv.roughness.seed_spectrum()
    v, w = 40.0, 2 * np.pi * np.array([300.0, 900.0])
    esd = np.asarray(rv.rail_esd(TABLE1, WHEEL, law, 0.2, w, v))
    energy = np.asarray(rv.passage_energy(TABLE1, WHEEL, 0.2, w, v))
    density = np.asarray(law.psd(w / v)) / v
    assert_close(esd, energy * density, rtol=1e-12)
    psd = rv.contact_psd(TABLE1, WHEEL, law, w, v)
    co = rv.contact_force_coefficients(TABLE1, WHEEL, w)
    assert_close(np.asarray(psd.rail), np.asarray(co.rail_mean_square) * density, rtol=1e-12)
    assert_close(np.asarray(psd.force), np.asarray(co.force_mean_square) * density, rtol=1e-12)


def test_band_level_quadrature_and_gradient():
    """The band integral converges (default, 1 per Hz -> twice that) and its gradient with respect to
    pad stiffness and ballast damping (log-space) matches central differences, h = 1e-4:
    truncation O(h^2) ~ 1e-8 of the curvature scale."""
    law = rv.roughness.seed_spectrum()
    band = np.array([[800.0, 1100.0]])
    a = rv.band_levels(TABLE1, WHEEL, law, 0.5 * L, 220 / 3.6, band).rail_energy_db[0]
    b = rv.band_levels(TABLE1, WHEEL, law, 0.5 * L, 220 / 3.6, band, points_per_band=608).rail_energy_db[0]
    assert abs(float(a) - float(b)) < 0.01  # dB

    def level(logs):
        t = dataclasses.replace(TABLE1, pad_stiffness=jnp.exp(logs[0]), ballast_damping=jnp.exp(logs[1]))
        return _modulation._band_levels(t, WHEEL, law, 0.5 * L, 30.0, jnp.asarray([[300.0, 500.0]]), 8, 2, 16, 16).rail_energy_db[0]

    x = jnp.log(jnp.array([500e6, 60e3]))
    grad = np.asarray(jax.grad(level)(x))
    h = 1e-4
    fd = np.array([(level(x + h * e) - level(x - h * e)) / (2 * h) for e in np.eye(2)])
    assert np.all(np.isfinite(grad))
    assert_close(grad, fd, rtol=1e-5, atol=1e-6)


def test_critical_speed_growth():
    """A moving constant load's spectrum grows as v approaches the critical speed."""
    v_cr, f_cr = rv.critical_speed(TABLE1)
    assert 500 < v_cr < 2000 and f_cr > 0
    w = 2 * np.pi * np.linspace(1.0, 2500.0, 4000)
    peaks = [float(np.max(np.abs(np.asarray(rv.moving_force_spectrum(TABLE1, 0.0, w, 0.0, frac * v_cr)))) * frac * v_cr) for frac in (0.3, 0.6, 0.95)]
    assert peaks[0] < peaks[1] < peaks[2]


def test_modulation_bad_inputs():
    law = rv.roughness.seed_spectrum()
    with pytest.raises(ValueError, match="speed=-1"):
        rv.passage_energy(TABLE1, WHEEL, 0.0, 2 * np.pi * 900.0, -1.0)
    with pytest.raises(ValueError, match="n_max"):
        rv.contact_force_coefficients(TABLE1, WHEEL, 100.0, n_max=-1)
    with pytest.raises(ValueError, match="valid range"):
        rv.passage_energy(TABLE1, WHEEL, 0.0, 2 * np.pi * 13000.0, 60.0)
    with pytest.raises(ValueError, match="wavenumbers"):
        table = rv.roughness.ThirdOctaveSpectrum(np.array([0.1, 0.05]), np.array([0.0, 0.0]))
        rv.rail_esd(TABLE1, WHEEL, table, 0.0, 2 * np.pi * 900.0, 10.0)
    with pytest.raises(ValueError, match="omega0"):
        rv.rail_esd(TABLE1, WHEEL, law, 0.0, 0.0, 10.0)
    with pytest.raises(ValueError, match="every band"):
        rv.band_levels(TABLE1, WHEEL, law, 0.0, 10.0, np.array([[100.0, 50.0]]))
    with pytest.raises(ValueError, match="level"):
        rv.roughness.PowerLaw(level=-1.0, reference_wavenumber=1.0)


def test_tabulated_wheel_receptance():
    """A measured (tabulated) radial receptance drives the modulation like the model it samples:
    a table of the rigid wheel's -1/(M w^2) every 10 Hz (the Hermite interpolation of D = -M w^2
    is exact for a quadratic in the interior) gives the same b_n and ESD."""
    f = np.arange(10.0, 3010.0, 10.0)
    w = 2 * np.pi * f
    table = rv.vehicles.tabulated(f, -1.0 / (600.0 * w**2) + 0j, 100e3, float(rv.vehicles.hertz_contact_stiffness(100e3)))
    w0 = 2 * np.pi * np.array([455.0, 931.0])
    a = rv.contact_force_coefficients(TABLE1, WHEEL, w0)
    b = rv.contact_force_coefficients(TABLE1, table, w0)
    assert_close(np.asarray(b.b), np.asarray(a.b), rtol=1e-9, atol=1e-9 * float(np.max(np.abs(np.asarray(a.b)))))
    law = rv.roughness.seed_spectrum()
    assert_close(np.asarray(rv.rail_esd(TABLE1, table, law, 0.1, w0, 30.0)), np.asarray(rv.rail_esd(TABLE1, WHEEL, law, 0.1, w0, 30.0)), rtol=1e-8)
    with pytest.raises(ValueError, match="tabulated range"):
        rv.contact_force_coefficients(TABLE1, table, 2 * np.pi * 3500.0)

"""Track-design quantities (railvib_jax._design) against independent methods.

* ``static_deflection`` (a lattice sum over exact beam elements): the finite-support static
  solve of tests/references/direct.py (cubic static Green's function, 401 supports, equilibrium
  conditions), with the support stiffness from the finite-element sleeper, scanned over the
  whole bay: this checks both the value and the claim that the maximum lies above a support or
  at mid-span; and the Floquet-wave static receptance of the library.
* ``rolling_noise_proxy``: its definition with EN 15461 decay rates evaluated independently (a
  dense trapezoid of the receptance at the standard's positions); ``decay_rate`` (the Floquet
  wave) against the finite-support dynamic solve (the transfer ratio ``|G(x0 + n2 l|x0) /
  G(x0 + n1 l|x0)|`` far from the load, where only the least-decaying wave is left).
* Gradients against central finite differences, under ``grad``, ``jacfwd`` and ``vmap``.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import EN15461_FIGURE2_SPANS, assert_close
from references import direct as ref

import railvib_jax as rv
from railvib_jax._design import NOISE_BANDS_HZ

BEAM_TRACKS = {
    "table1": rv.tracks.table1(),
    "soft pads": rv.tracks.table1(pad_stiffness=60e6),
    "soft ballast, 0.5 m": rv.tracks.table1(ballast_stiffness=20e6, sleeper_spacing=0.5),
    "stiff, UIC 60": rv.tracks.uic60(pad_stiffness=1e9, ballast_stiffness=150e6),
}


def _support_receptance_fe(track, omega):
    """Pad (hysteretic and viscous) in series with the FE sleeper on its bed [m/N]."""
    pad = track.pad_stiffness * (1 - 1j * track.pad_loss_factor * np.sign(omega)) - 1j * omega * track.pad_damping
    return 1.0 / pad + ref.fe_sleeper_receptance(track, omega)


@pytest.mark.parametrize("name", list(BEAM_TRACKS))
def test_static_deflection_against_finite_support_scan(name):
    track = BEAM_TRACKS[name]
    l = track.sleeper_spacing
    x = np.linspace(0.0, l, 41)  # the whole bay, both ends included
    alpha = _support_receptance_fe(track, 0.0).real
    g = np.diag(ref.finite_support_green(track, alpha, 0.0, x, x)).real  # G_0(x|x) [m/N]
    load = 100e3
    # Recipe: 401 supports at j l, load and response in the central bay; 41 points per bay.
    assert_close(rv.static_deflection(track, load), load * g.max(), rtol=2e-6)
    assert np.argmax(g) in (0, 20, 40)  # the maximum is above a support or at mid-span
    # A second method: the Floquet-wave static point receptance (railvib_jax._green).
    floquet = rv.point_receptance(track, np.array([0.0, 0.5 * l]), 0.0).real
    assert_close(rv.static_deflection(track, load), load * floquet.max(), rtol=1e-13)


def test_static_deflection_is_linear_in_the_load_and_broadcasts():
    t = rv.tracks.table1()
    loads = np.array([25e3, 100e3, 250e3])
    w = rv.static_deflection(t, loads)
    assert w.shape == (3,)
    assert_close(w, loads / 100e3 * float(rv.static_deflection(t, 100e3)), rtol=1e-14)


def _finite_support_decay_rate(track, f_hz, n1=6, n2=16):
    """Decay rate [dB/m] from the finite-support solve: the transfer ratio between bays n1, n2."""
    omega = 2 * np.pi * f_hz
    alpha = _support_receptance_fe(track, omega)
    l = track.sleeper_spacing
    x0 = 0.3 * l
    g = ref.finite_support_green(track, alpha, omega, np.array([x0 + n1 * l, x0 + n2 * l]), x0)
    return -20.0 * np.log10(abs(g[1] / g[0])) / ((n2 - n1) * l)


@pytest.mark.parametrize("name", ["table1", "soft pads"])
def test_floquet_decay_rate_against_finite_support_decay(name):
    """``decay_rate`` (the least-decaying Floquet wave) against the finite-support transfer ratio
    far from the load, where only that wave is left: compared as the mean radiating length over
    the noise bands (the form the proxy used before it took EN 15461 rates)."""
    track = BEAM_TRACKS[name]
    decay = np.array([_finite_support_decay_rate(track, f) for f in NOISE_BANDS_HZ])
    assert np.all(decay > 0)
    floquet = np.asarray(rv.decay_rate(track, 2 * np.pi * NOISE_BANDS_HZ))
    assert 10 * np.log10(np.mean(1.0 / floquet)) == pytest.approx(10 * np.log10(np.mean(1.0 / decay)), abs=5e-3)


def _en15461_by_trapezoid(track, fc, m=4000):
    """EN 15461 (clause 7, Formula 1, A.2 weights) with the band means of |G(l/2 + x_n | l/2)|^2
    by a trapezoid of m intervals of ``receptance`` over f_c 2^(-+1/6) (0.06 Hz at 1 kHz: the
    pinned-pinned peak is 1.9 Hz wide on Table 1)."""
    l = float(track.sleeper_spacing)
    x = EN15461_FIGURE2_SPANS * l
    f = np.linspace(fc * 2 ** (-1 / 6), fc * 2 ** (1 / 6), m + 1)
    g = np.asarray(rv.receptance(track, l / 2 + x[:, None], np.full((1, 1), l / 2), 2 * np.pi * f[None, :]))
    mean = np.trapezoid(np.abs(g) ** 2, f, axis=1)
    w = np.empty_like(x)
    w[0], w[1:-1], w[-1] = 0.5 * (x[1] - x[0]), 0.5 * (x[2:] - x[:-2]), x[-1] - x[-2]
    return 10 / np.log(10) / np.sum(mean / mean[0] * w)


@pytest.mark.parametrize("name", ["table1", "soft pads"])
@pytest.mark.slow
def test_rolling_noise_proxy_against_a_dense_en15461_evaluation(name):
    """The proxy's definition with EN 15461 decay rates computed independently (dense trapezoid of
    the receptance, the standard's sum written out); 5e-3 dB covers the trapezoid's O(h^2)
    error and the proxy's 8-point band rule (at most 2e-3 dB against 256 points)."""
    track = BEAM_TRACKS[name]
    decay = np.array([_en15461_by_trapezoid(track, f) for f in NOISE_BANDS_HZ])
    assert np.all(decay > 0)
    expected = 10 * np.log10(np.mean(1.0 / decay))
    assert float(rv.rolling_noise_proxy(track)) == pytest.approx(expected, abs=5e-3)


@pytest.mark.slow
def test_softer_pads_raise_the_noise_proxy():
    """Softer pads decouple the rail from the sleepers: lower decay rate, more rail noise."""
    levels = [float(rv.rolling_noise_proxy(rv.tracks.table1(pad_stiffness=k))) for k in (1e9, 500e6, 120e6, 60e6)]
    assert levels == sorted(levels)
    assert levels[-1] - levels[0] > 3.0


FD_FIELDS = ("pad_stiffness", "ballast_stiffness", "sleeper_spacing", "rail_second_moment")
FUNCTIONS = {
    "static_deflection": lambda tr: rv.static_deflection(tr, 100e3),
    "rolling_noise_proxy": rv.rolling_noise_proxy,
}


def _fd(fn, track, field, h=1e-5):
    v = float(getattr(track, field))
    up, down = (fn(dataclasses.replace(track, **{field: v * (1 + s * h)})) for s in (1, -1))
    return (float(up) - float(down)) / (2 * h * v)


@pytest.mark.slow
@pytest.mark.parametrize("function", list(FUNCTIONS))
def test_vmap_grad_against_finite_differences(function):
    """One compiled jit(vmap(value_and_grad)) over two stacked tracks: values as one at a time,
    gradients as central finite differences of the eager function."""
    fn = FUNCTIONS[function]
    tracks = [rv.tracks.table1(pad_stiffness=k) for k in (60e6, 500e6)]
    values, grads = jax.jit(jax.vmap(jax.value_and_grad(fn)))(rv.tracks.stack(tracks))
    assert_close(values, [float(fn(t)) for t in tracks], rtol=1e-12)
    for i, t in enumerate(tracks):
        for field in FD_FIELDS:
            assert float(getattr(grads, field)[i]) == pytest.approx(_fd(fn, t, field), rel=2e-5), field


@pytest.mark.slow
@pytest.mark.parametrize("function", list(FUNCTIONS))
def test_forward_mode_matches_reverse_mode(function):
    fn, t = FUNCTIONS[function], rv.tracks.table1()
    g, jf = jax.grad(fn)(t), jax.jacfwd(fn)(t)
    for field in FD_FIELDS:
        assert float(getattr(jf, field)) == pytest.approx(float(getattr(g, field)), rel=1e-10), field


def test_static_deflection_gradient_in_the_load():
    t = rv.tracks.table1()
    d_load = jax.grad(lambda p: rv.static_deflection(t, p))(100e3)
    assert float(d_load) == pytest.approx(float(rv.static_deflection(t, 1.0)), rel=1e-12)


def test_bad_input():
    t = rv.tracks.table1()
    with pytest.raises(ValueError, match=r"static_deflection: load=-1 N is outside"):
        rv.static_deflection(t, -1.0)
    with pytest.raises(ValueError, match="static_deflection"):
        rv.static_deflection(t, jnp.asarray(1e5, dtype=jnp.float32))
    with pytest.raises(TypeError, match="static_deflection: track must be a railvib_jax.Track"):
        rv.static_deflection({"pad_stiffness": 1e8}, 1e5)
    with pytest.raises(ValueError, match="rolling_noise_proxy: track has array fields.*jax.vmap"):
        rv.rolling_noise_proxy(rv.tracks.stack([t, t]))
    # A rail so flexible that the validated range ends below the top noise band (2000 Hz).
    thin = rv.tracks.table1(rail_second_moment=3e-7)
    assert float(rv.max_frequency(thin)) < 2000.0
    with pytest.raises(ValueError, match="rolling_noise_proxy: omega.*above the validated range"):
        rv.rolling_noise_proxy(thin)

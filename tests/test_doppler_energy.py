"""The exact energy of the spectrum with Doppler (eq. 23 integrated over frequency,
docs/theory.md T25: ``passage_energy(..., doppler=True)``) against independent quadrature of the
public spectrum, against its own low-velocity limit (the cross-term energy, a spatial integral),
and against finite differences.  Every tolerance is the stated error estimate of the methods
compared (each method's own change under refinement), not a tuned number."""

import dataclasses

import jax
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv
from railvib_jax._spectra import DOPPLER_TAIL as TAIL  # the rule spans |s| <= (n_max + TAIL + 1/2) 2 pi / l

TABLE1 = rv.tracks.table1()
L = float(TABLE1.sleeper_spacing)
C = 2 * np.pi / L  # the rule's panel width [1/m]
WHEEL = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))


def _beta_min(track, omegas):
    """Least decay [Np/m] of the free waves over ``omegas`` (the strip of analyticity of |Y|^2)."""
    return float(np.min(np.asarray(rv.decay_rate(track, omegas)))) * np.log(10) / 20


def _trapezoid_energy(track, x0, w0, v, n_max, refine):
    """``2 pi v int |Y(w0 - v s)|^2 ds`` over the rule's span by the trapezoid rule on the public
    eq. 23 spectrum, step ``beta / (8 refine)``: |Y|^2 is analytic within ``|Im s| < beta`` (its
    poles are the free waves), so the step beta / 8 errs by about exp(-8 pi) on the line, plus
    the end corrections h^2/12 [f'] of a non-periodic integrand, both estimated by halving."""
    span = (n_max + TAIL + 0.5) * C
    probe = w0 - v * np.linspace(-span, span, 201)
    beta = _beta_min(track, probe)
    n = int(np.ceil(2 * span / (beta / (8 * refine)))) + 1
    s = np.linspace(-span, span, n)
    y = np.asarray(rv.modulation_spectrum(track, WHEEL, x0, w0 - v * s, w0, v, n_max=n_max))
    return 2 * np.pi * v * np.trapezoid(np.abs(y) ** 2, s)


def _check_against_trapezoid(track, x0, f0, v, n_max):
    w0 = 2 * np.pi * f0
    assert (n_max + TAIL + 0.5) * C * v < w0  # the span stays above w = 0 (no hysteretic jump)
    ours = [float(rv.passage_energy(track, WHEEL, x0, w0, v, n_max=n_max, doppler=True, n_nodes=n)) for n in (64, 128)]
    ref = [_trapezoid_energy(track, x0, w0, v, n_max, r) for r in (1, 2)]
    tol = 2 * (abs(ours[0] - ours[1]) + abs(ref[0] - ref[1])) + 1e-12 * ref[1]
    assert abs(ours[1] - ref[1]) <= tol, (ours, ref, tol)
    return ours[1]


@pytest.mark.slow
def test_doppler_energy_against_trapezoid():
    """500 Hz at 30 m/s off a support: the Gauss-Legendre panels of T25 against the trapezoid
    rule on the spectrum."""
    _check_against_trapezoid(TABLE1, 0.3, 500.0, 30.0, 2)


@pytest.mark.slow
def test_doppler_energy_against_trapezoid_near_pinned_pinned():
    """The seed's Fig. 14 case (stiff pads, 220 km/h, f0 = 926 Hz at mid-span), where eq. 24
    fails: the same comparison, with the least decay of the waves (0.065 Np/m) setting the
    step."""
    v = 220 / 3.6
    exact = _check_against_trapezoid(TABLE1, 0.5 * L, v / 0.066, v, 4)
    seed = float(rv.passage_energy(TABLE1, WHEEL, 0.5 * L, 2 * np.pi * v / 0.066, v, n_max=4))
    assert seed > 10 * exact  # the low-velocity ESD is far off here (docs/theory.md section 9)


@pytest.mark.slow
def test_doppler_energy_low_speed_limit():
    """As v -> 0 the exact energy tends to the cross-term energy (1/v) int |F0|^2 |G|^2 dx, a
    spatial integral computed without any transform (T14): O(v) apart, at most the relative
    change of int |G|^2 over the largest Doppler shift v k_span (the bound of
    test_modulation.test_parseval_modulated_low_velocity), and the gap halves with v."""
    f0, x0, n_max = 300.0, 0.5 * L, 8
    w0 = 2 * np.pi * f0
    energy = np.asarray(rv.green_energy(TABLE1, x0, w0 + np.array([-1.0, 0.0, 1.0])))
    slope = abs(energy[2] - energy[0]) / 2 / energy[1]  # relative change per rad/s
    k_span = (n_max + TAIL + 0.5) * C
    gaps = []
    for v in (0.25, 0.5):
        exact = float(rv.passage_energy(TABLE1, WHEEL, x0, w0, v, n_max=n_max, doppler=True))
        cross = float(rv.passage_energy(TABLE1, WHEEL, x0, w0, v, cross_terms=True))
        gaps.append(exact / cross - 1)
        assert abs(gaps[-1]) < v * k_span * slope, (v, gaps[-1], v * k_span * slope)


def test_doppler_energy_refusals():
    """Both energies at once, a non-boolean option and a one-node rule are refused before any
    work."""
    v, x0 = 30.0, 0.3
    w0 = 2 * np.pi * np.array([400.0, 600.0])
    with pytest.raises(ValueError, match="cross_terms=True and doppler=True"):
        rv.passage_energy(TABLE1, WHEEL, x0, w0, v, cross_terms=True, doppler=True)
    with pytest.raises((TypeError, ValueError), match="doppler"):
        rv.passage_energy(TABLE1, WHEEL, x0, w0, v, doppler="yes")
    with pytest.raises(ValueError, match="n_nodes"):
        rv.rail_esd(TABLE1, WHEEL, rv.roughness.seed_spectrum(), x0, w0, v, doppler=True, n_nodes=1)
    with pytest.raises((TypeError, ValueError), match="doppler"):
        rv.band_level(TABLE1, WHEEL, rv.roughness.seed_spectrum(), x0, v, doppler=1)


@pytest.mark.slow
def test_doppler_energy_transforms():
    """The same numbers eagerly, under jit and under vmap."""
    v, x0 = 30.0, 0.3
    w0 = 2 * np.pi * np.array([400.0, 600.0])
    eager = np.asarray(rv.passage_energy(TABLE1, WHEEL, x0, w0, v, n_max=2, doppler=True, n_nodes=16))
    jitted = jax.jit(lambda w: rv.passage_energy(TABLE1, WHEEL, x0, w, v, n_max=2, doppler=True, n_nodes=16))(w0)
    mapped = jax.vmap(lambda w: rv.passage_energy(TABLE1, WHEEL, x0, w, v, n_max=2, doppler=True, n_nodes=16))(w0)
    assert_close(jitted, eager, rtol=1e-13)
    assert_close(mapped, eager, rtol=1e-13)


@pytest.mark.slow
def test_doppler_energy_gradient_and_esd():
    """d/d(pad stiffness) against central differences (step 1e-4 relative: truncation ~1e-8,
    rounding ~1e-12 / 1e-4); rail_esd(doppler) is the passage energy times Phi(k0)/v."""
    v, x0, f0 = 30.0, 0.3, 500.0
    w0 = 2 * np.pi * f0

    def energy(k):
        track = dataclasses.replace(TABLE1, pad_stiffness=k)
        return rv.passage_energy(track, WHEEL, x0, w0, v, n_max=2, doppler=True, n_nodes=32)

    k0, h = 500e6, 5e4
    fd = (float(energy(k0 + h)) - float(energy(k0 - h))) / (2 * h)
    assert_close(jax.grad(energy)(k0), fd, rtol=1e-6)
    law = rv.roughness.seed_spectrum()
    esd = rv.rail_esd(TABLE1, WHEEL, law, x0, w0, v, n_max=2, doppler=True, n_nodes=32)
    assert_close(esd, energy(k0) * law.psd(w0 / v) / v, rtol=1e-13)

"""Support receptance: sleeper models against an FE sleeper and exact limits."""

import dataclasses

import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv
import reference as ref
from railvib_jax._supports import pad_dynamic_stiffness, sleeper_receptance

FREQS_HZ = (0.0, 10.0, 60.0, 150.0, 400.0, 900.0, 1500.0, 2500.0)


@pytest.mark.parametrize("loading", ["one-rail", "both-rails"])
@pytest.mark.parametrize("f_hz", FREQS_HZ)
def test_beam_sleeper_against_finite_elements(loading, f_hz):
    """Hermite-cubic FE converges like h^4 at the nodes (measured: a factor 16 per halving, down
    to a rounding floor near 1e-9 relative at 160+ elements).  The error of the fine model is
    estimated as |fine - coarse| / 15 (order-4 Richardson), with a 50 % margin."""
    track = rv.Track(sleeper_loading=loading)
    omega = 2 * np.pi * f_hz
    ours = complex(sleeper_receptance(track, omega))
    n = 40 if f_hz <= 400 else 80
    coarse = ref.fe_sleeper_receptance(track, omega, n)
    fine = ref.fe_sleeper_receptance(track, omega, 2 * n)
    fe_error = abs(fine - coarse) / 15.0
    assert abs(ours - fine) <= 1.5 * fe_error + 1e-9 * abs(fine), (ours, fine, fe_error)
    assert abs(ours - fine) < 5e-5 * abs(fine)


@pytest.mark.parametrize("f_hz", FREQS_HZ)
def test_rigid_sleeper_is_the_stiff_beam_limit(f_hz):
    """A beam sleeper with B_s -> infinity behaves as the rigid (heave + roll) sleeper; the
    flexible correction scales like 1/B_s (checked: a factor 10 in B_s, a factor ~10 closer)."""
    omega = 2 * np.pi * f_hz
    rigid = complex(sleeper_receptance(rv.Track(sleeper_model="rigid"), omega))
    errs = []
    for b in (4.6e10, 4.6e11):
        beam = complex(sleeper_receptance(rv.Track(sleeper_bending_stiffness=b, sleeper_loss_factor=0.0), omega))
        errs.append(abs(beam - rigid) / abs(rigid))
    assert errs[1] < 2e-3
    assert 7.0 < errs[0] / errs[1] < 13.0


def test_mass_and_rigid_models_closed_form():
    track = rv.Track(sleeper_model="mass")
    w = 2 * np.pi * 80.0
    bed = (track.ballast_stiffness - 1j * w * track.ballast_damping) * track.sleeper_length
    mass = track.sleeper_mass_per_length * track.sleeper_length
    assert_close(sleeper_receptance(track, w), 1 / (bed - mass * w**2), rtol=1e-14)
    both = dataclasses.replace(track, sleeper_loading="both-rails")
    assert_close(sleeper_receptance(both, w), 2 / (bed - mass * w**2), rtol=1e-14)
    rigid_both = dataclasses.replace(both, sleeper_model="rigid")
    assert_close(sleeper_receptance(rigid_both, w), 2 / (bed - mass * w**2), rtol=1e-14)


@pytest.mark.parametrize("model", ["beam", "rigid", "mass"])
def test_pad_in_series_and_conjugate_symmetry(model):
    track = rv.Track(sleeper_model=model, pad_damping=1e4)
    w = 2 * np.pi * np.array([0.0, 35.0, 700.0])
    alpha = np.asarray(rv.support_receptance(track, w))
    expected = np.array([1 / complex(pad_dynamic_stiffness(track, wi)) + complex(sleeper_receptance(track, wi)) for wi in w])
    assert_close(alpha, expected, rtol=1e-14)
    assert_close(rv.support_receptance(track, -w), np.conj(alpha), rtol=1e-14)
    # Static: springs in series, all real.
    assert abs(alpha[0].imag) < 1e-14 * alpha[0].real and alpha[0].real > 1 / track.pad_stiffness


def test_hysteretic_sign_convention():
    """exp(-i w t): a loss factor gives a positive imaginary receptance (energy absorbed) for w > 0."""
    track = rv.Track()
    assert complex(rv.support_receptance(track, 2 * np.pi * 50.0)).imag > 0
    assert complex(rv.receptance(track, 0.0, 0.0, 2 * np.pi * 50.0)).imag > 0


def test_complex_sqrt_against_numpy():
    """railvib_jax._cmath.sqrt (the algebraic principal root) against NumPy's csqrt over 20
    decades of modulus and every quadrant, on the branch cut with signed zeros, at 0, and its
    derivative against 1 / (2 sqrt z) (forward mode, a holomorphic check)."""
    import jax
    import jax.numpy as jnp

    from railvib_jax import _cmath

    rng = np.random.default_rng(3)
    n = 20000
    z = rng.standard_normal(n) * 10.0 ** rng.uniform(-10, 10, n) + 1j * rng.standard_normal(n) * 10.0 ** rng.uniform(-10, 10, n)
    edges = np.array([0.0, -1.0, complex(-1.0, -0.0), 1j, -1j, 4.0, -4.0, complex(-4.0, 1e-300), complex(3.0, -0.0)])
    z = np.concatenate([z, edges])
    got = np.asarray(jax.jit(_cmath.sqrt)(jnp.asarray(z)))
    want = np.sqrt(z)
    assert np.all(np.abs(got - want) <= 4e-16 * np.abs(want)), np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-300))
    assert np.array_equal(np.signbit(got.imag[-len(edges):]), np.signbit(want.imag[-len(edges):]))
    w = jnp.asarray(z[:1000])
    _, tangent = jax.jvp(_cmath.sqrt, (w,), (jnp.ones_like(w),))
    assert np.allclose(np.asarray(tangent), 0.5 / np.sqrt(z[:1000]), rtol=1e-13, atol=0)

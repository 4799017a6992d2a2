"""Support receptance: sleeper models against an FE sleeper and exact limits."""

import dataclasses

import numpy as np
import pytest
from conftest import assert_close
from references import direct as ref

import railvib_jax as rv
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
    expected = np.array(
        [1 / complex(pad_dynamic_stiffness(track, wi)) + complex(sleeper_receptance(track, wi)) for wi in w]
    )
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
    z = rng.standard_normal(n) * 10.0 ** rng.uniform(-10, 10, n) + 1j * rng.standard_normal(n) * 10.0 ** rng.uniform(
        -10, 10, n
    )
    edges = np.array([0.0, -1.0, complex(-1.0, -0.0), 1j, -1j, 4.0, -4.0, complex(-4.0, 1e-300), complex(3.0, -0.0)])
    z = np.concatenate([z, edges])
    got = np.asarray(jax.jit(_cmath.sqrt)(jnp.asarray(z)))
    want = np.sqrt(z)
    assert np.all(np.abs(got - want) <= 4e-16 * np.abs(want)), np.max(
        np.abs(got - want) / np.maximum(np.abs(want), 1e-300)
    )
    assert np.array_equal(np.signbit(got.imag[-len(edges) :]), np.signbit(want.imag[-len(edges) :]))
    w = jnp.asarray(z[:1000])
    _, tangent = jax.jvp(_cmath.sqrt, (w,), (jnp.ones_like(w),))
    assert np.allclose(np.asarray(tangent), 0.5 / np.sqrt(z[:1000]), rtol=1e-13, atol=0)


def test_complex_sqrt_derivative_against_differences_of_the_formula():
    """The derivative rule of railvib_jax._cmath.sqrt against central differences of the formula
    itself (not of the rule) along the real and the imaginary axis, in forward and reverse mode,
    away from the branch cut (|arg z| <= 3) over 12 decades of modulus.  Step ``h = 1e-5 |z|``:
    the difference's truncation error is about ``h^2 |f^(3)| / 6``, 2e-11 of ``|f'|``, and its
    rounding ``eps |f| / h``, 2e-11 of ``|f'|``; bound 1e-9 of ``|f'| = 1 / (2 |z|^(1/2))``."""
    import jax
    import jax.numpy as jnp

    from railvib_jax import _cmath

    rng = np.random.default_rng(7)
    n = 400
    z = 10.0 ** rng.uniform(-6, 6, n) * np.exp(1j * rng.uniform(-3.0, 3.0, n))
    h = 1e-5 * np.abs(z)
    scale = 0.5 / np.sqrt(np.abs(z))
    root = jax.jit(_cmath.sqrt)

    def difference(direction, part=lambda a: a):
        step = h * direction
        return (part(np.asarray(root(jnp.asarray(z + step)))) - part(np.asarray(root(jnp.asarray(z - step))))) / (2 * h)

    for direction in (1.0, 1j):
        _, tangent = jax.jvp(_cmath.sqrt, (jnp.asarray(z),), (jnp.asarray(np.full(n, direction, dtype=complex)),))
        error = np.abs(np.asarray(tangent) - difference(direction)) / scale
        assert np.all(error <= 1e-9), np.max(error)
    # Reverse mode: the real and imaginary parts' gradients with respect to Re z and Im z.
    x, y = jnp.asarray(z.real), jnp.asarray(z.imag)
    for part, traced_part in ((np.real, jnp.real), (np.imag, jnp.imag)):
        one = lambda a, b, f=traced_part: f(_cmath.sqrt(jax.lax.complex(a, b)))  # noqa: E731
        gx, gy = jax.vmap(jax.grad(one, argnums=(0, 1)))(x, y)
        for g, direction in ((gx, 1.0), (gy, 1j)):
            error = np.abs(np.asarray(g) - difference(direction, part)) / scale
            assert np.all(error <= 1e-9), np.max(error)


#: Tracks for the static form: every test track, the rail seat at the sleeper's end and at its
#: centre, a short sleeper on a soft bed (beta L = 0.3: nearly rigid, the free waves cancel
#: most of the direct term), a long one on a stiff bed (beta L = 75: the ends' waves vanish at
#: the seat), both rails with the seat left of the centre, and a USP with subgrade compliance.
def _static_tracks():
    from conftest import all_test_tracks

    out = dict(all_test_tracks())
    out.update(
        {
            "seat at the end": rv.tracks.table1(rail_seat=1.25),
            "both rails, seat at the centre": rv.Track(sleeper_loading="both-rails", rail_seat=0.0),
            "both rails, seat left": rv.Track(sleeper_loading="both-rails", rail_seat=-0.3),
            "short sleeper, soft bed": rv.tracks.table1(sleeper_length=0.5, rail_seat=0.2, ballast_stiffness=1e5),
            "long sleeper, stiff bed": rv.tracks.table1(sleeper_length=50.0, ballast_stiffness=1e12),
            "usp and subgrade": rv.tracks.table1(
                usp_compliance=2e-8, subgrade_compliance=1e-8, ballast_mass_per_length=500.0
            ),
        }
    )
    return out


@pytest.mark.slow
def test_static_support_receptance_is_the_general_form_at_rest():
    """The static form (real, the beam sleeper's waves 0 and 1 conjugate at omega = 0) against
    the general complex form at omega = 0, value and gradient w.r.t. every float field.  The
    same algebra in two orders of operations: both round at a few eps of the terms, which the
    near-rigid short sleeper (beta L = 0.3) amplifies by its cancellation (measured 4e-14):
    1e-12."""
    import jax

    from railvib_jax._supports import static_support_receptance, support_receptance_scalar

    static = jax.jit(jax.value_and_grad(static_support_receptance))
    general = jax.jit(jax.value_and_grad(lambda t: support_receptance_scalar(t, 0.0).real))
    for name, track in _static_tracks().items():
        (v_s, g_s), (v_g, g_g) = static(track), general(track)
        assert abs(float(v_s) - float(v_g)) <= 1e-12 * abs(float(v_g)), name
        for field in rv.tracks.FLOAT_FIELDS:
            a, b = float(getattr(g_s, field)), float(getattr(g_g, field))
            # alpha / |field|: a derivative of relative sensitivity one.  Rounding errs at a
            # few eps of that scale however small the derivative (the short sleeper's d/dB is
            # 1e-6 of it, a cancellation: measured 3e-14 of the scale).
            scale = abs(float(v_g)) / max(abs(float(getattr(track, field))), 1e-30)
            assert abs(a - b) <= 1e-10 * abs(b) + 1e-12 * scale, (name, field, a, b)


@pytest.mark.parametrize("loading", ["one-rail", "both-rails"])
def test_static_support_receptance_against_finite_elements(loading):
    """The static form against the Hermite FE sleeper at omega = 0 (the error estimate of
    test_beam_sleeper_against_finite_elements; the FE bed is the ballast alone), less the pad:
    an independent check of the closed form."""
    from railvib_jax._supports import static_support_receptance

    track = rv.Track(sleeper_loading=loading)
    ours = float(static_support_receptance(track)) - track.pad_dynamic_ratio / track.pad_stiffness
    coarse, fine = (ref.fe_sleeper_receptance(track, 0.0, n) for n in (40, 80))
    fe_error = abs(fine - coarse) / 15.0
    assert abs(ours - fine) <= 1.5 * fe_error + 1e-9 * abs(fine), (ours, fine, fe_error)

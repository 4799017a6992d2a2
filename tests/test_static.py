"""The static lattice (railvib_jax._static, docs/theory.md T26) against independent methods:
the Floquet closed form (T10a, T10b) and the Green's function at omega = 0, exact integrals of
the Hermite shape functions, and adaptive quadrature of the cosine moments."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ZERO_FIELD_SCALES, all_test_tracks, assert_close
from scipy import integrate

import railvib_jax as rv
from railvib_jax import _static
from railvib_jax.tracks import FLOAT_FIELDS

EULER_TRACKS = {k: t for k, t in all_test_tracks().items() if t.rail_model == "euler"}

#: Error model: the trapezoidal theta rule converges like exp(-256 beta l) (below 1e-40 for
#: these tracks), and the Floquet closed form at omega = 0 rounds at a few eps of a_0 (T10b
#: with lam = 0 has no exponential growth).  1e-12 of |a_0| leaves two orders for rounding in
#: the 4x4 algebra of either side.
RTOL_ROUNDING = 1e-12


#: In the inner loop (-m "not slow"): Table 1 and the mass sleeper; the other tracks in CI.
_QUICK = ("table1", "mass sleeper")


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=() if n in _QUICK else (pytest.mark.slow,)) for n in sorted(EULER_TRACKS)]
)
def test_static_row_equals_the_floquet_closed_form(name):
    track = EULER_TRACKS[name]
    n_max = 12
    lattice = np.asarray(_static.static_half_coefficients(track, n_max))
    floquet = np.asarray(rv.receptance_coefficients(track, 0.0, n_max))[n_max:]  # a_0..a_n_max
    assert np.all(lattice.imag == 0.0)
    assert_close(lattice, floquet, rtol=0, atol=RTOL_ROUNDING * abs(floquet[0]))


@pytest.mark.slow
def test_static_point_receptance_equals_the_green_function_through_the_bay(table1):
    for track in (table1, EULER_TRACKS["fig11: l = 0.5 m"], EULER_TRACKS["mass sleeper"]):
        xi = np.linspace(0.0, 1.0, 41)
        lattice = np.array([float(_static.static_point_receptance(track, x)) for x in xi])
        green = np.asarray(rv.point_receptance(track, xi * track.sleeper_spacing, 0.0))
        assert np.all(np.abs(green.imag) < RTOL_ROUNDING * np.abs(green.real))
        assert_close(lattice, green.real, rtol=RTOL_ROUNDING)


def test_cosine_moments_are_the_exact_integrals():
    big, small = _static._cosine_moments(8)
    # j = 0: the consistent mass matrix of an Euler-beam element (l = 1), M / 420, and
    # int xi^3 (1 - xi)^3 = 3! 3! / 7! = 1/140.
    mass = np.array([[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]]) / 420.0
    # Rounding of a 96-node weighted sum of terms below 1: at most 96 eps.
    assert_close(big[0], mass, rtol=0, atol=96 * np.finfo(float).eps)
    assert_close(small[0], 1.0 / 140.0, rtol=0, atol=96 * np.finfo(float).eps)
    # j > 0: adaptive quadrature with the cosine weight (QUADPACK's QAWO), to 1e-14.
    for j in (1, 4, 8):
        for p, q in ((0, 0), (0, 1), (1, 3), (2, 3)):
            f = lambda x, p=p, q=q: _static.shape_functions(x)[p] * _static.shape_functions(x)[q]  # noqa: E731
            ref, err = integrate.quad(f, 0.0, 1.0, weight="cos", wvar=2 * np.pi * j, epsabs=1e-15)
            assert abs(big[j, p, q] - ref) < 1e-14 + 96 * np.finfo(float).eps, (j, p, q, big[j, p, q], ref, err)
        ref, _ = integrate.quad(lambda x: x**3 * (1 - x) ** 3, 0.0, 1.0, weight="cos", wvar=2 * np.pi * j, epsabs=1e-16)
        assert abs(small[j] - ref) < 1e-15 + 96 * np.finfo(float).eps


@pytest.mark.slow
def test_static_row_gradient_equals_that_of_the_floquet_closed_form():
    """Reverse-mode derivatives of a real functional of the row w.r.t. every float field,
    through two different formulas: they agree to rounding (the functions are equal)."""
    weights = jnp.asarray(np.linspace(1.0, 2.0, 9))

    def lattice(track):
        return jnp.sum(weights * _static.static_half_coefficients(track, 8).real)

    def floquet(track):
        return jnp.sum(weights * rv.receptance_coefficients(track, 0.0, 8)[8:].real)

    track = rv.Track(
        pad_dynamic_ratio=2.0, usp_compliance=2e-8, subgrade_compliance=1e-8, ballast_mass_per_length=500.0
    )
    for t in (track,):  # soft elastomers, a USP and a subgrade: every static field enters
        g_lattice, g_floquet = (
            jax.jit(jax.grad(lattice, allow_int=True))(t),
            jax.jit(jax.grad(floquet, allow_int=True))(t),
        )
        value = abs(float(lattice(t)))
        for field in FLOAT_FIELDS:
            a, b = float(getattr(g_lattice, field)), float(getattr(g_floquet, field))
            # Absolute floor: 1e-10 of the value per unit relative change of the field (its
            # typical scale where it is zero), for the fields the static row does not depend on.
            scale = abs(float(getattr(t, field))) or ZERO_FIELD_SCALES.get(field, 1.0)
            assert abs(a - b) <= 1e-10 * max(abs(b), value / scale), (field, a, b)

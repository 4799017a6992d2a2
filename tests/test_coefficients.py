"""Bay Fourier coefficients a_n: the closed form against quadrature and an independent
reference, quadrature convergence, paper targets."""

import jax
import numpy as np
import pytest
from conftest import all_test_tracks, assert_close
from references import direct as ref

import railvib_jax as rv

L = 0.65


@pytest.mark.slow
@pytest.mark.parametrize("f_hz", [0.0, 300.0, 927.0, 2500.0])
def test_gauss_legendre_converges_geometrically(table1, f_hz):
    """G(x|x) is entire in x, so the half-bay Gauss-Legendre error falls geometrically with the
    node count: fit log10(error) against nodes and require a straight-line decay of at least
    0.4 decades per node until the rounding floor; the default is at that floor."""
    omega = 2 * np.pi * f_hz
    n_max = 4
    exact = np.asarray(rv.receptance_coefficients(table1, omega, n_max))  # closed form: no nodes
    scale = abs(exact[n_max])
    nodes = np.arange(3, 9)
    quad = lambda n: np.asarray(rv.receptance_coefficients(table1, omega, n_max, method="quadrature", n_nodes=int(n)))  # noqa: E731
    err = np.array([np.max(np.abs(quad(n) - exact)) for n in nodes])
    slope, _ = np.polyfit(nodes, np.log10(err / scale), 1)
    assert slope < -0.4, (slope, err / scale)
    # At the quadrature's default (16 nodes) both methods agree to rounding: eps for the
    # quadrature, eps / eta_r = 6e-14 for (T10a) near k l = pi (927 Hz), with a factor 10.
    assert np.max(np.abs(quad(rv.default_nodes(n_max)) - exact)) < 1e-12 * scale


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    ["table1", "fig6: pad 20 MN/m", "fig8: pad 500 MN/m", "rigid sleeper", "mass sleeper", "both rails", "pad damping"],
)
def test_closed_form_against_quadrature(name):
    """The closed form (T10a, T10b) against 48-node Gauss-Legendre quadrature of G(x|x) on the
    half bay (converged to rounding below 3 kHz: 12 + n_max nodes already are), a_0..a_10 at
    0-3 kHz, 0.3 Hz around f_pp and at half the validated range.  Rounding model: both
    methods combine the projectors, whose rounding grows like eps exp(|k| l); measured worst
    4e-13 exp(|k| l) -> tolerance 1e-12 exp(|k| l) of |a_0| (2e-10 at 3 kHz, 5e-9 at half the
    range, |k| l = 8.5)."""
    track = all_test_tracks()[name]
    f_pp = float(rv.pinned_pinned_frequency(track))
    f = np.concatenate([[0.0, 1e-3, 1.0], np.linspace(5.0, 3000.0, 120), f_pp + np.linspace(-0.3, 0.3, 7)])
    closed = np.asarray(rv.receptance_coefficients(track, 2 * np.pi * f, 10))
    quad = np.asarray(rv.receptance_coefficients(track, 2 * np.pi * f, 10, method="quadrature", n_nodes=48))

    def kl(f):
        return (
            float(track.sleeper_spacing)
            * (float(track.rail_mass_per_length) * (2 * np.pi * f) ** 2 / float(track.rail_bending_stiffness)) ** 0.25
        )

    tol = 1e-12 * np.exp(kl(f))[:, None] * np.abs(quad[:, 10:11])
    assert np.all(np.abs(closed - quad) <= tol), np.max(np.abs(closed - quad) / tol)
    half = 0.5 * float(rv.max_frequency(track))
    top = np.asarray(rv.receptance_coefficients(track, 2 * np.pi * half, 10))
    top_q = np.asarray(rv.receptance_coefficients(track, 2 * np.pi * half, 10, method="quadrature", n_nodes=64))
    assert np.max(np.abs(top - top_q)) < 1e-12 * np.exp(kl(half)) * abs(top_q[10])


@pytest.mark.slow
def test_closed_form_lossless_rail_near_pinned_pinned():
    """With every loss zero the rail gets the limiting loss 1e-10, and (T10a) loses
    eps / (|P^2 - 16 lam| / |16 lam|) near k l = pi: measured at most 9e-6 of |a_0| within
    1e-4 Hz of f_pp (bound 2e-5), back to rounding 1 Hz away."""
    track = rv.Track(rail_loss_factor=0.0, pad_loss_factor=0.0, ballast_damping=0.0, sleeper_loss_factor=0.0)
    f_pp = float(rv.pinned_pinned_frequency(track))
    for df, bound in ((0.0, 2e-5), (1e-4, 2e-5), (1.0, 1e-11)):
        w = 2 * np.pi * (f_pp + df)
        closed = np.asarray(rv.receptance_coefficients(track, w, 4))
        quad = np.asarray(rv.receptance_coefficients(track, w, 4, method="quadrature", n_nodes=48))
        assert np.max(np.abs(closed - quad)) < bound * abs(quad[4]), (df, np.max(np.abs(closed - quad)) / abs(quad[4]))


@pytest.mark.slow
@pytest.mark.parametrize("f_hz", [0.0, 300.0, 927.0])
def test_against_finite_support_full_bay_quadrature(table1, f_hz):
    """a_n from the finite-support direct solve's point receptance at 48 Gauss-Legendre points of
    the full bay with exp(+i k_n x) (no symmetry used), against ours; tolerance: the reference's
    truncation error (N vs 2N supports) plus 1e-10 of |a_0| for its rounding."""
    omega = 2 * np.pi * f_hz
    alpha = complex(rv.support_receptance(table1, omega))
    u, w = np.polynomial.legendre.leggauss(48)
    x = 0.5 * L * (u + 1)
    n = np.arange(-3, 4)
    phase = np.exp(1j * 2 * np.pi * n[:, None] * x[None, :] / L) * (0.5 * w)[None, :]
    n_sup = 100 if f_hz == 0.0 else 400
    a_small = phase @ np.diag(ref.finite_support_green(table1, alpha, omega, x, x, n_sup))
    a_big = phase @ np.diag(ref.finite_support_green(table1, alpha, omega, x, x, 2 * n_sup))
    ours = np.asarray(rv.receptance_coefficients(table1, omega, 3))
    scale = abs(ours[3])
    assert np.all(np.abs(ours - a_big) <= np.abs(a_small - a_big) + 1e-10 * scale)
    assert_close(ours, ours[::-1], rtol=0, atol=1e-15 * scale)  # a_n = a_-n


@pytest.mark.parametrize("f_hz", [0.0, 300.0, 927.0])
def test_coefficients_decay_like_n_to_the_minus_4(table1, f_hz):
    a = np.abs(np.asarray(rv.receptance_coefficients(table1, 2 * np.pi * f_hz, 16, n_nodes=80))[16:])
    n = np.arange(17)
    slope = np.polyfit(np.log(n[6:]), np.log(a[6:]), 1)[0]
    assert -4.3 < slope < -3.7, slope


@pytest.mark.slow
def test_fourier_series_reconstructs_the_receptance(table1):
    """sum_n a_n exp(-i k_n x) = G(x|x).  With |a_n| ~ C n^-4 the omitted tail is at most
    2 sum_{n>N} |a_n| ~ 2 |a_N| N / 3 (N = 12), allowed with a 50 % margin."""
    omega = 2 * np.pi * 120.0
    a = np.asarray(rv.receptance_coefficients(table1, omega, 12))
    x = np.linspace(0, L, 9)
    n = np.arange(-12, 13)
    series = np.exp(-1j * 2 * np.pi * np.outer(x, n) / L) @ a
    direct = np.asarray(rv.receptance(table1, x, x, omega))
    tail = 2 * abs(a[-1]) * 12 / 3
    assert np.max(np.abs(series - direct)) < 1.5 * tail


def test_paper_targets(table1):
    """Nordborg section 3.1: a_1(0) about -82.5e-12 m/N, 2 P |a_1(0)| = 16.5 um for 100 kN,
    f_pp about 927 Hz.  The paper's values are rounded and its FE check agreed to 0.1 %: we
    require 0.5 %."""
    a = np.asarray(rv.receptance_coefficients(table1, 0.0, 1))
    a1 = a[2]
    assert abs(a1.imag) < 1e-12 * abs(a1)
    assert abs(a1.real - (-82.5e-12)) < 0.005 * 82.5e-12
    assert abs(2 * 100e3 * abs(a1) - 16.5e-6) < 0.005 * 16.5e-6
    assert abs(float(rv.pinned_pinned_frequency(table1)) - 927.0) < 0.005 * 927.0


@pytest.mark.slow
def test_shapes_and_bad_arguments(table1):
    w = 2 * np.pi * np.linspace(0, 1000, 6).reshape(2, 3)
    assert rv.receptance_coefficients(table1, w, 4).shape == (2, 3, 9)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="n_max"):
            rv.receptance_coefficients(table1, 0.0, bad)
    with pytest.raises(ValueError, match="n_nodes"):
        rv.receptance_coefficients(table1, 0.0, 2, method="quadrature", n_nodes=0)
    with pytest.raises(ValueError, match="method"):
        rv.receptance_coefficients(table1, 0.0, 2, method="magic")
    with pytest.raises(ValueError, match="omega"):
        rv.receptance_coefficients(table1, 1e6, 2)


def test_range_check_survives_jit_and_vmap(table1):
    """Above the validated range (or NaN) the traced check stops the program (it used to give
    numbers silently under vmap)."""
    f = jax.jit(jax.vmap(lambda w: rv.receptance_coefficients(table1, w, 2)))
    assert np.all(np.isfinite(np.asarray(f(np.array([0.0, 1e3])))))
    for bad in (1e6, np.nan):
        with pytest.raises(Exception, match="validated range"):
            jax.block_until_ready(f(np.array([0.0, bad])))


@pytest.mark.slow
def test_jit_vmap_compose(table1):
    f = jax.jit(jax.vmap(lambda w: rv.receptance_coefficients(table1, w, 2)[3]))
    w = 2 * np.pi * np.array([0.0, 50.0, 500.0])
    assert_close(f(w), np.asarray(rv.receptance_coefficients(table1, w, 2))[:, 3], rtol=1e-13)

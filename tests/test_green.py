"""The periodic Green's function against independent methods and physics identities."""

import dataclasses

import jax
import numpy as np
import pytest
from conftest import CHECK_FREQUENCIES_HZ, all_test_tracks, assert_close
from hypothesis import given, settings
from hypothesis import strategies as st
from references import direct as ref

import railvib_jax as rv

L = 0.65  # Table 1 sleeper spacing [m]
# Over a sleeper, mid-span, and transfer receptances up to 10 bays away (x, x0) [m].
PAIRS = [(0.0, 0.0), (L / 2, L / 2), (0.1, 0.4), (0.4, 0.1), (0.2 + 3 * L, 0.2), (0.3 + 10 * L, 0.3), (-10 * L, L / 2)]


def _ours(track, omega, pairs):
    x, x0 = np.array(pairs).T
    return np.asarray(rv.receptance(track, x, x0, omega))


@pytest.mark.slow
@pytest.mark.parametrize("f_hz", CHECK_FREQUENCIES_HZ)
def test_finite_support_direct_solve(table1, f_hz):
    """G against an infinite rail with N discrete supports (free-beam Green's function).

    The finite-support answer converges geometrically in N (reflections from the ends of
    the supported stretch, attenuated by the decay rate, as low as 0.26 dB/m at 2.5 kHz).
    Its error at N is estimated by the change to 2N; ours must agree with the 2N solution
    to within that estimate plus the reference's rounding (1e-10 of the point receptance:
    the free-beam g loses digits to cancellation at small k l).
    """
    omega = 2 * np.pi * f_hz
    alpha = complex(rv.support_receptance(table1, omega))
    # Static: the cubic Green's function |x|^3 / 12 EI over the supported stretch cancels to the
    # 1e-8 m/N answer, losing digits like (span^3 / 12 EI) / G; 40 supports (26 m, ten decay
    # lengths of the static bowl) keep that below 1e-11, where 100 lost 2e-9.
    n_small = {0.0: 40}.get(f_hz, 1200 if f_hz >= 1600 else 400)
    x, x0 = np.array(PAIRS).T
    ours = _ours(table1, omega, PAIRS)
    scale = abs(ours[0])
    idx = np.arange(len(PAIRS))
    small = ref.finite_support_green(table1, alpha, omega, x, x0, n_small)[idx, idx]
    big = ref.finite_support_green(table1, alpha, omega, x, x0, 2 * n_small)[idx, idx]
    truncation = np.abs(small - big)
    assert np.all(truncation < 1e-6 * scale), f"finite-support reference not converged at {f_hz} Hz"
    err = np.abs(ours - big)
    assert np.all(err <= truncation + 1e-10 * scale), (f_hz, err / scale, truncation / scale)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(all_test_tracks()))
def test_theta_quadrature_all_tracks(name):
    """G against the dense theta-quadrature of the lattice integral (docs/theory.md section 2).

    The trapezoidal rule on the periodic integrand converges like exp(-n d), d the
    distance of the nearest pole from the real axis; the error at n is estimated from
    the change n/2 -> n (the n/2 rule: every other node of the n-node rule).
    """
    track = all_test_tracks()[name]
    l = float(track.sleeper_spacing)
    pairs = [(0.0, 0.0), (l / 2, l / 2), (0.15 * l, 0.7 * l), (0.3 * l + 4 * l, 0.3 * l), (-2 * l, 0.9 * l)]
    for f_hz in (20.0, 80.0, 400.0, 930.0, 1800.0):
        omega = 2 * np.pi * f_hz
        alpha = complex(rv.support_receptance(track, omega))
        ours = _ours(track, omega, pairs)
        scale = abs(ours[0])
        fine, coarse = ref.theta_quadrature_green_pairs(track, alpha, omega, pairs, 2**17)
        for (x, x0), g, f, c in zip(pairs, ours, fine, coarse):
            quad_err = abs(f - c)
            assert quad_err < 1e-7 * scale
            assert abs(g - f) <= quad_err + 1e-10 * scale, (name, f_hz, x, x0, g, f)


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-3 * L, 3 * L) | st.sampled_from([k * L for k in range(-3, 4)]),
    x0=st.floats(-3 * L, 3 * L) | st.sampled_from([k * L for k in range(-3, 4)]),
    f_hz=st.floats(0.0, 2500.0),
)
@pytest.mark.slow
def test_reciprocity_periodicity_conjugate(table1, x, x0, f_hz):
    """G(x|x0) = G(x0|x) = G(x+l|x0+l) and G at -w is the conjugate of G at +w.

    Rounding of the closed form grows like eps * exp(2 |k l|) <= 1e-11 up to 2.5 kHz:
    the tolerance is 1e-8 of the point receptance.
    """
    omega = 2 * np.pi * f_hz
    g = rv.receptance(
        table1, np.array([x, x0, x + L, x]), np.array([x0, x, x0 + L, x0]), np.array([omega, omega, omega, -omega])
    )
    scale = abs(complex(rv.receptance(table1, x0, x0, omega)))
    atol = 1e-8 * scale
    assert_close(g[1], g[0], rtol=0, atol=atol)
    assert_close(g[2], g[0], rtol=0, atol=atol)
    assert_close(g[3], np.conj(g[0]), rtol=0, atol=atol)


@settings(max_examples=25, deadline=None)
@given(y=st.floats(0.0, L), f_hz=st.floats(0.0, 2500.0))
def test_bay_symmetry(table1, y, f_hz):
    """The point receptance is symmetric about mid-span: G(y|y) = G(l-y|l-y)."""
    omega = 2 * np.pi * f_hz
    g = rv.receptance(table1, np.array([y, L - y]), np.array([y, L - y]), omega)
    assert_close(g[1], g[0], rtol=1e-9)


@pytest.mark.slow
def test_static_limit_continuous():
    """G(w) -> G(0) as w -> 0: the static case is an ordinary point of the closed form.

    Hysteretic loss (K (1 - i eta sign w)) is discontinuous at w = 0 by definition, so the
    check uses a track whose losses are all viscous: then G is analytic in w and
    G(w) - G(0) = -i w dG/dw(0) + O(w^2), i.e. one decade in w gives one decade in the
    difference (5 % band for the next order).
    """
    track = rv.Track(rail_loss_factor=0.0, pad_loss_factor=0.0, sleeper_loss_factor=0.0, pad_damping=2e4)
    f = np.array([1e-4, 1e-3, 1e-2, 1e-1])
    pairs = [(0.0, 0.0), (L / 2, L / 2), (0.2 + 2 * L, 0.2)]
    x, x0 = np.array(pairs).T
    g0 = np.asarray(rv.receptance(track, x, x0, 0.0))
    g = np.asarray(rv.receptance(track, x[:, None], x0[:, None], 2 * np.pi * f[None, :]))
    diff = np.abs(g - g0[:, None])
    assert np.all(diff[:, 0] < 1e-6 * np.abs(g0[0]))
    ratio = diff[:, 1:] / diff[:, :-1]
    assert np.all((ratio > 9.5) & (ratio < 10.5)), ratio
    assert np.all(np.isfinite(g0)) and np.all(np.abs(g0.imag) < 1e-20)
    # With hysteretic loss the w -> 0+ limit is the static solution with complex stiffnesses:
    # its real part is within eta^2 of the static one.
    table1 = rv.tracks.table1()
    g0 = np.asarray(rv.receptance(table1, x, x0, 0.0))
    gp = np.asarray(rv.receptance(table1, x, x0, 1e-6))
    assert np.all(np.abs(gp.real - g0.real) < 0.15**2 * np.abs(g0))


@pytest.mark.parametrize("x0", [0.0, 0.2, L / 2])
def test_static_equilibrium(table1, x0):
    """At w = 0 the support forces R_n = G(nl|x0)/alpha_s balance the unit load and its moment."""
    alpha = float(rv.support_receptance(table1, 0.0).real)
    n = np.arange(-80, 81)
    forces = np.asarray(rv.receptance(table1, n * L, x0, 0.0)).real / alpha
    assert_close(forces.sum(), 1.0, rtol=1e-12)
    assert_close((forces * n * L).sum(), x0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("f_hz", [50.0, 200.0, 500.0, 1200.0, 2000.0])
def test_energy_balance(f_hz):
    """Input power = power dissipated in the supports, for a rail without internal loss.

    (w/2) Im G(x0|x0) = (w/2) Im(alpha_s) sum_n |G(nl|x0) / alpha_s|^2; the sum over
    +-1500 bays is converged (checked against +-750).
    """
    track = rv.Track(rail_loss_factor=0.0)
    omega = 2 * np.pi * f_hz
    x0 = 0.23
    alpha = complex(rv.support_receptance(track, omega))
    n = np.arange(-1500, 1501)
    g = np.asarray(rv.receptance(track, n * track.sleeper_spacing, x0, omega))
    dissipated = alpha.imag * np.abs(g / alpha) ** 2
    half = dissipated[750:2251].sum()
    total = dissipated.sum()
    assert abs(total - half) < 1e-10 * total
    injected = complex(rv.receptance(track, x0, x0, omega)).imag
    assert_close(total, injected, rtol=1e-8)


@pytest.mark.parametrize("f_hz", [1.0, 60.0, 300.0, 927.0, 2000.0])
def test_floquet_roots_solve_k_form_dispersion(table1, f_hz):
    """cosh(gamma) solves the classical quadratic (docs/theory.md T7) written with sin/sinh of k l (numpy k).
    (The k-form is 0/0 at w = 0 itself; the static case is covered by the static tests.)"""
    omega = 2 * np.pi * f_hz
    waves = rv.floquet_waves(table1, omega)
    k, ei = ref.rail_wavenumber(table1, omega)
    kl = k * L
    a = 4 * ei * k**3 * complex(rv.support_receptance(table1, omega))
    cc, ch, s, sh = np.cos(kl), np.cosh(kl), np.sin(kl), np.sinh(kl)
    c = np.asarray(waves.cosh_gamma)
    terms = np.abs(
        np.stack(np.broadcast_arrays(a * c**2, (a * (cc + ch) + s - sh) * c, a * cc * ch + s * ch - sh * cc))
    )
    residual = a * c**2 - (a * (cc + ch) + s - sh) * c + a * cc * ch + s * ch - sh * cc
    assert np.all(np.abs(residual) < 1e-10 * terms.max(axis=0))
    mu = np.asarray(waves.multiplier)
    assert np.all(np.abs(mu) < 1) and abs(mu[0]) >= abs(mu[1])
    assert_close(np.cosh(np.asarray(waves.gamma)), c, rtol=1e-12)


@pytest.mark.parametrize("f_hz", [700.0, 1500.0, 2000.0])  # pass bands: slow decay, measurable far field
def test_decay_rate_against_finite_support(table1, f_hz):
    """The bay-to-bay ratio of the finite-support solution far from the load -> the multiplier."""
    omega = 2 * np.pi * f_hz
    alpha = complex(rv.support_receptance(table1, omega))
    mu = np.asarray(rv.floquet_waves(table1, omega).multiplier)
    n = np.array([25, 26])
    g = ref.finite_support_green(table1, alpha, omega, n * L, 0.0, 1200)
    contamination = (abs(mu[1]) / abs(mu[0])) ** 25
    assert contamination < 1e-6
    assert_close(g[1] / g[0], mu[0], rtol=10 * contamination + 1e-8)
    expected_db_per_m = -20 * np.log10(abs(g[1] / g[0])) / L
    assert_close(rv.decay_rate(table1, omega), expected_db_per_m, rtol=1e-5)


def test_pinned_pinned_frequency(table1):
    """k l = pi at f_pp for the lossless rail (numpy wavenumber); Table 1: about 927 Hz."""
    f_pp = float(rv.pinned_pinned_frequency(table1))
    k, _ = ref.rail_wavenumber(dataclasses.replace(table1, rail_loss_factor=0.0), 2 * np.pi * f_pp)
    assert_close(k.real * L, np.pi, rtol=1e-12)
    assert abs(f_pp - 927.0) < 0.005 * 927.0


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 7, 10, 13, 100])
def test_points_on_supports_from_rounding(table1, k):
    """x0 = k l computed in floating point may land a hair below a support: same answer."""
    x0 = k * L
    shifted = np.nextafter(x0, -np.inf)
    g = rv.receptance(table1, np.array([x0, shifted, x0 + L]), np.array([x0, shifted, x0]), 2 * np.pi * 300.0)
    assert_close(g[1], g[0], rtol=1e-9)
    assert_close(g[2], rv.receptance(table1, L, 0.0, 2 * np.pi * 300.0), rtol=1e-9)


@pytest.mark.slow
def test_batched_over_tracks_at_supports_is_the_single_track():
    """Receivers at a mid-span and on two supports 3 and 4 bays from a mid-span source, batched over tracks and positions,
    give the single track's numbers to rounding.  XLA computes ``x0 + s l`` again in each fusion
    that uses it, some copies with a fused multiply-add; a bay index from one copy and an
    in-bay position from another had put the second receiver a bay off (a factor 5 here with
    the LLVM IR emitters of ``fast_cpu_compilation``; 76 in the decay rate's program with XLA's
    default ones)."""
    from railvib_jax import _green

    def at_supports(track):
        l = track.sleeper_spacing
        ops = _green.bay_operators(track, 2 * np.pi * 1000.0)
        spans = np.array([2.0, 2.5, 3.5])
        return jax.vmap(lambda s: _green.green_from_operators(ops, l, 0.5 * l + s * l, 0.5 * l))(spans)

    soft = rv.tracks.table1(pad_stiffness=60e6)
    one = np.asarray(jax.jit(at_supports)(soft))
    batched = np.asarray(jax.jit(jax.vmap(at_supports))(rv.tracks.stack([soft, rv.tracks.table1()])))
    assert_close(batched[0], one, rtol=1e-12)
    l = soft.sleeper_spacing
    direct = rv.receptance(soft, np.array([2.5, 3.0, 4.0]) * l, 0.5 * l, 2 * np.pi * 1000.0)
    assert_close(one, direct, rtol=1e-12)


def test_no_nan_at_singular_points(table1):
    """w = 0 exactly, a support point, and the pinned-pinned frequency give finite values."""
    omega = np.array([0.0, 2 * np.pi * float(rv.pinned_pinned_frequency(table1))])
    g = rv.receptance(table1, np.array([[0.0], [L / 2], [L]]), np.array([[0.0], [L / 2], [0.0]]), omega[None, :])
    assert np.all(np.isfinite(np.asarray(g)))


@pytest.mark.slow
def test_broadcasting_matches_elementwise(table1):
    x = np.linspace(-1.0, 2.0, 5)
    w = 2 * np.pi * np.array([0.0, 100.0, 1000.0])
    grid = np.asarray(rv.receptance(table1, x[:, None], 0.3, w[None, :]))
    for i, xi in enumerate(x):
        for j, wj in enumerate(w):
            assert grid[i, j] == pytest.approx(complex(rv.receptance(table1, xi, 0.3, wj)), rel=1e-13)


@pytest.mark.slow
def test_vmap_over_tracks_and_jit():
    pads = np.array([20e6, 60e6, 500e6])
    batch = rv.tracks.stack([rv.Track(pad_stiffness=kp) for kp in pads])
    out = jax.jit(jax.vmap(lambda t: rv.receptance(t, 0.0, 0.0, 2 * np.pi * 100.0)))(batch)
    for i, kp in enumerate(pads):
        assert complex(out[i]) == pytest.approx(
            complex(rv.receptance(rv.Track(pad_stiffness=kp), 0.0, 0.0, 2 * np.pi * 100.0)), rel=1e-13
        )


def test_precision_errors(table1):
    with pytest.raises(rv.PrecisionError, match="float64"):
        rv.receptance(table1, np.float32(0.1), 0.0, 10.0)
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(rv.PrecisionError, match="jax_enable_x64"):
            rv.receptance(table1, 0.1, 0.0, 10.0)
    finally:
        jax.config.update("jax_enable_x64", True)


def test_bad_inputs(table1):
    with pytest.raises(ValueError, match="omega.*validated range"):
        rv.receptance(table1, 0.0, 0.0, 2 * np.pi * 2e4)
    with pytest.raises(ValueError, match="x=nan m must be finite"):
        rv.receptance(table1, np.nan, 0.0, 1.0)
    with pytest.raises(TypeError, match="railvib_jax.Track"):
        rv.receptance({"pad_stiffness": 1e8}, 0.0, 0.0, 1.0)


@pytest.mark.slow
def test_point_receptance_matches_general_form(table1):
    x = np.array([-0.7, 0.0, 0.1, 0.325, 0.64, 3.3])
    w = 2 * np.pi * np.array([0.0, 80.0, 927.0, 2400.0])
    fast = np.asarray(rv.point_receptance(table1, x[:, None], w[None, :]))
    general = np.asarray(rv.receptance(table1, x[:, None], x[:, None], w[None, :]))
    assert_close(fast, general, rtol=1e-11)


@pytest.mark.slow
def test_krylov_derivative_rules_against_differentiating_the_series():
    """``krylov`` and ``krylov_derivative`` carry their own derivative rules (the lam-derivative
    series, ``(S, T, U, V)' = (lam V, S, T, U)``); first and second derivatives in lam and x agree
    with forward mode through the Horner loops themselves (``.fun``, the undecorated series) to
    rounding, over ``|k x| <= 12`` and complex lam (loss)."""
    from railvib_jax import _beam

    lam = np.array([0.0, 3.0, 40.0 - 2.0j, 1.5e3 + 30.0j]) + 0j
    x = np.array([0.0, 0.3, 0.6, 0.31])
    d_lam, d_x = np.array([1.0, 0.5 - 1.0j, 2.0, 1.0j]), np.array([1.0, -2.0, 0.5, 3.0])
    for fn in (_beam._krylov, _beam._krylov_derivative):
        for order in (1, 2):

            def derivative(f, order=order):
                g = lambda a, b: jax.jvp(f, (a, b), (d_lam, d_x))[1]  # noqa: E731
                return g if order == 1 else (lambda a, b: jax.jvp(g, (a, b), (d_lam, d_x))[1])

            got = derivative(fn)(lam, x)
            want = derivative(fn.fun)(lam, x)
            for g, w in zip(got, want):
                assert np.max(np.abs(np.asarray(g) - np.asarray(w))) <= 1e-13 * np.max(np.abs(np.asarray(w))), (
                    fn,
                    order,
                )
    # Reverse mode of the rule against central differences in x: error eps |f| / h + h^2 |f'''| / 6,
    # below 1e-8 of max(1, |f'|) here (|k x| <= 12, h = 1e-6 m).
    f = lambda a, b: jax.numpy.sum(jax.numpy.abs(jax.numpy.stack(_beam.krylov_derivative(a, b))) ** 2)  # noqa: E731
    g_lam, g_x = jax.grad(f, argnums=(0, 1))(lam, x)
    h = 1e-6
    for i in range(len(x)):
        e = np.eye(len(x))[i]
        fd = (f(lam, x + h * e) - f(lam, x - h * e)) / (2 * h)
        assert abs(float(g_x[i]) - float(fd)) <= 1e-8 * max(1.0, abs(float(fd))), i

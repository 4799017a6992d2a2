"""Spatial transform of G, velocity-dependent coefficients, and the roughness comparison."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv

L = 0.65


@pytest.mark.slow
@pytest.mark.parametrize("f_hz", [0.0, 300.0, 1200.0])
@pytest.mark.parametrize("x0", [0.0, 0.2, 0.2 + 3 * L])
def test_transform_against_numerical_fourier_integral(table1, f_hz, x0):
    """G^(kappa; x0) against the trapezoidal Fourier integral of G over +-80 bays: the truncated
    tails are below exp(-decay * 52 m) and the trapezoid error (G' jumps at the supports and the
    load, so O(h^2)) is estimated by halving h."""
    omega = 2 * np.pi * f_hz
    kappa = np.array([0.0, 1.3, -4.0, 9.7, 25.0])
    ours = np.asarray(rv.receptance_transform(table1, kappa, x0, omega))

    def numeric(n):
        x = np.linspace(x0 - 80 * L, x0 + 80 * L, n)
        g = np.asarray(rv.receptance(table1, x, x0, omega))
        return np.array([np.trapezoid(g * np.exp(-1j * k * x), x) for k in kappa])

    coarse, fine = numeric(80_001), numeric(160_001)
    err = np.abs(fine - coarse) / 3  # O(h^2): the fine error is a third of the change
    scale = np.max(np.abs(ours))
    assert np.all(np.abs(ours - fine) <= 2 * err + 1e-12 * scale)


@pytest.mark.slow
def test_moving_coefficients_low_velocity_limit(table1):
    """a_n(w0; v) -> a_n(w0) as v -> 0 (w0 != 0; at w0 = 0 hysteretic loss makes the limit the
    static solution with complex stiffnesses).  Quadrature error: the change n_kappa -> 2 n_kappa."""
    omega = 2 * np.pi * 300.0
    low = np.asarray(rv.receptance_coefficients(table1, omega, 2))
    a = np.asarray(rv.moving_receptance_coefficients(table1, omega, 1e-3, 2, n_kappa=512))
    b = np.asarray(rv.moving_receptance_coefficients(table1, omega, 1e-3, 2))
    quad = np.max(np.abs(a - b))
    assert quad < 1e-6 * abs(low[2])
    assert np.max(np.abs(b - low)) < 2 * quad + 1e-6 * abs(low[2])


@pytest.mark.slow
def test_moving_coefficients_viscous_static_limit():
    """With viscous losses only, the moving static load's coefficients tend to a_n(0)."""
    track = rv.Track(rail_loss_factor=0.0, pad_loss_factor=0.0, sleeper_loss_factor=0.0, pad_damping=1e5)
    low = np.asarray(rv.receptance_coefficients(track, 0.0, 1))
    a = np.asarray(rv.moving_receptance_coefficients(track, 0.0, 1e-3, 1))
    assert np.max(np.abs(a - low)) < 1e-5 * abs(low[1])


@pytest.mark.slow
def test_moving_coefficients_real_signal_symmetry(table1):
    """a_m(-w0; v) = conj(a_-m(w0; v)): a real force gives a real response."""
    w = 2 * np.pi * 80.0
    plus = np.asarray(rv.moving_receptance_coefficients(table1, w, 40.0, 2))
    minus = np.asarray(rv.moving_receptance_coefficients(table1, -w, 40.0, 2))
    assert_close(minus, np.conj(plus[::-1]), rtol=1e-9)
    assert abs(plus[1] - plus[3]) > 1e-3 * abs(plus[1])  # the motion breaks a_1 = a_-1


@pytest.mark.slow
def test_parametric_velocity_option_close_to_low_velocity(table1):
    """The velocity-dependent solution differs from the low-velocity one by < 1 dB up to
    500 km/h for Table 1 (docs/figures.md) and agrees at walking pace."""
    veh = rv.vehicles.seed_wheel()
    for v in (2.0, 139.0):
        exact = float(rv.parametric_response(table1, veh, v, low_velocity=False).rail_amplitude[0])
        low = float(rv.parametric_response(table1, veh, v).rail_amplitude[0])
        limit = 0.005 if v == 2.0 else 0.12  # 0.005: the hysteretic offset at w0 = 0 (~0.1 %)
        assert abs(exact / low - 1) < limit


@pytest.mark.slow
def test_roughness_identity(table1):
    """Seed 3.1: r0 = 2 P |a_1(0)|, alpha_r = a_0, alpha_w = alpha_veh, no contact spring: the
    wheel response equals the three-term parametric one (eq. 17) at f0 = f_s."""
    veh = rv.vehicles.seed_wheel()
    a1 = complex(rv.receptance_coefficients(table1, 0.0, 1)[2])
    r0 = 2 * veh.static_load * abs(a1)
    for v in (5.0, 39.0, 80.0):
        rough = rv.roughness_response(table1, veh, r0, L, v)
        three = rv.parametric_response(table1, veh, v, solver="three-term")
        assert_close(rough.wheel_amplitude, three.rail_amplitude[0], rtol=1e-12)
        # Force balance: the wheel (free mass) is pushed up by F0.
        w0 = 2 * np.pi * v / L
        assert_close(-veh.mass * w0**2 * complex(rough.wheel), complex(rough.contact_force), rtol=1e-12)


@pytest.mark.slow
def test_roughness_contact_spring_lowers_force(table1):
    veh_rigid = rv.vehicles.seed_wheel()
    veh_spring = rv.vehicles.seed_wheel(contact_stiffness=float(rv.vehicles.hertz_contact_stiffness(100e3)))
    f_r = abs(complex(rv.roughness_response(table1, veh_rigid, 1e-5, 0.05, 40.0).contact_force))
    f_s = abs(complex(rv.roughness_response(table1, veh_spring, 1e-5, 0.05, 40.0).contact_force))
    assert f_s < f_r
    with pytest.raises(ValueError, match="wavelength=-1 m is outside the allowed range"):
        rv.roughness_response(table1, veh_rigid, 1e-5, -1.0, 40.0)


@pytest.mark.slow
def test_moving_coefficients_under_jit_and_vmap(table1):
    """Bug fix: the speed check used np.asarray(speed), so jit and vmap over speeds failed."""
    speeds = np.array([10.0, 40.0])
    eager = np.stack([np.asarray(rv.moving_receptance_coefficients(table1, 300.0, v, 1, n_kappa=128)) for v in speeds])
    batched = jax.jit(jax.vmap(lambda v: rv.moving_receptance_coefficients(table1, 300.0, v, 1, n_kappa=128)))(speeds)
    # jit folds the constants differently, and the rule's pole search places its nodes from those
    # rounded values: agreement to the rounding times the rule's sensitivity to its nodes
    # (measured 3e-11 of max |a_n| at this small n_kappa), not bitwise.
    assert_close(batched, eager, rtol=0, atol=1e-9 * np.max(np.abs(eager)))
    with pytest.raises(Exception, match="speed must be finite and > 0"):
        jax.block_until_ready(
            jax.jit(lambda v: rv.moving_receptance_coefficients(table1, 300.0, v, 1, n_kappa=128))(-1.0)
        )


def _soft_lossless():
    """60 MN/m viscous pads (c_p w0 = 0.15 K_p at 940 Hz) on a lossless rail, mass sleepers: the
    pass band at 940 Hz, where the least-decaying wave decays 0.0067 Np/m."""
    w0 = 2 * np.pi * 940.0
    return rv.tracks.table1(
        sleeper_model="mass",
        pad_stiffness=60e6,
        pad_loss_factor=0.0,
        pad_damping=0.15 * 60e6 / w0,
        rail_loss_factor=0.0,
    )


@pytest.mark.slow
def test_integrand_poles_are_where_the_integrand_peaks():
    """The poles the (T12) rule clusters its nodes at, against the integrand itself on a dense
    uniform grid (steps of a tenth of the pole's half-width): with soft pads on a lossless rail at
    940 Hz and 220 km/h the two sharpest peaks of |g_0| lie at found poles, to half their
    half-width (the smooth background and the neighbouring peaks shift a maximum; measured 0.3), and their half-widths at half maximum are sqrt(3) times the poles' to 20 % (|g_0|
    near a pole is |R / (kappa - c - i delta)| over a smooth background)."""
    from railvib_jax import _kappa_rules, _velocity

    track, omega, v = _soft_lossless(), 2 * np.pi * 940.0, 220 / 3.6
    centre, width, found = (
        np.asarray(a) for a in jax.jit(_kappa_rules.integrand_poles, static_argnums=3)(track, omega, v, 8)
    )
    centre, width = centre[found], width[found]
    sharp = np.argsort(width)[:2]
    assert np.all(width[sharp] < 0.02)  # narrower than a fixed rule's spacing
    for i, (c, d) in enumerate(zip(centre[sharp], width[sharp])):
        h = d / 10
        kappa = c + h * np.arange(-200, 201)
        g = np.abs(np.asarray(jax.jit(_velocity._bay_transforms, static_argnums=4)(track, omega, v, kappa, 0))[:, 0])
        peak = np.argmax(g)
        assert abs(kappa[peak] - c) <= 0.5 * d
        if i:  # the second sits on the shoulder of a broad peak: no clean half maximum
            continue
        low = g < 0.5 * g[peak]  # the half-maximum crossings next to the peak
        left, right = peak - np.argmax(low[peak::-1]), peak + np.argmax(low[peak:])
        assert abs(0.5 * (kappa[right] - kappa[left]) / (np.sqrt(3) * d) - 1) < 0.2  # |1/(k - c - i d)|: sqrt(3) d


@pytest.mark.slow
def test_soft_pads_converge_against_a_dense_trapezoid():
    """a_n(w0; v) with soft pads on a lossless rail (940 Hz, 220 km/h, poles 0.007 1/m wide)
    against the trapezoidal rule on a uniform grid of 2 mm^-1 steps over |kappa| <= 40/m plus the
    library's rule beyond (the trapezoid on the analytic integrand errs by exp(-2 pi delta / h),
    below 1e-8 here; the part beyond 40/m is a few 1e-4 of the total and its rule error a
    small part of that).  Stated tolerance 1e-5 of max |a_n|; measured 3e-6."""
    from railvib_jax import _kappa_rules, _velocity

    track, omega, v = _soft_lossless(), 2 * np.pi * 940.0, 220 / 3.6
    ours = np.asarray(rv.moving_receptance_coefficients(track, omega, v, 2))
    h = 0.002
    kappa = np.arange(-40.0, 40.0, h) + h / 2
    inner = (
        np.asarray(
            jax.jit(
                lambda k: jax.lax.map(lambda kk: _velocity._bay_transforms(track, omega, v, kk, 2), k.reshape(-1, 2000))
            )(kappa)
        )
        .reshape(-1, 5)
        .sum(0)
        * h
        / (2 * np.pi)
    )
    nodes, weights = (np.asarray(a) for a in jax.jit(_kappa_rules.kappa_rule, static_argnums=3)(track, omega, v, 4096))
    outer = np.abs(nodes) > 40.0
    tail = weights[outer] @ np.asarray(
        jax.jit(_velocity._bay_transforms, static_argnums=4)(track, omega, v, nodes[outer], 2)
    )
    ref = inner + tail
    assert np.max(np.abs(ours - ref)) < 1e-5 * np.max(np.abs(ref))


@pytest.mark.slow
def test_soft_pads_transfer_at_offsets_against_a_dense_trapezoid():
    """c_n(w0; v; d) (T16) with soft pads on a lossless rail (940 Hz, 220 km/h, poles 0.007 1/m
    from the real line), n_max 3, at d = 0, 2.5 m (a bogie) and 17.5 m (a coach's bogie centres),
    against the whole (T16) integral written without the subtraction,
    c_n = exp(-i k_n d) (1/2pi) int dkappa exp(i kappa d) g_n(w0 + v kappa, kappa): independent
    of the closed form (T15a), the subtraction, the pole search and the correction rule; only the
    integrand g_n (_bay_transforms) is shared.

    Reference and its error, relative to max |c_n(d = 0)|: a trapezoid of 2 mm^-1 steps on
    |kappa| <= 40/m (kappa d steps 0.035 at 17.5 m).  On the analytic integrand it errs by about
    exp(-2 pi delta / h); step doubling (the 2h and 4h sub-grids, free) gives delta = 0.0064 1/m
    and an extrapolated error eps(2h)^3 / eps(4h)^2 of 1.7e-9 (asserted < 1e-7).  Beyond 40/m:
    the free-rail term 1/(EI kappa^4 - m (w0 + v kappa)^2), the n = 0 asymptote (5e-4 at d = 0),
    is added by QAWO on [40, 2000]/m and in closed form beyond (the oscillating part beyond 2000/m
    is below 3e-12); the rest of the integrand beyond 40/m, measured on the same grid out to
    80/m, is below 1.3e-7 in absolute value (n = +-3, whose integrand sits near k_3 +- 5/m =
    29 +- 5/m; 3e-9 for n = 0) and beyond 80/m below 1e-9.  Reference error < 1.5e-7.  (Cross-check
    in development: the subtraction form, closed-form c_n(d) plus a dense trapezoid of the bracket
    on |kappa| <= 80/m, agrees with this one to 1e-10 taken to 80/m and to 1.1e-7 at 40/m.)

    Measured |ours - ref|: 3.0e-7 at d = 0 (the point coefficients (T12) are 2.7e-6 from the same
    reference there, the level of the test above), 4.0e-7 at 2.5 m, 1.07e-6 at 17.5 m (n = -3);
    the rule's own error against 6144 nodes is 1.1e-6 (CORRECTION_NODES).  Tolerance: the stated
    accuracy, 1e-5 of max |c_n(d = 0)| (docs/theory.md section 10), plus the reference's bound."""
    from scipy import integrate

    from railvib_jax import _velocity

    track, omega, v = _soft_lossless(), 2 * np.pi * 940.0, 220 / 3.6
    n_max, offsets = 3, np.array([0.0, 2.5, 17.5])
    ours = np.asarray(rv.moving_transfer_coefficients(track, omega, v, offsets, n_max))
    h, top = 0.002, 40.0
    kappa = np.arange(-top, top, h) + h / 2
    g = np.asarray(
        jax.jit(
            lambda k: jax.lax.map(lambda kk: _velocity._bay_transforms(track, omega, v, kk, n_max), k.reshape(-1, 2000))
        )(kappa)
    ).reshape(-1, 2 * n_max + 1)
    phase = np.exp(1j * offsets[None, :] * kappa[:, None])  # (n_kappa, offsets)

    def trapezoid(step):  # every step-th node: the rule of step * h (a shifted grid)
        return step * h / (2 * np.pi) * (phase[::step].T @ g[::step])

    fine, half, quarter = trapezoid(1), trapezoid(2), trapezoid(4)
    e2, e4 = np.max(np.abs(half - fine)), np.max(np.abs(quarter - fine))

    ei, m = track.rail_youngs_modulus * track.rail_second_moment, track.rail_mass_per_length
    beam = lambda k: 1.0 / (ei * k**4 - m * (omega + v * k) ** 2)  # noqa: E731
    far = 2000.0

    def beam_tail(d):  # (1/2pi) int_{|kappa| > top} exp(i kappa d) beam(kappa)
        opts = dict(epsabs=0.0, epsrel=1e-10, limit=500)
        even = integrate.quad(lambda k: beam(k) + beam(-k), top, far, weight="cos", wvar=d, **opts)[0]
        odd = integrate.quad(lambda k: beam(k) - beam(-k), top, far, weight="sin", wvar=d, **opts)[0] if d else 0.0
        beyond = 2.0 / (3.0 * ei * far**3) if d == 0 else 0.0  # |oscillating part| < 2 / (EI d far^4)
        return (even + beyond + 1j * odd) / (2 * np.pi)

    fine[:, n_max] += np.array([beam_tail(d) for d in offsets])
    k_n = 2 * np.pi * np.arange(-n_max, n_max + 1) / track.sleeper_spacing
    ref = np.exp(-1j * offsets[:, None] * k_n[None, :]) * fine
    scale = np.max(np.abs(ref[0]))
    assert e2 < 0.05 * e4  # the exponential regime: each halving squares the error (x = e2 / e4)
    trap = e2**3 / e4**2  # eps(h) = C x^4 with eps(2h) = C x^2, eps(4h) = C x
    assert trap < 1e-7 * scale
    assert np.max(np.abs(ours - ref)) < (1e-5 + 1.5e-7) * scale + trap


@pytest.mark.slow
@pytest.mark.parametrize("which", ["point (T12)", "transfer (T16)"])
def test_gradient_at_the_static_harmonic_against_finite_differences(table1, which):
    """At w0 = 0 the rules put nodes at kappa = 0, where the support form (T12b) of the integrand
    is not finite (those nodes take the bay-quadrature form): the reverse gradient of sum |a_n|^2
    (or |c_n|^2 at offsets 0 and 2.5 m) with respect to the pad stiffness is finite and matches
    central differences.  Central differences err by ~h^2 (measured: 1e-6 of the gradient at a
    relative step 1e-3, 1e-8 at 1e-4), so the error of the one at h/10 is estimated from the two,
    ``|fd(h) - fd(h/10)| / 99``; allowed twice that, plus rounding (eps / 1e-4 relative)."""
    import dataclasses

    offsets = jnp.array([0.0, 2.5])

    def objective(k_p):
        track = dataclasses.replace(table1, pad_stiffness=k_p)
        if which == "point (T12)":
            coefficients = rv.moving_receptance_coefficients(track, 0.0, 30.0, 2)
        else:
            coefficients = rv.moving_transfer_coefficients(track, 0.0, 30.0, offsets, 2)
        return jnp.sum(jnp.abs(coefficients) ** 2)

    k0 = float(table1.pad_stiffness)
    grad = float(jax.jit(jax.grad(objective))(k0))
    f = jax.jit(objective)
    fd = [float((f(k0 + h) - f(k0 - h)) / (2 * h)) for h in (1e-3 * k0, 1e-4 * k0)]
    assert np.isfinite(grad)
    assert abs(grad - fd[1]) <= 2 * abs(fd[0] - fd[1]) / 99 + 1e-12 * abs(fd[1])


@pytest.mark.slow
@pytest.mark.parametrize("rail", ["euler", "timoshenko"])
def test_lattice_form_against_the_bay_quadrature_and_the_support_form(rail):
    """The lattice form (T12c) of the integrand g_n against two independent forms: the bay
    quadrature (T12, 2 x 24 nodes over the bay) on |kappa| <= 20/m, where its aliasing is below
    1e-12, and near kappa = 0 at the static harmonic, where the support form (T12b) loses digits
    (measured 1.5e-6); the support form (T12b) elsewhere out to 300/m (both exact, so rounding
    alone: 1e-11 of max |g_n| allowed, measured 3e-13), moving and frozen."""
    from railvib_jax import _velocity

    track = rv.tracks.table1() if rail == "euler" else rv.tracks.timoshenko_60e1()
    near = jnp.array([0.0, 1e-4, -3e-3, 0.05, 0.7, -20.0, 13.3])
    far = jnp.linspace(-300.0, 300.0, 96)  # |kappa| >= 3/m: away from the support form's cancellation
    forms = jax.jit(
        lambda t, w, v, k, fr: (
            _velocity._lattice_transforms(t, w, v, k, 8, fr),
            _velocity._bay_transforms(t, w, v, k, 8, fr) if k.shape == near.shape else None,
            _velocity._support_transforms(t, w, v, k, 8, fr),
        ),
        static_argnums=4,
    )
    for f_hz, v in ((0.0, 30.0), (60.0, 60.0), (940.0, 61.0), (1900.0, 80.0)):
        for frozen in (False, True):
            lattice, bay, _ = (
                np.asarray(a) if a is not None else None for a in forms(track, 2 * np.pi * f_hz, v, near, frozen)
            )
            assert np.all(np.isfinite(lattice))
            assert np.max(np.abs(lattice - bay)) < 1e-12 * np.max(np.abs(bay))
            lattice, _, support = (
                np.asarray(a) if a is not None else None for a in forms(track, 2 * np.pi * f_hz, v, far, frozen)
            )
            assert np.max(np.abs(lattice - support)) < 1e-11 * np.max(np.abs(support))


def _direct_lattice_sum(track, omega, kappa, terms=100_000):
    """``sum_(0 < |j| <= terms) W(kappa - k_j)`` term by term, plus the ``1/q^2`` part of the rest
    (Euler-Maclaurin's first term; what is left is below 1e-15 of the sum)."""
    from railvib_jax import _velocity

    cell = 2 * np.pi / track.sleeper_spacing
    n1, n0, d2, d1, d0 = (complex(np.asarray(c)) for c in _velocity._free_rail_parts(track, omega))
    j = np.concatenate([np.arange(-terms, 0), np.arange(1, terms + 1)]).astype(float)
    out = []
    for k in kappa:
        q = (k - j * cell) ** 2
        x = k / cell
        tail = n1 / d2 / cell**2 * (1 / (terms + 0.5 - x) + 1 / (terms + 0.5 + x))
        out.append(np.sum((n1 * q + n0) / ((d2 * q + d1) * q + d0)) + tail)  # pairwise summation
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("rail", ["euler", "timoshenko"])
def test_lattice_sum_against_a_direct_sum_on_bays_up_to_20_m(rail):
    """The lattice sum R of (T12c) against 2e5 of its terms summed one by one (an independent
    evaluation; rounding about 1e-13 of the largest sum), on bays of 0.6-20 m from 0 to the top of
    the validated range, the highest frequency any node of the velocity-dependent rules reaches
    (test_velocity_rules_keep_every_node_in_the_validated_range): within 1e-12 of the largest
    sum (measured 3e-13).  The far expansion's ratio is ``(k l)^2 / (2 pi 8.5)^2 <= 0.05`` there
    (``k l <= 12``), however long the bay."""
    import dataclasses

    from railvib_jax import _inputs, _velocity

    base = rv.tracks.table1() if rail == "euler" else rv.tracks.timoshenko_60e1()
    kappa = np.array([0.0, 0.37, -2.1, 13.0, 150.0, -299.0])
    for l in (0.6, 2.0, 6.0, 20.0):
        track = dataclasses.replace(base, sleeper_spacing=l)
        top = float(_inputs.max_omega(track))
        for omega in (0.0, 0.5 * top, top):
            parts = tuple(jnp.broadcast_to(c, kappa.shape) for c in _velocity._free_rail_parts(track, omega))
            rest = np.asarray(_velocity._lattice_rest(track, parts, jnp.asarray(kappa)))
            direct = _direct_lattice_sum(track, omega, kappa)
            assert np.max(np.abs(rest - direct)) < 1e-12 * np.max(np.abs(direct))


@pytest.mark.slow
@pytest.mark.parametrize("rail", ["euler", "timoshenko"])
def test_velocity_rules_keep_every_node_in_the_validated_range(rail):
    """Every node of the velocity-dependent rules (T12 and the T16 correction) on a 6 m bay has
    ``|w0 + v kappa|`` within the validated range, the range in which the lattice sum is exact
    (test_lattice_sum_against_a_direct_sum_on_bays_up_to_20_m)."""
    import dataclasses

    from railvib_jax import _inputs, _kappa_rules

    base = rv.tracks.table1() if rail == "euler" else rv.tracks.timoshenko_60e1()
    track = dataclasses.replace(base, sleeper_spacing=6.0)
    top = float(_inputs.max_omega(track))
    if rail == "euler":
        point = jax.jit(lambda w, v: [_kappa_rules.kappa_rule(track, w, v, 1024)[0]])
    else:
        point = jax.jit(lambda w, v: [k for k, _ in _kappa_rules.timoshenko_rule(track, w, v, 2048)[:2]])
    correction = jax.jit(lambda w, v: _kappa_rules.correction_rule(track, w, v, 1024)[0])
    for omega, speed in ((0.3 * top, 60.0), (0.0, 5.0), (0.9 * top, 100.0)):
        for k in point(omega, speed) + [correction(omega, speed)]:
            assert np.max(np.abs(omega + speed * np.asarray(k))) <= top * (1 + 1e-12)


@pytest.mark.parametrize(
    "name", ["table1", pytest.param("soft", marks=pytest.mark.slow), pytest.param("timoshenko", marks=pytest.mark.slow)]
)
def test_support_harmonic_transforms_against_the_closed_form(name):
    """``G^(k_m; 0)`` at the bay harmonics by the lattice identity (what the ballast force, T13,
    sums) against the closed form (T11, ``transform_scalar`` with the bay operators), |m| <= 9,
    0-2 kHz: within 1e-12 of the largest (measured 7e-14; above 2 kHz T11's own rounding grows,
    to 1e-6 at the top of the range, while the lattice sum stays exact: see the direct-sum test
    above).  At ``omega = 0`` the equilibrium of the support reactions: ``l alpha_s`` at m = 0 and
    0 elsewhere."""
    from railvib_jax import _green, _supports, _velocity

    track = {"table1": rv.tracks.table1(), "soft": _soft_lossless(), "timoshenko": rv.tracks.timoshenko_60e1()}[name]
    m = np.arange(-9, 10)
    l = float(track.sleeper_spacing)

    @jax.jit
    def both(w):
        ops = _green.bay_operators(track, w)
        closed = jax.vmap(lambda k: _velocity.transform_scalar(track, ops, k, 0.0))(2 * np.pi * m / l)
        return _velocity.support_harmonic_transforms(track, w, m), closed

    for f_hz in (1e-4, 5.0, 50.0, 300.0, 1000.0, 2000.0):
        lattice, closed = (np.asarray(a) for a in both(2 * np.pi * f_hz))
        assert np.max(np.abs(lattice - closed)) < 1e-12 * np.max(np.abs(closed)), f_hz
    static = np.asarray(both(0.0)[0])
    alpha = complex(_supports.support_receptance_scalar(track, 0.0))
    assert abs(static[9] - l * alpha) < 1e-14 * abs(l * alpha)
    assert np.all(static[m != 0] == 0.0)


def test_hurwitz_zeta_against_a_direct_sum():
    """zeta(s, a) by Euler-Maclaurin against the sum of 2e5 terms plus their tail (its next term
    is 1e-22 of the sum and less), s = 2..16, a in [8.5, 9.5]: within twice the first term left out
    (B_12: 1.7e-12 of the sum at s = 2, a = 8.5) and rounding."""
    import math

    from railvib_jax._velocity import _hurwitz_zeta

    j = np.arange(200_000.0)
    for s in (2, 4, 8, 16):
        for a in (8.5, 9.0, 9.5):
            top = a + j.size  # the tail from there by Euler-Maclaurin's first three terms
            direct = np.sum((a + j[::-1]) ** -s) + top ** (1 - s) / (s - 1) + 0.5 * top**-s + s / 12 * top ** (-s - 1)
            bound = 691 / 2730 * math.prod(range(s, s + 11)) / math.factorial(12) * a ** (-s - 11) / direct
            assert abs(float(_hurwitz_zeta(s, jnp.float64(a))) / direct - 1) < 2 * bound + 1e-15


@pytest.mark.slow
def test_floquet_zeros_are_the_zeros_of_the_dispersion_polynomial():
    """The frozen term's poles in closed form (every bay harmonic of both waves) are zeros of the
    dispersion polynomial D (|D| at 1e-9 of |D| a pole's width away), and they include every
    zero that the Newton search at rate 0 converges to (|D| < 1e-9) within the width limit:
    Table 1 and soft viscous pads on a lossless rail, 60-1900 Hz (Table 1's zeros are wider than
    the limit below 940 Hz, and so are the soft track's at 60 Hz)."""
    from railvib_jax import _green, _kappa_rules

    for track in (rv.tracks.table1(), _soft_lossless()):
        for f_hz in (60.0, 300.0, 940.0, 1900.0):
            omega = 2 * np.pi * f_hz
            centre, width, found = (np.asarray(a) for a in _kappa_rules.floquet_zeros(track, omega, 80.0, 40))
            poly = jax.vmap(lambda k: _green.dispersion_polynomial(track, omega, k))
            z = centre[found] + 1j * width[found]  # the zero is z or its conjugate (|Im| is kept)
            d = np.minimum(np.abs(np.asarray(poly(z))), np.abs(np.asarray(poly(np.conj(z)))))
            scale = np.abs(np.asarray(poly(z + width[found])))
            assert found.sum() > 0 or f_hz < 940.0
            assert np.all(d < 1e-9 * scale)
            assert np.all(width[found] <= _kappa_rules.FLOQUET_POLE_WIDTH)
            c, w, f = (np.asarray(a) for a in _kappa_rules.dispersion_zeros(track, omega, 0.0, -20.0, 20.0, 1000, 60))
            newton = c[f] + 1j * w[f]
            converged = np.minimum(np.abs(np.asarray(poly(newton))), np.abs(np.asarray(poly(np.conj(newton))))) < 1e-9
            inside = converged & (w[f] <= _kappa_rules.FLOQUET_POLE_WIDTH)
            closed = z[np.abs(z.real) <= 20.0]
            for zero in newton[inside]:
                assert np.min(np.abs(closed - zero)) < 1e-6 * (1 + abs(zero))

"""The Timoshenko rail (rail_model="timoshenko", docs/theory.md section 12): its Euler limit, the
free dispersion relation, physics identities, the closed-form coefficients against quadrature,
and gradients with respect to the new fields against finite differences.  The finite-support
reference with Timoshenko beams is in tests/test_timoshenko_reference.py."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railvib_jax as rv
from railvib_jax import tracks

EPS = np.finfo(float).eps
TIMO = tracks.timoshenko_60e1()
SOFT = tracks.timoshenko_60e1(pad_stiffness=60e6)


def _euler_limit(track, density=1e-12):
    """The Timoshenko rail with kGA -> inf and rho I -> 0: rho -> 0 at fixed m (so A = m / rho
    grows) and G = 1e15 Pa.  The physical difference from the Euler rail is of relative order
    rho I w^2 / (E I k^2) + E I k^2 / (kGA), below 1e-16 here up to 3 kHz."""
    return dataclasses.replace(track, rail_model="timoshenko", rail_shear_modulus=1e15, rail_density=density)


def _kl(track, f_hz):
    """|k| l of the Euler rail at f_hz (the rounding of the one-bay algebra grows like exp(2|k|l))."""
    return (
        float(track.sleeper_spacing)
        * (float(track.rail_mass_per_length) * (2 * np.pi * f_hz) ** 2 / float(track.rail_bending_stiffness)) ** 0.25
    )


def _by_imag(z):
    z = np.asarray(z)
    return np.take_along_axis(z, np.argsort(z.imag, axis=-1), -1)


F_HZ = np.array([0.0, 1e-3, 10.0, 100.0, 600.0, 927.0, 1500.0, 3000.0])


@pytest.mark.slow
def test_euler_limit_to_rounding():
    """Receptances (over and between sleepers, transfer), coefficients, waves and f_pp of the
    Timoshenko rail in its Euler limit equal the Euler rail's to rounding.  Rounding model: the
    projectors lose eps exp(2|k|l) (docs/theory.md section 2); tolerance 10 eps exp(2|k|l)
    relative to the largest value at that frequency."""
    euler = tracks.table1()
    limit = _euler_limit(euler)
    w = 2 * np.pi * F_HZ
    tol = 10 * EPS * np.exp(2 * np.array([_kl(euler, f) for f in F_HZ]))
    x, x0 = np.array([0.0, 0.1, 0.325, 0.6, 1.7]), np.array([0.0, 0.325, 0.2, 0.6, 0.0])
    for fn in (
        lambda t: rv.receptance(t, x[None, :], x0[None, :], w[:, None]),
        lambda t: rv.receptance_coefficients(t, w, 6),
        lambda t: _by_imag(rv.floquet_waves(t, w).multiplier),  # at w = 0 the pair is conjugate: ordered by rounding
        lambda t: rv.transfer_coefficients(t, w, 1.3, 2),
    ):
        a, b = np.asarray(fn(euler)), np.asarray(fn(limit))
        scale = np.max(np.abs(a), axis=-1)
        assert np.all(np.max(np.abs(a - b), axis=-1) <= tol * scale), np.max(np.abs(a - b), axis=-1) / (tol * scale)
    assert float(rv.pinned_pinned_frequency(limit)) == pytest.approx(
        float(rv.pinned_pinned_frequency(euler)), rel=1e-13
    )
    assert float(rv.max_frequency(limit)) == pytest.approx(float(rv.max_frequency(euler)), rel=1e-13)
    assert float(rv.static_deflection(limit, 1e5)) == pytest.approx(float(rv.static_deflection(euler, 1e5)), rel=1e-12)


@pytest.mark.slow
def test_euler_limit_is_approached_linearly():
    """The Timoshenko result converges to the Euler one like rho (rotary inertia and shear
    flexibility are first order): the difference falls 100x when rho falls 100x."""
    euler = tracks.table1()
    w = 2 * np.pi * 927.0
    ref = complex(rv.receptance(euler, 0.325, 0.325, w))
    d = [abs(complex(rv.receptance(_euler_limit(euler, rho), 0.325, 0.325, w)) - ref) for rho in (1e-2, 1e-4)]
    assert d[1] / d[0] == pytest.approx(1e-2, rel=0.05), d


def _free_wavenumbers(track, omega):
    """k^2 of both wave pairs of the free, lossless Timoshenko beam from its dispersion relation
    EI kGA k^4 - (rho I kGA + m EI) w^2 k^2 ... written directly in NumPy: the roots in k^2 of
    (EI/m) k^4 - w^2 (1 + rho I k^2 / m + EI k^2 / kGA) + (rho I / kGA) w^4 = 0."""
    ei, m = float(track.rail_bending_stiffness), float(track.rail_mass_per_length)
    kga = float(track.rail_shear_coefficient * track.rail_shear_modulus) * m / float(track.rail_density)
    rho_i = float(track.rail_density * track.rail_second_moment)
    w2 = omega**2
    return np.roots([ei / m, -w2 * (rho_i / m + ei / kga), -w2 + rho_i * w2**2 / kga])


@pytest.mark.parametrize("f_hz", [200.0, 2000.0, 7000.0, 12000.0])
def test_free_dispersion_far_from_supports(f_hz):
    """With supports 1e6 times softer than any real pad the Floquet waves are the free beam's:
    cosh(gamma) = cos(k l) for each root k^2 of the dispersion relation, below and above the
    second cut-on w_c = sqrt(kGA / rho I) (5.1 kHz for 60E1: at 7 and 12 kHz both wave pairs
    propagate).  A short bay (0.25 m) keeps the top frequency inside the validated range.
    Tolerance: the supports' effect on cos(k l), about |l / (4 EI k alpha_s)| < 1e-9, plus
    rounding."""
    track = tracks.timoshenko_60e1(pad_stiffness=1.0, pad_loss_factor=0.0, sleeper_spacing=0.25, rail_loss_factor=1e-9)
    omega = 2 * np.pi * f_hz
    kga = (
        float(track.rail_shear_coefficient * track.rail_shear_modulus)
        * float(track.rail_mass_per_length)
        / float(track.rail_density)
    )
    cut_on = np.sqrt(kga / float(track.rail_density * track.rail_second_moment)) / (2 * np.pi)
    assert (f_hz > cut_on) == (f_hz > 5000.0), cut_on
    assert f_hz < float(rv.max_frequency(track))
    l = float(track.sleeper_spacing)
    waves = rv.floquet_waves(track, omega)
    got = np.sort_complex(np.asarray(waves.cosh_gamma))
    expected = []
    for k2 in _free_wavenumbers(track, omega):
        k = np.sqrt(complex(k2))
        expected.append(np.cosh(1j * k * l))  # cosh(gamma) = cos(k l) for both signs of k
    expected = np.sort_complex(np.array(expected))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8 * np.max(np.abs(expected)))


@pytest.mark.slow
def test_reciprocity_symmetry_and_static_equilibrium():
    """G(x|x0) = G(x0|x); the point receptance is symmetric in the bay; at w = 0 the support
    forces G(n l|x0) / alpha_s(0) add up to the unit load (the static bowl decays by > 1e-15
    within the 80 supports summed)."""
    x = np.array([0.0, 0.13, 0.4, 1.1, -2.3])
    x0 = np.array([0.27, -0.6, 0.4, 0.0, 0.9])
    for track in (TIMO, SOFT):
        for f in (0.0, 300.0, 1000.0, 2500.0):
            w = 2 * np.pi * f
            a, b = np.asarray(rv.receptance(track, x, x0, w)), np.asarray(rv.receptance(track, x0, x, w))
            np.testing.assert_allclose(a, b, rtol=1e-11)
            l = float(track.sleeper_spacing)
            y = np.array([0.05, 0.2, 0.31])
            np.testing.assert_allclose(
                np.asarray(rv.point_receptance(track, y, w)),
                np.asarray(rv.point_receptance(track, l - y, w)),
                rtol=1e-11,
            )
        l = float(track.sleeper_spacing)
        n = np.arange(-40, 41)
        for src in (0.0, 0.2 * l, 0.5 * l):
            forces = np.asarray(rv.receptance(track, n * l, src, 0.0)).real / float(
                rv.support_receptance(track, 0.0).real
            )
            assert np.sum(forces) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.slow
def test_static_deflection_is_the_greens_function():
    """static_deflection of a Timoshenko rail is max(G_0(0|0), G_0(l/2|l/2)) P, and more than the
    Euler rail's with the same I (shear adds flexibility)."""
    load = 1e5
    l = float(TIMO.sleeper_spacing)
    g = np.asarray(rv.point_receptance(TIMO, np.array([0.0, 0.5 * l]), 0.0)).real
    assert float(rv.static_deflection(TIMO, load)) == pytest.approx(load * g.max(), rel=1e-13)
    euler = dataclasses.replace(TIMO, rail_model="euler")
    assert float(rv.static_deflection(TIMO, load)) > float(rv.static_deflection(euler, load))


@pytest.mark.parametrize("track", [TIMO, SOFT], ids=["60E1 stiff pads", "60E1 soft pads"])
@pytest.mark.slow
def test_closed_form_coefficients_against_quadrature(track):
    """(T10c) against 48-node Gauss-Legendre quadrature of G(x|x) on the half bay (entire in x
    inside the bay), a_0..a_10 from 0 to 3 kHz and around f_pp; rounding model as for the
    Euler rail (tests/test_coefficients.py): 1e-12 exp(|k| l) of |a_0|, with |k| the larger
    root modulus of the Timoshenko rail."""
    f_pp = float(rv.pinned_pinned_frequency(track))
    f = np.concatenate([[0.0, 1e-3, 1.0], np.linspace(5.0, 3000.0, 40), f_pp + np.linspace(-0.3, 0.3, 5)])
    w = 2 * np.pi * f
    closed = np.asarray(rv.receptance_coefficients(track, w, 10))
    quad = np.asarray(rv.receptance_coefficients(track, w, 10, method="quadrature", n_nodes=48))
    kl = np.array([np.sqrt(np.max(np.abs(_free_wavenumbers(track, wi)))) for wi in w]) * float(track.sleeper_spacing)
    tol = 1e-12 * np.exp(kl)[:, None] * np.abs(quad[:, 10:11])
    assert np.all(np.abs(closed - quad) <= tol), np.max(np.abs(closed - quad) / tol)


@pytest.mark.slow
def test_slope_at_support_is_not_zero():
    """For the Timoshenko rail w' jumps with the shear force at a support, so the point
    receptance has a corner there (alpha'(0+) != 0, unlike the Euler rail's), which (T10c)
    keeps: its a_n decay like n^-2 where the Euler ones decay faster."""
    l = float(TIMO.sleeper_spacing)
    w = 2 * np.pi * 300.0
    h = 1e-6 * l
    for track, nonzero in ((TIMO, True), (dataclasses.replace(TIMO, rail_model="euler"), False)):
        a = np.asarray(rv.point_receptance(track, np.array([h, 2 * h]), w))
        slope = (4 * a[0] - a[1] - 3 * complex(rv.point_receptance(track, 0.0, w))) / (2 * h)  # one-sided, 2nd order
        scale = abs(complex(rv.point_receptance(track, 0.0, w))) / l
        assert (abs(slope) > 1e-3 * scale) == nonzero, (track.rail_model, abs(slope) / scale)


FIELDS_FD = ("rail_shear_modulus", "rail_shear_coefficient", "rail_density", "rail_second_moment", "rail_loss_factor")


def _quantities(track, omega):
    """A vector of real outputs: receptance over a sleeper and at mid-span, a_1, the decay rate."""
    l = track.sleeper_spacing
    g = rv.receptance(track, jnp.array([0.0, 0.5 * l]), jnp.array([0.0, 0.5 * l]), omega)
    a = rv.receptance_coefficients(track, omega, 1)[2]
    scale = 1e9
    return jnp.concatenate(
        [
            scale * g.real,
            scale * g.imag,
            scale * jnp.array([a.real, a.imag]),
            jnp.atleast_1d(rv.decay_rate(track, omega)),
        ]
    )


_q = jax.jit(_quantities)
#: The Jacobian w.r.t. the fields under test only (the others are held at TIMO's values, so the
#: reverse pass carries five cotangents instead of one per Track field; tests/test_gradients.py
#: checks every field).
_jac = jax.jit(jax.jacrev(lambda values, omega: _quantities(dataclasses.replace(TIMO, **values), omega)))


@pytest.mark.slow
def test_gradients_of_the_new_fields_against_finite_differences():
    """Scaled derivatives p df/dp at 0, 700 and 2000 Hz against central differences; the error
    model of tests/test_gradients.py: truncation estimated from h -> 2h, rounding from 1e-14
    changes, the best of three steps."""
    track = TIMO
    for f_hz in (0.0, 700.0, 2000.0):
        omega = 2 * np.pi * f_hz
        jac = _jac({name: jnp.float64(getattr(track, name)) for name in FIELDS_FD}, omega)
        f0 = np.asarray(_q(track, omega))
        for name in FIELDS_FD:
            p = float(getattr(track, name))
            ev = lambda step: np.asarray(_q(dataclasses.replace(track, **{name: p * (1 + step)}), omega))  # noqa: E731
            noise = max(np.max(np.abs(ev(k * 1e-14) - f0)) for k in (-1, 1))
            noise = max(noise, 1e-16 * np.max(np.abs(f0)))
            best = None
            for h in (1e-3, 1e-4, 1e-5):
                d1 = (ev(h) - ev(-h)) / (2 * h)
                d2 = (ev(2 * h) - ev(-2 * h)) / (4 * h)
                tol = 2 * np.max(np.abs(d2 - d1)) + 2 * noise / h
                if best is None or tol < best[0]:
                    best = (tol, d1)
            tol, d1 = best
            ad = np.asarray(jac[name]) * p
            assert np.max(np.abs(ad - d1)) <= tol, (name, f_hz, ad, d1, tol)
            if name != "rail_loss_factor" and f_hz > 0:
                assert np.max(np.abs(ad)) > 1e3 * tol, (name, f_hz, "the field must matter for the Timoshenko rail")


@pytest.mark.slow
def test_parametric_response_runs_and_its_euler_limit():
    """The whole chain (coefficients, solve) for the Timoshenko rail: in its Euler limit the
    sleeper-passing amplitude equals the Euler rail's to rounding, and the real 60E1 section
    responds differently from the seed's Euler rail with I reduced 25 %."""
    veh = rv.vehicles.seed_wheel()
    speeds = jnp.array([10.0, 40.0, 80.0])
    fn = jax.jit(jax.vmap(lambda t, v: rv.sleeper_passing_amplitude(t, veh, v), in_axes=(None, 0)))
    euler = tracks.table1()
    a, b = np.asarray(fn(euler, speeds)), np.asarray(fn(_euler_limit(euler), speeds))
    np.testing.assert_allclose(b, a, rtol=1e-11)
    c = np.asarray(fn(TIMO, speeds))
    assert np.all(np.isfinite(c)) and np.max(np.abs(c / a - 1)) > 0.01


@pytest.mark.slow
def test_velocity_dependent_coefficients_tend_to_the_low_velocity_ones():
    """The moving-load coefficients (T12) of the Timoshenko rail at 0.5 m/s against its point
    coefficients (T10c), relative to |a_0|, as for the Euler rail.  At 300 and 1000 Hz the
    difference is the effect of the speed itself: it halves with the speed and does not move
    with the node count (1024 or 4096): measured 1.4e-4 and 1.7e-3 (Euler 1.0e-4 and 1.2e-3).
    At 0 Hz it is the hysteretic static limit (docs/theory.md section 4), 1.8e-3 (Euler 1.9e-3)
    at any speed and node count.  Tolerance 5e-3."""
    for f in (0.0, 300.0, 1000.0):
        w = 2 * np.pi * f
        err = {}
        for track in (tracks.table1(), TIMO):
            lo = np.asarray(rv.receptance_coefficients(track, w, 2))
            mv = np.asarray(rv.moving_receptance_coefficients(track, w, 0.5, 2))
            err[track.rail_model] = np.max(np.abs(mv - lo)) / abs(lo[2])
        assert err["timoshenko"] < 5e-3 and err["euler"] < 5e-3, (f, err)


@pytest.mark.slow
def test_static_response_euler_limit():
    """static_response (deflection, seat load, and the bending moment read from the state M of the
    Timoshenko rail) of a bogie equals the Euler rail's in the Euler limit, to rounding."""
    train = rv.trains.bogie(rv.vehicles.seed_wheel())
    euler = tracks.design()
    a, b = rv.static_response(euler, train), rv.static_response(_euler_limit(euler), train)
    for name in a._fields:
        assert float(getattr(b, name)) == pytest.approx(float(getattr(a, name)), rel=1e-11), name


def _free_timoshenko(track, kappa, omega):
    """The unsupported Timoshenko rail's transform [m/N], written from its field equations (T22):
    with ``b = EI* kappa^2 - rho I w^2``, ``(1 + b / kGA*) / (kappa^2 b - m w^2 (1 + b / kGA*))``."""
    loss = 1.0 - 1j * float(track.rail_loss_factor) * np.sign(omega)
    ei = float(track.rail_bending_stiffness) * loss
    kga = float(
        track.rail_shear_coefficient * track.rail_shear_modulus * track.rail_mass_per_length / track.rail_density
    )
    kga = kga * loss
    b = ei * kappa**2 - float(track.rail_density * track.rail_second_moment) * omega**2
    return (1.0 + b / kga) / (kappa**2 * b - float(track.rail_mass_per_length) * omega**2 * (1.0 + b / kga))


@pytest.mark.slow
def test_velocity_dependent_coefficients_against_a_dense_reference():
    """a_n(w0; v) (T12) of Table 1 with a Timoshenko rail at 300 Hz and 300 km/h, n_max 2, against a
    reference built without the library's rules, relative to max |a_n|.

    Reference, in three parts.  (1) |kappa| <= 120/m: the trapezoid of steps h = 0.03/m on the
    bay-quadrature form of the integrand (_bay_transforms, 2 x 24 nodes in xi, within 1e-11 of
    the integrand there), split at the hysteretic jump w0 + v kappa = 0.  On the analytic
    integrand it errs by about exp(-2 pi delta / h) (the narrowest pole here is 0.06/m wide), and
    by O(h^2) at the ends and the jump; measured |I(h) - I(2h)| = 2.4e-10, a quarter of
    |I(h) - I(4h)| (the h^2 regime), which bounds it.  (2) 120/m < |kappa| <= K = 346/m: the
    trapezoid of steps 0.02/m on the support form (T12b), the form that holds there (the 2 x 24
    bay quadrature aliases beyond about 180/m), compared with the bay-quadrature form at a few
    kappa first.  (3) |kappa| > K: adaptive quadrature of the free rail's transform, written here
    from the field equations.  The support part of the integrand beyond K, below 1e-4 of it, is
    left out by both; extrapolated from its decay below K, 1e-8.

    Measured: the tail beyond K is 1.5e-3 of max |a_n| (the error of the former rule, which
    stopped at K), the part 120/m < |kappa| <= K 2.8e-3 (free rail) and 3.8e-7 (support part);
    |ours - ref| = 2.9e-9.  Tolerance: the stated accuracy, 1e-6 of max |a_n| (docs/theory.md
    section 4), plus the reference's bound."""
    from scipy import integrate

    from railvib_jax import _kappa_rules, _velocity

    track = tracks.table1(rail_model="timoshenko")
    omega, v, n_max = 2 * np.pi * 300.0, 300 / 3.6, 2
    ours = np.asarray(rv.moving_receptance_coefficients(track, omega, v, n_max))
    top, k_jump = float(_kappa_rules._kappa_top(track, omega, v)), -omega / v
    chunk, compiled = 2000, {}

    def integrand(form, kappa):  # in chunks of one shape: one compilation per form
        if form not in compiled:
            compiled[form] = jax.jit(lambda kk: form(track, omega, v, kk, n_max))
        pad = -len(kappa) % chunk
        k = np.concatenate([kappa, np.full(pad, kappa[-1])]).reshape(-1, chunk)
        return np.concatenate([np.asarray(compiled[form](kk)) for kk in k])[: len(kappa)]

    def trapezoid(form, pieces, h):  # (rule of h, of 2h, of 4h) on each piece, summed
        total = np.zeros((3, 2 * n_max + 1), complex)
        for lo, hi in pieces:
            n = 4 * int(np.ceil((hi - lo) / (4 * h)))
            g = integrand(form, np.linspace(lo, hi, n + 1))
            for i, step in enumerate((1, 2, 4)):
                w = np.full(n // step + 1, (hi - lo) * step / n)
                w[[0, -1]] /= 2
                total[i] += w @ g[::step] / (2 * np.pi)
        return total

    # (1) the bay-quadrature form on |kappa| <= 120/m, split at the jump (one-sided limits).
    inner = trapezoid(_velocity._bay_transforms, [(-120.0, k_jump - 1e-9), (k_jump + 1e-9, 120.0)], 0.03)
    e2, e4 = np.max(np.abs(inner[1] - inner[0])), np.max(np.abs(inner[2] - inner[0]))
    # (2) the support form beyond, after checking it against the bay-quadrature form.
    probe = np.array([-150.0, -60.0, -3.0, 7.0, 40.0, 130.0])
    bay, support = integrand(_velocity._bay_transforms, probe), integrand(_velocity._support_transforms, probe)
    np.testing.assert_allclose(support, bay, rtol=0, atol=1e-9 * np.max(np.abs(bay)))
    outer = trapezoid(_velocity._support_transforms, [(-top, -120.0), (120.0, top)], 0.02)[0]
    # (3) the free rail beyond K.
    tail = 0.0
    for lo, hi in ((top, np.inf), (-np.inf, -top)):
        for part, unit in ((np.real, 1.0), (np.imag, 1j)):
            f = lambda k: part(_free_timoshenko(track, k, omega + v * k))  # noqa: E731
            tail += unit * integrate.quad(f, lo, hi, epsabs=0.0, epsrel=1e-12, limit=200)[0] / (2 * np.pi)
    ref = inner[0] + outer
    ref[n_max] += tail
    scale = np.max(np.abs(ref))
    assert e2 < 0.5 * e4  # converging: the error of h is below |I(h) - I(2h)|
    trap = e2
    assert trap < 1e-8 * scale
    assert abs(tail) > 1e-3 * scale  # the tail the former rule left out
    assert np.max(np.abs(ours - ref)) < 1e-6 * scale + trap


def _tail_reference(track, omega, v, top, d):
    """``(1/2pi) int_{|kappa| > top} exp(i kappa d) [W(kappa, w0 + v kappa) - W(kappa, w0)] dkappa``
    on the real line by QUADPACK (``_free_timoshenko``, or the Euler rail's ``1 / (EI* kappa^4 - m
    w^2)``), split at the hysteretic jump ``kappa = -w0 / v``: QAWO (weights cos, sin) on each piece
    to 1e5/m (the rest, below ``2 |W(1e5)| / |d|`` a side, is counted in the error); at ``d = 0`` plain
    quadrature in ``u = 1/kappa`` out to ``u = 0``.  Absolute
    tolerance 1e-10 of the tail's size ``top |W(top)|`` (relative 1e-12 on each piece).
    Returns the value and the sum of QUADPACK's error estimates."""
    from scipy import integrate

    def free(k, w):
        if track.rail_model == "timoshenko":
            return _free_timoshenko(track, k, w)
        loss = 1.0 - 1j * float(track.rail_loss_factor) * np.sign(w)
        return 1.0 / (float(track.rail_bending_stiffness) * loss * k**4 - float(track.rail_mass_per_length) * w**2)

    bracket = lambda k: free(k, omega + v * k) - free(k, omega)  # noqa: E731
    far, k_jump = 1e5, -omega / v
    size = top * max(abs(bracket(top)), abs(bracket(-top)))
    opts = dict(epsabs=1e-10 * size, epsrel=1e-12, limit=2000)
    value, error = 0j, 0.0
    for side in (1.0, -1.0):
        cuts = [top, abs(k_jump)] if side * k_jump > top else [top]
        cuts = cuts + [np.inf if d == 0 else far]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            for part, unit in ((np.real, 1.0), (np.imag, 1j)):
                g = lambda k: part(bracket(side * k))  # noqa: B023, E731
                if d == 0:
                    pieces = [integrate.quad(lambda u: g(1.0 / u) / u**2, 1.0 / hi, 1.0 / lo, **opts)]  # noqa: B023
                else:
                    pieces = [
                        integrate.quad(g, lo, hi, weight="cos", wvar=d, **opts),
                        integrate.quad(g, lo, hi, weight="sin", wvar=side * d, **opts),
                    ]
                value += unit * (pieces[0][0] + (1j * pieces[1][0] if d != 0 else 0.0))
                error += sum(p[1] for p in pieces)
        if d != 0:  # beyond 1e5/m, where |W| falls like kappa^-2 or faster
            error += 2.0 * abs(bracket(side * far)) / abs(d)
    return value / (2 * np.pi), error / (2 * np.pi)


@pytest.mark.slow
@pytest.mark.parametrize(
    "rail, f_hz, kmh",
    [
        ("timoshenko", 300.0, 100.0),
        ("timoshenko", 2000.0, 300.0),
        ("timoshenko", -940.0, 300.0),
        ("euler", 1500.0, 30.0),
    ],
)
def test_offset_tail_against_adaptive_quadrature(rail, f_hz, kmh):
    """The free rail's part of the (T16) correction beyond the rule's reach (offset_tail, along
    vertical contours in the complex kappa-plane) against QUADPACK on the real line, at offsets
    0, 0.3, +-2.5 and 17.5 m (_tail_reference: no contour, no change of branch).  The cases put
    the hysteretic jump inside the reach (300 Hz at 100 km/h, -940 Hz at 300 km/h) and beyond it
    (2000 Hz at 300 km/h, 1500 Hz at 30 km/h: the moving term changes branch in the tail).

    Measured |ours - ref| relative to |tail(d = 0)|: 1e-13 at d = 0 (Euler 6e-11); at the other
    offsets, for the Timoshenko rail, within the reference's own error (its truncation at 1e5/m:
    5e-8 at 0.3 m, 5e-9 at 2.5 m), for the Euler rail 5e-9 at 0.3 m; a 16-node contour rule errs
    by 1e-6 to 1e-5.  Tolerance: 1e-8 of |tail(0)| plus the reference's error.  For the Timoshenko rail the tail is 1e-5 to 1e-4 of max |a_n|,
    what the correction lacked before it was added."""
    from railvib_jax import _velocity

    track = TIMO if rail == "timoshenko" else tracks.table1()
    omega, v, top = 2 * np.pi * f_hz, kmh / 3.6, 120.0 if rail == "timoshenko" else 80.0
    offsets = np.array([0.0, 0.3, 2.5, -2.5, 17.5])
    ours = np.asarray(jax.jit(_velocity.offset_tail)(track, omega, v, top, offsets))
    ref = [_tail_reference(track, omega, v, top, d) for d in offsets]
    scale = abs(ref[0][0])
    for got, (want, error) in zip(ours, ref):
        assert abs(got - want) <= 1e-8 * scale + error
    if rail == "timoshenko":
        a = np.asarray(rv.moving_receptance_coefficients(track, omega, v, 1))
        assert scale > 1e-5 * np.max(np.abs(a))


def test_free_rail_pole_bound_holds():
    """Fujiwara's bound on the poles of W (free_rail_pole_bound, from the quartic's coefficients
    written out) against the roots of the same quartic found by numpy from the denominator of W
    sampled at five points (an independent expansion), for both rails, both branches, moving and
    frozen; and the bound is within a factor 4 of the largest root (Fujiwara's is within 2 of a
    quartic's largest root by its form; twice that allows for the two-term maximum)."""
    from railvib_jax import _velocity

    for track in (TIMO, tracks.table1()):
        for f_hz, v in ((0.0, 80.0), (300.0, 30.0), (2000.0, 83.0), (-940.0, 60.0), (940.0, 0.0)):
            omega = 2 * np.pi * f_hz
            for branch in (1.0, -1.0):
                bound = float(_velocity.free_rail_pole_bound(track, omega, v, branch))
                k = (np.arange(5.0) - 2.3) * (1.0 + bound)  # no sample at kappa = 0, a pole at w = 0
                den = 1.0 / np.asarray(_velocity.free_rail_transform(track, omega + v * k, k, branch))
                if track.rail_model == "timoshenko":  # the denominator of W is P / (1 + b / kGA*)
                    ei, kga = _velocity._free_rail_stiffnesses(track, branch)
                    b = ei * k**2 - float(track.rail_density * track.rail_second_moment) * (omega + v * k) ** 2
                    den = den * (1.0 + b / kga)
                roots = np.roots(np.polyfit(k, den, 4))
                assert np.max(np.abs(roots)) <= bound * (1 + 1e-6)
                assert bound <= 4.0 * np.max(np.abs(roots))


@pytest.mark.slow
def test_moving_transfer_at_offset_zero_is_the_moving_point_coefficient():
    """c_n(w0; v; 0) (T16: the low-velocity point coefficient plus the correction rule and the
    free rail's tail) against a_n(w0; v) (T12 at 4096 nodes: an independent rule, tan- and
    sinh-mapped, no subtraction, within 1e-6 of a dense reference above) for Table 1's supports
    with a 60E1 Timoshenko rail, n_max 3, at 300 and 940 Hz (100, 300 km/h) and 2000 Hz (300 km/h).

    Measured 2.5e-7 to 2.1e-6 of max |a_n| (before the tail and the Timoshenko rule's reach and
    nodes: 2.7e-5 to 5e-4).  What is left is the supports' part of the integrand beyond 120/m,
    which neither adds.  Tolerance: the stated accuracy of (T16), 1e-5 of max |c_n(0)|
    (docs/theory.md section 10)."""
    for f_hz, kmh in ((300.0, 100.0), (940.0, 100.0), (940.0, 300.0), (2000.0, 300.0)):
        omega, v = 2 * np.pi * f_hz, kmh / 3.6
        a = np.asarray(rv.moving_receptance_coefficients(TIMO, omega, v, 3, n_kappa=4096))
        c = np.asarray(rv.moving_transfer_coefficients(TIMO, omega, v, np.array([0.0, 2.5]), 3))[0]
        assert np.max(np.abs(c - a)) < 1e-5 * np.max(np.abs(a)), (f_hz, kmh)

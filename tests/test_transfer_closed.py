"""Closed-form transfer coefficients c_n(omega; d) (T15a) against the Gauss-Legendre quadrature of
(T15), the point coefficients (T10a-c), and central finite differences of their gradients.

Rounding models, relative to |c_0(omega; 0)| (the bay mean of the point receptance):

* The quadrature (the reference, at 4x its default nodes: converged to ~1e-15) evaluates
  ``G(u + d | u) = phi0(u) X phi3(-u) / L`` with ``|phi0(u)| |phi3(-u)|`` up to ``exp(2 |k| l)``
  at the arc ends (``|k|`` the largest root modulus of ``s^4 - sigma s^2 - tau``), and both
  methods use the projectors ``E_j``, whose division by ``mu_j - 1/mu_j`` (T8) magnifies
  rounding by ``B = max(1, 1 / min_j |mu_j - 1/mu_j|)`` near a band edge (``mu -> -1``: the
  pinned-pinned frequency of a soft or lossless track).  The closed form rounds like
  ``eps exp(|k| l) B`` (T15a), below that.
* The closed form's ``n != 0`` terms lose ``eps`` of the boundary terms over ``|Q(p)|``, about
  ``eps |P|^4 / |R(P)|`` (``P = -k_n^2``): at most ``eps / eta_r`` near ``k_n = 2k`` (5e-14 for
  Table 1), 1e10 eps on a lossless rail (limiting loss 1e-10) at f_pp.
* Against the point coefficients (both closed forms): ``eps exp(|k| l) B`` each, and both divide
  by ``Q(p)``.
* The projectors of ``P = J Phi(l)`` carry ``g_s = 1 / (alpha_s EI*)``: near ``alpha_s = 0`` (the
  antiresonance of a track without loss) both methods round like ``eps S``,
  ``S = l^3 / (|alpha_s| EI)`` (3e6 at 1e-3 Hz from it; 5-60 for Table 1); the closed form takes
  the jumps from the mirror symmetry there, not from ``g_s`` times a small support displacement.

Tolerance: 100 eps times the model (measured: at most 18 times it, e.g. 30 eps at omega = 0 from
the sums over nodes and harmonics; the worst differences 2.2e-12 of |c_0| with a rail loss, 2.3e-5
on the lossless rail at f_pp itself).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from conftest import assert_close

import railvib_jax as rv
from railvib_jax import _coefficients, _green, _rail, _supports, _transfer
from railvib_jax.tracks import FLOAT_FIELDS

EPS = np.finfo(float).eps
N_MAX = 8
NODES = 4 * _transfer.default_transfer_nodes(N_MAX)
OFFSETS_IN_BAYS = np.array([0.0, 0.1, 0.5, 0.999, 1.0, 1.3, 2.5, 6.7, -1.3])
LOSSLESS = rv.Track(rail_loss_factor=0.0, pad_loss_factor=0.0, ballast_damping=0.0, sleeper_loss_factor=0.0)
TRACKS = {
    "table1": rv.tracks.table1(),
    "soft": rv.tracks.table1(pad_stiffness=20e6),
    "lossless": LOSSLESS,
    "timoshenko": rv.Track(rail_model="timoshenko"),
}


def _antiresonance_hz(track):
    """Where the support receptance of a track without loss crosses zero near 740 Hz (pad and
    sleeper in antiresonance: a rigid support, ``g_s = 1 / (alpha_s EI*)`` unbounded)."""
    return scipy.optimize.brentq(lambda f: float(np.real(rv.support_receptance(track, 2 * np.pi * f))), 700.0, 780.0)


def _frequencies_hz(name, track):
    """0 to 2 kHz: static, near zero, 32 on a grid, 0.3 Hz around the pinned-pinned frequency, and
    1e-3 Hz around the antiresonance of the lossless track (1 Hz around f_pp for the others)."""
    f_pp = float(rv.pinned_pinned_frequency(track))
    extra = _antiresonance_hz(track) + np.array([-1e-3, 1e-3]) if name == "lossless" else f_pp + np.array([-1.0, 1.0])
    f_grid = np.linspace(20.0, 2000.0, 32)
    return np.concatenate([[0.0, 1e-3, 1.0], f_grid, f_pp + np.array([-0.3, -1e-4, 0.0, 1e-4, 0.3]), extra])


def _rounding_scales(track, omega):
    """``|k| l``, the band-edge factor ``B``, ``max_n |P|^4 / |R(P)|`` (n = 1..N_MAX) and the
    support stiffness ``S = l^3 / (|alpha_s| EI)`` at ``omega``."""
    rail = _rail.rail_at(track, omega)
    sig, tau = rail.sigma, rail.lam
    root = jnp.sqrt(sig * sig + 4.0 * tau)
    k2 = jnp.maximum(jnp.abs(0.5 * (sig + root)), jnp.abs(0.5 * (sig - root)))
    mu = _green.one_bay(track, omega).mu
    edge = jnp.maximum(1.0, 1.0 / jnp.min(jnp.abs(mu - 1.0 / mu)))
    p = -((2.0 * np.pi * np.arange(1, N_MAX + 1) / track.sleeper_spacing) ** 2)
    r = (p * p - 4.0 * sig * p - 16.0 * tau) * (p * p - 2.0 * sig * p + sig * sig + 4.0 * tau)
    support = track.sleeper_spacing**3 / (
        jnp.abs(_supports.support_receptance_scalar(track, omega)) * track.rail_bending_stiffness
    )
    return jnp.sqrt(k2) * track.sleeper_spacing, edge, jnp.max(p**4 / jnp.abs(r)), support


def _with(track, name, value):
    leaves, treedef = jax.tree_util.tree_flatten(track)
    leaves[FLOAT_FIELDS.index(name)] = value
    return jax.tree_util.tree_unflatten(treedef, leaves)


def _objective(track, kp, d, omega):
    """A real scalar of c_-1..c_2: a product, an imaginary and a real part, scaled to O(1)."""
    c = _transfer.offset_coefficients_scalar(_with(track, "pad_stiffness", kp), omega, d, 2)
    return jnp.real(c[2] * jnp.conj(c[1])) * 1e20 + jnp.imag(c[3]) * 1e10 + jnp.real(c[4]) * 1e11


@jax.jit
def _evaluate(track, omega, offset):
    """The closed form and the quadrature on the grid omega x offset, the rounding scales (beside
    them: XLA shares the bay operators) and the point coefficients: one program per rail model."""

    def at(w, d):
        closed = _transfer.offset_coefficients_scalar(track, w, d, N_MAX)
        quad = _transfer.offset_coefficients_scalar(track, w, d, N_MAX, NODES, method="quadrature")
        return closed, quad, _rounding_scales(track, w)

    closed, quad, scales = jax.vmap(lambda w: jax.vmap(lambda d: at(w, d))(offset))(omega)
    point = jax.vmap(lambda w: _coefficients.coefficients_scalar(track, w, N_MAX))(omega)
    return closed, quad, point, jax.tree_util.tree_map(lambda a: a[:, 0], scales)


_value_and_grad = jax.jit(jax.vmap(jax.value_and_grad(_objective, argnums=(1, 2)), in_axes=(None, 0, 0, 0)))


#: Gradient checks: offsets 0.3, 1 (an arc boundary), 1.3, 2.5 and -1.3 bays at 80 Hz and f_pp;
#: relative steps of the central differences: 1e-4 of K_p, 1e-5 of l.
GRAD_OFFSETS_IN_BAYS = np.array([0.3, 1.0, 1.3, 2.5, -1.3])
STEP_KP, STEP_D = 1e-4, 1e-5


def _grad_points(track):
    """(kp, d, omega) at the points and at their four shifted copies (kp +- h, d +- h)."""
    l, kp = float(track.sleeper_spacing), float(track.pad_stiffness)
    d = np.tile(GRAD_OFFSETS_IN_BAYS * l, 2)
    omega = 2 * np.pi * np.repeat([80.0, float(rv.pinned_pinned_frequency(track))], GRAD_OFFSETS_IN_BAYS.size)
    kps, hk, hd = np.full(d.size, kp), STEP_KP * kp, STEP_D * l
    return (
        np.concatenate([kps, kps + hk, kps - hk, kps, kps]),
        np.concatenate([d, d, d, d + hd, d - hd]),
        np.tile(omega, 5),
    )


@pytest.mark.parametrize("name", list(TRACKS))
@pytest.mark.slow
def test_closed_form_against_quadrature_and_point_coefficients(name):
    """Offsets 0 to 6.7 bays (and -1.3: reciprocity), 0-2 kHz, f_pp and (no loss) a rigid support;
    c_n(omega; 0) = a_n."""
    track = TRACKS[name]
    omega = 2 * np.pi * _frequencies_hz(name, track)
    out = _evaluate(track, omega, OFFSETS_IN_BAYS * track.sleeper_spacing)
    closed, quad, point, (kl, edge, amplification, support) = jax.tree_util.tree_map(np.asarray, out)
    assert np.all(np.isfinite(closed))
    scale = np.abs(point[:, N_MAX])
    err = np.max(np.abs(closed - quad), axis=(1, 2)) / scale
    tol = 100 * EPS * (np.exp(2 * kl) * edge + amplification + support)
    assert np.all(err <= tol), (np.max(err / tol), np.max(err))
    err_point = np.max(np.abs(closed[:, 0] - point), axis=1) / scale
    tol_point = 100 * EPS * (np.exp(kl) * edge + amplification + support)
    assert np.all(err_point <= tol_point), (np.max(err_point / tol_point), np.max(err_point))
    if name != "lossless":  # the rail loss keeps |Q(p)| away from zero: rounding everywhere
        assert np.max(err) < 5e-12, np.max(err)


@pytest.mark.parametrize("name", ["table1", pytest.param("timoshenko", marks=pytest.mark.slow)])
@pytest.mark.slow
def test_gradients_against_central_differences(name):
    """d/d(pad_stiffness) and d/d(offset) against central differences.  Relative steps h = 1e-4
    (of K_p) and 1e-5 (of l): truncation |f'''| h^2 / 6 ~ 1e-9 relative, rounding eps |f| / h
    ~ 1e-11; tolerance 1e-7 of the largest derivative."""
    track = TRACKS[name]
    l, kp = float(track.sleeper_spacing), float(track.pad_stiffness)
    values, (g_kp, g_d) = jax.tree_util.tree_map(np.asarray, _value_and_grad(track, *_grad_points(track)))
    v = values.reshape(5, -1)
    m = v.shape[1]
    g_kp, g_d = g_kp[:m], g_d[:m]
    fd_kp = (v[1] - v[2]) / (2 * STEP_KP * kp)
    fd_d = (v[3] - v[4]) / (2 * STEP_D * l)
    assert_close(g_kp * kp, fd_kp * kp, rtol=0, atol=1e-7 * np.max(np.abs(fd_kp * kp)))
    assert_close(g_d * l, fd_d * l, rtol=0, atol=1e-7 * np.max(np.abs(fd_d * l)))


def test_method_argument_is_validated():
    track = TRACKS["table1"]
    with pytest.raises(ValueError, match="method"):
        rv.transfer_coefficients(track, 0.0, 1.0, 2, method="magic")
    with pytest.raises(ValueError, match="n_nodes"):
        rv.transfer_coefficients(track, 0.0, 1.0, 2, method="quadrature", n_nodes=0)


@pytest.mark.parametrize("name", ["table1", "soft"])
@pytest.mark.slow
def test_all_offsets_at_once_against_quadrature(name):
    """``closed_cross_coefficients`` (one call for all offsets of a frequency, the shared
    frequency-only work) against the quadrature of each offset on its own, at the offsets of a
    coach (2.5, 15, 17.5, 20 m) and two in-bay ones, 0-2 kHz; tolerance as above."""
    track = TRACKS[name]
    offsets = np.array([2.5, 15.0, 17.5, 20.0, 0.1, 0.0])
    omega = 2 * np.pi * np.linspace(0.0, 2000.0, 9)

    @jax.jit
    def both(w):
        closed = _transfer.closed_cross_coefficients(track, w, offsets, N_MAX)
        quad = jax.vmap(lambda d: _transfer.quadrature_offset_coefficients_scalar(track, w, d, N_MAX, NODES))(offsets)
        return closed, quad, _rounding_scales(track, w), _coefficients.half_coefficients_scalar(track, w, 0)[0]

    for w in omega:
        closed, quad, (kl, edge, amplification, support), a0 = jax.tree_util.tree_map(np.asarray, both(w))
        err = np.max(np.abs(closed - quad)) / abs(a0)
        assert err <= 100 * EPS * (np.exp(2 * kl) * edge + amplification + support), (w, err)


@pytest.mark.parametrize("name", ["table1", "timoshenko"])
def test_jets_against_forward_mode(name):
    """``_jets``: ``Psi(x)``, ``d Psi / d tau`` (Euler: the series differentiated term by term,
    ``_euler_jets``) and ``Psi(2 x)`` (from the first row of ``Psi(x)^2``) against the rail's
    Krylov series at ``2 x`` and ``jax.jvp`` of that series in ``tau``, over a bay at 0-2 kHz."""
    track = TRACKS[name]
    x = np.array([0.0, 0.05, 0.3, 0.6])

    def series(rail, tau, xs):
        z, o = jnp.zeros_like(tau), jnp.ones_like(tau)
        comp = jnp.stack([jnp.stack([z, o, z, z]), jnp.stack([z, z, o, z]), jnp.stack([z, z, z, o])])
        comp = jnp.concatenate([comp, jnp.stack([tau, z, rail.sigma + z, z])[None]])
        companion = _rail.Rail(rail.model, tau, rail.sigma, comp, rail.load)
        return jax.vmap(lambda xi: _rail.transfer_matrix(companion, xi))(xs)

    @jax.jit
    def both(w):
        rail = _rail.rail_at(track, w)
        ref, d_ref = jax.jvp(lambda tau: series(rail, tau, x), (rail.lam,), (jnp.ones_like(rail.lam),))
        return _transfer._jets(rail, x), (ref, d_ref, series(rail, rail.lam, 2.0 * x))

    for w in 2 * np.pi * np.array([0.0, 1.0, 300.0, 2000.0]):
        got, want = jax.tree_util.tree_map(np.asarray, both(w))
        for g, r in zip(got, want):
            assert np.max(np.abs(g - r)) <= 1e-14 * np.max(np.abs(r)), (w, np.max(np.abs(g - r)) / np.max(np.abs(r)))


def test_euler_form_entries_are_the_derivative_forms():
    """The Euler forms from static integers (``_form_entries``: one monomial ``C lam^e`` per entry)
    against ``_derivative_forms`` (the Cayley-Hamilton sums, written for any rail) at several
    frequencies: the same entries, and every entry left out is zero."""
    for w in 2 * np.pi * np.array([0.0, 50.0, 900.0]):
        rail = _rail.rail_at(TRACKS["table1"], w)
        forms = np.asarray(_transfer._derivative_forms(rail))
        kept = np.zeros_like(forms)
        for j, entries in enumerate(_transfer._form_entries(rail)):
            for a, b, g in entries:
                kept[j, a, b] = np.asarray(g)
        assert np.max(np.abs(kept - forms)) <= 1e-15 * np.max(np.abs(forms)), w


@pytest.mark.slow
def test_harmonic_window_against_all_harmonics():
    """``closed_cross_coefficients`` for the window ``k = first..first + 2 n`` (``first`` traced,
    as in the train windows of T17b) against the same harmonics of the full ``-2n..2n`` call (the
    phases ``exp(-i k r)`` are products from different starts: rounding of a few eps per step)."""
    track = TRACKS["soft"]
    n = 4
    offsets = np.array([2.5, 15.0, 0.1, 0.0])
    window = jax.jit(lambda w, k0: _transfer.closed_cross_coefficients(track, w, offsets, n, k0))
    for w in 2 * np.pi * np.array([0.0, 40.0, 700.0]):
        full = np.asarray(_transfer.closed_cross_coefficients(track, w, offsets, 2 * n))
        for first in range(-2 * n, 1):
            got = np.asarray(window(w, float(first)))
            want = full[:, first + 2 * n : first + 4 * n + 1]
            assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want)), (w, first)

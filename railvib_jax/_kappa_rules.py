"""The wavenumber rules of the velocity-dependent coefficients (T12, T16): the poles of the
integrand as zeros of the dispersion polynomial at the moving frequency, and the Gauss-Legendre
panels split and clustered at them (docs/theory.md section 4).

The integrand of (T12) has poles a distance ``~ beta`` (the wave's decay, Np/m) from the real
line wherever a free wave at ``w0 + v kappa`` has the wavenumber ``kappa`` (modulo ``2 pi / l``):
0.007 1/m for soft pads on a lossless rail, narrower than any fixed rule's spacing.  The rules
split at each pole and cluster their nodes there with a ``sinh`` map of the pole's width.

The Timoshenko rail's integrand decays like ``kappa^-2`` and keeps poles of weight out to
``|kappa| ~ 100/m``; its rule (:func:`timoshenko_rule`) is denser, with half of its breakpoints
given to poles, and is completed by a wavenumber tail evaluated in railvib_jax._velocity.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import _green, _inputs
from ._quadrature import gauss_legendre

__all__ = [
    "default_kappa_nodes",
    "dispersion_zeros",
    "floquet_zeros",
    "FLOQUET_POLE_WIDTH",
    "integrand_poles",
    "rule_panels",
    "half_panels",
    "split_rule",
    "kappa_rule",
    "correction_rule",
    "timoshenko_rule",
    "CORRECTION_NODES",
    "TIMOSHENKO_CORRECTION_KAPPA",
    "TIMOSHENKO_CORRECTION_FACTOR",
    "VELOCITY_TRANSFER_RANGE",
]


def default_kappa_nodes() -> int:
    """Wavenumber nodes of the kappa-integral (T12), about (:func:`rule_panels`): within a few
    1e-6 of max |a_n| for the Euler tracks of tests/test_velocity.py (against 4096 nodes and a
    dense trapezoid).  The Timoshenko rail's rule spends ``TIMOSHENKO_NODE_FACTOR`` times as
    many nodes on a cheaper form of the integrand (:func:`timoshenko_rule`): within 4e-8 of
    max |a_n| for Table 1's supports at 300-2000 Hz and 100-300 km/h against a dense reference
    (docs/theory.md section 4; tests/test_timoshenko.py)."""
    return 1024


#: Poles of the (T12) integrand are looked for on ``|kappa| <= POLE_SCAN_KAPPA`` [1/m] (space
#: harmonics up to about 12 on a 0.6 m bay; beyond, their residues are below 1e-5 of the total).
POLE_SCAN_KAPPA = 120.0
#: Spacing [1/m] of the scan's starting points: poles closer than this are found as one.
POLE_SCAN_STEP = 0.04
#: Newton steps from each starting point of the scan.
POLE_NEWTON_STEPS = 4
#: Gauss-Legendre nodes on each half panel of the (T12) rule.
HALF_PANEL_NODES = 8


def _newton_step(track, omega, speed, kappa):
    """One Newton step on ``D(kappa) = 0`` (:func:`railvib_jax._green.dispersion_polynomial` at
    the moving frequency ``omega + v kappa``) from a real ``kappa`` [1/m]: the complex root
    estimate ``kappa - D / D'`` (``D`` is analytic, so its derivative along the real line is
    the complex one)."""
    f = lambda k: _green.dispersion_polynomial(track, omega + speed * k, k)  # noqa: E731
    d, dd = jax.jvp(f, (kappa,), (jnp.ones_like(kappa),))
    return kappa - d / dd


def dispersion_zeros(track, omega, rate, low, high, n_scan: int, n_zeros):
    """Zeros of ``D(kappa) = (cos kappa l - c_1)(cos kappa l - c_2)`` at the frequency ``omega +
    rate kappa`` (T7) with real part in ``[low, high]`` [1/m], nearest ``kappa = 0`` first:
    ``(real part [1/m], |imaginary part| [1/m], found)``, each of shape ``(n_zeros,)``.

    Newton's method from ``n_scan`` real starting points (cell centres on ``[low, high]``),
    ``POLE_NEWTON_STEPS`` steps (a rolled loop: one copy of the dispersion kernel to compile),
    the real part kept after each; a zero counts once, for the starting point whose cell holds
    its real part.

    ``rate`` may also be a tuple of rates with ``n_zeros`` a tuple of counts: one search,
    batched over the rates (one kernel copy for all), and a tuple of results.
    """
    start = low + (high - low) * (np.arange(n_scan) + 0.5) / n_scan

    def newton(r):
        step = jax.vmap(lambda k: _newton_step(track, omega, r, k))

        def body(_, carry):
            kappa, _ = carry
            z = step(kappa)
            return jnp.clip(jnp.where(jnp.isfinite(z.real), z.real, kappa), low, high), z

        kappa0 = jnp.asarray(start, dtype=jnp.float64)
        return jax.lax.fori_loop(0, POLE_NEWTON_STEPS, body, (kappa0, jnp.zeros(kappa0.shape, jnp.complex128)))[1]

    def select(z, count):
        found = (jnp.abs(z.real - start) <= 0.5 * (high - low) / n_scan) & jnp.isfinite(z.real) & jnp.isfinite(z.imag)
        order = jnp.argsort(jnp.where(found, jnp.abs(z.real), jnp.inf))[:count]
        return z.real[order], jnp.abs(z.imag[order]), found[order]

    if not isinstance(rate, tuple):
        return select(newton(rate), n_zeros)
    zs = jax.vmap(newton)(jnp.stack([jnp.asarray(r, dtype=jnp.float64) for r in rate]))
    return tuple(select(zs[i], count) for i, count in enumerate(n_zeros))


#: Half-width [1/m] above which :func:`floquet_zeros` leaves a zero out: a pole that wide is
#: smooth on the correction rule's panels (about 1/m wide near ``kappa = 0``, 32 nodes each), and
#: the strongly evanescent waves' zeros, 1-5/m wide, would take the slots of the narrow ones.
FLOQUET_POLE_WIDTH = 1.0


def floquet_zeros(track, omega, k_top, n_zeros: int):
    """The zeros of :func:`dispersion_zeros` at ``rate = 0`` (the frozen frequency ``omega``
    [rad/s]) with real part in ``[-k_top, k_top]`` [1/m], in closed form: ``D(kappa) = (cos kappa
    l - c_1)(cos kappa l - c_2)`` with ``c_1, c_2`` fixed, so ``kappa = (+-arccos c_i + 2 pi j) /
    l``, every bay harmonic of both waves, less those wider than ``FLOQUET_POLE_WIDTH``.  Same
    output as there; each of the four progressions gives at most ``n_zeros`` of the zeros
    nearest ``kappa = 0``, so ``|j| <= n_zeros + 1``."""
    bay = _green._bay_map(track, omega)
    theta = jnp.arccos(jnp.stack(_green._stable_quadratic_roots(bay.b, bay.d)) + 0j)
    j = np.arange(-(n_zeros + 1), n_zeros + 2)
    z = ((jnp.concatenate([theta, -theta])[:, None] + 2.0 * np.pi * j[None, :]) / track.sleeper_spacing).ravel()
    found = (jnp.abs(z.real) <= k_top) & (jnp.abs(z.imag) <= FLOQUET_POLE_WIDTH)
    order = jnp.argsort(jnp.where(found, jnp.abs(z.real), jnp.inf))[:n_zeros]
    return z.real[order], jnp.abs(z.imag[order]), found[order]


def integrand_poles(track, omega, speed, n_poles: int):
    """The poles of the (T12) integrand nearest ``kappa = 0``: ``(centre [1/m], half-width [1/m],
    found)``, each of shape ``(n_poles,)``.

    The integrand ``g_n(w0 + v kappa, kappa)`` has a pole wherever a free Floquet wave at the
    moving frequency ``w0 + v kappa`` has the wavenumber ``kappa`` modulo ``2 pi / l``: the
    zeros of ``D(kappa) = (cos kappa l - c_1)(cos kappa l - c_2)`` (T7), complex, a distance
    ``~ beta / |1 - v / c_g|`` from the real line (``beta`` the wave's decay [Np/m], ``c_g``
    its group velocity).  In a pass band with light damping (soft pads, a lossless rail) that
    is 0.01 1/m or less.  Found by :func:`dispersion_zeros` from starting points
    ``POLE_SCAN_STEP`` apart on ``|kappa| <= POLE_SCAN_KAPPA``.
    """
    k_scan = jnp.minimum(POLE_SCAN_KAPPA, _kappa_top(track, omega, speed))
    n_scan = int(round(2.0 * POLE_SCAN_KAPPA / POLE_SCAN_STEP))
    return dispersion_zeros(track, omega, speed, -k_scan, k_scan, n_scan, n_poles)


def _kappa_top(track, omega, speed):
    """The rule's reach ``K = min(1000, 0.9 (w_max - |w0|) / v)`` [1/m]: every frequency
    ``w0 + v kappa`` stays in the validated range."""
    return jnp.minimum(1000.0, 0.9 * (_inputs.max_omega(track) - jnp.abs(omega)) / speed)


def rule_panels(n_kappa: int) -> tuple[int, int]:
    """``(uniform panels, pole slots)`` of the (T12) rule for a budget of ``n_kappa`` nodes:
    ``n_kappa // (2 HALF_PANEL_NODES)`` panels (at least 3), a third of the breakpoints given to
    poles; the rule has ``2 HALF_PANEL_NODES`` nodes per panel."""
    panels = max(3, n_kappa // (2 * HALF_PANEL_NODES))
    n_poles = (panels - 1) // 3
    return panels - 1 - n_poles, n_poles


def half_panels(edge, length, width, is_pole, n_nodes: int = HALF_PANEL_NODES):
    """Nodes and weights, shape ``(panels, n_nodes)``, on ``[edge, edge + length]`` (``length``
    signed; arrays of panels): Gauss-Legendre, clustered at ``edge`` by ``x = edge + width
    sinh(u)`` where a pole sits there, which makes a Lorentzian of half-width ``width`` smooth in
    ``u``."""
    t, w = gauss_legendre(n_nodes)
    t, w = t[None, :], w[None, :]
    safe = jnp.where(is_pole, jnp.maximum(width, 1e-9 * jnp.abs(length) + 1e-300), 1.0)[:, None]
    u_top = jnp.arcsinh(jnp.abs(length)[:, None] / safe)
    u = u_top * t
    x_pole = edge[:, None] + jnp.sign(length)[:, None] * safe * jnp.sinh(u)
    w_pole = safe * jnp.cosh(u) * u_top * w
    x_flat = edge[:, None] + length[:, None] * t
    w_flat = jnp.abs(length)[:, None] * w
    return jnp.where(is_pole[:, None], x_pole, x_flat), jnp.where(is_pole[:, None], w_pole, w_flat)


def split_rule(points, widths, is_pole, n_nodes: int):
    """Composite Gauss-Legendre rule on the breakpoints ``points`` (any order): nodes and weights
    of shape ``(panels, n_nodes)``.  Each panel between neighbouring breakpoints is halved, each
    half clustered at its breakpoint where that is a pole of half-width ``widths``
    (:func:`half_panels`)."""
    order = jnp.argsort(points)
    points, widths, is_pole = points[order], widths[order], is_pole[order]
    half = 0.5 * (points[1:] - points[:-1])
    x_left, w_left = half_panels(points[:-1], half, widths[:-1], is_pole[:-1], n_nodes // 2)
    x_right, w_right = half_panels(points[1:], -half, widths[1:], is_pole[1:], n_nodes - n_nodes // 2)
    return jnp.concatenate([x_left, x_right], axis=1), jnp.concatenate([w_left, w_right], axis=1)


def _mirrored_poles(track, omega, speed, n_poles: int):
    """:func:`integrand_poles` searched at ``|w0|`` on the primal values and mirrored: the integrand
    at ``-w0`` is the conjugate mirror image of that at ``w0``, so the rule for ``-w0`` is exactly
    the mirror image, ``a_m(-w0) = conj(a_-m(w0))``.  ``(centre [1/m], half-width [1/m], found)``."""
    flip = jnp.where(omega < 0, -1.0, 1.0)
    centre, width, found = integrand_poles(*jax.lax.stop_gradient((track, flip * omega, speed)), n_poles)
    return flip * centre, width, found


def kappa_rule(track, omega, speed, n_kappa: int):
    """Nodes ``kappa`` [1/m] and weights (the ``dkappa / 2 pi`` included) of the (T12) integral.

    For the Timoshenko rail: all nodes of :func:`timoshenko_rule` (central, inner and outer
    rules), which reach ``K`` as this one does; the tail beyond ``K`` is not part of it.

    Composite Gauss-Legendre in ``theta``, ``kappa = c tan theta`` (``c = 2 pi / l``; the
    integrand decays like ``kappa^-4``, Timoshenko ``kappa^-2``), on ``|kappa| <= K``
    (:func:`_kappa_top`).  Breakpoints: a uniform grid in ``theta``, the point where ``w0 + v
    kappa = 0`` (hysteretic losses jump there), and the poles of :func:`integrand_poles`, at
    which the nodes cluster with the pole's half-width.  The poles only place nodes, so they are
    found from the primal values (no derivative flows through the search).
    """
    if track.rail_model == "timoshenko":
        (k_c, w_c), (k_s, w_s), _ = timoshenko_rule(track, omega, speed, n_kappa)
        return jnp.concatenate([k_c, k_s]), jnp.concatenate([w_c, w_s])
    l = track.sleeper_spacing
    c = 2.0 * np.pi / l  # mapping scale [1/m]: the first bay harmonic
    n_base, n_poles = rule_panels(n_kappa)
    k_top = _kappa_top(track, omega, speed)
    theta_top = jnp.arctan(k_top / c)
    fixed = [
        theta_top * np.linspace(-1.0, 1.0, n_base + 1),
        jnp.clip(jnp.arctan(-omega / (speed * c)), -theta_top, theta_top)[None],
    ]
    poles = [jnp.zeros(0)] * 2 + [jnp.zeros(0, dtype=bool)]
    if n_poles:
        centre, width, found = _mirrored_poles(track, omega, speed, n_poles)
        theta_p = jnp.where(found, jnp.arctan(centre / c), theta_top)
        poles = [theta_p, width / (c * (1.0 + (centre / c) ** 2)), found]  # half-width in theta
    theta = jnp.concatenate(fixed + poles[:1])
    width = jnp.concatenate([jnp.ones(n_base + 2), poles[1]])
    is_pole = jnp.concatenate([jnp.zeros(n_base + 2, dtype=bool), poles[2]])
    th, w_th = (a.ravel() for a in split_rule(theta, width, is_pole, 2 * HALF_PANEL_NODES))
    return c * jnp.tan(th), w_th * (c / jnp.cos(th) ** 2) / (2.0 * np.pi)


#: The Timoshenko rule's nodes per node of ``n_kappa`` in its inner rule (:func:`timoshenko_rule`;
#: the outer rule has half as many): its integrand (the lattice form, T12c) needs no quadrature over
#: the bay, so its nodes are cheap.
TIMOSHENKO_NODE_FACTOR = 4
#: Half-width [1/m] of the Timoshenko rule's central rule, whose panels are split at the two
#: poles nearest 0 and at the hysteretic jump.
CENTRAL_KAPPA = 1.0
#: A breakpoint of the Timoshenko rule's uniform grid closer than this fraction of the grid's
#: spacing to a pole is moved onto it, so that no plain half panel starts next to a pole.
POLE_SNAP = 0.25


def timoshenko_rule(track, omega, speed, n_kappa: int):
    """The (T12) rule of the Timoshenko rail: ``((kappa_c, w_c), (kappa, w), K)``, nodes [1/m] and
    weights (``dkappa / 2 pi`` included) of the central rule and of the inner and outer rules
    (the integrand is the lattice form (T12c) on all three); ``K`` [1/m]
    (:func:`_kappa_top`) is their reach.

    * Central rule, ``|kappa| <= CENTRAL_KAPPA``: four Gauss-Legendre panels of ``2
      HALF_PANEL_NODES`` nodes, split at ``w0 + v kappa = 0`` and at the two poles nearest 0
      where they fall inside.
    * Inner rule, ``CENTRAL_KAPPA < |kappa| <= K_1 = min(K, POLE_SCAN_KAPPA)``:
      ``TIMOSHENKO_NODE_FACTOR n_kappa`` nodes, composite Gauss-Legendre in ``theta``, ``kappa =
      c sinh theta`` (``c = 2 pi / l``; the integrand's weight falls like ``kappa^-2`` and its
      poles stand about ``2 pi / l`` apart, so nodes thin out like ``1 / |kappa|``); breakpoints
      a uniform grid, ``+-CENTRAL_KAPPA``, the hysteretic jump and, for half of them, the poles
      of :func:`integrand_poles` nearest ``kappa = 0``, at which the nodes cluster (the grid's
      points within ``POLE_SNAP`` of its spacing of a pole are moved onto it).
    * Outer rule, ``K_1 < |kappa| <= K``: ``TIMOSHENKO_NODE_FACTOR n_kappa / 4`` nodes a side,
      Gauss-Legendre panels uniform in ``log |kappa|`` and split at the hysteretic jump.  There
      the integrand is the free rail's (:func:`railvib_jax._velocity.free_rail_transform`) plus
      a part 1e-4 of it at most, whose poles are not resolved: measured 0.2-2 % of that part, at
      most 2e-8 of max |a_n|, at 300-2000 Hz and 100-300 km/h (Table 1's supports).
    """
    l = track.sleeper_spacing
    c = 2.0 * np.pi / l
    npp = 2 * HALF_PANEL_NODES
    k_top = jnp.maximum(_kappa_top(track, omega, speed), 1e-9)
    k_in = jnp.minimum(k_top, POLE_SCAN_KAPPA)
    k_c = jnp.minimum(CENTRAL_KAPPA, k_in)
    k_jump = -omega / speed
    panels = max(8, TIMOSHENKO_NODE_FACTOR * n_kappa // npp)
    n_poles = (panels - 1) // 2
    n_base = panels - 3 - n_poles
    centre, width, found = _mirrored_poles(track, omega, speed, max(n_poles, 2))

    # Central rule, in kappa.
    inside = found[:2] & (jnp.abs(centre[:2]) < k_c)
    points = jnp.concatenate([jnp.stack([-k_c, k_c, jnp.clip(k_jump, -k_c, k_c)]), jnp.where(inside, centre[:2], k_c)])
    widths = jnp.concatenate([jnp.ones(3), width[:2]])
    is_pole = jnp.concatenate([jnp.zeros(3, dtype=bool), inside])
    x, w = split_rule(points, widths, is_pole, npp)
    central = (x.ravel(), w.ravel() / (2.0 * np.pi))

    # Inner rule, in theta = asinh(kappa / c).
    theta_top, theta_c = jnp.arcsinh(k_in / c), jnp.arcsinh(k_c / c)
    theta_p = jnp.where(found, jnp.arcsinh(centre / c), theta_top)[:n_poles]
    width_p = (width / jnp.sqrt(c**2 + centre**2))[:n_poles]  # half-width in theta
    found = found[:n_poles]
    grid = theta_top * np.linspace(-1.0, 1.0, n_base + 1)
    gap = jnp.abs(grid[1:-1, None] - theta_p[None, :]) + jnp.where(found, 0.0, jnp.inf)[None, :]
    nearest = jnp.argmin(gap, axis=1)
    snap = jnp.min(gap, axis=1) < POLE_SNAP * 2.0 * theta_top / n_base
    grid = jnp.concatenate([grid[:1], jnp.where(snap, theta_p[nearest], grid[1:-1]), grid[-1:]])
    fixed = jnp.stack([-theta_c, theta_c, jnp.clip(jnp.arcsinh(k_jump / c), -theta_top, theta_top)])
    points = jnp.concatenate([grid, fixed, theta_p])
    widths = jnp.concatenate([jnp.ones(1), jnp.where(snap, width_p[nearest], 1.0), jnp.ones(4), width_p])
    is_pole = jnp.concatenate([jnp.zeros(1, dtype=bool), snap, jnp.zeros(4, dtype=bool), found])
    th, w_th = (a.ravel() for a in split_rule(points, widths, is_pole, npp))
    central_share = jnp.abs(th) < theta_c  # nodes left to the central rule, moved where (T12b) is finite
    k_inner = jnp.where(central_share, k_c, c * jnp.sinh(th))
    w_in = jnp.where(central_share, 0.0, w_th * c * jnp.cosh(th))

    # Outer rule, in t = log |kappa| on each side.
    n_out = max(1, TIMOSHENKO_NODE_FACTOR * n_kappa // (4 * npp))
    t_in, t_top = jnp.log(k_in), jnp.log(jnp.maximum(k_top, k_in))
    nodes, weights = [k_inner], [w_in]
    for side in (1.0, -1.0):
        t_jump = jnp.where(side * k_jump > 0, jnp.log(jnp.clip(jnp.abs(k_jump), k_in, jnp.exp(t_top))), t_top)
        points = jnp.concatenate([t_in + (t_top - t_in) * np.linspace(0.0, 1.0, n_out + 1), t_jump[None]])
        t, w_t = (a.ravel() for a in split_rule(points, jnp.ones(n_out + 2), jnp.zeros(n_out + 2, dtype=bool), npp))
        nodes.append(side * jnp.exp(t))
        weights.append(w_t * jnp.exp(t))
    return central, (jnp.concatenate(nodes), jnp.concatenate(weights) / (2.0 * np.pi)), k_top


#: The velocity correction of the transfer coefficients is integrated over ``|kappa| <= K_c``
#: [1/m]: beyond it the correction decays like ``kappa^-7`` (viscous loss) or, where the sign of
#: the frequency flips (hysteretic loss), like ``eta / (EI kappa^4)``, below ``2 eta / (3 EI K_c^3)``
#: in all; that free rail's part of it is added (railvib_jax._velocity.offset_tail).
CORRECTION_KAPPA = 80.0
#: Nodes of the correction rule (:func:`correction_rule`).  Measured at 220 km/h, n_max 3,
#: offsets 0, 2.5 and 17.5 m, against 6144 nodes, relative to max |c_n(d = 0)|: Table 1 at 940 Hz
#: 1.1e-7 (the 17.5 m offset; 3e-11 at the others); 60 MN/m viscous pads on a lossless rail
#: (poles 0.007 /m wide) at 940 Hz 4.8e-7 (3.2e-10) (benchmarks/results/velocity_rule.json).  The
#: truncation at ``K_c = 40`` instead of 80 changes the result by 3e-6 of ``|a_0|`` (Table 1)
#: without the free rail's tail.
CORRECTION_NODES = 3072
#: The Timoshenko rail's correction reaches ``K_c = POLE_SCAN_KAPPA``: its bracket decays only
#: like ``kappa^-2``, and beyond ``K_c`` only the free rail's part is added
#: (railvib_jax._velocity.offset_tail), while the supports' part of the integrand (T12b) is
#: 1e-4 of ``W`` beyond 120/m and more at 80/m.  Measured at d = 0 against (T12) at 4096 nodes
#: (60E1 on Table 1's supports, 940 Hz, 100 and 300 km/h): 2.8e-6 and 3.3e-6 of max |a_n| with
#: ``K_c = 80``, 5e-7 and 1.2e-6 with 120 (both with twice the nodes).
TIMOSHENKO_CORRECTION_KAPPA = POLE_SCAN_KAPPA
#: The Timoshenko rail's correction rule has this many times ``n_kappa`` nodes: its poles
#: keep their weight out to ``K_c`` (the bracket decays like ``kappa^-2``), about one per ``2 pi /
#: l`` per wave and term, more than the Euler rule's pole slots (``CORRECTION_NODES`` nodes
#: are 1.6e-4 off at 940 Hz, 100 km/h; twice as many 2.8e-6, four times 2.4e-6, with ``K_c =
#: 80``).
TIMOSHENKO_CORRECTION_FACTOR = 2
#: Offsets [m] up to which the velocity correction of a transfer coefficient is computed.  The
#: rule resolves ``exp(i kappa d)`` at 17.5 m (the errors above) and not at 100 m; beyond this
#: range the low-velocity transfer (T15) is used: the coupling there is the far tail of the
#: deflection bowl and its velocity correction is a fraction ``v / c`` (wave speed) of that.
VELOCITY_TRANSFER_RANGE = 25.0


#: Gauss-Legendre nodes on each panel of the correction rule (both halves together).
CORRECTION_PANEL_NODES = 32
#: One breakpoint in this many is a pole slot (measured: a half gives 1e-6 where a third gives
#: 7e-6 at 3072 nodes; there are many poles, one per bay harmonic of each lightly damped wave).
CORRECTION_POLE_SHARE = 2


def correction_rule(track, omega, speed, n_kappa: int):
    """Nodes and weights (``1/2pi`` included) of the (T16) correction on ``|kappa| <= K_c``, and
    ``K_c`` [1/m] (``CORRECTION_KAPPA``, or less where the moving frequency would leave the
    validated range), where the free rail's tail takes over (railvib_jax._velocity.offset_tail).
    The Timoshenko rail's rule reaches ``TIMOSHENKO_CORRECTION_KAPPA`` with
    ``TIMOSHENKO_CORRECTION_FACTOR`` times the nodes.

    Composite Gauss-Legendre, ``CORRECTION_PANEL_NODES`` nodes per panel.  Breakpoints: a grid
    ``kappa = K_c sinh(3 t) / sinh 3`` on uniform ``t`` (panels about 1 /m wide near ``kappa =
    0``, where the correction and ``exp(i kappa d)`` must both be resolved, widening outwards
    where the correction has decayed like ``kappa^-7``), ``kappa = 0`` and the point where ``w0 +
    v kappa = 0`` (hysteretic losses jump there), and the poles of both terms of the bracket,
    at which the nodes cluster with the pole's half-width (:func:`split_rule`): the zeros of
    the dispersion polynomial at the moving frequency ``w0 + v kappa`` (the moving term, by the
    search of (T12)) and at ``w0`` (the frozen term, in closed form: :func:`floquet_zeros`).  In
    a pass band with light damping these are 0.01 /m wide or less, far narrower than any fixed
    grid.  One breakpoint in ``CORRECTION_POLE_SHARE`` is a pole slot, shared between the two
    terms, nearest ``kappa = 0`` first.  As in (T12) the zeros are found at ``|w0|`` on the
    primal values and mirrored, so that the rule at ``-w0`` is the mirror image of the rule at
    ``w0``.
    """
    timoshenko = track.rail_model == "timoshenko"
    reach = TIMOSHENKO_CORRECTION_KAPPA if timoshenko else CORRECTION_KAPPA
    panels = max(3, n_kappa * (TIMOSHENKO_CORRECTION_FACTOR if timoshenko else 1) // CORRECTION_PANEL_NODES)
    n_poles = (panels - 1) // CORRECTION_POLE_SHARE
    n_base = panels - 1 - n_poles
    k_top = jnp.minimum(reach, 0.9 * (_inputs.max_omega(track) - jnp.abs(omega)) / speed)
    grid = k_top * np.sinh(3.0 * np.linspace(-1.0, 1.0, n_base - 1)) / np.sinh(3.0)
    fixed = [grid, jnp.zeros(1), jnp.clip(-omega / speed, -k_top, k_top)[None]]
    n_fixed = grid.size + 2
    points, widths, is_pole = fixed, [jnp.ones(n_fixed)], [jnp.zeros(n_fixed, dtype=bool)]
    if n_poles:
        flip = jnp.where(omega < 0, -1.0, 1.0)
        n_scan = int(round(2.0 * reach / POLE_SCAN_STEP))
        primal = jax.lax.stop_gradient((track, flip * omega, speed, k_top))
        # The moving term's zeros by the search; the frozen term's in closed form.
        searches = (
            dispersion_zeros(*primal[:3], -primal[3], primal[3], n_scan, n_poles - n_poles // 2),
            floquet_zeros(primal[0], primal[1], primal[3], n_poles // 2),
        )
        for centre, width, found in searches:
            points.append(jnp.where(found, flip * centre, k_top))
            widths.append(width)
            is_pole.append(found)
    kappa, weights = split_rule(
        jnp.concatenate(points), jnp.concatenate(widths), jnp.concatenate(is_pole), CORRECTION_PANEL_NODES
    )
    return kappa.ravel(), weights.ravel() / (2.0 * np.pi), k_top

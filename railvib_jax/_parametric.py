"""Parametric excitation: the wheel/rail response at the sleeper-passing frequency.

A vehicle with static load ``P`` and contact-point dynamic stiffness ``D(w) = 1/alpha_veh``
rolls at speed ``v`` over the periodically supported rail.  The rail displacement at the
contact point is ``y_v(t) = sum_m x_m exp(-i W_m t)``, ``W_m = 2 pi m v / l``, and
(Nordborg eq. 15, y upwards; docs/theory.md section 6)

    x_m = - sum_n a_{m-n}(W_n) D(W_n) x_n  -  P a_m(0),      m, n = -N..N,

i.e. ``x = A x + b``.  The dynamic contact force on the rail at harmonic ``n`` is
``F_n = -D(W_n) x_n`` and the wheel displacement ``x_n + F_n / k_H``.

The coefficients are the closed-form ``a_j`` of :mod:`._coefficients` (no quadrature): the
static row ``a_j(0)`` depends on the track alone, so under ``vmap`` over speeds it is computed
once per track, and each speed needs the bay operators at ``W_1..W_N`` only.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _inputs, tracks
from . import _linalg as la
from ._coefficients import half_coefficients_scalar
from ._kappa_rules import default_kappa_nodes
from ._static import static_half_coefficients
from ._velocity import moving_coefficients_scalar
from .trains import Train

__all__ = [
    "ParametricResponse",
    "parametric_response",
    "sleeper_passing_amplitude",
    "DEFAULT_HARMONICS",
    "NEAR_SINGULAR_MARGIN",
    "SOLVERS",
]

#: Harmonics N (m = -N..N) kept by default.  Accuracy (tests/test_parametric.py, measured
#: against N = 12 for every track of the seed's Figs. 6-13, rigid 600 kg wheel, f_s = 5-150 Hz):
#: worst relative change of 2|x_1|: N = 3: 3.4e-5, N = 4: 2.0e-6, N = 5: 4.3e-7.  The default
#: accuracy is 1e-5 relative on 2|x_1|, so N = 4.
DEFAULT_HARMONICS = 4
#: The stated default accuracy: relative error of 2|x_1| from the truncation (see above).
DEFAULT_ACCURACY = 1e-5

#: ``near_singular`` is set when an eigenvalue of A lies within this distance of 1, i.e. when
#: the truncated system amplifies by more than 1/margin = 1000 (a resonance with Q > 1000,
#: far beyond any damped track: Table 1 and the figure variants stay above 0.1).
NEAR_SINGULAR_MARGIN = 1e-3

SOLVERS = ("direct", "iteration", "three-term")


class ParametricResponse(NamedTuple):
    """Result of :func:`parametric_response` (SI units).

    Attributes:
        x: complex ``x_{-N..N}`` [m], rail displacement at the contact point, index ``N + m``.
        rail_amplitude: ``2 |x_m|`` for m = 1..N [m] (peak amplitude of each harmonic).
        wheel_amplitude: ``2 |x_m + F_m / k_H|`` for m = 1..N [m].
        contact_force: complex dynamic contact force on the rail ``F_m = -D(W_m) x_m`` [N],
            m = 1..N (peak amplitude ``2 |F_m|``).
        frequencies_hz: ``m f_s`` for m = 1..N [Hz].
        spectral_radius: max |eigenvalue| of A [-] (the iteration converges iff < 1);
            ``None`` unless ``diagnostics=True`` or ``solver="iteration"``.
        singularity_margin: ``min |1 - eigenvalue of A|`` [-]; 1/margin bounds the
            amplification of the truncated system (``None`` without diagnostics).
        near_singular: ``singularity_margin < NEAR_SINGULAR_MARGIN`` (parametric
            instability of the truncated system; ``None`` without diagnostics).
        iterations: iterations used by the ``iteration`` solver (0 otherwise).
        converged: the solver's convergence test passed (always True for ``direct`` and
            ``three-term``).
    """

    x: jax.Array
    rail_amplitude: jax.Array
    wheel_amplitude: jax.Array
    contact_force: jax.Array
    frequencies_hz: jax.Array
    spectral_radius: jax.Array | None
    singularity_margin: jax.Array | None
    near_singular: jax.Array | None
    iterations: jax.Array
    converged: jax.Array


def coefficient_table(track, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0):
    """``(a_j(0), a_j(W_n))``: the static row (2 (2N) + 1,) and the rows n = 1..N [m/N].

    ``j = -2N..2N``; ``a_j(W_n)`` is the low-velocity coefficient (T10) or, with
    ``low_velocity=False``, the moving-point one at ``speed`` (T12).  The low-velocity static
    row of the Euler rail is the static lattice's (T26).
    """
    n = n_harmonics
    w1 = 2.0 * jnp.pi * speed / track.sleeper_spacing
    if low_velocity:  # a_-j = a_j: only j >= 0 is computed, then mirrored
        # The static row is independent of the speed, so vmap over speeds hoists it out of the
        # batch.  For the Euler rail it comes from the static lattice (T26), not from a second
        # copy of the Floquet kernel: the same row to rounding, and a smaller program.
        mirror = lambda h: jnp.concatenate([h[..., :0:-1], h], axis=-1)  # noqa: E731
        if track.rail_model == "euler":  # the static lattice (T26): the same row, a cheaper program
            static = mirror(static_half_coefficients(track, 2 * n))
        else:
            static = mirror(half_coefficients_scalar(track, 0.0, 2 * n))
        rows = mirror(jax.vmap(lambda m: half_coefficients_scalar(track, m * w1, 2 * n))(jnp.arange(1.0, n + 1.0)))
    else:
        # The moving static row depends on the speed too, so it is batched with the rows: one copy
        # of the (T12) kernel to compile, the same work.
        every = jax.vmap(lambda m: moving_coefficients_scalar(track, m * w1, speed, 2 * n, n_kappa))(
            jnp.arange(0.0, n + 1.0)
        )
        static, rows = every[0], every[1:]
    return static, rows


def _band_by_slices(full, n: int):
    """``B[m, n] = full[N + n, m - n + 2N]`` (m, n = -N..N at index N + m, N + n) of ``full``
    ((2N+1, 4N+1), rows n = -N..N, columns j = -2N..2N): ``full.ravel()[2N + 4N (N + n) + N + m]``,
    one slice and a reshape, which reverse mode transposes to a pad."""
    if n == 0:
        return full
    return full.reshape(-1)[2 * n : 2 * n + 4 * n * (2 * n + 1)].reshape(2 * n + 1, 4 * n)[:, : 2 * n + 1].T


@functools.partial(jax.custom_jvp, nondiff_argnums=(1,))
def _band(full, n: int):
    """:func:`_band_by_slices` by a gather (the faster form in the forward pass); its tangent by
    slices (a gather's transpose is a scatter, the slower form in reverse mode)."""
    m = np.arange(-n, n + 1)
    idx = (m[:, None] - m[None, :]) + 2 * n
    return full[np.broadcast_to(np.arange(2 * n + 1)[None, :], idx.shape), idx]


@_band.defjvp
def _band_jvp(n, primals, tangents):
    return _band(primals[0], n), _band_by_slices(tangents[0], n)


def system(track, vehicle, speed, n_harmonics: int, low_velocity: bool = True, n_kappa: int = 0):
    """``(A, b, D)`` of ``x = A x + b`` (seed eq. 15): A [-] (2N+1, 2N+1), b [m], ``D(W_m)`` [N/m].

    ``A[m, n] = -a_{m-n}(W_n) D(W_n)`` for m, n = -N..N at index N + m.
    """
    n = n_harmonics
    static, rows = coefficient_table(track, speed, n, low_velocity, n_kappa)
    w1 = 2.0 * jnp.pi * speed / track.sleeper_spacing
    m = np.arange(-n, n + 1)
    d = jax.vmap(vehicle.dynamic_stiffness)(w1 * m)  # D(W_n)
    b = -vehicle.static_load * static[n : 3 * n + 1]
    table = jnp.concatenate([static[None], rows], axis=0)  # rows n = 0..N, columns j = -2N..2N
    full = jnp.concatenate([jnp.conj(table[:0:-1, ::-1]), table], axis=0)  # rows n = -N..N
    amat = -_band(full, n) * d[None, :]
    return amat, b, d


def _eigen_diagnostics(amat):
    eig = jnp.linalg.eigvals(amat)
    return jnp.max(jnp.abs(eig)), jnp.min(jnp.abs(1.0 - eig))


def _iterate(amat, b, max_iterations, tolerance):
    """The seed's ``x^{k+1} = A x^k + b`` from ``x^0 = b``, stopped when the update falls below
    ``tolerance * |x|`` (a fixed-length scan, so it is reverse-differentiable)."""

    def step(carry, _):
        x, done, count = carry
        new = amat @ x + b
        size = jnp.linalg.norm(new)
        small = jnp.isfinite(size) & (jnp.linalg.norm(new - x) <= tolerance * size)
        return (jnp.where(done, x, new), done | small, jnp.where(done, count, count + 1)), None

    (x, converged, iterations), _ = jax.lax.scan(step, (b, jnp.array(False), jnp.array(0)), None, length=max_iterations)
    return x, converged, iterations


def traced_checks(track, vehicle, speed, n_harmonics):
    """``speed`` carrying the run-time checks (they survive tracing): the track's fields in
    range, the speed finite and > 0, every harmonic ``N f_s`` inside the valid range.  Every
    result depends on the speed, so threading the returned speed into the computation (the
    solve and the ballast force from a given solution) is enough; the track is not changed."""
    top_hz = n_harmonics * speed / track.sleeper_spacing
    limit_hz = jnp.minimum(_inputs.frequency_limit(track), vehicle.max_frequency_hz())
    ok = jnp.isfinite(speed) & (speed > 0) & (top_hz <= limit_hz)
    message = (
        f"parametric_response: speed must be finite and > 0 m/s, and n_harmonics={n_harmonics} times the "
        "sleeper-passing frequency speed/sleeper_spacing must stay within the valid range of the track "
        "(railvib_jax.max_frequency) and of the vehicle"
    )
    # One check on the speed, which every result depends on: the track's fields, then the speed.
    return tracks.traced_with_track("parametric_response", track, speed, ok, message)


_DIVERGED = (
    "parametric_response: the iteration did not converge (the spectral radius of A must be < 1, i.e. every "
    "harmonic below the wheel/track resonance): use solver='direct'"
)


def _diagnose_and_iterate(amat, b, solver, diagnostics, max_iterations, tolerance, refuse_divergence=False):
    """Eigenvalue diagnostics (when asked for, or needed by the iteration) and the iteration
    itself: ``(x or None, radius, margin, near, iterations, converged)``.  With
    ``refuse_divergence`` an iteration that did not converge stops the program at run time (the
    traced form of the eager refusal in :func:`parametric_response`)."""
    radius = margin = near = x = None
    if diagnostics or solver == "iteration":
        radius, margin = _eigen_diagnostics(amat)
        near = margin < NEAR_SINGULAR_MARGIN
    iterations, converged = jnp.array(0), jnp.array(True)
    if solver == "iteration":
        x, converged, iterations = _iterate(amat, b, max_iterations, tolerance)
        converged = converged & (radius < 1.0)
        if refuse_divergence:
            x = _checks.traced(x, converged, _DIVERGED)
    return x, radius, margin, near, iterations, converged


def _response(x, stiffness, compliance, w1, n, radius, margin, near, iterations, converged):
    """:class:`ParametricResponse` from ``x`` (..., 2N+1) and ``D(W_m)`` for m = 1..N (..., N)."""
    pos = x[..., n + 1 :]
    force = -stiffness * pos  # F_m = -D(W_m) x_m
    wheel = pos + force * compliance
    return ParametricResponse(
        x=x,
        rail_amplitude=2.0 * jnp.abs(pos),
        wheel_amplitude=2.0 * jnp.abs(wheel),
        contact_force=force,
        frequencies_hz=w1 * np.arange(1, n + 1) / (2.0 * jnp.pi),
        spectral_radius=radius,
        singularity_margin=margin,
        near_singular=near,
        iterations=iterations,
        converged=converged,
    )


def train_offset_classes(vehicle):
    """:func:`railvib_jax._train.offset_classes` of a train (None for one wheel or traced
    positions): a static argument of :func:`solve`, taken where the positions are still concrete."""
    from ._train import offset_classes

    return offset_classes(vehicle) if isinstance(vehicle, Train) else None


def _solve_train(track, train, speed, n, solver, low_velocity, diagnostics, iteration, n_kappa, offset_classes):
    """:func:`solve` for a :class:`railvib_jax.trains.Train` (T17): leading wheel axis.  The direct
    solve uses the real form (T17b, :func:`railvib_jax._train.solve_train`); the full matrix is
    assembled only for the eigenvalue diagnostics and the iteration; ``iteration`` is
    ``(max_iterations, tolerance, refuse_divergence)``."""
    from ._train import solve_train, train_system

    max_iterations, tolerance, refuse_divergence = iteration
    w1 = 2.0 * jnp.pi * speed / track.sleeper_spacing
    rest = (None, None, None, jnp.array(0), jnp.array(True))
    x = None
    if diagnostics or solver == "iteration":
        amat, b, d = train_system(track, train, speed, n, low_velocity, n_kappa, offset_classes)
        x, *rest = _diagnose_and_iterate(amat, b, solver, diagnostics, max_iterations, tolerance, refuse_divergence)
        stiffness = d[:, n + 1 :]
        if x is not None:
            x = x.reshape(train.n_wheels, 2 * n + 1)
    if x is None:
        x, stiffness = solve_train(track, train, speed, n, low_velocity, n_kappa, offset_classes)
    return _response(x, stiffness, train.contact_compliance[:, None], w1, n, *rest)


def solve(
    track,
    vehicle,
    speed,
    n_harmonics,
    solver="direct",
    low_velocity=True,
    diagnostics=False,
    max_iterations=200,
    tolerance=1e-12,
    n_kappa=0,
    refuse_divergence=False,
    offset_classes=None,
) -> ParametricResponse:
    """The kernel of :func:`parametric_response` for one speed (pure; no eager checks)."""
    n = n_harmonics
    speed = traced_checks(track, vehicle, speed, n)
    if isinstance(vehicle, Train):
        iteration = (max_iterations, tolerance, refuse_divergence)
        return _solve_train(
            track, vehicle, speed, n, solver, low_velocity, diagnostics, iteration, n_kappa, offset_classes
        )
    w1 = 2.0 * jnp.pi * speed / track.sleeper_spacing
    amat, b, _ = system(track, vehicle, speed, n, low_velocity, n_kappa)
    x, *rest = _diagnose_and_iterate(amat, b, solver, diagnostics, max_iterations, tolerance, refuse_divergence)
    if solver == "direct" and not diagnostics:
        # D(0) = 0 (a vehicle adds no static stiffness), so x_0 does not enter the other rows, and
        # x_-m = conj(x_m): solve for x_1..x_N from rows m = 1..N (A[m,n] x_n + A[m,-n] conj(x_n)).
        xs = la.solve_conjugate_linear(amat[n + 1 :, n + 1 :], amat[n + 1 :, n - 1 :: -1][:, :n], b[n + 1 :])
        x0 = b[n] + jnp.sum(amat[n, n + 1 :] * xs + amat[n, n - 1 :: -1][:n] * jnp.conj(xs))
        x = jnp.concatenate([jnp.conj(xs[::-1]), x0[None], xs])
    elif solver == "direct":
        x = jnp.linalg.solve(jnp.eye(2 * n + 1, dtype=amat.dtype) - amat, b)
    elif solver == "three-term":  # closed form, seed eq. 17: x_1 = -P a_1(0) / (1 + a_0(W_1) D(W_1))
        x1 = b[n + 1] / (1.0 - amat[n + 1, n + 1])
        x = jnp.zeros(2 * n + 1, dtype=amat.dtype).at[n].set(b[n]).at[n + 1].set(x1).at[n - 1].set(jnp.conj(x1))
    stiffness = jax.vmap(vehicle.dynamic_stiffness)(w1 * np.arange(1, n + 1))
    return _response(x, stiffness, vehicle.contact_compliance, w1, n, *rest)


_solve_jit = jax.jit(
    solve,
    static_argnames=(
        "n_harmonics",
        "solver",
        "low_velocity",
        "diagnostics",
        "max_iterations",
        "n_kappa",
        "refuse_divergence",
        "offset_classes",
    ),
)


def check_parametric(
    function_name,
    track,
    vehicle,
    speed,
    n_harmonics,
    solver="direct",
    low_velocity=True,
    diagnostics=False,
    max_iterations=200,
    tolerance=1e-12,
    n_kappa=None,
):
    """The eager checks of :func:`parametric_response` (concrete values; nothing is computed).

    Returns the resolved ``n_kappa``.
    """
    _checks.integer(function_name, "n_harmonics", n_harmonics, 1, 20)
    _checks.one_of(function_name, "solver", solver, SOLVERS)
    _checks.boolean(function_name, "low_velocity", low_velocity)
    _checks.boolean(function_name, "diagnostics", diagnostics)
    _checks.integer(function_name, "max_iterations", max_iterations, 1, 100_000)
    _checks.in_range(function_name, "tolerance", tolerance, "-", 0.0, 1.0, lo_inclusive=False, hi_inclusive=False)
    n_kappa = (
        default_kappa_nodes() if n_kappa is None else _checks.integer(function_name, "n_kappa", n_kappa, 16, 1 << 16)
    )
    tracks.check_track(function_name, track)
    _inputs.check_vehicle(function_name, vehicle)
    if isinstance(vehicle, Train) and solver == "three-term":
        raise _checks.InputError(
            function_name,
            "solver",
            f"'three-term' (seed eq. 17) is for one wheel; a Train with {vehicle.n_wheels} wheels needs solver='direct' or 'iteration'",
            separator="=",
        )
    _checks.scalar(function_name, "speed", speed)
    _inputs.check_positions(function_name, speed=(speed, "m/s"))
    _checks.positive(function_name, "speed", speed, "m/s")
    concrete = all(_checks.is_concrete(v) for v in jax.tree_util.tree_leaves((track, vehicle, speed)))
    if concrete and np.size(speed):
        v_top = float(np.max(np.asarray(speed, dtype=np.float64)))
        f_top = n_harmonics * v_top / float(track.sleeper_spacing)
        f_max = min(_inputs.concrete_max_frequency(track), float(vehicle.max_frequency_hz()))
        if f_top > f_max:
            raise _checks.InputError(
                function_name,
                "speed",
                f"{v_top:g} m/s with n_harmonics={n_harmonics} needs the receptances up to "
                f"{f_top:.6g} Hz (n_harmonics x speed / sleeper_spacing), above the valid range {f_max:.6g} Hz "
                "(of the track, or of the vehicle's table)",
                separator="=",
            )
    return n_kappa


@_checks.public
def parametric_response(
    track,
    vehicle,
    speed,
    *,
    n_harmonics: int = DEFAULT_HARMONICS,
    solver: str = "direct",
    low_velocity: bool = True,
    diagnostics: bool = False,
    max_iterations: int = 200,
    tolerance: float = 1e-12,
    n_kappa: int | None = None,
) -> ParametricResponse:
    """Response of wheel and rail at the sleeper-passing frequency and its harmonics.

    Solves Nordborg's eq. 15, ``x = A x + b`` truncated to ``m = -N..N`` (docs/theory.md
    section 6).  Works eagerly and under ``jax.jit``, ``jax.vmap`` (over speeds, tracks,
    vehicles) and ``jax.grad``; inside a transformation a speed that is not finite and > 0, or
    whose harmonics leave the valid frequency range, raises at run time with the same message.

    Args:
        track: the track.
        vehicle: a :class:`railvib_jax.vehicles.Vehicle` (static load and contact-point
            dynamic stiffness), or a :class:`railvib_jax.trains.Train` of several wheels
            coupled through the rail (docs/theory.md section 10, T17): then ``x``,
            ``rail_amplitude``, ``wheel_amplitude`` and ``contact_force`` get a leading
            wheel axis (leading wheel first) and the system has size W (2N + 1).
        speed: train speed v [m/s], a scalar (``jax.vmap`` over speeds and tracks).
        n_harmonics: N, the highest harmonic of ``f_s = v / l`` kept (keyword, static);
            the default 4 keeps 2|x_1| within 1e-5 (relative) of the converged value.
        solver: ``"direct"`` (LU solve of ``(I - A) x = b``), ``"iteration"`` (the seed's
            ``x^{k+1} = A x^k + b``; converges only if the spectral radius of A is < 1,
            i.e. when every kept harmonic ``N f_s`` lies below the wheel/track resonance; one
            that does not converge is refused, eagerly and at run time under transformations)
            or ``"three-term"`` (seed eq. 17).
        low_velocity: the seed's low-velocity coefficients ``a_n(w)`` (eq. 7, default) or
            the velocity-dependent ones (eq. 6; :func:`moving_receptance_coefficients`).
        diagnostics: also compute the eigenvalues of A (``spectral_radius``,
            ``singularity_margin``, ``near_singular``); they cost more than the solve.
        max_iterations, tolerance: for ``solver="iteration"`` (relative update norm).
        n_kappa: wavenumber quadrature nodes for ``low_velocity=False``.

    Returns:
        :class:`ParametricResponse`.

    Example:
        >>> import jax; jax.config.update("jax_enable_x64", True)
        >>> from railvib_jax import parametric_response, tracks, trains, vehicles
        >>> r = parametric_response(tracks.table1(), vehicles.seed_wheel(), speed=1.0)
        >>> round(float(r.rail_amplitude[0]) * 1e6, 2)  # [um]; 2 P |a_1(0)| = 16.48 as v -> 0
        16.49
        >>> r = parametric_response(tracks.table1(), trains.bogie(vehicles.seed_wheel()), speed=1.0)
        >>> r.rail_amplitude.shape  # (wheels, harmonics)
        (2, 4)
    """
    n_kappa = check_parametric(
        "parametric_response",
        track,
        vehicle,
        speed,
        n_harmonics,
        solver,
        low_velocity,
        diagnostics,
        max_iterations,
        tolerance,
        n_kappa,
    )
    result = _solve_jit(
        track,
        vehicle,
        speed,
        n_harmonics=int(n_harmonics),
        solver=solver,
        low_velocity=low_velocity,
        diagnostics=diagnostics,
        max_iterations=int(max_iterations),
        tolerance=tolerance,
        n_kappa=n_kappa if not low_velocity else 0,
        refuse_divergence=solver == "iteration" and _checks.is_traced((track, vehicle, speed, tolerance)),
        offset_classes=train_offset_classes(vehicle),
    )
    if solver == "iteration" and _checks.is_concrete(result.converged) and not bool(np.all(result.converged)):
        raise ValueError(
            f"parametric_response: the iteration did not converge (spectral radius of A = "
            f"{float(np.max(result.spectral_radius)):.3g}; it must be < 1, i.e. every harmonic below the "
            "wheel/track resonance): use solver='direct'"
        )
    return result


@_checks.public
def sleeper_passing_amplitude(track, vehicle, speed, *, n_harmonics: int = DEFAULT_HARMONICS):
    """``2 |x_1|`` [m]: peak rail (= wheel, for a rigid contact) displacement at ``f_s = v/l``.

    Valid range: ``speed`` [m/s] finite and > 0 with ``n_harmonics speed / sleeper_spacing <=
    max_frequency(track)`` (and within a tabulated vehicle's range).

    :func:`parametric_response` at its defaults (direct solve, no diagnostics); ``speed``
    [m/s].  Transformation-safe like it: ``jax.jit(jax.vmap(jax.vmap(...)))`` over tracks and
    speeds is the intended use for sweeps.
    """
    return parametric_response(track, vehicle, speed, n_harmonics=n_harmonics).rail_amplitude[..., 0]

"""The track-design problem as pure functions: design variables, objective, constraints.

Design variables are float fields of :class:`railvib_jax.Track`, optimised in log-space and
scaled to ``u in [0, 1]`` between their bounds.  The objective is the level (dB) of the
response at the sleeper-passing frequency over the line's speeds (:func:`level_db`), aggregated
by a smooth maximum (default), an energy mean, or a traffic-weighted energy mean.  The
constraint is the static rail deflection under the design load
(:func:`railvib_jax.static_deflection`), enforced by :func:`deflection_penalty`.

Only public names of :mod:`railvib_jax` are used.  :func:`make_problem` validates everything
with plain arithmetic on concrete values, before anything is traced or compiled; its errors
are :class:`ProblemError` naming its own parameters (the CLI maps them to its flags).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import railvib_jax as rv
from railvib_jax import InputError, check_choice, trains

FLOAT_FIELDS = rv.tracks.FLOAT_FIELDS

__all__ = [
    "DEFAULT_VARIABLES",
    "DEFAULT_BOUNDS",
    "BOUND_REASONS",
    "OBJECTIVES",
    "AGGREGATIONS",
    "NOISE_MODELS",
    "DesignProblem",
    "ProblemError",
    "make_problem",
    "level_db",
    "deflection_penalty",
    "check_frequency_range",
    "positions_key",
    "train_at",
    "vehicle_parts",
    "vehicle_of",
]

from .choices import (  # noqa: E402  (re-exported: the problem's constants)
    AGGREGATIONS,
    BOUND_REASONS,
    DEFAULT_BOUNDS,
    DEFAULT_VARIABLES,
    ESD_BAND_HZ,
    ESD_HARMONICS,
    ESD_POINTS,
    N_HARMONICS,
    NOISE_MODELS,
    NOISE_TOP_HZ,
    OBJECTIVES,
)


class ProblemError(InputError):
    """A bad argument of :func:`make_problem` (or :func:`optimise.sweep.run_sweep`).

    ``parameter`` is the argument's name, ``detail`` the message without it; the command line
    reports ``detail`` under its own flag for ``parameter`` (as it does for every
    :class:`~railvib_jax.InputError` of these two functions).
    """

    def __init__(self, parameter: str, detail: str, function: str = "make_problem"):
        super().__init__(function, parameter, detail)


# ---------------------------------------------------------------------------------- physics
def level_db(track, vehicle, speed, objective: str, *, n_harmonics: int = N_HARMONICS, load_scale=1.0):
    """Level of ``objective`` at the sleeper-passing frequency ``f_s = v/l`` [dB re its
    reference, OBJECTIVES], for one speed [m/s]; the response is scaled by ``load_scale``
    (linear in the static load).  Pure: ``jit``/``vmap``/``grad`` over track and speed."""
    reference = OBJECTIVES[objective][2]
    if objective == "ballast_force":
        amplitude = 2.0 * jnp.abs(rv.ballast_force(track, vehicle, speed, n_harmonics=n_harmonics))
    else:
        r = rv.parametric_response(track, vehicle, speed, n_harmonics=n_harmonics)
        if objective == "displacement":
            amplitude = r.rail_amplitude[..., 0]
        elif objective == "wheel":
            amplitude = r.wheel_amplitude[..., 0]
        else:
            amplitude = 2.0 * jnp.abs(r.contact_force[..., 0])
    level = 20.0 * jnp.log10(load_scale * amplitude / reference)
    if jnp.ndim(level):  # a train: the smooth maximum over its wheels (1 dB temperature)
        level = WHEEL_SMOOTHNESS_DB * jax.scipy.special.logsumexp(level / WHEEL_SMOOTHNESS_DB, b=1.0 / level.shape[0])
    return level


def positions_key(train):
    """The train's wheel positions [m] as a static tuple (a ``jit`` static argument and a stored
    program's key): inside the program the train is rebuilt on them (:func:`train_at`)."""
    return tuple(float(x) for x in np.asarray(train.positions, dtype=np.float64))


def train_at(wheels, positions):
    """The train of ``wheels`` at the static ``positions`` [m]: concrete inside the ``jit``, so that
    the public functions it calls compute each distinct wheel offset once (a coach's six wheel
    pairs have four), which traced positions would not let them see."""
    return trains.Train(tuple(wheels), np.asarray(positions, dtype=np.float64))


def vehicle_parts(vehicle):
    """``(argument, positions)``: a train's wheels and their positions as a static tuple [m]
    (:func:`positions_key`), or a wheel and None; a compiled program takes the first as its
    argument and the second as a static one, and rebuilds the vehicle by :func:`vehicle_of`."""
    if isinstance(vehicle, trains.Train):
        return vehicle.wheels, positions_key(vehicle)
    return vehicle, None


def vehicle_of(argument, positions):
    """The vehicle of :func:`vehicle_parts` inside a compiled program."""
    return argument if positions is None else train_at(argument, positions)


#: Temperature [dB] of the smooth maximum over the wheels of a train (log-mean-exp: within
#: ``tau ln W`` below the largest wheel's level).
WHEEL_SMOOTHNESS_DB = 1.0


def design_load(vehicle):
    """The design static load of one wheel [N] (a train's heaviest wheel)."""
    if isinstance(vehicle, trains.Train):
        return max(float(w.static_load) for w in vehicle.wheels)
    return float(vehicle.static_load)


def deflection_penalty(ratio):
    """Penalty [dB] of a static deflection ratio (deflection / limit) above 1: ``100 v^2 + 1000 v``,
    ``v = max(ratio - 1, 0)``; zero, with zero slope, for feasible designs."""
    violation = jax.nn.relu(ratio - 1.0)
    return 100.0 * violation**2 + 1e3 * violation


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=[
        "base",
        "vehicle",
        "speeds",
        "weights",
        "load_scale",
        "lower",
        "upper",
        "smoothness_db",
        "max_deflection",
        "noise_vehicle",
    ],
    meta_fields=["variables", "objective", "aggregation", "n_harmonics", "noise"],
)
@dataclasses.dataclass(frozen=True)
class DesignProblem:
    """Everything the optimiser needs; built by :func:`make_problem` (validated there).

    A pytree: the numbers (tracks, vehicles, speeds, weights, bounds, limits) are leaves, the
    choices (variables, objective, aggregation, harmonics, noise model) static.  Compiled
    functions take it as an argument, so problems that differ only in their numbers share one
    compiled program (in a process, and in the persistent compilation cache across runs).

    Attributes:
        base: the baseline track [SI].
        vehicle: a railvib_jax vehicle (its static load is the design load).
        speeds: train speeds [m/s], shape (S,).
        weights: per-speed weights (sum 1) for the energy and traffic aggregations.
        load_scale: per-speed load / design load (traffic mixes with several loads).
        variables: names of the design fields.
        lower, upper: their bounds [SI].
        objective: one of OBJECTIVES.
        aggregation: one of AGGREGATIONS.
        smoothness_db: temperature of the smooth maximum [dB].
        max_deflection: static deflection limit [m].
        n_harmonics: harmonics in the solver during optimisation.
        noise: the second objective of a Pareto front (and the report's noise level), one of
            NOISE_MODELS.
        noise_vehicle: the vehicle with a contact spring, for ``noise="esd"``.
    """

    base: Any
    vehicle: Any
    speeds: np.ndarray
    weights: np.ndarray
    load_scale: np.ndarray
    variables: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    objective: str = "displacement"
    aggregation: str = "smoothmax"
    smoothness_db: float = 1.0
    max_deflection: float = 2e-3
    n_harmonics: int = N_HARMONICS
    noise: str = "decay"
    noise_vehicle: Any = None

    @property
    def reference(self) -> float:
        return OBJECTIVES[self.objective][2]

    # ------------------------------------------------------------------ pure functions
    def to_track(self, u):
        """Design vector ``u`` in [0, 1]^V (log-scaled between the bounds) -> Track."""
        lo, hi = jnp.log(self.lower), jnp.log(self.upper)
        # Clamp with where (not clip): the gradient stays 1 on the bounds themselves, where
        # projected designs sit, instead of jnp.clip's 1/2.
        u = jnp.where(u < 0.0, 0.0, jnp.where(u > 1.0, 1.0, u))
        values = jnp.exp(lo + u * (hi - lo))
        return dataclasses.replace(self.base, **{name: values[i] for i, name in enumerate(self.variables)})

    def design(self, u) -> dict:
        """The design variables [SI] of a concrete design vector ``u`` (NumPy: no tracing)."""
        lo, hi = np.log(self.lower), np.log(self.upper)
        values = np.exp(lo + np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0) * (hi - lo))
        return {name: float(v) for name, v in zip(self.variables, values)}

    def to_u(self, track) -> np.ndarray:
        lo, hi = np.log(self.lower), np.log(self.upper)
        p = np.array([float(getattr(track, n)) for n in self.variables])
        return (np.log(p) - lo) / (hi - lo)

    def levels(self, track, n_harmonics=None):
        """Level at f_s for every speed [dB re reference], shape (S,) (:func:`level_db`)."""
        n = self.n_harmonics if n_harmonics is None else int(n_harmonics)
        one = lambda v, scale: level_db(track, self.vehicle, v, self.objective, n_harmonics=n, load_scale=scale)  # noqa: E731
        return jax.vmap(one)(jnp.asarray(self.speeds), jnp.asarray(self.load_scale))

    def aggregate(self, levels):
        """Single number [dB]: smooth maximum (log-mean-exp, within tau ln S of the max),
        energy mean, or traffic-weighted energy mean."""
        if self.aggregation == "smoothmax":
            tau = self.smoothness_db
            return tau * jax.scipy.special.logsumexp(levels / tau, b=1.0 / levels.shape[0])
        return 10.0 * jnp.log10(jnp.sum(jnp.asarray(self.weights) * 10.0 ** (levels / 10.0)))

    def objective_db(self, track):
        """The aggregated level [dB] of a track (what the optimiser minimises, unpenalised)."""
        return self.aggregate(self.levels(track))

    def deflection_ratio(self, track):
        """Static deflection / limit [-] (<= 1 is feasible)."""
        load = self.vehicle if isinstance(self.vehicle, trains.Train) else self.vehicle.static_load
        return rv.static_deflection(track, load) / self.max_deflection

    def noise_level(self, track):
        """The noise level [dB] of ``track``, by ``self.noise`` (NOISE_MODELS):

        * ``decay``: :func:`railvib_jax.rolling_noise_proxy` [dB re 1 m/dB] (a higher track
          decay rate means a shorter radiating rail, less rolling noise).
        * ``esd``: :func:`railvib_jax.band_level`, the rail vibration energy at mid-span for one
          wheel passage at the top speed over excitation frequencies 700-1400 Hz
          [dB re 1 nm^2 s] (seed eq. 24: the modulated contact force near f_pp, which stiff
          pads raise), seed roughness spectrum, the wheel on its contact spring.  Eq. 24 is the
          low-velocity limit; against the exact energy with Doppler (``doppler=True``, T25,
          minutes per design, so not in the loop) it lies -0.1 dB (60 MN/m pads) to +2.7 dB
          (1000 MN/m) off at 250 km/h on Table 1 supports (benchmarks/noise_esd.py).
        """
        if self.noise == "esd":
            return rv.band_level(
                track,
                self.noise_vehicle,
                rv.roughness.seed_spectrum(),
                0.5 * track.sleeper_spacing,
                jnp.max(self.speeds),
                band_hz=ESD_BAND_HZ,
                n_max=ESD_HARMONICS,
                n_panels=4,
                n_nodes=12,
                points_per_band=ESD_POINTS,
            )
        return rv.rolling_noise_proxy(track)

    def penalised_with_aux(self, u):
        """``(objective + deflection_penalty [dB], (deflection ratio, levels (S,) [dB]))`` of the
        design ``u``: the value the optimiser minimises and what its report needs."""
        track = self.to_track(u)
        ratio = self.deflection_ratio(track)
        levels = self.levels(track)
        return self.aggregate(levels) + deflection_penalty(ratio), (ratio, levels)

    def penalised(self, u):
        """Objective [dB] plus the deflection penalty: what the optimiser minimises."""
        return self.penalised_with_aux(u)[0]


# ------------------------------------------------------------------------------ validation
#: Track fields that set the validated frequency range (rv.max_frequency) or f_s = v/l.
_RANGE_FIELDS = ("sleeper_spacing", "rail_youngs_modulus", "rail_second_moment", "rail_mass_per_length")


def _corners(base, variables, lower, upper):
    """The base track at every corner of the design box in the fields of _RANGE_FIELDS
    (max_frequency and v/l are monotonic in each, so the extremes are at corners)."""
    box = [(n, lo, hi) for n, lo, hi in zip(variables, lower, upper) if n in _RANGE_FIELDS]
    for values in itertools.product(*[(lo, hi) for _, lo, hi in box]):
        yield dataclasses.replace(base, **{n: v for (n, _, _), v in zip(box, values)})


def check_frequency_range(
    base,
    vehicle,
    speeds,
    n_harmonics,
    variables=(),
    lower=(),
    upper=(),
    *,
    noise=None,
    function="make_problem",
    parameter="speeds",
):
    """Every frequency the objective needs, for every design in the box, within the validated
    range of the track (:func:`railvib_jax.max_frequency`) and of the vehicle
    (``vehicle.max_frequency_hz()``); plain arithmetic, no solver.  ProblemError otherwise.

    * the parametric response: harmonics up to ``N f_s = N v_max / l``;
    * ``noise="decay"``: the rolling-noise bands up to 2000 Hz;
    * ``noise="esd"``: the excitation band up to 1400 Hz plus ``ESD_HARMONICS`` sleeper-passing
      harmonics on the track; the band itself on the vehicle.
    """
    v_max = float(np.max(speeds))
    f_vehicle = float(vehicle.max_frequency_hz())
    for track in _corners(base, variables, lower, upper):
        l = float(track.sleeper_spacing)
        f_track = float(rv.max_frequency(track))
        f_top = n_harmonics * v_max / l
        where = f"sleeper_spacing={l:g} m" + ("" if l == float(base.sleeper_spacing) else " (a bound)")
        if f_top > min(f_track, f_vehicle):
            owner = "track" if f_track <= f_vehicle else "vehicle's table"
            raise ProblemError(
                parameter,
                f"the top speed {v_max:g} m/s ({v_max * 3.6:g} km/h) with n_harmonics={n_harmonics} needs the receptances "
                f"up to {f_top:.6g} Hz at {where}, above the valid range of the {owner} "
                f"({min(f_track, f_vehicle):.6g} Hz): lower the top speed",
                function,
            )
        if noise == "decay" and NOISE_TOP_HZ > f_track:
            raise ProblemError(
                "noise",
                f"'decay' needs the track's receptance up to {NOISE_TOP_HZ:g} Hz; at {where} the valid range ends at "
                f"{f_track:.6g} Hz",
                function,
            )
        if noise == "esd":
            f_esd = ESD_BAND_HZ[1] + ESD_HARMONICS * v_max / l
            if f_esd > f_track:
                raise ProblemError(
                    "noise",
                    f"'esd' needs the track's receptance up to {f_esd:.6g} Hz ({ESD_BAND_HZ[1]:g} Hz plus "
                    f"{ESD_HARMONICS} sleeper-passing harmonics at {v_max * 3.6:g} km/h) at {where}, above its valid "
                    f"range {f_track:.6g} Hz",
                    function,
                )
    if noise == "esd" and ESD_BAND_HZ[1] > f_vehicle:
        raise ProblemError(
            "noise",
            f"'esd' needs the wheel receptance up to {ESD_BAND_HZ[1]:g} Hz; the vehicle's table ends at {f_vehicle:g} Hz",
            function,
        )


def _bounds_for(name, bounds):
    if name in bounds:
        return bounds[name]
    if name in DEFAULT_BOUNDS:
        return DEFAULT_BOUNDS[name]
    raise ProblemError("bounds", f"no default bounds for {name!r}: give them as {name}=(low, high)")


def _finite_positive(parameter, value, unit) -> float:
    try:
        number = float(value) if not isinstance(value, (bool, str)) and np.ndim(value) == 0 else math.nan
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number > 0):
        raise ProblemError(parameter, f"{value!r} must be a finite number > 0 [{unit}]")
    return number


def make_problem(
    base,
    vehicle,
    speeds,
    *,
    variables=DEFAULT_VARIABLES,
    bounds=None,
    objective="displacement",
    aggregation="smoothmax",
    weights=None,
    load_scale=None,
    max_deflection=2e-3,
    smoothness_db=1.0,
    n_harmonics=N_HARMONICS,
    noise="decay",
) -> DesignProblem:
    """Validate and build a :class:`DesignProblem`.

    Args:
        base: the baseline :class:`railvib_jax.Track` [SI].
        vehicle: a :mod:`railvib_jax.vehicles` model; its static load is the design load.
        speeds: train speeds [m/s], 1-d.
        variables: the design fields (float Track fields, > 0: optimised in log-space).
        bounds: ``{field: (low, high)}`` [SI]; DEFAULT_BOUNDS where not given.
        objective, aggregation, noise: one of OBJECTIVES, AGGREGATIONS, NOISE_MODELS.
        weights: per-speed weights (``aggregation="traffic"``/``"energy"``; default equal).
        load_scale: per-speed load / design load (default 1).
        max_deflection: static deflection limit [m]; smoothness_db: smooth-maximum temperature [dB].
        n_harmonics: harmonics of the parametric solver.

    Raises:
        ProblemError (a ValueError) naming the parameter.  Nothing is traced or compiled here.
    """
    if not isinstance(base, rv.Track):
        raise ProblemError("base", f"must be a railvib_jax.Track, got {type(base).__name__}")
    if not isinstance(vehicle, (rv.vehicles.Vehicle, trains.Train)):
        raise ProblemError("vehicle", f"must be a railvib_jax.vehicles model or Train, got {type(vehicle).__name__}")
    bounds = dict(bounds or {})
    variables = tuple(variables)
    if not variables:
        raise ProblemError("variables", "at least one design variable is needed")
    for parameter, names in (("variables", variables), ("bounds", tuple(bounds))):
        for name in names:
            if name not in FLOAT_FIELDS:
                raise ProblemError(
                    parameter,
                    f"unknown track field {name!r}; design variables are float Track fields: {', '.join(FLOAT_FIELDS)}",
                )
    if len(set(variables)) != len(variables):
        raise ProblemError("variables", "a design variable is listed twice")
    if "rail_seat" in variables:
        raise ProblemError(
            "variables", "rail_seat cannot be a design variable (it can be negative; log-space needs > 0)"
        )
    lower, upper = [], []
    for name in variables:
        lo, hi = _bounds_for(name, bounds)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ProblemError("bounds", f"{name}=({lo:g}, {hi:g}) must satisfy 0 < LOW < HIGH (SI units)")
        for value in (lo, hi):
            try:
                dataclasses.replace(base, **{name: value})
            except ValueError as exc:
                raise ProblemError("bounds", f"{name}: {exc}") from None
        lower.append(float(lo))
        upper.append(float(hi))
    speeds = np.asarray(speeds, dtype=np.float64)
    if speeds.ndim != 1 or speeds.size == 0:
        raise ProblemError("speeds", f"must be a non-empty 1-d array [m/s], got shape {speeds.shape}")
    if np.any(~np.isfinite(speeds)) or np.any(speeds <= 0):
        bad = speeds[~(np.isfinite(speeds) & (speeds > 0))][0]
        raise ProblemError("speeds", f"every speed must be finite and > 0, got {bad:g} m/s ({bad * 3.6:g} km/h)")
    check_choice("make_problem", "objective", objective, OBJECTIVES)
    check_choice("make_problem", "aggregation", aggregation, AGGREGATIONS)
    check_choice("make_problem", "noise", noise, NOISE_MODELS)
    max_deflection = _finite_positive("max_deflection", max_deflection, "m")
    smoothness_db = _finite_positive("smoothness_db", smoothness_db, "dB")
    if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)) or not 1 <= n_harmonics <= 20:
        raise ProblemError("n_harmonics", f"{n_harmonics!r} must be an integer in [1, 20]")
    weights = np.full(speeds.size, 1.0 / speeds.size) if weights is None else np.asarray(weights, dtype=np.float64)
    if weights.shape != speeds.shape or np.any(~np.isfinite(weights)) or np.any(weights < 0) or not weights.sum() > 0:
        raise ProblemError("weights", "traffic weights must be finite, >= 0, one per speed, not all zero")
    load_scale = np.ones(speeds.size) if load_scale is None else np.asarray(load_scale, dtype=np.float64)
    if load_scale.shape != speeds.shape or np.any(~np.isfinite(load_scale)) or np.any(load_scale <= 0):
        raise ProblemError("load_scale", "load scales must be finite, > 0, one per speed")
    weights = weights / weights.sum()
    # Every frequency the objective and the noise level need, for every design in the box.
    check_frequency_range(base, vehicle, speeds, int(n_harmonics), variables, lower, upper, noise=noise)
    noise_vehicle = None
    if noise == "esd":
        # The modulation needs a contact spring: the vehicle's own, or Hertz at its static load.
        # A train's noise is that of its heaviest wheel (the contact filter is per wheel).
        noise_vehicle = vehicle
        if isinstance(vehicle, trains.Train):
            noise_vehicle = max(vehicle.wheels, key=lambda w: float(w.static_load))
        if noise_vehicle.rigid_contact:
            k_h = float(rv.vehicles.hertz_contact_stiffness(float(noise_vehicle.static_load)))
            noise_vehicle = dataclasses.replace(noise_vehicle, contact_stiffness=k_h, rigid_contact=False)
        v_top = float(np.max(speeds))
        k_lo, k_hi = (2 * np.pi * f / v_top for f in ESD_BAND_HZ)
        r_lo, r_hi = rv.roughness.seed_spectrum().wavenumber_range()
        if k_lo < r_lo or k_hi > r_hi:
            raise ProblemError(
                "noise",
                f"'esd' at the top speed {v_top * 3.6:g} km/h needs roughness wavenumbers {k_lo:.4g}-{k_hi:.4g} rad/m, "
                f"outside the seed spectrum's {r_lo:.4g}-{r_hi:.4g} rad/m",
            )
    return DesignProblem(
        base=base,
        vehicle=vehicle,
        speeds=speeds,
        weights=weights,
        load_scale=load_scale,
        variables=variables,
        lower=np.array(lower),
        upper=np.array(upper),
        objective=objective,
        aggregation=aggregation,
        smoothness_db=float(smoothness_db),
        max_deflection=float(max_deflection),
        n_harmonics=int(n_harmonics),
        noise=noise,
        noise_vehicle=noise_vehicle,
    )

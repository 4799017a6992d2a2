"""The track-design problem as pure functions: design variables, objective, constraints.

Design variables are float fields of :class:`railvib_jax.Track`, optimised in log-space and
scaled to ``u in [0, 1]`` between their bounds.  The objective is the level (dB) of the
response at the sleeper-passing frequency over the line's speeds, aggregated by a smooth
maximum (default), an energy mean, or a traffic-weighted energy mean.  The constraint is the
static rail deflection under the design load.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import railvib_jax as rv
from railvib_jax import _green
from railvib_jax._ballast import ballast_force_harmonics
from railvib_jax._parametric import parametric_amplitudes
from railvib_jax.tracks import FLOAT_FIELDS, Track

__all__ = [
    "DEFAULT_VARIABLES",
    "DEFAULT_BOUNDS",
    "BOUND_REASONS",
    "OBJECTIVES",
    "AGGREGATIONS",
    "DesignProblem",
    "make_problem",
    "static_deflection",
]

DEFAULT_VARIABLES = ("pad_stiffness", "pad_loss_factor", "ballast_stiffness", "ballast_damping", "sleeper_spacing")

#: Default bounds [SI] and the reasoning for each (also printed in report.json).
DEFAULT_BOUNDS = {
    "pad_stiffness": (20e6, 1000e6),
    "pad_loss_factor": (0.05, 0.5),
    "ballast_stiffness": (15e6, 200e6),
    "ballast_damping": (15e3, 200e3),
    "sleeper_spacing": (0.5, 0.75),
    "rail_mass_per_length": (40.0, 70.0),
    "rail_second_moment": (10e-6, 30e-6),
    "sleeper_mass_per_length": (60.0, 160.0),
    "pad_damping": (1e3, 1e6),
}
BOUND_REASONS = {
    "pad_stiffness": "N/m: very soft resilient pads (~20 MN/m, the seed's softest) to stiff studded/HDPE pads (~1000 MN/m)",
    "pad_loss_factor": "-: typical of rubber, EVA and TPE rail pads (0.05-0.5)",
    "ballast_stiffness": "N/m^2 per metre of sleeper: the seed's light-traffic ballast (15 MN/m^2) to very stiff ballast on a stiff subgrade (200 MN/m^2)",
    "ballast_damping": "N s/m^2 per metre of sleeper: the seed's 15-120 kN s/m^2 with margin",
    "sleeper_spacing": "m: 0.5 m (dense, the seed's Fig. 11) to 0.75 m (wide, light lines)",
    "rail_mass_per_length": "kg/m: light rails to UIC 60 and heavier",
    "rail_second_moment": "m^4: effective (shear-reduced) bending inertia from light rails to UIC 60 (22.5e-6)",
    "sleeper_mass_per_length": "kg/m: timber to heavy concrete sleepers",
    "pad_damping": "N s/m: viscous pad damping, when modelled",
}

OBJECTIVES = {
    "displacement": ("contact-point (rail under the wheel) displacement 2|x_1|", "dB re 1 um", 1e-6),
    "wheel": ("wheel displacement at f_s", "dB re 1 um", 1e-6),
    "force": ("dynamic contact force 2|F_1|", "dB re 1 N", 1.0),
    "ballast_force": ("dynamic force into the ballast 2|B_1| (all sleepers)", "dB re 1 N", 1.0),
}
AGGREGATIONS = ("smoothmax", "energy", "traffic")
#: Third-octave band centres [Hz] of the rolling-noise proxy (where rail radiation dominates).
NOISE_BANDS_HZ = (250.0, 315.0, 400.0, 500.0, 630.0, 800.0, 1000.0, 1250.0, 1600.0, 2000.0)
#: Excitation band [Hz] of the ``esd`` noise level: the octave around the pinned-pinned frequency.
ESD_BAND_HZ = (700.0, 1400.0)
#: Harmonics and band quadrature of the ``esd`` noise level during optimisation: n = -8..8 keeps
#: all but 1e-2 of the bay-mean |F0|^2 in the worst case (60 MN/m pads at 937 Hz; 500 MN/m: 1e-2
#: at 988 Hz; railvib_jax DEFAULT_MODULATION_HARMONICS), 2 Hz per point.
ESD_HARMONICS = 8
ESD_POINTS = 352
NOISE_MODELS = {
    "decay": ("10 log10 mean over 250-2000 Hz third-octave bands of 1/decay rate (rolling-noise proxy)", "dB re 1 m/dB"),
    "esd": (
        "rail vibration energy at mid-span for one wheel passage at the top speed, excitation 700-1400 Hz "
        "(the modulated contact force near f_pp, seed eq. 24), seed roughness spectrum k0^-1.83 "
        "(10 um sinusoid's mean square in the 66 mm band)",
        "dB re 1 nm^2 s",
    ),
}


def static_deflection(track: Track, load):
    """Largest static rail deflection under a wheel load ``load`` [N] anywhere in the bay [m]:
    ``P max(G_0(0|0), G_0(l/2|l/2))`` (the static point receptance is extremal at those points)."""
    l = track.sleeper_spacing
    g = rv.point_receptance(track, jnp.stack([0.0 * l, 0.5 * l]), 0.0).real
    return load * jnp.max(g)


@dataclasses.dataclass(frozen=True)
class DesignProblem:
    """Everything the optimiser needs; built by :func:`make_problem` (validated there).

    Attributes:
        base: the baseline track [SI].
        vehicle: a railvib_jax vehicle (its static load is the design load) .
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
        noise: the second objective of ``--pareto``, one of NOISE_MODELS.
        noise_vehicle: the vehicle with a Hertz contact spring, for ``noise="esd"``.
    """

    base: Track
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
    n_harmonics: int = 3
    noise: str = "decay"
    noise_vehicle: Any = None

    @property
    def reference(self) -> float:
        return OBJECTIVES[self.objective][2]

    # ------------------------------------------------------------------ pure functions
    def to_track(self, u):
        """Design vector ``u`` in [0, 1]^V (log-scaled between the bounds) -> Track."""
        lo, hi = np.log(self.lower), np.log(self.upper)
        # Clamp with where (not clip): the gradient stays 1 on the bounds themselves, where
        # projected designs sit, instead of jnp.clip's 1/2.
        u = jnp.where(u < 0.0, 0.0, jnp.where(u > 1.0, 1.0, u))
        values = jnp.exp(lo + u * (hi - lo))
        leaves, treedef = jax.tree_util.tree_flatten(self.base)
        for name, value in zip(self.variables, values):
            leaves[FLOAT_FIELDS.index(name)] = value
        return jax.tree_util.tree_unflatten(treedef, leaves)

    def to_u(self, track: Track) -> np.ndarray:
        lo, hi = np.log(self.lower), np.log(self.upper)
        p = np.array([float(getattr(track, n)) for n in self.variables])
        return (np.log(p) - lo) / (hi - lo)

    def levels(self, track, n_harmonics=None):
        """Level at f_s for every speed [dB re reference], shape (S,)."""
        n = self.n_harmonics if n_harmonics is None else n_harmonics

        def one(v, scale):
            if self.objective == "ballast_force":
                amp = 2.0 * jnp.abs(ballast_force_harmonics(track, self.vehicle, v, n, 1)[1])
                return 20.0 * jnp.log10(scale * amp / self.reference)
            rail, wheel, force = parametric_amplitudes(track, self.vehicle, v, n)
            amp = {"displacement": rail[0], "wheel": wheel[0], "force": 2.0 * jnp.abs(force[0])}[self.objective]
            return 20.0 * jnp.log10(scale * amp / self.reference)

        return jax.vmap(one)(jnp.asarray(self.speeds), jnp.asarray(self.load_scale))

    def aggregate(self, levels):
        """Single number [dB]: smooth maximum (log-mean-exp, within tau ln S of the max),
        energy mean, or traffic-weighted energy mean."""
        if self.aggregation == "smoothmax":
            tau = self.smoothness_db
            return tau * jax.scipy.special.logsumexp(levels / tau, b=1.0 / levels.shape[0])
        return 10.0 * jnp.log10(jnp.sum(jnp.asarray(self.weights) * 10.0 ** (levels / 10.0)))

    def deflection_ratio(self, track):
        """Static deflection / limit [-] (<= 1 is feasible)."""
        return static_deflection(track, self.vehicle.static_load) / self.max_deflection

    def noise_level(self, track):
        """The second (noise) objective [dB], by ``self.noise``:

        * ``decay``: rolling-noise proxy [dB re 1 m/dB], ``10 log10`` of the mean over the
          third-octave bands 250-2000 Hz of ``1 / decay rate``.  The rail radiates over a length
          ~ 8.7/Delta, so a higher track decay rate Delta [dB/m] means less rolling noise (TWINS).
        * ``esd``: the rail vibration energy at mid-span for one wheel passage at the top speed
          over excitation frequencies 700-1400 Hz [dB re 1 nm^2 s] (seed eq. 24: the modulated
          contact force near f_pp, which stiff pads raise), seed roughness spectrum.
        """
        l = track.sleeper_spacing
        if self.noise == "esd":
            from railvib_jax import _modulation, roughness

            levels = _modulation._band_levels(
                track, self.noise_vehicle, roughness.seed_spectrum(), 0.5 * l, float(np.max(self.speeds)),
                jnp.asarray([ESD_BAND_HZ]), ESD_HARMONICS, 4, 12, ESD_POINTS,
            )
            return levels.rail_energy_db[0]

        def inverse_decay(f):
            gamma = _green.bay_operators(track, 2.0 * jnp.pi * f).waves.gamma[0]
            return 1.0 / (-20.0 / jnp.log(10.0) * gamma.real / l)

        return 10.0 * jnp.log10(jnp.mean(jax.vmap(inverse_decay)(jnp.asarray(NOISE_BANDS_HZ))))

    def penalised(self, u):
        """Objective [dB] plus a quadratic penalty of 100 dB per unit relative violation^2."""
        track = self.to_track(u)
        violation = jax.nn.relu(self.deflection_ratio(track) - 1.0)
        return self.aggregate(self.levels(track)) + 100.0 * violation**2 + 1e3 * violation


def _bounds_for(name, bounds):
    if name in bounds:
        return bounds[name]
    if name in DEFAULT_BOUNDS:
        return DEFAULT_BOUNDS[name]
    raise ValueError(f"--bounds: no default bounds for {name!r}; give them as {name}=LOW:HIGH")


def make_problem(
    base: Track,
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
    n_harmonics=3,
    noise="decay",
) -> DesignProblem:
    """Validate and build a :class:`DesignProblem` (ValueError naming the bad input)."""
    bounds = dict(bounds or {})
    variables = tuple(variables)
    if not variables:
        raise ValueError("--vary: at least one design variable is needed")
    for name in variables + tuple(bounds):
        if name not in FLOAT_FIELDS:
            raise ValueError(f"unknown track field {name!r}; design variables are float Track fields: {', '.join(FLOAT_FIELDS)}")
    if len(set(variables)) != len(variables):
        raise ValueError("--vary: a design variable is listed twice")
    if "rail_seat" in variables:
        raise ValueError("rail_seat cannot be a design variable (it can be negative; log-space needs > 0)")
    lower, upper = [], []
    for name in variables:
        lo, hi = _bounds_for(name, bounds)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"--bounds {name}={lo:g}:{hi:g} must satisfy 0 < LOW < HIGH (SI units)")
        try:
            dataclasses.replace(base, **{name: lo})
            dataclasses.replace(base, **{name: hi})
        except ValueError as exc:
            raise ValueError(f"--bounds {name}: {exc}") from None
        lower.append(lo)
        upper.append(hi)
    speeds = np.asarray(speeds, dtype=np.float64)
    if speeds.ndim != 1 or speeds.size == 0:
        raise ValueError("--speeds: the speed range is empty")
    if np.any(~np.isfinite(speeds)) or np.any(speeds <= 0):
        raise ValueError(f"--speeds: speeds must be finite and > 0 km/h, got {speeds.min() * 3.6:g} km/h")
    if objective not in OBJECTIVES:
        raise ValueError(f"--objective {objective!r} is not one of {', '.join(OBJECTIVES)}")
    if aggregation not in AGGREGATIONS:
        raise ValueError(f"--aggregate {aggregation!r} is not one of {', '.join(AGGREGATIONS)}")
    if not (math.isfinite(max_deflection) and max_deflection > 0):
        raise ValueError(f"--max-deflection must be > 0 mm, got {max_deflection * 1e3:g} mm")
    if noise not in NOISE_MODELS:
        raise ValueError(f"--noise {noise!r} is not one of {', '.join(NOISE_MODELS)}")
    if not smoothness_db > 0:
        raise ValueError(f"smoothness_db={smoothness_db!r} must be > 0 dB")
    weights = np.full(speeds.size, 1.0 / speeds.size) if weights is None else np.asarray(weights, dtype=np.float64)
    load_scale = np.ones(speeds.size) if load_scale is None else np.asarray(load_scale, dtype=np.float64)
    if weights.shape != speeds.shape or np.any(weights < 0) or not weights.sum() > 0:
        raise ValueError("traffic weights must be >= 0, one per speed, not all zero")
    weights = weights / weights.sum()
    # The highest speed must stay inside the model's validated range for every design.
    top = float(np.max(speeds))
    for name, lo in zip(variables, lower):
        if name == "sleeper_spacing":
            rv.parametric_response(dataclasses.replace(base, sleeper_spacing=lo), vehicle, top, n_harmonics)
    rv.parametric_response(base, vehicle, top, n_harmonics)
    noise_vehicle = None
    if noise == "esd":
        # The modulation needs a contact spring: the vehicle's own, or Hertz at its static load.
        noise_vehicle = vehicle
        if vehicle.rigid_contact:
            k_h = float(rv.vehicles.hertz_contact_stiffness(float(vehicle.static_load)))
            noise_vehicle = dataclasses.replace(vehicle, contact_stiffness=k_h, rigid_contact=False)
        if ESD_BAND_HZ[1] > vehicle.max_frequency_hz():
            raise ValueError(f"--noise esd needs the wheel receptance up to {ESD_BAND_HZ[1]:g} Hz; the vehicle's table ends at {vehicle.max_frequency_hz():g} Hz")
        for name, lo in zip(variables, lower):
            check = dataclasses.replace(base, sleeper_spacing=lo) if name == "sleeper_spacing" else base
            from railvib_jax import _modulation

            _modulation._check_common("--noise esd", check, noise_vehicle, 2 * np.pi * ESD_BAND_HZ[1], top, ESD_HARMONICS)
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

"""Recommend a construction from the catalogues for a site: the search, the constraints, the cost.

The site (bed modulus with its uncertainty scenarios) is given; the construction (rail, rail
pad, sleeper, under-sleeper pad, sleeper spacing) is chosen.  For every catalogue combination
(one vmapped batch) and every sleeper spacing on a grid, the model gives:

* the **level** of the objective at the sleeper-passing frequency for every site scenario and
  speed (:func:`optimise.problem.level_db`; a train's wheels by their smooth maximum), and the
  **robust objective**: the smooth maximum (1 dB temperature) over scenarios and speeds (or, with
  ``aggregation="energy"``/``"traffic"``, the weighted energy mean over speeds, then the smooth
  maximum over scenarios);
* the **constraints**, each in every scenario (:func:`railvib_jax.static_response` under all
  the train's static loads, static stiffnesses; :func:`railvib_jax.rolling_noise_proxy`):
  static rail deflection; rail-seat load, pad compression, ballast pressure and rail-foot
  bending stress, each x the dynamic factor; rolling noise not above the baseline's by more
  than a margin; optionally a per-band minimum decay rate; and the cost per km.

Search: stage 1 screens every combination on a 5 cm spacing grid with the train's heaviest
wheel alone (the train's static constraints are exact already); stage 2 evaluates the best
combinations with the whole train on a 1 cm grid around their best screened spacing (a
buildable resolution), and ranks the feasible ones.  ``brute_force`` evaluates every
combination and spacing with the whole train (the check of the ranking, and small catalogues).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import railvib_jax as rv
from railvib_jax import trains

from . import aot, standards
from .catalogue import (
    EULER_SHEAR_FACTOR,
    Catalogue,
    Construction,
    Site,
    cost_per_km,
    specified_pad,
    specified_usp,
    track_fields,
)
from .choices import GROUND_OBJECTIVES, N_HARMONICS, OBJECTIVES
from .problem import level_db, positions_key, train_at, vehicle_of, vehicle_parts
from .standards import SOURCES as STANDARDS

__all__ = [
    "Limits",
    "Ground",
    "Evaluation",
    "evaluate",
    "search",
    "eisenmann_factor",
    "LIMIT_SOURCES",
    "LOAD_COMBINATIONS",
    "CONSTRAINTS",
    "metric_levels",
    "LineCoherence",
    "line_coherence",
    "ground_levels",
]

#: The constraints, their units and the source of each default limit and formula (report.json
#: repeats them; docs/theory.md T31 gives every formula).
LIMIT_SOURCES = {
    "deflection": (
        "m",
        "2 mm static rail deflection under the static wheel loads: a usual upper limit for ballasted "
        "main-line track (Esveld, Modern Railway Track, 2001, ch. 6); --max-deflection",
    ),
    "track_stiffness": (
        "N/m",
        "static wheel load / deflection per rail at the nominal site scenario, outside the window by "
        "(0: inside): " + STANDARDS["track_stiffness"] + "; --track-stiffness (off below 250 km/h unless given)",
    ),
    "rail_stress": (
        "Pa",
        STANDARDS["rail_stress"] + "; --rail-grade, --rail-temperature-drop, --rail-residual-stress, "
        "--rail-allowable-stress",
    ),
    "sleeper_rail_seat_moment": (
        "N m",
        "positive moment at the rail seat, q (l - g)/8 of the design rail-seat load q (static x "
        "2.5), against the sleeper's M_k,r,pos: " + STANDARDS["sleeper_moments"],
    ),
    "sleeper_centre_negative_moment": (
        "N m",
        "negative moment at the centre, 0.5 (q g - W g (l - g) - W (2g - l)^2/8), "
        "W = 4q/(3l - 2g), against |M_k,c,neg|: " + STANDARDS["sleeper_moments"],
    ),
    "sleeper_centre_positive_moment": (
        "N m",
        "positive moment at the centre, 0.05 q (l - g), against M_k,c,pos: " + STANDARDS["sleeper_moments"],
    ),
    "pad_compression": (
        "m",
        "the fastening's allowed pad compression from pads.toml (clip travel), under the static rail-seat "
        "load x the dynamic factor; --max-pad-compression",
    ),
    "pad_test_load": (
        "N",
        "static rail-seat load + the clamping preload (the pad's lower EN 13146-9 test load) within the loads "
        "its static stiffness was measured between (its upper test load)",
    ),
    "ballast_pressure": ("Pa", STANDARDS["ballast_pressure"] + "; --max-ballast-pressure"),
    "formation_pressure": ("Pa", STANDARDS["formation_pressure"] + "; --ballast-depth, --formation-pressure"),
    "noise": (
        "dB",
        "rolling-noise proxy (1 / decay rate, 250-2000 Hz) not above the baseline's by more than 0 dB: --noise-margin",
    ),
    "decay": (
        "dB/m",
        "minimum EN 15461 track decay rate per third-octave band from --min-decay (a CSV, or iso3095: "
        "ISO 3095:2013 Figure 3, vertical; off by default)",
    ),
    "cost": ("relative per km", "25 % above the baseline construction's cost per km: --max-cost"),
    "level_vs_baseline": (
        "dB",
        "the objective's level (over the speeds) in each site scenario, and for a fleet also each "
        "vehicle's, not above the baseline's: a recommendation improves every scenario and every "
        "vehicle type, not only the robust maximum or the fleet mean",
    ),
    "ground_bands": (
        "dB",
        "no third-octave band of the force into the ground (roughness and sleeper-passing lines, "
        "--bands; each band's energy mean over the speeds) above the baseline's by more than --band-margin "
        "(off unless given)",
    ),
}
CONSTRAINTS = tuple(LIMIT_SOURCES)
#: The static checks' load combinations (report.json repeats them).
LOAD_COMBINATIONS = {
    "deflection": "static wheel loads",
    "track_stiffness": "one static wheel load",
    "rail_stress": "static loads x max(dynamic factor, P2/P0) x (1 + curve increment), + CWR temperature + residual stress",
    "sleeper_rail_seat_moment": "static rail-seat load x max(AS 1085.14's impact factor 2.5, P2/P0) x (1 + curve increment)",
    "sleeper_centre_negative_moment": "static rail-seat load x max(AS 1085.14's impact factor 2.5, P2/P0) x (1 + curve increment)",
    "sleeper_centre_positive_moment": "static rail-seat load x max(AS 1085.14's impact factor 2.5, P2/P0) x (1 + curve increment)",
    "pad_compression": "static rail-seat load x dynamic factor x (1 + curve increment)",
    "pad_test_load": "static rail-seat load + clamping preload",
    "ballast_pressure": "static rail-seat load x (1 + AREMA's 200 % impact)",
    "formation_pressure": "static rail-seat load x (1 + AREMA's 200 % impact), spread by Talbot's equation",
}


def eisenmann_factor(
    speed_kmh: float, quality: str = "very-good", confidence: str = "99.7", above_200: str = "extrapolate"
) -> float:
    """Eisenmann's dynamic factor at ``speed_kmh`` (:func:`optimise.standards.eisenmann_factor`)."""
    return float(standards.eisenmann_factor(speed_kmh, quality, confidence, above_200))


@dataclasses.dataclass(frozen=True)
class Limits:
    """Constraint limits and load factors [SI]; ``None``: the default of LIMIT_SOURCES."""

    max_deflection: float = 2e-3
    max_pad_compression: float | None = None  # None: each pad's own
    max_ballast_pressure: float = 0.586e6
    max_formation_pressure: float = 138e3  # AREMA's 20 psi
    ballast_depth: float = 0.60  # ballast + sub-ballast under the sleeper [m]
    rail_grade: str = "R260"
    rail_allowable_stress: float | None = None  # None: the grade's (standards.rail_allowable_stress)
    rail_temperature_drop: float = 45.0  # stress-free minus the lowest rail temperature [K]
    rail_residual_stress: float = 100e6  # [Pa]
    track_stiffness: Any = None  # (low, high) [N/m] per rail at the nominal scenario, or None
    noise_margin_db: float = 0.0
    max_cost: float | None = None  # None: 1.25 x the baseline's
    dynamic_factor: float = 1.5  # Eisenmann's [-]
    curve_increment: float = 0.0  # outer-wheel quasi-static increment [-]
    impact_ratio: float = 1.0  # P2 / P0 (1: no impact load case)
    min_decay: Any = None  # (bands_hz (B,), min_db_per_m (B,)) or None
    band_margin_db: float | None = None  # None: the ground-band constraint is off

    @property
    def strength_factor(self) -> float:
        """The load factor of the rail-foot check: ``max(dynamic, P2/P0) x (1 + curve)``."""
        return max(self.dynamic_factor, self.impact_ratio) * (1.0 + self.curve_increment)

    @property
    def sleeper_factor(self) -> float:
        """The load factor of the sleeper moments: ``max(2.5, P2/P0) x (1 + curve)`` (AS 1085.14)."""
        return max(standards.SLEEPER_IMPACT, self.impact_ratio) * (1.0 + self.curve_increment)

    @property
    def rail_allowable(self) -> float:
        """The allowable total tensile stress in the rail foot [Pa]."""
        return (
            standards.rail_allowable_stress(self.rail_grade)
            if self.rail_allowable_stress is None
            else self.rail_allowable_stress
        )


#: Corner frequency of DIN 4150-2:1999's KB weighting [Hz] (``H_KB = 1 / sqrt(1 + (f_0/f)^2)``).
KB_CORNER_HZ = 5.6


@dataclasses.dataclass(frozen=True)
class Ground:
    """The force into the ground in bands (railvib_jax.ground_force_bands) and the variation of
    the geometry that every coherent wheel sum is averaged over (docs/theory.md T27-T28)."""

    roughness: Any  # a railvib_jax.roughness spectrum [m^3]
    bands_hz: Any  # (B, 2) band edges [Hz]
    axle_tolerance: float = 0.03  # relative half range of a bogie's wheelbase across the fleet [-]
    bogie_tolerance: float = 0.03  # relative half range of bogie centres and couplings [-]
    spacing_half_width: float = 0.01  # half range of the laid mean sleeper spacing [m]
    contact_radius: float = 6e-3  # contact patch radius [m] (Hertz, 100 kN wheel)
    points_per_band: int = 8
    weighting: str = "none"  # frequency weighting of the ground-force objective: none or kb (DIN 4150-2)

    def band_weights(self):
        """``|H(f_c)|^2`` (B,) of :attr:`weighting` at the band centres [-]: 1, or DIN 4150-2's KB
        weighting ``|H_KB|^2 = 1 / (1 + (f_0/f)^2)``, ``f_0 = 5.6 Hz`` (vibration in buildings;
        the building's own transfer from the ground force is not modelled)."""
        f = np.sqrt(np.asarray(self.bands_hz)[:, 0] * np.asarray(self.bands_hz)[:, 1])
        return np.ones_like(f) if self.weighting == "none" else 1.0 / (1.0 + (KB_CORNER_HZ / f) ** 2)

    def spread(self, vehicle):
        return rv.train_spread(as_train(vehicle), self.axle_tolerance, self.bogie_tolerance)


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Model results for a batch of constructions (leading axis C) on the site's scenarios (E)."""

    constructions: list
    levels_db: np.ndarray  # (C, E, S)
    objective_db: np.ndarray  # (C,)
    values: dict  # constraint -> (C, E) values [SI]  (cost: (C,))
    limits: dict  # constraint -> (C,) limits [SI]
    feasible: np.ndarray  # (C,)
    amplitudes: Any = None  # per level vehicle: (per-wheel (C, E, S, 3, W), ballast terms (C, E, S, W), chi (C, W, W))
    baseline: Any = None  # the baseline's Evaluation, evaluated in the same batch
    ground_ms: Any = None  # (C, E x M, S, B) band mean squares of the force into the ground [N^2]
    vehicle_levels_db: Any = (
        None  # a fleet's: each vehicle's levels (C, M x E, S), one block of E scenarios per vehicle
    )


def _stack_tracks(catalogue, site, constructions, scenarios):
    """Float fields (C, E) of every construction on every scenario; the static structure."""
    rows = [[track_fields(catalogue, site, c, e) for e in scenarios] for c in constructions]
    names = list(rows[0][0])
    models = {catalogue.sleepers[c.sleeper].model for c in constructions}
    if len(models) != 1:
        raise ValueError("one search batch needs sleepers of one model (beam, rigid or mass)")
    fields = {n: np.array([[r[n] for r in row] for row in rows]) for n in names}
    template = rv.Track(
        **{n: v[0, 0] for n, v in fields.items()},
        sleeper_model=models.pop(),
        sleeper_loading="both-rails",
        rail_model=catalogue.rail_model,
    )
    shape = (len(constructions), len(scenarios))
    for name in rv.tracks.FLOAT_FIELDS:  # every leaf batched (C, E)
        fields.setdefault(name, np.full(shape, float(getattr(template, name))))
    return dataclasses.replace(template, **fields)


def _over_tracks(fn, tracks):
    """``fn(track)`` for every track of a (C, E) batch, outputs with leading axes (C, E): one
    ``vmap`` over the C x E tracks flattened (tracing cost grows with the nesting of ``vmap``)."""
    shape = jax.tree_util.tree_leaves(tracks)[0].shape[:2]
    flat = jax.tree_util.tree_map(lambda a: a.reshape((-1,) + a.shape[2:]), tracks)
    return jax.tree_util.tree_map(lambda o: o.reshape(shape + o.shape[1:]), jax.vmap(fn)(flat))


#: Tracks per call of the constraint, decay and ground programs: their batches are cut into
#: pieces of this many tracks (the last padded, so one program serves every piece).  The EN 15461
#: rates of the noise proxy hold about 2 MB per track while they run, so a piece stays near 1 GB
#: however many combinations, spacings and scenarios the batch holds.
TRACKS_PER_CALL = 512


def in_pieces(call, tracks, *rest, rows=None):
    """``call(tracks_piece, *rest)`` over pieces of the (C, E) batch ``tracks`` along C (at most
    :data:`TRACKS_PER_CALL` tracks each), the outputs (NumPy pytrees, leading axis C) joined.
    ``rows``: only these constructions (their outputs, in that order), every piece padded to
    the full piece size so that one compiled program serves any subset."""
    if rows is not None:
        rows = np.asarray(rows, dtype=int)
        c, e = len(rows), jax.tree_util.tree_leaves(tracks)[0].shape[1]
        per = max(1, TRACKS_PER_CALL // e)
        pieces = []
        for start in range(0, c, per):
            idx = rows[np.minimum(np.arange(start, start + per), c - 1)]
            out = call(jax.tree_util.tree_map(lambda a: a[idx], tracks), *rest)
            pieces.append(jax.tree_util.tree_map(lambda a: np.asarray(a)[: min(per, c - start)], out))
        return jax.tree_util.tree_map(lambda *a: np.concatenate(a), *pieces)
    c, e = jax.tree_util.tree_leaves(tracks)[0].shape[:2]
    per = max(1, TRACKS_PER_CALL // e)
    if c <= per:
        return jax.tree_util.tree_map(np.asarray, call(tracks, *rest))
    pieces = []
    for start in range(0, c, per):
        idx = np.minimum(np.arange(start, start + per), c - 1)  # the last piece padded with its last row
        out = call(jax.tree_util.tree_map(lambda a: a[idx], tracks), *rest)
        pieces.append(jax.tree_util.tree_map(lambda a: np.asarray(a)[: min(per, c - start)], out))
    return jax.tree_util.tree_map(lambda *a: np.concatenate(a), *pieces)


def _level_program(objective, n_harmonics, positions):
    @jax.jit
    def run(tracks, vehicle, speeds, load_scale):  # tracks (C, E) -> (C, E, S) [dB]
        vehicle = vehicle_of(vehicle, positions)
        one = lambda t, v, s: level_db(t, vehicle, v, objective, n_harmonics=n_harmonics, load_scale=s)  # noqa: E731
        return _over_tracks(lambda t: jax.vmap(one, in_axes=(None, 0, 0))(t, speeds, load_scale), tracks)

    return run


_LEVEL_PROGRAMS: dict = {}
#: Result structures of the compiled programs (for :func:`optimise.aot.call`, which reloads them
#: on later runs without tracing: tracing these vmapped programs costs seconds).
_ONE = jax.tree_util.tree_structure(0)
_PAIR = jax.tree_util.tree_structure((0, 0))


def levels(tracks, vehicle, speeds, load_scale, objective, n_harmonics=N_HARMONICS):
    """Levels [dB] (C, E, S) of a (C, E) batch of tracks at every speed (one compiled program
    per objective and harmonics; the shapes are arguments)."""
    argument, positions = vehicle_parts(vehicle)
    key = (objective, n_harmonics, positions)
    if key not in _LEVEL_PROGRAMS:
        _LEVEL_PROGRAMS[key] = _level_program(*key)
    args = (tracks, argument, jnp.asarray(speeds), jnp.asarray(load_scale))
    return np.asarray(aot.call(_LEVEL_PROGRAMS[key], "construction_levels", args, _ONE, key=repr(key)))


@jax.jit
def _noise(tracks):
    return _over_tracks(rv.rolling_noise_proxy, tracks)


@jax.jit
def _static_only(tracks, train):
    return _over_tracks(lambda t: rv.static_response(t, train), tracks)


_STATIC_TREE = jax.tree_util.tree_structure(rv.StaticResponse(*[0] * len(rv.StaticResponse._fields)))


@jax.jit
def _unit_deflection(tracks):
    """Largest static rail deflection under one unit wheel load [m/N] (C, E): 1 / track stiffness."""
    return _over_tracks(lambda t: rv.static_deflection(t, 1.0), tracks)


@jax.jit
def _decay_rates(tracks, bands_hz):
    """EN 15461 decay rates [dB/m] (C, E, B): what ISO 3095 and field limits state."""
    return _over_tracks(lambda t: rv.en15461_decay_rate(t, bands_hz), tracks)


def over_speeds(levels_db, weights, aggregation, smoothness_db=1.0):
    """Level [dB] (C, E) of each scenario: over the speeds by ``aggregation`` (smoothmax, or
    the ``weights``-weighted energy mean) of levels (C, E, S)."""
    tau = smoothness_db
    if aggregation == "smoothmax":
        return tau * (np.logaddexp.reduce(levels_db / tau, axis=-1) - np.log(levels_db.shape[-1]))
    return 10.0 * np.log10(np.sum(np.asarray(weights) * 10.0 ** (levels_db / 10.0), axis=-1))


def aggregate(levels_db, weights, aggregation, smoothness_db=1.0):
    """Robust objective [dB] (C,) of levels (C, E, S): :func:`over_speeds`, then the smooth
    maximum over scenarios."""
    tau = smoothness_db
    per_scenario = over_speeds(levels_db, weights, aggregation, smoothness_db)
    return tau * (np.logaddexp.reduce(per_scenario / tau, axis=-1) - np.log(per_scenario.shape[-1]))


def as_train(vehicle):
    return vehicle if isinstance(vehicle, trains.Train) else trains.single(vehicle)


@functools.partial(jax.jit, static_argnames=("n_harmonics", "positions"))
def _amplitudes(tracks, wheels, speeds, n_harmonics, positions):
    """Peak amplitudes of every response metric for a (C, E) batch of tracks at every speed, for
    the train of ``wheels`` at ``positions`` [m] (static): ``(per-wheel (C, E, S, 3, W): rail [m],
    wheel [m], contact force [N]; each wheel's complex ballast-force term B_1 (C, E, S, W) [N])``."""
    train = train_at(wheels, positions)

    def one(t, v):
        r = rv.parametric_response(t, train, v, n_harmonics=n_harmonics)
        per_wheel = jnp.stack([r.rail_amplitude[:, 0], r.wheel_amplitude[:, 0], 2.0 * jnp.abs(r.contact_force[:, 0])])
        return per_wheel, rv.ballast_force(t, train, v, n_harmonics=n_harmonics, response=r, per_wheel=True)

    return _over_tracks(lambda t: jax.vmap(lambda v: one(t, v))(speeds), tracks)


#: METRIC -> row of the per-wheel amplitudes (None: the train's coherent ballast force).
_ROWS = {"displacement": 0, "wheel": 1, "force": 2, "ballast_force": None}


@dataclasses.dataclass(frozen=True)
class LineCoherence:
    """How the wheels' ballast-force terms at f_s add for a batch of C constructions: the
    fleet's coherence ``chi`` (C, W, W), the wheels' ``positions`` (W,) [m], each
    construction's ``spacing`` (C,) [m] and the laid spacing's ``half_width`` [m]."""

    chi: Any
    positions: Any
    spacing: Any
    half_width: float

    def __getitem__(self, idx):  # the constructions idx (Evaluation subsets)
        return LineCoherence(self.chi[idx], self.positions, self.spacing[idx], self.half_width)

    def energy(self, terms):
        """E|sum|^2 (C, ...) of ``terms`` (C, ..., W) [N^2]: the fleet's expected energy at the
        worst laid spacing (railvib_jax laid_spacing_energy, docs/theory.md T29)."""
        if terms.shape[0] == 0:
            return np.zeros(terms.shape[:-1])
        # One vmapped call, every construction at the densest sampling any of them needs.
        n = max(rv.spacing_samples(self.positions, float(x), self.half_width) for x in np.asarray(self.spacing))
        one = lambda t, x, chi: rv.laid_spacing_energy(t, self.positions, x, self.half_width, chi, n_samples=n)  # noqa: E731
        return np.asarray(jax.vmap(one)(jnp.asarray(terms), jnp.asarray(self.spacing), jnp.asarray(self.chi)))


def metric_levels(per_wheel, ballast_terms, coherence: LineCoherence, metric, load_scale):
    """Level [dB re the metric's reference] (C, E, S) of ``metric``: a train's wheels by their
    smooth maximum (:data:`optimise.problem.WHEEL_SMOOTHNESS_DB`, as the objective); the
    ballast force, which adds the wheels coherently, as the expected energy over the fleet's
    geometry at the worst laid spacing (docs/theory.md T29)."""
    from .problem import WHEEL_SMOOTHNESS_DB as tau

    ref = OBJECTIVES[metric][2]
    if _ROWS[metric] is None:
        energy = coherence.energy(ballast_terms)
        return 10.0 * np.log10(np.asarray(load_scale) ** 2 * 4.0 * energy / ref**2)
    db = 20.0 * np.log10(np.asarray(load_scale)[:, None] * per_wheel[..., _ROWS[metric], :] / ref)
    return tau * (np.logaddexp.reduce(db / tau, axis=-1) - np.log(db.shape[-1]))


def line_coherence(constructions, vehicle, ground) -> LineCoherence:
    """The :class:`LineCoherence` of ``constructions`` for ``vehicle`` (exact geometry without ``ground``)."""
    train = as_train(vehicle)
    w = train.n_wheels
    spacing = np.array([c.spacing for c in constructions])
    if ground is None:
        return LineCoherence(np.ones((len(constructions), w, w)), np.asarray(train.positions), spacing, 0.0)
    spread = ground.spread(train)
    chi = np.stack([np.asarray(rv.position_coherence(spread, 2 * np.pi / x)) * np.ones((w, w)) for x in spacing])
    return LineCoherence(chi, np.asarray(train.positions), spacing, ground.spacing_half_width)


@functools.partial(jax.jit, static_argnames=("points_per_band", "positions"))
def _ground_bands(
    tracks, wheels, speeds, roughness, bands, spread, spacing_half_width, contact_radius, points_per_band, positions
):
    """Band mean squares [N^2] (C, E, S, 2, B) of the force into the ground for a (C, E) batch:
    the roughness-excited part and the sleeper-passing lines, for the train of ``wheels`` at
    ``positions`` [m] (static, :func:`train_at`)."""
    train = train_at(wheels, positions)

    def one(t):
        r = rv.ground_force_bands(
            t,
            train,
            roughness,
            speeds,
            bands,
            spread=spread,
            spacing_half_width=spacing_half_width,
            contact_radius=contact_radius,
            n_harmonics=N_HARMONICS,
            points_per_band=points_per_band,
        )
        return jnp.stack([r.roughness, r.lines], axis=-2)

    return _over_tracks(one, tracks)


def ground_levels(tracks, vehicle, speeds, ground: Ground):
    """:func:`_ground_bands` for ``vehicle`` (a wheel or a train) [N^2] (C, E, S, 2, B)."""
    train = as_train(vehicle)
    positions = positions_key(train)
    rest = (
        train.wheels,
        jnp.asarray(speeds),
        ground.roughness,
        jnp.asarray(ground.bands_hz),
        ground.spread(train),
        jnp.asarray(ground.spacing_half_width),
        jnp.asarray(ground.contact_radius),
    )
    program = functools.partial(_ground_bands, points_per_band=ground.points_per_band, positions=positions)
    key = f"points_per_band={ground.points_per_band}, positions={positions}"
    return in_pieces(
        lambda t, *r: aot.call(program, "construction_ground", (t, *r), _ONE, key=key),
        tracks,
        *rest,
    )


def ground_objective_levels(ms, objective, band_weights=None):
    """Levels (C, E, S) [dB] of a ground objective from band mean squares (C, E, S, B), the
    baseline last: ``ground-force``, the energy over the bands [dB re 1 N]; ``insertion-loss``,
    the largest rise over the bands above the baseline's band level [dB] (the worst band)."""
    if objective == "ground-force":
        return 10.0 * np.log10(np.sum(ms * (1.0 if band_weights is None else band_weights), axis=-1))
    return np.max(10.0 * np.log10(ms / ms[-1:]), axis=-1)


def evaluate(
    catalogue: Catalogue,
    site: Site,
    constructions,
    vehicle,
    speeds,
    *,
    baseline: Construction,
    objective="displacement",
    limits: Limits,
    weights=None,
    load_scale=None,
    aggregation="smoothmax",
    n_harmonics=N_HARMONICS,
    level_vehicles=None,
    with_levels=True,
    constraints_from=None,
    all_metrics=False,
    ground: Ground | None = None,
    shares=None,
    constraint_vehicles=None,
) -> tuple[Evaluation, Evaluation]:
    """Levels, robust objective, constraints and feasibility of ``constructions`` and of the
    ``baseline`` (evaluated in the same batch: its noise is the reference of the noise
    constraint) on every scenario of ``site``.  ``level_vehicles``: the vehicles of the levels
    if not the train itself (stage 1: its heaviest wheel; a range of unsprung masses: one
    vehicle each, their levels side by side with the scenarios: ``levels_db`` is then
    (C, E x M, S), scenario-major); the static constraints always use ``vehicle``.
    ``constraints_from``: an Evaluation holding these constructions' constraints already (they
    are looked up, not recomputed); ``all_metrics``: the levels come from every metric's
    amplitudes of the whole train (kept in ``Evaluation.amplitudes``).
    Returns ``(constructions' Evaluation, baseline's Evaluation)``."""
    constructions = list(constructions) + [baseline]
    speeds = np.asarray(speeds, dtype=np.float64)
    scenarios = tuple(site.scenarios)
    load_scale = np.ones(speeds.size) if load_scale is None else np.asarray(load_scale)
    weights = np.full(speeds.size, 1.0 / speeds.size) if weights is None else np.asarray(weights)
    tracks = _stack_tracks(catalogue, site, constructions, scenarios)
    amplitudes = ground_ms = per_vehicle = None
    level_vehicles = level_vehicles or [vehicle]

    def combine(parts, energy_unit=False):
        """The level vehicles' levels (C, E, S) side by side (variants: the robust maximum over
        them), or with ``shares`` a fleet's traffic: the share-weighted energy mean (each
        vehicle's levels kept in ``per_vehicle``)."""
        nonlocal per_vehicle
        if shares is None:
            return np.concatenate(parts, axis=1)
        w = np.asarray(shares, dtype=np.float64) / np.sum(shares)
        if energy_unit:
            return sum(wi * p for wi, p in zip(w, parts))
        per_vehicle = np.concatenate(parts, axis=1)
        return 10.0 * np.log10(sum(wi * 10.0 ** (p / 10.0) for wi, p in zip(w, parts)))

    wants_bands = objective in GROUND_OBJECTIVES or (all_metrics and limits.band_margin_db is not None)
    if with_levels and ground is not None and wants_bands:
        scale2 = (
            np.asarray(load_scale)[None, None, :, None] ** 2
        )  # the lines scale with the static load, the roughness force does not
        parts = [
            g[..., 0, :] + scale2 * g[..., 1, :]
            for g in (ground_levels(tracks, v, speeds, ground) for v in level_vehicles)
        ]
        ground_ms = combine(parts, energy_unit=True)
    if with_levels and objective in GROUND_OBJECTIVES:
        lv = ground_objective_levels(ground_ms, objective, band_weights=ground.band_weights())
        objective_db = aggregate(lv, weights, aggregation)
        if shares is not None:
            per_vehicle = np.concatenate(
                [ground_objective_levels(p, objective, band_weights=ground.band_weights()) for p in parts], axis=1
            )
    if with_levels and all_metrics:
        amplitudes = [
            tuple(
                jax.tree_util.tree_map(
                    np.asarray,
                    aot.call(
                        functools.partial(_amplitudes, n_harmonics=n_harmonics, positions=positions),
                        "construction_amplitudes",
                        (tracks, wheels, jnp.asarray(speeds)),
                        _PAIR,
                        key=f"n_harmonics={n_harmonics}, positions={positions}",
                    ),
                )
            )
            + (line_coherence(constructions, v, ground),)
            for v in level_vehicles
            for wheels, positions in [vehicle_parts(as_train(v))]
        ]
        if objective not in GROUND_OBJECTIVES:
            lv = combine([metric_levels(a, b, chi, objective, load_scale) for a, b, chi in amplitudes])
            objective_db = aggregate(lv, weights, aggregation)
    elif with_levels and objective in GROUND_OBJECTIVES:
        pass
    elif with_levels:
        lv = combine([levels(tracks, v, speeds, load_scale, objective, n_harmonics) for v in level_vehicles])
        objective_db = aggregate(lv, weights, aggregation)
    else:  # the constraints alone (none depends on the vehicle's dynamics)
        lv, objective_db = np.zeros((len(constructions), len(scenarios), 0)), np.zeros(len(constructions))
    if constraints_from is not None:
        where = {c: i for i, c in enumerate(constraints_from.constructions)}
        idx = [where[c] for c in constructions[:-1]]
        base_ev = constraints_from.baseline
        values = {k: np.concatenate([v[idx], base_ev.values[k]]) for k, v in constraints_from.values.items()}
        limit = {k: np.concatenate([v[idx], base_ev.limits[k]]) for k, v in constraints_from.limits.items()}
        feasible = np.concatenate([constraints_from.feasible[idx], base_ev.feasible]) & np.isfinite(objective_db)
        ev = Evaluation(
            constructions, lv, objective_db, values, limit, feasible, amplitudes, None, ground_ms, per_vehicle
        )
        return _subset(ev, range(len(constructions) - 1)), _subset(ev, [len(constructions) - 1])
    static_tracks = (
        tracks
        if catalogue.rail_model == "timoshenko"
        else dataclasses.replace(  # the static checks use the section's full I
            tracks, rail_second_moment=np.asarray(tracks.rail_second_moment) / EULER_SHEAR_FACTOR
        )
    )
    stat = None
    for v in constraint_vehicles or [vehicle]:  # every vehicle of a fleet: the worst of each static quantity
        s_v = in_pieces(
            lambda t, train: aot.call(_static_only, "construction_static", (t, train), _STATIC_TREE),
            static_tracks,
            as_train(v),
        )
        stat = s_v if stat is None else jax.tree_util.tree_map(np.maximum, stat, s_v)
    # A traffic mix's static loads (load_scale per speed, relative to the vehicle's): the heaviest
    # is the design load, and every static quantity is linear in the loads.
    stat = jax.tree_util.tree_map(lambda a: a * float(np.max(load_scale)), stat)
    compliance = in_pieces(lambda t: aot.call(_unit_deflection, "construction_compliance", (t,), _ONE), static_tracks)
    values, limit = static_checks(catalogue, constructions, stat, compliance, limits, nominal_scenario(scenarios))
    n = len(constructions)
    full = lambda v: np.full(n, float(v))  # noqa: E731
    values["cost"] = np.array([cost_per_km(catalogue, c) for c in constructions])[:, None]
    limit["cost"] = full(math.inf if limits.max_cost is None else limits.max_cost)

    def holds(names):
        ok = np.ones(n, dtype=bool)
        for name in names:
            ok &= np.all(
                values[name] <= limit[name][:, None] * (1.0 + 1e-12) + (1e-12 if name in ("noise", "decay") else 0.0),
                axis=-1,
            )
        return ok

    # The rolling-noise proxy (EN 15461 rates: about 500 parametric evaluations' worth per track)
    # only where every other constraint holds, and for the baseline, its reference; elsewhere
    # the construction is out already and its noise is not evaluated (-inf: not counted as failing).
    others = holds(list(values))
    others[-1] = True
    rows = np.flatnonzero(others)
    noise = np.full((n, len(scenarios)), -np.inf)
    noise[rows] = in_pieces(lambda t: aot.call(_noise, "construction_noise", (t,), _ONE), tracks, rows=rows)
    values["noise"] = noise - noise[-1][None, :]  # above the baseline's, per scenario [dB]
    limit["noise"] = full(limits.noise_margin_db)
    if limits.min_decay is not None:  # EN 15461 rates too, where everything else holds
        bands, minimum = (np.asarray(a, dtype=np.float64) for a in limits.min_decay)
        wanted = holds(list(values))
        wanted[-1] = True  # the baseline's, for its report
        rows = np.flatnonzero(wanted)
        shortfall = np.full((n, len(scenarios)), -np.inf)
        if rows.size:
            rates = in_pieces(
                lambda t, b: aot.call(_decay_rates, "construction_decay_en15461", (t, b), _ONE),
                tracks,
                jnp.asarray(bands),
                rows=rows,
            )
            shortfall[rows] = np.max(minimum - rates, axis=-1)  # shortfall below the minimum [dB/m]
        values["decay"] = shortfall
        limit["decay"] = full(0.0)
    feasible = holds(list(values))
    feasible &= np.isfinite(objective_db)
    ev = Evaluation(constructions, lv, objective_db, values, limit, feasible, amplitudes, None, ground_ms, per_vehicle)
    out, base = _subset(ev, range(n - 1)), _subset(ev, [n - 1])
    return dataclasses.replace(out, baseline=base), base


def nominal_scenario(scenarios) -> int:
    """Index of the nominal site scenario: the multiplier 1 if present, else the middle one."""
    scenarios = list(scenarios)
    return scenarios.index(1.0) if 1.0 in scenarios else len(scenarios) // 2


def static_checks(catalogue, constructions, stat, compliance, limits: Limits, nominal: int):
    """The static checks (values (C, E) and limits (C,) [SI]) of constructions from the static
    response ``stat`` (:class:`railvib_jax.StaticResponse`, (C, E) leaves, the worst vehicle's) and
    the unit-load deflection ``compliance`` (C, E) [m/N], by the formulas and load combinations
    of :data:`LIMIT_SOURCES` and :data:`LOAD_COMBINATIONS` (docs/theory.md T31)."""
    n = len(constructions)
    rails = [catalogue.rails[c.rail] for c in constructions]
    pads = [catalogue.pads[c.pad] for c in constructions]
    sleepers = [catalogue.sleepers[c.sleeper] for c in constructions]
    column = lambda xs: np.array(xs, dtype=np.float64)[:, None]  # noqa: E731
    strength, service = limits.strength_factor, limits.dynamic_factor * (1.0 + limits.curve_increment)
    seat = np.asarray(stat.rail_seat_load)  # static [N]
    rail_seat_moment, centre_negative, centre_positive = standards.sleeper_moments(
        limits.sleeper_factor * seat, column([s.length for s in sleepers])
    )
    ballast = standards.arema_ballast_pressure(seat, column([s.bearing_area for s in sleepers]))
    stiffness = 1.0 / np.asarray(compliance)
    window = np.full_like(stiffness, -np.inf)
    if limits.track_stiffness is not None:
        low, high = limits.track_stiffness
        window[:, nominal] = np.maximum(low - stiffness[:, nominal], stiffness[:, nominal] - high)
    values = {
        "deflection": np.asarray(stat.deflection),
        "track_stiffness": window,
        "rail_stress": strength * np.asarray(stat.rail_moment) / column([r.foot_section_modulus for r in rails])
        + standards.thermal_stress(column([r.youngs_modulus for r in rails]), limits.rail_temperature_drop)
        + limits.rail_residual_stress,
        "sleeper_rail_seat_moment": rail_seat_moment,
        "sleeper_centre_negative_moment": centre_negative,
        "sleeper_centre_positive_moment": centre_positive,
        "pad_compression": service * np.asarray(stat.pad_compression),
        "pad_test_load": seat + column([p.static_test_loads[0] for p in pads]),
        "ballast_pressure": ballast,
        "formation_pressure": standards.talbot_formation_pressure(ballast, limits.ballast_depth),
    }
    full = lambda v: np.full(n, float(v))  # noqa: E731
    limit = {
        "deflection": full(limits.max_deflection),
        "track_stiffness": full(0.0),
        "rail_stress": full(limits.rail_allowable),
        "sleeper_rail_seat_moment": np.array([s.rail_seat_moment for s in sleepers]),
        "sleeper_centre_negative_moment": np.array([s.centre_negative_moment for s in sleepers]),
        "sleeper_centre_positive_moment": np.array([s.centre_positive_moment for s in sleepers]),
        "pad_compression": np.array(
            [p.max_compression if limits.max_pad_compression is None else limits.max_pad_compression for p in pads]
        ),
        "pad_test_load": np.array([p.static_test_loads[1] for p in pads]),
        "ballast_pressure": full(limits.max_ballast_pressure),
        "formation_pressure": full(limits.max_formation_pressure),
    }
    return values, limit


def _robust_db(lv, weights, aggregation, tau=1.0):
    """:func:`aggregate` in jax.numpy for one construction: levels (E, S) -> dB."""
    if aggregation == "smoothmax":
        per = tau * (jax.scipy.special.logsumexp(lv / tau, axis=-1) - jnp.log(lv.shape[-1]))
    else:
        per = 10.0 * jnp.log10(jnp.sum(weights * 10.0 ** (lv / 10.0), axis=-1))
    return tau * (jax.scipy.special.logsumexp(per / tau) - jnp.log(per.shape[0]))


#: Units of the continuous variables in the gradient step: one 1 cm spacing step, and one
#: factor ``CUSTOM_STEP`` of a specified product's stiffness (a pad's static stiffness, a USP's
#: bedding modulus), so that one unit of each changes the level by a similar amount.
SPACING_UNIT = 0.01
CUSTOM_STEP = 1.15
#: The longest step of one gradient iteration, in those units (also the step where the
#: objective is not convex along the direction): the best point seen is kept, so a step that
#: overshoots costs one evaluation.
MAX_STEP = 4.0


def _at(tracks, u):
    """``tracks`` (E,) at the continuous choices ``u`` (3,): spacing / SPACING_UNIT, and the pad's
    and the USP's log stiffness factors in units of ``ln CUSTOM_STEP`` (0: as built)."""
    factor = jnp.exp(jnp.log(CUSTOM_STEP) * u[1:])
    return dataclasses.replace(
        tracks,
        sleeper_spacing=jnp.ones_like(tracks.sleeper_spacing) * (SPACING_UNIT * u[0]),
        pad_stiffness=tracks.pad_stiffness * factor[0],
        usp_compliance=tracks.usp_compliance / factor[1],
    )


def _slope_program(objective, aggregation, n_harmonics, positions):
    """``(J, dJ/du)`` (C,), (C, 3) of the screen's robust objective for a (C, E) batch at the
    continuous choices ``u`` (C, 3) (:func:`_at`): one construction per row, its scenarios E,
    the speeds."""

    @jax.jit
    def run(tracks, u, vehicle, speeds, load_scale, weights):
        vehicle = vehicle_of(vehicle, positions)

        def robust(u_c, tracks_c):
            def one(te):
                return jax.vmap(
                    lambda v, s: level_db(te, vehicle, v, objective, n_harmonics=n_harmonics, load_scale=s)
                )(speeds, load_scale)

            return _robust_db(jax.vmap(one)(_at(tracks_c, u_c)), weights, aggregation)

        return jax.vmap(jax.value_and_grad(robust))(u, tracks)

    return run


def _ground_slope_program(objective, aggregation, points_per_band):
    """As :func:`_slope_program` for the ground objectives (one wheel; ``base_db`` (E, S, B): the
    baseline's band levels for ``insertion-loss``)."""

    @jax.jit
    def run(
        tracks,
        u,
        wheel,
        speeds,
        load_scale,
        weights,
        roughness,
        bands,
        spread,
        half_width,
        radius,
        base_db,
        band_weights,
    ):
        def robust(u_c, tracks_c):
            def one(te):
                r = rv.ground_force_bands(
                    te,
                    wheel,
                    roughness,
                    speeds,
                    bands,
                    spread=spread,
                    spacing_half_width=half_width,
                    contact_radius=radius,
                    n_harmonics=N_HARMONICS,
                    points_per_band=points_per_band,
                )
                return r.roughness + load_scale[:, None] ** 2 * r.lines  # (S, B)

            ms = jax.vmap(one)(_at(tracks_c, u_c))  # (E, S, B)
            if objective == "ground-force":
                lv = 10.0 * jnp.log10(jnp.sum(ms * band_weights[None, None, :], axis=-1))
            else:
                rise = 10.0 * jnp.log10(ms) - base_db  # the worst band, as a smooth maximum of 0.1 dB for the gradient
                lv = 0.1 * jax.scipy.special.logsumexp(rise / 0.1, axis=-1)
            return _robust_db(lv, weights, aggregation)

        return jax.vmap(jax.value_and_grad(robust))(u, tracks)

    return run


_SLOPE_PROGRAMS: dict = {}


@dataclasses.dataclass(frozen=True)
class Start:
    """Where the gradient step of one combination starts and the box it stays in: the spacing
    ``spacing`` [m] in ``spacing_range`` [m]; where the pad (the USP) is a specified product, the
    range of its static stiffness ``pad_range`` [N/m] (bedding modulus ``usp_range`` [N/m^3])
    around the combination's own."""

    combo: tuple
    spacing: float
    spacing_range: tuple
    pad_range: tuple | None = None
    usp_range: tuple | None = None


@dataclasses.dataclass(frozen=True)
class Polished:
    """The continuous optimum of each combination: ``spacing`` (C,) [m], the specified pad's
    static stiffness ``pad_static_stiffness`` (C,) [N/m] and the USP's ``usp_bedding_modulus``
    (C,) [N/m^3] (NaN where not free), the objective there (C,) [dB] and its slopes
    ``slope_spacing`` [dB/m], ``slope_pad`` and ``slope_usp`` [dB per factor CUSTOM_STEP]."""

    spacing: np.ndarray
    pad_static_stiffness: np.ndarray
    usp_bedding_modulus: np.ndarray
    objective_db: np.ndarray
    slope_spacing: np.ndarray
    slope_pad: np.ndarray
    slope_usp: np.ndarray


def polish_continuous(
    catalogue,
    site,
    starts,
    vehicle,
    speeds,
    *,
    objective,
    aggregation,
    weights,
    load_scale,
    n_harmonics=N_HARMONICS,
    iterations=4,
    ground: Ground | None = None,
    base_db=None,
) -> Polished:
    """The continuous optimum of each combination's spacing and, where it is a specified product
    (``Start.pad_range``, ``Start.usp_range``), of its pad's static stiffness and its USP's bedding
    modulus, driven by the gradient of the screen's robust objective (the heaviest wheel, every
    scenario and speed).

    Projected steepest descent with a Newton step along the direction: the gradient in the units
    of :func:`_at` (1 cm, a factor 1.15), its components pushing out of the box dropped; the
    curvature along it from a probe 0.2 units downhill; ``MAX_STEP`` units where the objective is
    not convex, at most that per iteration; the best point seen is kept.  With the spacing alone this
    is the secant-Newton method on ``dJ/dl``.  The box is not the feasible set: the constraints
    are checked exactly at the rounded result (:func:`search`)."""
    constructions = [Construction(*s.combo, float(s.spacing)) for s in starts]
    tracks = _stack_tracks(catalogue, site, constructions, tuple(site.scenarios))
    k0 = np.array([catalogue.pads[s.combo[1]].static_stiffness for s in starts])
    c0 = np.array([catalogue.usps[s.combo[3]].bedding_modulus if s.usp_range else 1.0 for s in starts])
    log_step = math.log(CUSTOM_STEP)
    box = lambda r, x0: (0.0, 0.0) if r is None else (math.log(r[0] / x0) / log_step, math.log(r[1] / x0) / log_step)  # noqa: E731
    lo = np.array(
        [
            [s.spacing_range[0] / SPACING_UNIT, box(s.pad_range, k)[0], box(s.usp_range, c)[0]]
            for s, k, c in zip(starts, k0, c0)
        ]
    )
    hi = np.array(
        [
            [s.spacing_range[1] / SPACING_UNIT, box(s.pad_range, k)[1], box(s.usp_range, c)[1]]
            for s, k, c in zip(starts, k0, c0)
        ]
    )
    args = (tracks, vehicle, jnp.asarray(speeds), jnp.asarray(load_scale), jnp.asarray(weights))
    if objective in GROUND_OBJECTIVES:
        key = ("ground", objective, aggregation, ground.points_per_band)
        if key not in _SLOPE_PROGRAMS:
            _SLOPE_PROGRAMS[key] = _ground_slope_program(*key[1:])
        single = as_train(vehicle)
        base = (
            jnp.zeros((len(site.scenarios), np.size(speeds), len(ground.bands_hz)))
            if base_db is None
            else jnp.asarray(base_db)
        )
        args += (
            ground.roughness,
            jnp.asarray(ground.bands_hz),
            ground.spread(single),
            jnp.asarray(ground.spacing_half_width),
            jnp.asarray(ground.contact_radius),
            base,
            jnp.asarray(ground.band_weights()),
        )
    else:
        argument, positions = vehicle_parts(vehicle)
        args = (tracks, argument) + args[2:]
        key = (objective, aggregation, n_harmonics, positions)
        if key not in _SLOPE_PROGRAMS:
            _SLOPE_PROGRAMS[key] = _slope_program(*key)
    program = _SLOPE_PROGRAMS[key]

    def evaluate_at(u):
        value, slope = program(args[0], jnp.asarray(u), *args[1:])
        return np.asarray(value), np.asarray(slope)

    u = np.clip(
        np.stack(
            [np.array([s.spacing for s in starts]) / SPACING_UNIT, np.zeros(len(starts)), np.zeros(len(starts))],
            axis=-1,
        ),
        lo,
        hi,
    )
    fu, gu = evaluate_at(u)
    for _ in range(iterations):
        d = -gu * (hi > lo)
        d[((u <= lo + 1e-12) & (d < 0)) | ((u >= hi - 1e-12) & (d > 0))] = 0.0
        norm = np.linalg.norm(d, axis=-1, keepdims=True)
        dh = d / np.where(norm > 0, norm, 1.0)
        probe = np.clip(u + 0.2 * dh, lo, hi)
        fp, gp = evaluate_at(probe)
        s = probe - u
        ss = np.sum(s * s, axis=-1)
        curvature = np.where(ss > 1e-18, np.sum((gp - gu) * s, axis=-1) / np.where(ss > 1e-18, ss, 1.0), -1.0)
        descent = -np.sum(gu * dh, axis=-1)
        t = np.where(curvature > 0, descent / np.where(curvature > 0, curvature, 1.0), MAX_STEP)
        cand = np.clip(u + np.minimum(t, MAX_STEP)[:, None] * dh, lo, hi)
        fc, gc = evaluate_at(cand)
        for f_new, g_new, u_new in ((fp, gp, probe), (fc, gc, cand)):
            better = f_new < fu
            u, fu, gu = (
                np.where(better[:, None], u_new, u),
                np.where(better, f_new, fu),
                np.where(better[:, None], g_new, gu),
            )
    free_pad = np.array([s.pad_range is not None for s in starts])
    free_usp = np.array([s.usp_range is not None for s in starts])
    return Polished(
        spacing=SPACING_UNIT * u[:, 0],
        pad_static_stiffness=np.where(free_pad, k0 * CUSTOM_STEP ** u[:, 1], np.nan),
        usp_bedding_modulus=np.where(free_usp, c0 * CUSTOM_STEP ** u[:, 2], np.nan),
        objective_db=fu,
        slope_spacing=gu[:, 0] / SPACING_UNIT,
        slope_pad=gu[:, 1],
        slope_usp=gu[:, 2],
    )


#: Tolerance of a specified product's stiffness (a pad's static stiffness, a USP's bedding
#: modulus) that the constraints are checked over: +-15 %, the span usually written into a
#: specification of either (an assumption of this tool, not a standard's figure: state your
#: supplier's).
SPECIFIED_TOLERANCE = 0.15


def _family(catalogue, key):
    """A combination's family: specified pads (USPs) of any stiffness are one."""
    rail, pad, sleeper, usp = key
    usp_specified = usp != "none" and catalogue.usps[usp].specified
    return (rail, "specified" if catalogue.pads[pad].specified else pad, sleeper, "specified" if usp_specified else usp)


def _start(catalogue, key, x0, feasible) -> Start:
    """The gradient's start at ``key`` and spacing ``x0`` [m], in the box of its family's feasible
    spacings and specified stiffnesses."""
    members = [k for k in feasible if _family(catalogue, k) == _family(catalogue, key)]
    spacings = [x for k in members for x in feasible[k]]
    pad_range = usp_range = None
    if catalogue.pads[key[1]].specified:
        k = [catalogue.pads[m[1]].static_stiffness for m in members]
        pad_range = (min(k), max(k))
    if key[3] != "none" and catalogue.usps[key[3]].specified:
        c = [catalogue.usps[m[3]].bedding_modulus for m in members]
        usp_range = (min(c), max(c))
    return Start(key, float(x0), (min(spacings), max(spacings)), pad_range, usp_range)


def _over_laying_tolerance(xs, grid, reach, step):
    """The spacings of ``xs`` whose every neighbour within ``reach`` steps that lies on ``grid``
    is in ``xs`` too: the constraints hold however the sleepers are laid within the tolerance."""
    have = {round(float(x), 6) for x in xs}
    on_grid = {round(float(x), 6) for x in grid}
    return [
        x
        for x in xs
        if all(
            round(x + j * step, 6) in have or round(x + j * step, 6) not in on_grid for j in range(-reach, reach + 1)
        )
    ]


def _specified(catalogue, chosen, starts, pol: Polished, feasible, fine, screen_step, reach, check):
    """Round each polished specified product to what can be ordered (two significant figures,
    inside its family's range) and keep it where the constraints hold over its tolerance
    (x (1 -+ SPECIFIED_TOLERANCE), every combination of the pad's and the USP's) and the laying
    tolerance; elsewhere the family is not ranked.  ``check(catalogue, constructions)``: their
    constraints (an Evaluation).  Returns ``(catalogue, chosen, continuous, extra constraints)``."""
    fine_step = float(fine[1] - fine[0]) if fine.size > 1 else 1.0

    def two(x, r):  # two significant figures, inside the range r
        step = lambda v: 10.0 ** (math.floor(math.log10(v)) - 1)  # noqa: E731
        v = float(f"{x:.2g}")
        if v > r[1]:
            v = math.floor(r[1] / step(r[1]) + 1e-9) * step(r[1])
        if v < r[0]:
            v = math.ceil(r[0] / step(r[0]) - 1e-9) * step(r[0])
        return float(f"{v:.2g}") if r[0] <= float(f"{v:.2g}") <= r[1] else v

    variants = lambda x: (x, x * (1.0 - SPECIFIED_TOLERANCE), x * (1.0 + SPECIFIED_TOLERANCE))  # noqa: E731
    pads, usps = dict(catalogue.pads), dict(catalogue.usps)
    continuous, out, plans = {}, [], []
    for i, ((key, (score, x0)), st) in enumerate(zip(chosen, starts)):
        rail, pad, sleeper, usp = key
        entry = {
            "spacing_m": float(pol.spacing[i]),
            "objective_db": float(pol.objective_db[i]),
            "slope_db_per_m": float(pol.slope_spacing[i]),
        }
        if st.pad_range is None and st.usp_range is None:
            continuous[key] = entry
            out.append((key, (score, float(pol.spacing[i]))))
            continue
        pad_items, usp_items = [catalogue.pads[pad]], [usp]
        if st.pad_range is not None:
            entry.update(
                pad_static_stiffness_N_per_m=float(pol.pad_static_stiffness[i]),
                slope_db_per_pad_step=float(pol.slope_pad[i]),
                pad_range_N_per_m=list(st.pad_range),
            )
            pad_items = [
                specified_pad(catalogue.pads[pad], k) for k in variants(two(pol.pad_static_stiffness[i], st.pad_range))
            ]
        if st.usp_range is not None:
            entry.update(
                usp_bedding_modulus_N_per_m3=float(pol.usp_bedding_modulus[i]),
                slope_db_per_usp_step=float(pol.slope_usp[i]),
                usp_range_N_per_m3=list(st.usp_range),
            )
            usp_items = [
                specified_usp(catalogue.usps[usp], c) for c in variants(two(pol.usp_bedding_modulus[i], st.usp_range))
            ]
        pads.update({p.name: p for p in pad_items})
        usps.update({u.name: u for u in usp_items if not isinstance(u, str)})
        usp_names = [u if isinstance(u, str) else u.name for u in usp_items]
        new_key = (rail, pad_items[0].name, sleeper, usp_names[0])
        spacings = [float(x) for x in fine if abs(x - pol.spacing[i]) <= screen_step + reach * fine_step + 1e-9]
        cs = [Construction(rail, p.name, sleeper, u, x) for p in pad_items for u in usp_names for x in spacings]
        plans.append((key, score, x0, entry, new_key, spacings, cs))
    catalogue = dataclasses.replace(catalogue, pads=pads, usps=usps)
    extra = None
    if plans:
        extra = check(catalogue, [c for plan in plans for c in plan[-1]])
        where = {c: bool(ok) for c, ok in zip(extra.constructions, extra.feasible)}
        for _, score, _, entry, new_key, spacings, cs in plans:
            nominal = [c for c in cs if (c.rail, c.pad, c.sleeper, c.usp) == new_key]
            holds = [x for x, c in zip(spacings, nominal) if all(where[d] for d in cs if abs(d.spacing - x) < 1e-9)]
            xs = _over_laying_tolerance(holds, fine, reach, fine_step)
            if xs:
                feasible[new_key] = xs
                continuous[new_key] = dict(entry, specified_tolerance=SPECIFIED_TOLERANCE)
                out.append((new_key, (score, entry["spacing_m"])))
            # else: the rounded product fails a constraint within its tolerance, and so is not ranked
            # (its grid neighbours were not checked over the tolerance either).
    return catalogue, out, continuous, extra


def _concat(a: Evaluation, b: Evaluation) -> Evaluation:
    """The constraints of two Evaluations' constructions (``a``'s baseline)."""
    return Evaluation(
        list(a.constructions) + list(b.constructions),
        np.concatenate([a.levels_db, b.levels_db]),
        np.concatenate([a.objective_db, b.objective_db]),
        {k: np.concatenate([v, b.values[k]]) for k, v in a.values.items()},
        {k: np.concatenate([v, b.limits[k]]) for k, v in a.limits.items()},
        np.concatenate([a.feasible, b.feasible]),
        None,
        a.baseline,
        None,
    )


def _heaviest(vehicle):
    train = as_train(vehicle)
    return max(train.wheels, key=lambda w: float(w.static_load))


def _spacing_grid(lo, hi, step):
    n = int(math.floor((hi - lo) / step + 1e-9))
    return np.round(lo + step * np.arange(n + 1), 6)


def search(
    catalogue,
    site,
    vehicle,
    speeds,
    *,
    combos,
    baseline: Construction,
    spacing_bounds=(0.55, 0.70),
    limits: Limits,
    objective="displacement",
    weights=None,
    load_scale=None,
    aggregation="smoothmax",
    top_k=3,
    screen_step=0.05,
    fine_step=0.01,
    n_refine=None,
    progress=None,
    vehicles=None,
    ground: Ground | None = None,
    polish=True,
    shares=None,
):
    """Find the best constructions: three passes.

    1. The constraints (all static or vehicle-independent, so exact here) of every combination
       at every spacing of the ``fine_step`` grid: which constructions are feasible.
    2. The screen: the levels of every combination with a feasible spacing on the coarser
       ``screen_step`` grid, with the train's heaviest wheel alone; a combination's score is its
       best level at the coarse spacings within one screen step of a feasible spacing.
    3. The ``n_refine`` best-scoring combinations (default max(16, 4 top_k)) at each of their
       feasible fine spacings within one screen step of their best coarse one, with the whole
       train: the best spacing of each, and the ranking.

    Returns ``(ranking, baseline, details)``: the combinations at their best spacing, best
    first (an Evaluation; ``None`` if no construction is feasible), the baseline's Evaluation
    with the whole train, and counts.  ``vehicles``: several variants of ``vehicle`` (a range
    of unsprung masses) whose levels all enter the robust objective (its maximum over them);
    with ``shares`` they are a fleet instead: its levels are the share-weighted energy mean of
    the vehicles' (the traffic's exposure), and every static constraint holds for each of them.
    The gradient step of the spacing uses the first vehicle's heaviest wheel.
    """
    lo, hi = spacing_bounds
    fine = _spacing_grid(lo, hi, fine_step)
    if fine[-1] < hi - 1e-9:
        fine = np.append(fine, hi)
    stride = max(1, int(round(screen_step / fine_step)))
    coarse = (
        fine[::stride] if (fine.size - 1) % stride == 0 else np.append(fine[::stride], fine[-1])
    )  # a subset of the fine grid
    vehicles = list(vehicles or [vehicle])
    kwargs = dict(
        baseline=baseline,
        objective=objective,
        limits=limits,
        weights=weights,
        load_scale=load_scale,
        aggregation=aggregation,
        ground=ground,
        shares=shares,
        constraint_vehicles=vehicles if shares is not None else None,
    )
    key = lambda c: (c.rail, c.pad, c.sleeper, c.usp)  # noqa: E731
    every = [Construction(*combo, float(x)) for combo in combos for x in fine]
    if progress:
        progress(
            f"constraints: {len(combos)} combinations x {fine.size} spacings x {len(site.scenarios)} site scenarios"
        )
    ev0, _ = evaluate(catalogue, site, every, vehicle, speeds, with_levels=False, **kwargs)
    feasible = {}
    for c, ok in zip(every, ev0.feasible):
        if ok:
            feasible.setdefault(key(c), []).append(c.spacing)
    # The constraints hold over the laying tolerance: a spacing counts only if every grid spacing
    # within +- the tolerance of it (inside --spacing) is feasible too.
    reach = 0 if ground is None else int(round(ground.spacing_half_width / fine_step + 1e-9))
    if reach:
        feasible = {k: _over_laying_tolerance(xs, fine, reach, fine_step) for k, xs in feasible.items()}
        feasible = {k: xs for k, xs in feasible.items() if xs}
    info = {
        "constraint_checked": len(every),
        "feasible_constructions": int(np.sum(ev0.feasible)),
        "constraints": ev0,
        "feasible_over_laying_tolerance": sum(len(xs) for xs in feasible.values()),
    }
    near = lambda x, xs: any(abs(x - y) <= screen_step + 1e-9 for y in xs)  # noqa: E731
    screen = [Construction(*k, float(x)) for k, xs in feasible.items() for x in coarse if near(x, xs)]
    if not screen:  # nothing to rank (and no report to write: no levels are computed)
        info.update(screened=0, refined=0, stage2=_subset(ev0, []))
        return None, ev0.baseline, info
    if progress:
        progress(
            f"screen: {len(feasible)} feasible combinations, {len(screen)} constructions x {np.size(speeds)} speeds (one wheel)"
        )
    ev1, base1 = evaluate(
        catalogue,
        site,
        screen,
        vehicle,
        speeds,
        level_vehicles=[_heaviest(v) for v in vehicles],
        constraints_from=ev0,
        **kwargs,
    )
    best = {}
    for c, score in zip(screen, ev1.objective_db):
        if key(c) not in best or score < best[key(c)][0]:
            best[key(c)] = (score, c.spacing)
    n_refine = n_refine or max(4 * top_k, 16)
    ranked = sorted(best.items(), key=lambda kv: kv[1][0])
    if polish:  # one start per family of specified products: the gradient moves along the family
        seen = set()
        ranked = [kv for kv in ranked if not (_family(catalogue, kv[0]) in seen or seen.add(_family(catalogue, kv[0])))]
    chosen = ranked[:n_refine]
    continuous = {}
    if polish:
        # Gradients drive the continuous choices: each chosen combination's spacing and, where the
        # pad or the USP is a specified product, its stiffness (one start per family of them).
        if progress:
            progress(f"gradient: the continuous optimum of {len(chosen)} combinations (one wheel)")
        w = np.full(np.size(speeds), 1.0 / np.size(speeds)) if weights is None else np.asarray(weights)
        scale = np.ones(np.size(speeds)) if load_scale is None else np.asarray(load_scale)
        base_db = None
        if objective == "insertion-loss":  # the baseline's band levels with the same wheel (the screen's last row)
            base_db = 10.0 * np.log10(base1.ground_ms[0, : len(site.scenarios)])
        starts = [_start(catalogue, k, x0, feasible) for k, (_, x0) in chosen]
        pol = polish_continuous(
            catalogue,
            site,
            starts,
            _heaviest(vehicles[0]),
            speeds,
            objective=objective,
            aggregation=aggregation,
            weights=w,
            load_scale=scale,
            ground=ground,
            base_db=base_db,
        )
        check = lambda cat, cs: evaluate(cat, site, cs, vehicle, speeds, with_levels=False, **kwargs)[0]  # noqa: E731
        catalogue, chosen, continuous, extra = _specified(
            catalogue, chosen, starts, pol, feasible, fine, screen_step, reach, check
        )
        if extra is not None:
            ev0 = _concat(ev0, extra)
    # Within one screen step of the gradient's spacing; every feasible spacing where the whole
    # train's level can differ from the one wheel's by interference (wheels adding coherently:
    # the ballast force, the ground bands) or where the screen does not see a constraint (the
    # ground bands): there the train's best spacing may lie anywhere the constraints allow.
    coherent = objective == "ballast_force" or objective in GROUND_OBJECTIVES
    window = math.inf if coherent or (ground is not None and limits.band_margin_db is not None) else screen_step + 1e-9
    refine = [Construction(*k, float(x)) for k, (_, x0) in chosen for x in feasible[k] if abs(x - x0) <= window]
    if progress:
        progress(
            f"refine: the best {len(chosen)} combinations at {len(refine)} feasible spacings ({fine_step * 100:g} cm grid) with the whole train"
        )
    ev2, base = evaluate(
        catalogue,
        site,
        refine,
        vehicle,
        speeds,
        level_vehicles=vehicles,
        constraints_from=ev0,
        all_metrics=True,
        **kwargs,
    )
    # A recommendation must lower the level in every site scenario (and for every unsprung
    # mass), not only the robust maximum: the rise over the baseline is a constraint too.
    w = np.full(np.size(speeds), 1.0 / np.size(speeds)) if weights is None else np.asarray(weights)
    rise = over_speeds(ev2.levels_db, w, aggregation) - over_speeds(base.levels_db, w, aggregation)
    if ev2.vehicle_levels_db is not None:  # a fleet: no vehicle type louder than on the baseline either
        rise = np.concatenate(
            [
                rise,
                over_speeds(ev2.vehicle_levels_db, w, aggregation)
                - over_speeds(base.vehicle_levels_db, w, aggregation),
            ],
            axis=-1,
        )
    ev2.values["level_vs_baseline"] = rise
    ev2.limits["level_vs_baseline"] = np.zeros(len(refine))
    ev2.feasible[:] &= np.all(rise <= 1e-9, axis=-1)
    base.values["level_vs_baseline"] = np.zeros_like(rise[:1])
    base.limits["level_vs_baseline"] = np.zeros(1)
    if (
        ground is not None and limits.band_margin_db is not None
    ):  # no band of the force into the ground above the baseline's
        # Each band's energy mean over the speeds (the traffic's weights with --aggregate traffic): ground-borne
        # vibration is assessed as the energy of the passages (an equivalent level), not as the worst speed's.
        bands_db = lambda ms: over_speeds(np.moveaxis(10.0 * np.log10(ms), -1, -2), w, "energy")  # noqa: E731  (C, E, B)
        band_rise = np.max(bands_db(ev2.ground_ms) - bands_db(base.ground_ms), axis=-1)
        ev2.values["ground_bands"] = band_rise
        ev2.limits["ground_bands"] = np.full(len(refine), limits.band_margin_db)
        ev2.feasible[:] &= np.all(band_rise <= limits.band_margin_db + 1e-9, axis=-1)
        base.values["ground_bands"] = np.zeros_like(band_rise[:1])
        base.limits["ground_bands"] = np.full(1, limits.band_margin_db)
    info.update(
        screened=len(screen), refined=len(refine), stage1=ev1, stage2=ev2, continuous=continuous, catalogue=catalogue
    )
    per_combo = {}
    for i, c in enumerate(refine):
        score = ev2.objective_db[i] if ev2.feasible[i] else math.inf
        if key(c) not in per_combo or score < per_combo[key(c)][0]:
            per_combo[key(c)] = (score, i)
    order = [i for _, (score, i) in sorted(per_combo.items(), key=lambda kv: kv[1][0]) if math.isfinite(score)]
    return _subset(ev2, order), base, info


def _subset(ev: Evaluation, idx) -> Evaluation:
    idx = list(idx)
    amps = None if ev.amplitudes is None else [(a[0][idx], a[1][idx], a[2][idx]) for a in ev.amplitudes]
    return Evaluation(
        [ev.constructions[i] for i in idx],
        ev.levels_db[idx],
        ev.objective_db[idx],
        {k: v[idx] for k, v in ev.values.items()},
        {k: v[idx] for k, v in ev.limits.items()},
        ev.feasible[idx],
        amps,
        ev.baseline,
        None if ev.ground_ms is None else ev.ground_ms[idx],
        None if ev.vehicle_levels_db is None else ev.vehicle_levels_db[idx],
    )

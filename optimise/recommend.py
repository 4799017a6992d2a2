"""The main job: recommend a construction from the catalogues for a site, and write the evidence.

``run_recommendation`` is what ``railvib optimise`` calls (without ``--vary``).  It searches
(:func:`optimise.construction.search`), evaluates every response metric for the baseline and
the top-k constructions on every site scenario at the library's default harmonics, and writes
into ``out``: ``report.json``, ``ranking.csv`` (the top-k with levels, constraints and cost),
``levels.csv`` (metric x scenario x speed, baseline and recommendation), ``levels.png`` (one panel
per site scenario) and, with ``pareto``, ``pareto.csv``/``pareto.png`` (vibration vs cost).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import pathlib
import time

import numpy as np

from .catalogue import NO_USP, Catalogue, Construction, Site, build_track, cost_per_km
from .choices import ALL_OBJECTIVES, OBJECTIVES
from .construction import LIMIT_SOURCES, LOAD_COMBINATIONS, Evaluation, Limits, evaluate, metric_levels, search
from .outputs import preload_matplotlib
from .standards import SOURCES as STANDARDS
from .tracks_io import vehicle_to_dict

__all__ = ["run_recommendation", "METRICS", "NoFeasibleConstruction"]

#: Every response metric reported for baseline and recommendation: (description, unit, reference).
METRICS = {k: OBJECTIVES[k] for k in ("displacement", "wheel", "force", "ballast_force")}


class NoFeasibleConstruction(ValueError):
    """No catalogue combination meets every constraint on every site scenario."""


def _construction_dict(catalogue: Catalogue, c: Construction) -> dict:
    pad, sleeper, rail = catalogue.pads[c.pad], catalogue.sleepers[c.sleeper], catalogue.rails[c.rail]
    out = {
        "label": c.label(),
        "rail": {"name": c.rail, **{k: v for k, v in dataclasses.asdict(rail).items() if k != "name"}},
        "rail_pad": {
            "name": c.pad,
            "dynamic_stiffness_N_per_m": pad.dynamic_stiffness,
            **{k: v for k, v in dataclasses.asdict(pad).items() if k != "name"},
        },
        "sleeper": {"name": c.sleeper, **{k: v for k, v in dataclasses.asdict(sleeper).items() if k != "name"}},
        "sleeper_spacing_m": c.spacing,
        "under_sleeper_pad": None
        if c.usp == NO_USP
        else {"name": c.usp, **{k: v for k, v in dataclasses.asdict(catalogue.usps[c.usp]).items() if k != "name"}},
        "cost_per_km": cost_per_km(catalogue, c),
    }
    finite = lambda v: None if isinstance(v, float) and not math.isfinite(v) else v  # noqa: E731  (inf: no rating -> null)
    return json.loads(
        json.dumps(
            {k: {kk: finite(vv) for kk, vv in v.items()} if isinstance(v, dict) else finite(v) for k, v in out.items()},
            default=lambda v: None,
        )
    )


def _constraints(ev: Evaluation, i: int, scenarios, spacing_bounds=None) -> list:
    rows = []
    if spacing_bounds is not None:  # the design bound of the one continuous variable
        lo, hi = spacing_bounds
        x = ev.constructions[i].spacing
        at = "lower" if x <= lo + 1e-9 else "upper" if x >= hi - 1e-9 else None
        rows.append(
            {
                "name": "spacing_bounds",
                "unit": "m",
                "limit": [lo, hi],
                "value": x,
                "per_scenario": None,
                "holds": True,
                "binds": at is not None,
                "at": at,
                "limit_source": "--spacing (default 0.55-0.70 m: the narrowest crib that can be tamped beside a 0.3 m "
                "sleeper, to a wide main-line spacing); denser is better for the sleeper-passing level",
            }
        )
    for name, value in ev.values.items():
        unit, source = LIMIT_SOURCES[name]
        limit = float(ev.limits[name][i])
        per = [
            float(v) if np.isfinite(v) else None for v in np.atleast_1d(value[i])
        ]  # None: not evaluated in that scenario
        if all(v is None for v in per):
            continue  # a check that is off (the track-stiffness window without one)
        worst = max(v for v in per if v is not None)
        rows.append(
            {
                "name": name,
                "unit": unit,
                "limit": limit if math.isfinite(limit) else None,
                "value": worst,
                "per_scenario": per if len(per) == len(scenarios) else None,
                "holds": bool(worst <= limit * (1 + 1e-12) + 1e-12),
                "binds": bool(math.isfinite(limit) and worst >= limit - 0.02 * abs(limit) - 1e-9),
                "limit_source": source,
                "load_combination": LOAD_COMBINATIONS.get(name),
            }
        )
    return rows


def _loads_report(limits: Limits, line) -> dict:
    """The design loads of the static checks: the factors, what set them, and their sources."""
    line = line or {}
    return {
        "dynamic_factor": limits.dynamic_factor,
        "dynamic_factor_source": STANDARDS["dynamic_factor"],
        "track_quality": line.get("track_quality"),
        "load_confidence_percent": line.get("load_confidence_percent"),
        "top_speed_km_per_h": line.get("top_speed_kmh"),
        "above_200_km_per_h": None
        if line.get("top_speed_kmh", 0.0) <= 200.0
        else (
            "Eisenmann's speed term (stated to 200 km/h) "
            + (
                "extrapolated linearly"
                if line.get("eisenmann_above_200") == "extrapolate"
                else "held at its 200 km/h value"
            )
        ),
        "curve_increment": limits.curve_increment,
        "cant_deficiency_m": line.get("cant_deficiency_m"),
        "cg_height_m": line.get("cg_height_m"),
        "curve_source": STANDARDS["curve"],
        "impact_ratio_p2_over_p0": limits.impact_ratio,
        "dip_angle_rad": line.get("dip_angle_rad"),
        "p2_source": STANDARDS["p2"],
        "rail_factor": limits.strength_factor,
        "sleeper_factor": limits.sleeper_factor,
        "axle_load_t": line.get("axle_load_t"),
        "curve_radius_m": None
        if not math.isfinite(line.get("curve_radius_m", math.inf))
        else line["curve_radius_m"],  # None: tangent track
        "ratings_source": STANDARDS["fastening_category"] + "; " + STANDARDS["line_category"],
        "rail_grade": limits.rail_grade,
        "rail_allowable_stress_Pa": limits.rail_allowable,
        "rail_temperature_drop_K": limits.rail_temperature_drop,
        "rail_residual_stress_Pa": limits.rail_residual_stress,
        "ballast_depth_m": limits.ballast_depth,
        "formation_allowable_Pa": limits.max_formation_pressure,
        "track_stiffness_window_N_per_m": None if limits.track_stiffness is None else list(limits.track_stiffness),
        "decay_bands_not_checked_hz": line.get("decay_bands_not_checked_hz", []),
        "combinations": dict(LOAD_COMBINATIONS),
    }


def _differences(catalogue, first: Construction, other: Construction) -> str:
    parts = []
    for attr, what in (("rail", "rail"), ("pad", "pads"), ("sleeper", "sleepers"), ("usp", "USP")):
        a, b = getattr(first, attr), getattr(other, attr)
        if a != b:
            parts.append(f"{what} {b} instead of {a}")
    if abs(first.spacing - other.spacing) > 1e-9:
        parts.append(f"spacing {other.spacing:.2f} m instead of {first.spacing:.2f} m")
    return "; ".join(parts) or "the same construction"


def _wheel_gains(
    catalogue, site, ranking: Evaluation, base: Evaluation, vehicle, speeds, scale, weights, aggregation
) -> dict:
    """Rank 1's reduction of the train's ballast force split into what each wheel gains alone and
    what the interference between the wheels adds (robust aggregates, dB): the train's
    expected-energy level, the incoherent sum of its wheels' terms, and the heaviest wheel
    rolling alone."""
    from .construction import _heaviest, _stack_tracks, aggregate, levels

    w = np.full(speeds.size, 1.0 / speeds.size) if weights is None else np.asarray(weights)
    ref = OBJECTIVES["ballast_force"][2]

    def robust(lv):
        return float(aggregate(lv[None], w, aggregation)[0])

    out = {}
    for name, ev in (("baseline", base), ("recommended", ranking)):
        per_wheel, terms, coherence = (a[[0]] for a in ev.amplitudes[0])
        train = metric_levels(per_wheel, terms, coherence, "ballast_force", scale)[0]
        incoherent = 10.0 * np.log10(np.asarray(scale) ** 2 * 4.0 * np.sum(np.abs(terms[0]) ** 2, axis=-1) / ref**2)
        out[name] = {"train_db": robust(train), "incoherent_db": robust(incoherent)}
    tracks = _stack_tracks(catalogue, site, [ranking.constructions[0], base.constructions[0]], tuple(site.scenarios))
    one = levels(tracks, _heaviest(vehicle), speeds, scale, "ballast_force")  # (2, E, S)
    out["recommended"]["one_wheel_db"], out["baseline"]["one_wheel_db"] = robust(one[0]), robust(one[1])
    gain = {k: out["baseline"][k] - out["recommended"][k] for k in ("train_db", "incoherent_db", "one_wheel_db")}
    out["reduction_db"] = {
        "train": gain["train_db"],
        "one_wheel": gain["one_wheel_db"],
        "wheels_without_interference": gain["incoherent_db"],
        "from_interference": gain["train_db"] - gain["incoherent_db"],
    }
    out["note"] = (
        "the train's ballast force is the expected energy over the fleet's geometry at the worst laid spacing within "
        "--spacing-tolerance (docs/theory.md T29); 'wheels_without_interference' sums the wheels' energies; the difference "
        "is what interference between the wheels contributes to the reduction"
    )
    return out


def _specification(catalogue, rec: Construction, continuous: dict, spacing_bounds, ground) -> dict:
    """What to order and lay for rank 1: the spacing (the gradient's continuous optimum of the
    screen objective, the whole train's best on the 1 cm grid, the laying tolerance), the pad's
    static stiffness and, where fitted, the USP's bedding modulus, each with its tolerance (a
    specified product: the gradient's optimum, rounded; the constraints hold over its tolerance)."""
    from .construction import SPECIFIED_TOLERANCE

    key = (rec.rail, rec.pad, rec.sleeper, rec.usp)
    tol = None if ground is None else ground.spacing_half_width
    spec = {"sleeper_spacing_m": rec.spacing, "sleeper_spacing_tolerance_m": tol}
    c = continuous.get(key)
    if c is not None:
        x = c["spacing_m"]
        spec.update(
            continuous_optimum_m=x,
            continuous_objective_db_one_wheel=c["objective_db"],
            slope_db_per_m=c["slope_db_per_m"],
            at_bound=bool(x <= spacing_bounds[0] + 1e-6 or x >= spacing_bounds[1] - 1e-6),
            method="projected steepest descent with a Newton step on the gradient of the screen's robust objective "
            "(heaviest wheel), then the whole train on the 1 cm grid around it",
        )
    pad = catalogue.pads[rec.pad]
    text = [
        f"sleeper spacing {rec.spacing:.2f} m"
        + (f" +- {tol * 1e3:.0f} mm (constraints checked over it)" if tol else "")
        + (
            f" (the one-wheel screen's continuous optimum {c['spacing_m']:.3f} m{', at the bound' if spec.get('at_bound') else ''}; "
            "the whole train's best on the 1 cm grid is the spacing given)"
            if c is not None
            else ""
        )
    ]
    spec["pad_static_stiffness_kN_per_mm"] = pad.static_stiffness / 1e6
    if pad.specified:
        spec["pad_static_stiffness_tolerance"] = (
            f"+-{SPECIFIED_TOLERANCE * 100:.0f} % (constraints checked at both ends; an assumed usual "
            "specification tolerance: state your supplier's)"
        )
        optimum = None if c is None else c.get("pad_static_stiffness_N_per_m")
        spec["pad_continuous_optimum_kN_per_mm"] = None if optimum is None else optimum / 1e6
        end = _at_end(optimum, None if c is None else c.get("pad_range_N_per_m"), "--custom-pad")
        text.append(
            f"rail pad static stiffness {pad.static_stiffness / 1e6:.3g} kN/mm +- {SPECIFIED_TOLERANCE * 100:.0f} % "
            + (f"(the gradient's optimum {optimum / 1e6:.1f} kN/mm{end}, rounded to order; " if optimum else "(")
            + "its other properties those of --custom-pad-like)"
        )
    else:
        spec["pad_static_stiffness_tolerance"] = "the catalogue product's own"
        text.append(
            f"rail pad {rec.pad} (static stiffness {pad.static_stiffness / 1e6:.0f} kN/mm, the catalogue product)"
        )
    if rec.usp != "none":
        usp = catalogue.usps[rec.usp]
        spec["usp_bedding_modulus_N_per_mm3"] = usp.bedding_modulus / 1e9
        if usp.specified:
            optimum = None if c is None else c.get("usp_bedding_modulus_N_per_m3")
            spec["usp_bedding_modulus_tolerance"] = (
                f"+-{SPECIFIED_TOLERANCE * 100:.0f} % (constraints checked at both ends)"
            )
            spec["usp_continuous_optimum_N_per_mm3"] = None if optimum is None else optimum / 1e9
            end = _at_end(optimum, None if c is None else c.get("usp_range_N_per_m3"), "--custom-usp")
            text.append(
                f"under-sleeper pad static bedding modulus {usp.bedding_modulus / 1e9:#.2g} N/mm^3 +- {SPECIFIED_TOLERANCE * 100:.0f} %"
                + (f" (the gradient's optimum {optimum / 1e9:.3f} N/mm^3{end}, rounded to order)" if optimum else "")
            )
    spec["text"] = "; ".join(text)
    return spec


def _at_end(optimum, box, option) -> str:
    """ ", at the end of OPTION's range" where the gradient's optimum sits on its box's end."""
    if optimum is None or not box:
        return ""
    lo, hi = box
    return (
        f", at the end of the feasible range of {option}"
        if optimum <= lo * (1 + 1e-6) or optimum >= hi * (1 - 1e-6)
        else ""
    )


def _ground_report(ground, ranking: Evaluation, base: Evaluation, speeds, weights, scenarios, constrained: bool):
    """The force into the ground per band (energy mean over the speeds) for the baseline and
    rank 1 in each site scenario [dB re 1 N], and rank 1's worst band rise over the baseline's
    (a warning where it rises and --band-margin does not constrain it)."""
    if ground is None or ranking.ground_ms is None:
        return None
    from .construction import over_speeds

    w = np.full(speeds.size, 1.0 / speeds.size) if weights is None else np.asarray(weights)
    bands_db = lambda ms: over_speeds(np.moveaxis(10.0 * np.log10(ms), -1, -2), w, "energy")  # noqa: E731
    edges = np.asarray(ground.bands_hz)
    centres = np.sqrt(edges[:, 0] * edges[:, 1])
    before, after = bands_db(base.ground_ms[:1])[0], bands_db(ranking.ground_ms[:1])[0]  # (E, B)
    rise = after - before
    e, b = np.unravel_index(int(np.argmax(rise)), rise.shape)
    worst = {
        "rise_db": float(rise[e, b]),
        "band_centre_hz": float(centres[b]),
        "scenario": float(list(scenarios)[e % len(scenarios)]),
    }
    warning = None
    if not constrained and worst["rise_db"] > 0:
        from .choices import nominal_hz

        warning = (
            f"rank 1 raises the force into the ground in the {nominal_hz(centres[b])} Hz band by {rise[e, b]:.2f} dB over the "
            f"baseline's (site scenario x{worst['scenario']:g}); no constraint checks it: --band-margin DB makes it one (on the "
            "shipped catalogue nothing lowers the default line's level at 0 dB, README)"
        )
    return {
        "band_centres_hz": centres.tolist(),
        "scenarios": list(scenarios),
        "unit": "dB re 1 N",
        "baseline_db": before.tolist(),
        "recommended_db": after.tolist(),
        "worst_band_rise": worst,
        "constrained": constrained,
        "warning": warning,
        "tolerances": {
            "axle_relative": ground.axle_tolerance,
            "bogie_relative": ground.bogie_tolerance,
            "laid_spacing_m": ground.spacing_half_width,
        },
        "contact_radius_m": ground.contact_radius,
        "weighting": ground.weighting
        if ground.weighting == "none"
        else "KB, DIN 4150-2:1999 (|H|^2 = 1/(1 + (5.6 Hz/f)^2))",
        "note": "bay mean of the force of all sleepers on the bed: roughness (contact filtered) and sleeper-passing lines, "
        "each band's energy mean over the speeds; docs/theory.md section 15",
    }


def _fleet_report(vehicles, shares, ranking: Evaluation, base: Evaluation, speeds, weights, aggregation, n_scenarios):
    """Each vehicle type of a fleet with its share and rank 1's change of its level over the
    speeds in each site scenario [dB] (every one <= 0: the search's constraint)."""
    from .construction import over_speeds

    w = np.full(speeds.size, 1.0 / speeds.size) if weights is None else np.asarray(weights)
    change = (
        over_speeds(ranking.vehicle_levels_db[:1], w, aggregation)[0]
        - over_speeds(base.vehicle_levels_db[:1], w, aggregation)[0]
    )
    return [
        {
            "share": float(s),
            "vehicle": vehicle_to_dict(v),
            "level_change_db": change[m * n_scenarios : (m + 1) * n_scenarios].tolist(),
        }
        for m, (v, s) in enumerate(zip(vehicles, shares))
    ]


def _same_combo(a: Construction, b: Construction) -> bool:
    return (a.rail, a.pad, a.sleeper, a.usp) == (b.rail, b.pad, b.sleeper, b.usp)


def _decision(
    catalogue, ranking: Evaluation, stage2: Evaluation, top, spacing_bounds, tie_db=None, baseline=None
) -> dict:
    """What decided rank 1, and which constructions the model cannot tell from it.

    * The tie: by default the change of rank 1's objective when its spacing moves one 1 cm grid
      step (the order of a laying tolerance), measured on the refined neighbours: two
      constructions closer than that are not told apart by the physics but by how they are
      laid.  Every ranked construction within it of rank 1 is in the tie group, cheapest first.
    * The decider: the spacing bound (with the level one step inside it), the cost cap (with the
      dB gained per 1000 cost units over the best cheaper construction), another binding
      constraint, or the physics (nothing binds).
    """
    first = ranking.constructions[0]
    best = float(ranking.objective_db[0])
    steps = [
        float(stage2.objective_db[i]) - best
        for i, c in enumerate(stage2.constructions)
        if _same_combo(c, first)
        and abs(abs(c.spacing - first.spacing) - 0.01) < 1e-6
        and np.isfinite(stage2.objective_db[i])
    ]
    measured = max((abs(d) for d in steps), default=None)
    tie = tie_db if tie_db is not None else (measured if measured is not None else 0.5)
    tie_source = (
        "--tie-db"
        if tie_db is not None
        else "the change of rank 1's objective for a 1 cm change of its spacing (measured)"
        if measured is not None
        else "0.5 dB (no neighbouring spacing of rank 1 was evaluated)"
    )
    group = sorted(
        (i for i in range(len(ranking.constructions)) if ranking.objective_db[i] <= best + tie + 1e-12),
        key=lambda i: cost_per_km(catalogue, ranking.constructions[i]),
    )
    binds = [x for x in top[0]["constraints"] if x["binds"]]
    names = [x["name"] for x in binds if x["name"] not in ("level_vs_baseline",)]
    out = {
        "tie_db": tie,
        "tie_source": tie_source,
        "tie_group": [
            {
                "construction": ranking.constructions[i].label(),
                "objective_db": float(ranking.objective_db[i]),
                "cost_per_km": cost_per_km(catalogue, ranking.constructions[i]),
            }
            for i in group
        ],
    }
    if baseline is not None and first == baseline:
        out.update(
            decided_by="nothing better",
            text="rank 1 is the baseline itself: no construction of the catalogue lowers the "
            "objective while meeting every constraint",
        )
    elif "spacing_bounds" in names:
        lo, hi = spacing_bounds
        inside = first.spacing + (0.01 if first.spacing <= lo + 1e-9 else -0.01)
        level = [
            float(stage2.objective_db[i])
            for i, c in enumerate(stage2.constructions)
            if _same_combo(c, first) and abs(c.spacing - inside) < 1e-6
        ]
        out.update(
            decided_by="the spacing bound",
            bound_m=first.spacing,
            one_step_inside_m=inside,
            one_step_inside_db=level[0] if level else None,
            text=f"the spacing bound at {first.spacing:.2f} m decides: {'denser' if first.spacing <= lo + 1e-9 else 'wider'} is better; "
            f"one step inside, at {inside:.2f} m, the "
            f"level is {'not evaluated' if not level else f'{level[0]:.2f} dB ({level[0] - best:+.2f} dB)'}: review --spacing",
        )
    elif "cost" in names:
        cheaper = [
            i
            for i in range(len(ranking.constructions))
            if cost_per_km(catalogue, ranking.constructions[i]) < cost_per_km(catalogue, first) - 1e-9
        ]
        slope = gain = extra = None
        if cheaper:
            j = min(cheaper, key=lambda i: ranking.objective_db[i])
            gain = float(ranking.objective_db[j]) - best
            extra = cost_per_km(catalogue, first) - cost_per_km(catalogue, ranking.constructions[j])
            slope = 1000.0 * gain / extra
        out.update(
            decided_by="the cost cap",
            db_per_1000_cost=slope,
            db_over_best_cheaper=gain,
            cost_over_best_cheaper=extra,
            text="the cost cap decides"
            + (
                f": rank 1 is {gain:.2f} dB quieter than the best cheaper construction for {extra:.0f} "
                "cost units/km more; a higher --max-cost may buy more"
                if slope is not None
                else ""
            ),
        )
    elif names:
        out.update(decided_by="a constraint", text=f"the binding constraint(s) {', '.join(names)} decide")
    else:
        out.update(decided_by="the physics", text="the physics decides: no constraint or bound binds")
    if len(group) > 1:
        out["text"] += (
            f"; {len(group)} constructions within {tie:.2f} dB of rank 1 (the tie group, cheapest first in report.json)"
        )
    return out


def _levels_png(out, speeds, scenarios, base_db, rec_db, metric, unit, labels):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0 * len(scenarios), 3.8))
    axes = fig.subplots(1, len(scenarios), sharey=True, squeeze=False)[0]
    for j, (ax, e) in enumerate(zip(axes, scenarios)):
        ax.plot(speeds * 3.6, base_db[j], label=f"baseline: {labels[0]}")
        ax.plot(speeds * 3.6, rec_db[j], label=f"recommended: {labels[1]}")
        ax.set(xlabel="train speed [km/h]", title=f"site scenario: bed modulus x{e:g}")
        ax.grid(True, alpha=0.3)
    axes[0].set(ylabel=f"{metric} at f_s [{unit}]")
    # Fixed margins (in inches, converted to figure fractions), not tight_layout: measuring every
    # label's extent took 0.5 s of a 7 s cached run.
    width, height = fig.get_size_inches()
    fig.subplots_adjust(
        left=0.75 / width, right=1 - 0.15 / width, top=1 - 0.35 / height, bottom=0.95 / height, wspace=0.08
    )
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.savefig(out / "levels.png", dpi=120)


def _pareto(out, ev: Evaluation, base: Evaluation, unit):
    from matplotlib.figure import Figure

    idx = [i for i in range(len(ev.constructions)) if ev.feasible[i]]
    cost = ev.values["cost"][:, 0]
    front = []
    for i in sorted(idx, key=lambda i: (cost[i], ev.objective_db[i])):
        if not front or ev.objective_db[i] < ev.objective_db[front[-1]] - 1e-9:
            front.append(i)
    with open(out / "pareto.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["cost_per_km_relative", f"objective_{unit.replace(' ', '_')}", "construction"])
        for i in front:
            w.writerow([f"{cost[i]:.6g}", f"{ev.objective_db[i]:.6f}", ev.constructions[i].label()])
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ax.plot(cost[idx], ev.objective_db[idx], ".", color="0.7", label="feasible constructions evaluated")
    ax.plot(cost[front], ev.objective_db[front], "o-", label="Pareto front")
    ax.plot(base.values["cost"][0], base.objective_db, "s", label="baseline")
    ax.set(xlabel="cost per km [relative]", ylabel=f"robust objective [{unit}]", title="vibration vs cost")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "pareto.png", dpi=120)
    return [
        {
            "cost_per_km": float(cost[i]),
            "objective_db": float(ev.objective_db[i]),
            "construction": ev.constructions[i].label(),
        }
        for i in front
    ]


#: The files :func:`run_recommendation` writes into its output folder, and those it adds with a Pareto front.
OUTPUT_NAMES, PARETO_NAMES = ("report.json", "ranking.csv", "levels.csv", "levels.png"), ("pareto.csv", "pareto.png")


def run_recommendation(
    catalogue: Catalogue,
    site: Site,
    baseline: Construction,
    vehicle,
    speeds,
    out,
    *,
    limits: Limits,
    combos,
    excluded=None,
    objective="displacement",
    aggregation="smoothmax",
    weights=None,
    load_scale=None,
    spacing_bounds=(0.55, 0.70),
    top_k=3,
    vehicles=None,
    pareto=False,
    progress=None,
    ground=None,
    tie_db=None,
    shares=None,
    line=None,
) -> dict:
    """Search, evaluate and write; returns the report dict.  Raises NoFeasibleConstruction."""
    t0 = time.perf_counter()
    # matplotlib's import (~0.8 s) overlaps the search, whose compiled programs release the GIL.
    preload = preload_matplotlib()
    speeds = np.asarray(speeds, dtype=np.float64)
    ranking, base, info = search(
        catalogue,
        site,
        vehicle,
        speeds,
        combos=combos,
        baseline=baseline,
        spacing_bounds=spacing_bounds,
        limits=limits,
        objective=objective,
        weights=weights,
        load_scale=load_scale,
        aggregation=aggregation,
        top_k=top_k,
        progress=progress,
        vehicles=vehicles,
        ground=ground,
        shares=shares,
    )
    catalogue = info.get("catalogue", catalogue)  # with the specified products the gradient chose
    if ranking is not None and not len(ranking.constructions):
        stage2 = info["stage2"]
        failing = {
            name: int(np.sum(~np.all(stage2.values[name] <= stage2.limits[name][:, None] + 1e-9, axis=-1)))
            for name in ("level_vs_baseline", "ground_bands")
            if name in stage2.values
        }
        detail = ", ".join(f"{k} ({n} of {info['refined']})" for k, n in failing.items() if n)
        best = {k: float(np.min(np.max(stage2.values[k], axis=-1))) for k in failing if failing[k]}
        raise NoFeasibleConstruction(
            f"{info['feasible_constructions']} constructions meet the static and noise constraints at their nominal spacing "
            f"({info.get('feasible_over_laying_tolerance', '?')} also over the laying tolerance), but none of the {info['refined']} "
            f"refined with the whole train also meets: {detail} (smallest worst-scenario excess: "
            + ", ".join(f"{k} {v:+.2f} dB" for k, v in best.items())
            + "): none improves on the baseline in every scenario"
            + ("; relax --band-margin" if "ground_bands" in best else "")
            + ", or widen the catalogue"
        )
    if ranking is None and info["feasible_constructions"] and not info.get("feasible_over_laying_tolerance", 1):
        raise NoFeasibleConstruction(
            f"{info['feasible_constructions']} constructions meet every constraint at their nominal spacing, but none also at the "
            "spacings within the laying tolerance of it (--spacing-tolerance): widen --spacing or the catalogue, or relax a limit"
        )
    if ranking is None:
        stage1 = info["constraints"]
        failing = {
            name: int(np.sum(~np.all(v <= stage1.limits[name][:, None] * (1 + 1e-12) + 1e-12, axis=-1)))
            for name, v in stage1.values.items()
        }
        worst = ", ".join(
            f"{k} ({n} of {len(stage1.constructions)})" for k, n in sorted(failing.items(), key=lambda kv: -kv[1]) if n
        )
        raise NoFeasibleConstruction(
            f"no construction of the catalogue meets every constraint on every site scenario (x{', x'.join(f'{e:g}' for e in site.scenarios)}); "
            f"constraints failed: {worst}: relax a limit or widen the catalogue"
        )
    k = min(top_k, len(ranking.constructions))
    unit = ALL_OBJECTIVES[objective][1]
    scenarios = tuple(site.scenarios)
    if progress:
        progress("writing the report")
    scale = np.ones(speeds.size) if load_scale is None else np.asarray(load_scale)
    metric_db = {}
    for name in METRICS:  # the nominal vehicle's amplitudes (the first level vehicle), kept by the search
        rows = [
            metric_levels(*ev.amplitudes[0], name, scale)[i]
            for ev, i in ((base, 0),) + tuple((ranking, j) for j in range(k))
        ]
        metric_db[name] = np.stack(rows)  # (1 + k, E, S)
    first = (vehicles or [vehicle])[0]  # the vehicle of the per-vehicle figures (a fleet's first)
    wheels = (
        _wheel_gains(catalogue, site, ranking, base, first, speeds, scale, weights, aggregation)
        if objective == "ballast_force"
        else None
    )
    top = []
    for i in range(k):
        c = ranking.constructions[i]
        top.append(
            {
                "rank": i + 1,
                "construction": _construction_dict(catalogue, c),
                "objective_db": float(ranking.objective_db[i]),
                "reduction_db": float(base.objective_db[0] - ranking.objective_db[i]),
                "constraints": _constraints(ranking, i, scenarios, spacing_bounds),
                "differs_from_first": None if i == 0 else _differences(catalogue, ranking.constructions[0], c),
                "track_nominal_scenario": build_track(catalogue, site, c).as_dict(),
            }
        )
    rec = ranking.constructions[0]
    banded = (ranking, base)
    if (
        ground is not None and ranking.ground_ms is None
    ):  # the bands of rank 1 and the baseline for the report (not constrained)
        if progress:
            progress("the force into the ground in bands of the baseline and rank 1")
        banded = evaluate(
            catalogue,
            site,
            ranking.constructions[:1],
            vehicle,
            speeds,
            baseline=baseline,
            objective="ground-force",
            limits=limits,
            weights=weights,
            load_scale=load_scale,
            aggregation=aggregation,
            level_vehicles=vehicles,
            constraints_from=dataclasses.replace(info["stage2"], baseline=base),
            ground=ground,
            shares=shares,
        )
    decision = _decision(catalogue, ranking, info["stage2"], top, spacing_bounds, tie_db, baseline)
    report = {
        "mode": "construction",
        "site": {
            "bed_modulus_N_per_m3": site.bed_modulus,
            "bed_damping_time_s": site.damping_time,
            "scenarios": list(scenarios),
            "ballast_mass_kg_per_m2": site.ballast_mass,
            "subgrade_modulus_N_per_m3": site.subgrade_modulus,
            "note": "site properties, not design choices: the bed damping follows the bed stiffness (c_b = damping_time x k_b)",
        },
        "vehicle": vehicle_to_dict(vehicle),
        "unsprung_mass_variants": None
        if shares is not None or not vehicles or len(vehicles) < 2
        else [vehicle_to_dict(v) for v in vehicles],
        "fleet": None
        if shares is None
        else _fleet_report(vehicles, shares, ranking, base, speeds, weights, aggregation, len(scenarios)),
        "speeds_km_per_h": (speeds * 3.6).tolist(),
        "objective": {
            "quantity": objective,
            "description": ALL_OBJECTIVES[objective][0],
            "unit": unit,
            "aggregation": aggregation,
            "weighting": None
            if ground is None or objective != "ground-force" or ground.weighting == "none"
            else "KB (DIN 4150-2:1999)",
            "robust_over": "site scenarios x speeds x the train's wheels"
            + (
                " (the fleet: the share-weighted energy mean of its vehicles)"
                if shares is not None
                else " x unsprung masses"
                if vehicles and len(vehicles) > 1
                else ""
            ),
            "smoothness_db": 1.0,
            "baseline_db": float(base.objective_db[0]),
            "recommended_db": float(ranking.objective_db[0]),
            "reduction_db": float(base.objective_db[0] - ranking.objective_db[0]),
        },
        "dynamic_factor": limits.dynamic_factor,
        "loads": _loads_report(limits, line),
        "rail_model": {
            "model": catalogue.rail_model,
            "dynamics": "Timoshenko beam with the section's own I, shear and rotary inertia"
            if catalogue.rail_model == "timoshenko"
            else "Euler beam with 0.75 x the section's I (the seed's shear correction)",
            "static_checks": "the section's own I"
            + (
                " (Timoshenko beam at omega = 0)"
                if catalogue.rail_model == "timoshenko"
                else " (Euler beam at omega = 0)"
            ),
        },
        "baseline": {
            "construction": _construction_dict(catalogue, baseline),
            "objective_db": float(base.objective_db[0]),
            "constraints": _constraints(base, 0, scenarios),
            "feasible": bool(base.feasible[0]),
        },
        "recommendation": top[0],
        "ranking": top,
        "decision": decision,
        "specification": _specification(catalogue, rec, info.get("continuous", {}), spacing_bounds, ground),
        "wheels": wheels,
        "ground": _ground_report(ground, *banded, speeds, weights, scenarios, limits.band_margin_db is not None),
        "metrics": {
            name: {
                "description": d,
                "unit": u,
                "baseline_db": metric_db[name][0].tolist(),
                "recommended_db": metric_db[name][1].tolist(),
                "max_over_speeds_baseline_db": np.max(metric_db[name][0], axis=-1).tolist(),
                "max_over_speeds_recommended_db": np.max(metric_db[name][1], axis=-1).tolist(),
            }
            for name, (d, u, _) in METRICS.items()
        },
        "search": {
            "combinations": len(combos),
            "excluded_items": excluded or {},
            "constructions_checked": info["constraint_checked"],
            "feasible_constructions": info["feasible_constructions"],
            "screened_constructions": info["screened"],
            "refined_constructions": info["refined"],
            "spacing_bounds_m": list(spacing_bounds),
            "top_requested": top_k,
            "feasible_over_laying_tolerance": info.get("feasible_over_laying_tolerance"),
            "method": "1: every constraint of every combination at every spacing on a 1 cm grid (whole train), a spacing "
            "counting only where its laying-tolerance neighbours are feasible too; 2: levels of the feasible "
            "combinations on a 5 cm grid with the heaviest wheel alone; 3: the gradient's continuous optimum of "
            "the spacing (and of specified products) of the best 16 (or 4 x top-k) combinations, one wheel "
            "(docs/theory.md T30); 4: those combinations at their feasible 1 cm spacings within 5 cm of it (every "
            "feasible spacing where wheels add coherently or the ground bands are constrained), whole train; "
            "ranked by the robust objective",
            "wall_time_s": time.perf_counter() - t0,
        },
    }
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "ranking.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        names = [c["name"] for c in top[0]["constraints"] if c["name"] != "spacing_bounds"]
        w.writerow(
            [
                "rank",
                "rail",
                "pad",
                "sleeper",
                "usp",
                "spacing_m",
                "cost_per_km_relative",
                f"objective_{unit.replace(' ', '_')}",
                "reduction_dB",
            ]
            + [f"{n}_{LIMIT_SOURCES[n][0].replace(' ', '_')}" for n in names]
            + ["binding"]
        )
        for t in [
            {
                "rank": 0,
                "construction": report["baseline"]["construction"],
                "objective_db": report["baseline"]["objective_db"],
                "reduction_db": 0.0,
                "constraints": report["baseline"]["constraints"],
            }
        ] + top:
            c = t["construction"]
            w.writerow(
                [
                    t["rank"] or "baseline",
                    c["rail"]["name"],
                    c["rail_pad"]["name"],
                    c["sleeper"]["name"],
                    (c["under_sleeper_pad"] or {"name": NO_USP})["name"],
                    f"{c['sleeper_spacing_m']:.2f}",
                    f"{c['cost_per_km']:.6g}",
                    f"{t['objective_db']:.4f}",
                    f"{t['reduction_db']:.4f}",
                ]
                + [f"{x['value']:.6g}" for x in t["constraints"] if x["name"] != "spacing_bounds"]
                + [" ".join(x["name"] for x in t["constraints"] if x["binds"])]
            )
    with open(out / "levels.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "metric",
                "unit",
                "bed_modulus_scenario",
                "speed_km_per_h",
                "fs_baseline_hz",
                "fs_recommended_hz",
                "baseline_level",
                "recommended_level",
            ]
        )
        for name, (_, u, _) in METRICS.items():
            for j, e in enumerate(scenarios):
                for s, v in enumerate(speeds):
                    w.writerow(
                        [
                            name,
                            u,
                            f"{e:g}",
                            f"{v * 3.6:.6g}",
                            f"{v / baseline.spacing:.6g}",
                            f"{v / rec.spacing:.6g}",
                            f"{metric_db[name][0, j, s]:.6f}",
                            f"{metric_db[name][1, j, s]:.6f}",
                        ]
                    )
    preload.join()
    plotted = (
        (metric_db[objective][0], metric_db[objective][1])
        if objective in metric_db
        else (base.levels_db[0], ranking.levels_db[0])
    )
    _levels_png(out, speeds, scenarios, plotted[0], plotted[1], objective, unit, (baseline.label(), rec.label()))
    files = ["report.json", "ranking.csv", "levels.csv", "levels.png"]
    if pareto:
        report["pareto_front"] = _pareto(out, info["stage2"], base, unit)
        files += ["pareto.csv", "pareto.png"]
    report["files"] = files
    (out / "report.json").write_text(json.dumps(report, indent=2, default=lambda v: None) + "\n")
    return report

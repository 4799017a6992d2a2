"""The main job: optimise a track over a line's speeds and write the evidence.

``run_optimisation`` is what ``railvib optimise`` calls; it returns the report dict and writes
``report.json``, ``levels.csv``, ``levels.png`` and ``convergence.png`` into ``out``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import railvib_jax as rv

from . import aot
from .choices import DEFAULT_BOUNDS
from .optimizer import optimise
from .outputs import preload_matplotlib
from .problem import BOUND_REASONS, NOISE_MODELS, OBJECTIVES, DesignProblem
from .tracks_io import vehicle_to_dict

__all__ = ["run_optimisation", "vehicle_to_dict"]


def _import_matplotlib():
    # Matplotlib's object-oriented API (no pyplot, no GUI backend): PNGs through Agg.
    from matplotlib.figure import Figure

    return Figure


def _plots(out, problem, base_levels, rec_levels, history, unit):
    Figure = _import_matplotlib()
    kmh = problem.speeds * 3.6
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    ax.plot(kmh, base_levels, label="baseline")
    ax.plot(kmh, rec_levels, label="recommended")
    ax.set(
        xlabel="train speed [km/h]",
        ylabel=f"{problem.objective} level [{unit}]",
        title=f"{OBJECTIVES[problem.objective][0]} at f_s",
    )
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "levels.png", dpi=120)
    fig = Figure(figsize=(6, 3.5))
    ax = fig.subplots()
    ax.plot(np.arange(1, history.size + 1), history)
    ax.set(xlabel="optimiser step", ylabel=f"best penalised objective [{unit}]", title="convergence")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=120)


def _pareto(problem, n_points, out, unit):
    from .pareto import pareto_front

    front, base = pareto_front(problem, n_points)
    rows = []
    for p in front:
        rows.append(
            {
                "weight_noise": p["weight_noise"],
                "vibration_db": p["vibration_db"],
                "noise_db": p["noise_db"],
                "design": problem.design(p["u"]),
            }
        )
    with open(out / "pareto.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        noise_unit = NOISE_MODELS[problem.noise][1]
        w.writerow(
            [
                "weight_noise",
                f"vibration_{unit.replace(' ', '_')}",
                f"noise_{problem.noise}_{noise_unit.replace(' ', '_')}",
            ]
            + list(problem.variables)
        )
        for r in rows:
            w.writerow(
                [f"{r['weight_noise']:.4g}", f"{r['vibration_db']:.6f}", f"{r['noise_db']:.6f}"]
                + [f"{r['design'][n]:.6g}" for n in problem.variables]
            )
    fig = _import_matplotlib()(figsize=(6, 4))
    ax = fig.subplots()
    ax.plot([r["vibration_db"] for r in rows], [r["noise_db"] for r in rows], "o-", label="Pareto front")
    ax.plot([base["vibration_db"]], [base["noise_db"]], "s", label="baseline")
    ax.set(
        xlabel=f"vibration: {problem.aggregation} level at f_s [{unit}]",
        ylabel=f"noise ({problem.noise}) [{NOISE_MODELS[problem.noise][1]}]",
        title="vibration vs noise",
    )
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "pareto.png", dpi=120)
    return {
        "noise_model": problem.noise,
        "baseline": {"vibration_db": base["vibration_db"], "noise_db": base["noise_db"]},
        "points": rows,
    }


def _bound_reason(name, lo, hi) -> str:
    """Why the bounds are what they are: the default's reasoning, or that the user gave them."""
    if name in DEFAULT_BOUNDS and np.allclose(DEFAULT_BOUNDS[name], (lo, hi), rtol=1e-12, atol=0.0):
        return BOUND_REASONS.get(name, "default")
    return "user-given (--bounds or make_problem(bounds=...))"


@jax.jit
def _noise_levels(problem, tracks):
    """The noise level [dB] of each of a stack of tracks (one compiled program)."""
    return jax.vmap(problem.noise_level)(tracks)


#: The files :func:`run_optimisation` writes into its output folder, and those it adds with a Pareto front.
OUTPUT_NAMES, PARETO_NAMES = (
    ("report.json", "levels.csv", "levels.png", "convergence.png"),
    ("pareto.csv", "pareto.png"),
)


def run_optimisation(problem: DesignProblem, out, *, n_starts=4, max_steps=150, progress=None, pareto_points=0) -> dict:
    t0 = time.perf_counter()
    # Matplotlib is imported while the optimiser runs (XLA releases the interpreter lock).
    preload = preload_matplotlib()
    result = optimise(problem, n_starts=n_starts, max_steps=max_steps, progress=progress)
    recommended = dataclasses.replace(problem.base, **problem.design(result.u))
    # The levels and deflections come from the optimiser's own compiled step (no second
    # program): the recommendation's from its last call, the baseline's from the first start,
    # which is the baseline unless that lies outside the bounds.
    rec_levels, defl = result.levels_db, result.deflection_ratio * problem.max_deflection
    u_base = problem.to_u(problem.base)
    if np.all((u_base >= 0.0) & (u_base <= 1.0)):
        base_levels, base_defl = result.start_levels_db, result.start_deflection_ratio * problem.max_deflection
    else:
        evaluate = jax.jit(lambda t: (problem.levels(t), problem.deflection_ratio(t)))
        base_levels, base_ratio = (np.asarray(a) for a in evaluate(problem.base))
        base_defl = float(base_ratio) * problem.max_deflection
    aggregate = jax.jit(problem.aggregate)
    base_agg, rec_agg = (float(aggregate(jnp.asarray(v))) for v in (base_levels, rec_levels))
    tracks = rv.tracks.stack([problem.base, recommended])
    noise = [
        float(v) for v in aot.call(_noise_levels, "noise_levels", (problem, tracks), jax.tree_util.tree_structure(0))
    ]
    sens = result.sensitivities_db_per_doubling
    unit = OBJECTIVES[problem.objective][1]
    constraints = [
        {
            "name": "static_rail_deflection",
            "unit": "m",
            "limit": problem.max_deflection,
            "value": defl,
            "baseline_value": base_defl,
            "baseline_feasible": bool(base_defl <= problem.max_deflection),
            "binds": bool(defl >= 0.99 * problem.max_deflection),
        }
    ]
    for name, lo, hi in zip(problem.variables, problem.lower, problem.upper):
        value = float(getattr(recommended, name))
        at = "lower" if value <= lo * 1.01 else "upper" if value >= hi / 1.01 else None
        constraints.append(
            {
                "name": f"bounds:{name}",
                "unit": "SI",
                "limit": [float(lo), float(hi)],
                "value": value,
                "binds": at is not None,
                "at": at,
            }
        )
    report = {
        "baseline_track": problem.base.as_dict(),
        "recommended_track": recommended.as_dict(),
        "vehicle": vehicle_to_dict(problem.vehicle),
        "speeds_m_per_s": problem.speeds.tolist(),
        "speeds_km_per_h": (problem.speeds * 3.6).tolist(),
        "baseline_levels_db": base_levels.tolist(),
        "recommended_levels_db": rec_levels.tolist(),
        "objective": {
            "quantity": problem.objective,
            "description": OBJECTIVES[problem.objective][0],
            "unit": unit,
            "reference": problem.reference,
            "aggregation": problem.aggregation,
            "smoothness_db": problem.smoothness_db,
            "baseline_db": base_agg,
            "recommended_db": rec_agg,
            "reduction_db": base_agg - rec_agg,
        },
        "variables": list(problem.variables),
        "bounds": {
            n: {"low": float(lo), "high": float(hi), "reason": _bound_reason(n, lo, hi)}
            for n, lo, hi in zip(problem.variables, problem.lower, problem.upper)
        },
        "constraints": constraints,
        "sensitivities_db_per_doubling": sens,
        "noise_db": {
            "model": problem.noise,
            "description": NOISE_MODELS[problem.noise][0],
            "unit": NOISE_MODELS[problem.noise][1],
            "baseline": noise[0],
            "recommended": noise[1],
        },
        "optimiser": {
            "method": "projected Adam (optax) in log-space, multi-start (vmap)",
            "starts": result.starts,
            "steps": result.steps,
            "converged": result.converged,
            "criterion": "best penalised objective changed < 0.01 dB over 15 steps",
            "model_evaluations": result.evaluations,
            "wall_time_s": time.perf_counter() - t0,
            "first_step_s_compile_included": result.first_step_s,
            "mean_step_s": result.mean_step_s,
            "history_db": result.history_db.tolist(),
        },
    }
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    with open(out / "levels.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "speed_km_per_h",
                "speed_m_per_s",
                "fs_baseline_hz",
                "fs_recommended_hz",
                f"baseline_level_{unit.replace(' ', '_')}",
                f"recommended_level_{unit.replace(' ', '_')}",
            ]
        )
        for v, b, r in zip(problem.speeds, base_levels, rec_levels):
            w.writerow(
                [
                    f"{v * 3.6:.6g}",
                    f"{v:.6g}",
                    f"{v / float(problem.base.sleeper_spacing):.6g}",
                    f"{v / float(recommended.sleeper_spacing):.6g}",
                    f"{b:.6f}",
                    f"{r:.6f}",
                ]
            )
    preload.join()
    _plots(out, problem, base_levels, rec_levels, result.history_db, unit)
    if pareto_points:
        report["pareto_front"] = _pareto(problem, pareto_points, out, unit)
        (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    return report

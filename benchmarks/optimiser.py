"""Benchmark: the optimiser against a brute-force grid, and `railvib optimise` end to end.

* Two variables (ballast stiffness and damping, 80-160 km/h, Table 1, 600 kg / 100 kN):
  the optimiser's best against the best of a 128 x 128 grid of the same objective
  (aim: within 0.2 dB, with at least 100x fewer model evaluations; a gradient is counted as
  one evaluation).
* The default `railvib optimise` (41 speeds, 5 variables, 4 starts) in a fresh process:
  wall time, and the compile share (first optimiser step, compile included).

    python benchmarks/optimiser.py         # writes benchmarks/results/optimiser.json
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tempfile
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402
from optimise.optimizer import optimise  # noqa: E402
from optimise.problem import make_problem  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def main():
    problem = make_problem(
        rv.tracks.table1(), rv.vehicles.seed_wheel(), np.arange(80.0, 161.0, 5.0) / 3.6, variables=("ballast_stiffness", "ballast_damping")
    )
    t0 = time.perf_counter()
    result = optimise(problem, n_starts=2, max_steps=150)
    t_opt = time.perf_counter() - t0
    g = np.linspace(0.0, 1.0, 128)
    grid = jnp.asarray(np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2))
    t0 = time.perf_counter()
    values = np.asarray(jax.jit(jax.vmap(lambda u: problem.aggregate(problem.levels(problem.to_track(u)))))(grid))
    feasible = np.asarray(jax.jit(jax.vmap(lambda u: problem.deflection_ratio(problem.to_track(u))))(grid)) <= 1
    t_grid = time.perf_counter() - t0
    best = float(np.min(np.where(feasible, values, np.inf)))
    grid_evals = grid.shape[0] * problem.speeds.size

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "optimise.cli", "optimise", "--out", tmp, "--json"], capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t0
        report = json.loads(proc.stdout)
    opt = report["optimiser"]
    result_json = {
        "jax_version": jax.__version__,
        "two_variable_check": {
            "optimiser_best_db": result.objective_db,
            "grid_best_db": best,
            "difference_db": result.objective_db - best,
            "optimiser_evaluations": result.evaluations,
            "grid_evaluations": grid_evals,
            "evaluation_ratio": grid_evals / result.evaluations,
            "optimiser_s": t_opt,
            "grid_s": t_grid,
            "steps": result.steps,
        },
        "default_cli_run": {
            "wall_s_end_to_end": wall,
            "optimiser_s": opt["wall_time_s"],
            "first_step_s_compile_included": opt["first_step_s_compile_included"],
            "mean_step_s": opt["mean_step_s"],
            "compile_share_of_wall": (opt["first_step_s_compile_included"] - opt["mean_step_s"]) / wall,
            "steps": opt["steps"],
            "reduction_db": report["objective"]["reduction_db"],
        },
    }
    path = HERE / "results" / "optimiser.json"
    path.write_text(json.dumps(result_json, indent=2) + "\n")
    print(json.dumps(result_json, indent=2))


if __name__ == "__main__":
    main()

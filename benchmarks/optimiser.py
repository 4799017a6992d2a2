"""Benchmark: the optimiser against a brute-force grid, and `railvib optimise` end to end.

* Two variables (ballast stiffness and damping, 80-160 km/h, Table 1, 600 kg / 100 kN):
  the optimiser's best against the best of a 128 x 128 grid of the same objective
  (aim: within 0.2 dB, with at least 100x fewer model evaluations; a gradient is counted as
  one evaluation).
* The field-mode optimiser step's compile time on its own (the default problem: 41 speeds,
  5 variables, 4 starts; `jax.jit(...).lower(...).compile()`), with the XLA flags the command
  line sets (`railvib_jax.fast_cpu_compilation(low_optimization=True)`); and side by side, two
  fresh processes at once, at XLA's default LLVM level and at O1, with the ratio.
* The default `railvib optimise` (construction mode, the README's main job) in fresh
  processes: without the persistent compilation cache (`--no-cache`), then with an empty
  cache (first run) and again with the cache it filled (second run), wall time each; and the
  same three for field mode (`--vary` the default variables) with the compile share (first
  optimiser step).

    python benchmarks/optimiser.py         # writes benchmarks/results/optimiser.json
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import railvib_jax as rv

#: As `railvib optimise` (low_optimization, before the first computation); the side-by-side
#: comparison below starts this script with RAILVIB_BENCH_LOW_OPTIMIZATION=0 for XLA's default.
LOW_OPTIMIZATION = os.environ.get("RAILVIB_BENCH_LOW_OPTIMIZATION", "1") == "1"
rv.fast_cpu_compilation(low_optimization=LOW_OPTIMIZATION)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from optimise.inputs import parse_speeds  # noqa: E402
from optimise.optimizer import optimise, projected_adam_init, projected_adam_step  # noqa: E402
from optimise.problem import DEFAULT_VARIABLES, make_problem  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def step_compile_s():
    """Trace + lower, and XLA compile, of the default problem's optimiser step [s]."""
    problem = make_problem(
        rv.tracks.table1(), rv.vehicles.seed_wheel(), parse_speeds("50:250:5"), variables=DEFAULT_VARIABLES
    )
    u = jnp.full((4, len(DEFAULT_VARIABLES)), 0.5)
    state = projected_adam_init(u, learning_rate=0.05)
    t0 = time.perf_counter()
    lowered = projected_adam_step.lower(problem, u, state, learning_rate=0.05)
    t1 = time.perf_counter()
    lowered.compile()
    t2 = time.perf_counter()
    return {"trace_and_lower_s": t1 - t0, "compile_s": t2 - t1}


def step_compile_side_by_side(repeats=2):
    """The step's compile [s] at XLA's default LLVM level and with ``low_optimization`` (O1), each
    in a fresh process, the two running at the same time (the same machine conditions: this
    machine's speed varies 2x within an hour), ``repeats`` times; and the ratio O1 / default."""
    out = {"default_s": [], "low_optimization_s": []}
    for _ in range(repeats):
        procs = {}
        for key, flag in (("default_s", "0"), ("low_optimization_s", "1")):
            env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
            env["RAILVIB_BENCH_LOW_OPTIMIZATION"] = flag
            procs[key] = subprocess.Popen(
                [sys.executable, __file__, "--step-compile"], stdout=subprocess.PIPE, text=True, env=env
            )
        for key, proc in procs.items():
            stdout, _ = proc.communicate()
            assert proc.returncode == 0, f"{key}: exit {proc.returncode}"
            out[key].append(json.loads(stdout)["compile_s"])
    out["ratio_low_to_default"] = [a / b for a, b in zip(out["low_optimization_s"], out["default_s"])]
    return out


def construction_run(out, *extra, env=None):
    """``railvib optimise`` (defaults: construction mode) in a fresh process: wall time [s]."""
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "optimise.cli", "optimise", "--out", out, *extra],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    )
    return {"wall_s_end_to_end": time.perf_counter() - t0}


def cli_run(out, *extra, env=None):
    """``railvib optimise --vary ...`` (field mode) in a fresh process: wall time [s] and its report."""
    t0 = time.perf_counter()
    argv = ["optimise", "--vary", ",".join(DEFAULT_VARIABLES), "--out", out, "--json", *extra]
    proc = subprocess.run(
        [sys.executable, "-m", "optimise.cli", *argv], capture_output=True, text=True, check=True, env=env
    )
    wall = time.perf_counter() - t0
    report = json.loads(proc.stdout)
    opt = report["optimiser"]
    return {
        "wall_s_end_to_end": wall,
        "optimiser_s": opt["wall_time_s"],
        "first_step_s_compile_included": opt["first_step_s_compile_included"],
        "mean_step_s": opt["mean_step_s"],
        "compile_share_of_wall": (opt["first_step_s_compile_included"] - opt["mean_step_s"]) / wall,
        "steps": opt["steps"],
        "reduction_db": report["objective"]["reduction_db"],
    }


def main():
    problem = make_problem(
        rv.tracks.table1(),
        rv.vehicles.seed_wheel(),
        np.arange(80.0, 161.0, 5.0) / 3.6,
        variables=("ballast_stiffness", "ballast_damping"),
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

    compile_times = step_compile_s()
    side_by_side = step_compile_side_by_side()
    runs = {}
    for mode, run in (("construction", construction_run), ("field", cli_run)):
        with tempfile.TemporaryDirectory() as tmp:
            # The output folder and the cache side by side: an output folder is replaced as a
            # whole by each run (optimise.outputs), so a cache inside it would not survive.
            out = os.path.join(tmp, "out")
            env = {k: v for k, v in os.environ.items() if k not in ("RAILVIB_NO_CACHE", "XLA_FLAGS")}
            runs[f"{mode}_no_cache"] = run(out, "--no-cache", env=env)
            env["XDG_CACHE_HOME"] = os.path.join(tmp, "cache")  # an empty cache, then the one it filled
            runs[f"{mode}_first_with_empty_cache"] = run(out, env=env)
            runs[f"{mode}_second_with_filled_cache"] = run(out, env=env)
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
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "step_compile_default_problem": compile_times,
        "step_compile_side_by_side": side_by_side,
        "cli_runs": runs,
    }
    path = HERE / "results" / "optimiser.json"
    path.write_text(json.dumps(result_json, indent=2) + "\n")
    print(json.dumps(result_json, indent=2))


if __name__ == "__main__":
    if sys.argv[1:] == ["--step-compile"]:
        print(json.dumps(step_compile_s()))
    else:
        main()

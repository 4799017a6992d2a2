"""Benchmark: trains as fast as wheels.  ``sleeper_passing_amplitude`` for one wheel, a bogie and a
coach over 100 tracks x 64 speeds (``jit(vmap(vmap))``, as benchmarks/transfer_closed.py
``trains_benchmark``), with this implementation and the previous one (commit ``PREVIOUS``: the
whole coefficient tensor, the per-offset closed form and the pivoted complex solve of size
W (2N + 1)), extracted with ``git archive`` and imported under its own name, in one process:
compile time, evaluations/s, the slow-down of each train against one wheel, the speed-up against
the previous implementation and the largest relative difference of the amplitudes; the same
against commit ``BEFORE`` (the same solver, every pair's offset computed).

    python benchmarks/trains.py     # writes benchmarks/results/trains.json
"""

from __future__ import annotations

import pathlib
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import load_commit, write_result  # noqa: E402
from parametric import batch_of_tracks  # noqa: E402

#: The last commit of the previous train solver.
PREVIOUS = "48343ab"
#: The last commit before equal offsets were computed once (the same solver as now).
BEFORE = "bdf14f5"


def compile_vehicles(lib, n_tracks=100):
    """``{name: (compiled program, batch, compile time [s])}`` for the wheel, the bogie and the coach."""
    speeds = np.linspace(5.0, 100.0, 64)
    wheel = lib.vehicles.seed_wheel()
    batch = batch_of_tracks(lib, n_tracks)
    vehicles = (("wheel", wheel), ("bogie", lib.trains.bogie(wheel)), ("coach", lib.trains.coach(wheel)))
    out = {}
    for name, vehicle in vehicles:
        fn = jax.vmap(lambda t, v=vehicle: jax.vmap(lambda s: lib.sleeper_passing_amplitude(t, v, s))(speeds))
        t0 = time.perf_counter()
        run = jax.jit(fn).lower(batch).compile()
        out[name] = (run, batch, time.perf_counter() - t0)
    return out


def time_interleaved(programs, repeats=5):
    """Best run time [s] of every program, the implementations timed in turn within each round (the
    machine's speed drifts over minutes; taking turns keeps their ratio fair)."""
    times = {key: [] for key in programs}
    for _ in range(repeats):
        for key, (run, batch, _) in programs.items():
            t0 = time.perf_counter()
            run(batch).block_until_ready()
            times[key].append(time.perf_counter() - t0)
    return {key: min(t) for key, t in times.items()}


def main():
    libs = {"new": rv}
    for key, commit in (("previous", PREVIOUS), ("before", BEFORE)):
        lib = load_commit(commit, f"railvib_trains_{key}")  # None without the git history
        if lib is not None:
            libs[key] = lib
    compiled = {key: compile_vehicles(lib) for key, lib in libs.items()}
    programs = {(key, name): entry for key, per in compiled.items() for name, entry in per.items()}
    best = time_interleaved(programs)
    amplitudes = {k: np.asarray(run(batch)) for k, (run, batch, _) in programs.items()}
    n_evaluations = 100 * 64
    result = {
        "jax_version": jax.__version__,
        "devices": jax.device_count(),
        "machine": platform.platform(),
        "batch": "100 tracks x 64 speeds (5-100 m/s), N = 4",
        "timing": "best of 5 rounds, every program timed once per round in turn",
    }
    for key in libs:
        out = {}
        for name in ("wheel", "bogie", "coach"):
            run_s = best[key, name]
            out[name] = {
                "compile_s": compiled[key][name][2],
                "run_s": run_s,
                "evaluations_per_s": n_evaluations / run_s,
            }
        for name in ("bogie", "coach"):
            out[name]["slowdown_vs_wheel"] = out[name]["run_s"] / out["wheel"]["run_s"]
        result[key] = out
    for key, commit in (("previous", PREVIOUS), ("before", BEFORE)):
        if key in libs:
            result[f"{key}_commit"] = commit
            result[f"speedup_vs_{key}"] = {n: best[key, n] / best["new", n] for n in ("wheel", "bogie", "coach")}
            result[f"max_rel_diff_vs_{key}"] = {
                n: float(np.max(np.abs(amplitudes["new", n] - amplitudes[key, n]) / np.abs(amplitudes[key, n])))
                for n in ("wheel", "bogie", "coach")
            }
    write_result("trains", result)


if __name__ == "__main__":
    main()

"""Benchmark: trains as fast as wheels.  ``sleeper_passing_amplitude`` for one wheel, a bogie and a
coach over 100 tracks x 64 speeds (``jit(vmap(vmap))``, as benchmarks/transfer_closed.py
``trains_benchmark``), with this implementation and the previous one (commit ``PREVIOUS``: the
whole coefficient tensor, the per-offset closed form and the pivoted complex solve of size
W (2N + 1)), extracted with ``git archive`` and imported under its own name, in one process:
compile time, evaluations/s, the slow-down of each train against one wheel, the speed-up against
the previous implementation and the largest relative difference of the amplitudes; the same
against commit ``BEFORE`` (the same solver, before the latest changes to the cross coefficients).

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
from _common import best_of, load_commit, write_result  # noqa: E402
from parametric import batch_of_tracks  # noqa: E402

#: The last commit of the previous train solver.
PREVIOUS = "48343ab"
#: The last commit before the cross coefficients' by-parts sums by Horner and the windows' phases
#: once per wheel (the same solver as now).
BEFORE = "676fe83"


def time_vehicles(lib, n_tracks=100, repeats=3):
    speeds = np.linspace(5.0, 100.0, 64)
    wheel = lib.vehicles.seed_wheel()
    batch = batch_of_tracks(lib, n_tracks)
    vehicles = (("wheel", wheel), ("bogie", lib.trains.bogie(wheel)), ("coach", lib.trains.coach(wheel)))
    out, amplitudes = {}, {}
    for name, vehicle in vehicles:
        fn = jax.vmap(lambda t, v=vehicle: jax.vmap(lambda s: lib.sleeper_passing_amplitude(t, v, s))(speeds))
        t0 = time.perf_counter()
        run = jax.jit(fn).lower(batch).compile()
        compile_s = time.perf_counter() - t0
        amplitudes[name] = np.asarray(run(batch))
        run_s = best_of(lambda run=run: run(batch).block_until_ready(), repeats)
        out[name] = {"compile_s": compile_s, "run_s": run_s, "evaluations_per_s": n_tracks * speeds.size / run_s}
    for name in ("bogie", "coach"):
        out[name]["slowdown_vs_wheel"] = out[name]["run_s"] / out["wheel"]["run_s"]
    return out, amplitudes


def main():
    new, new_amp = time_vehicles(rv)
    result = {
        "jax_version": jax.__version__,
        "devices": jax.device_count(),
        "machine": platform.platform(),
        "batch": "100 tracks x 64 speeds (5-100 m/s), N = 4",
        "new": new,
    }
    prev = load_commit(PREVIOUS, "railvib_trains_prev")  # None without the git history
    if prev is not None:
        old, old_amp = time_vehicles(prev)
        result["previous"] = old
        result["previous_commit"] = PREVIOUS
        result["speedup_vs_previous"] = {k: old[k]["run_s"] / new[k]["run_s"] for k in new}
        result["max_rel_diff_vs_previous"] = {
            k: float(np.max(np.abs(new_amp[k] - old_amp[k]) / np.abs(old_amp[k]))) for k in new
        }
    before = load_commit(BEFORE, "railvib_trains_before")
    if before is not None:
        old, old_amp = time_vehicles(before)
        result["before"] = old
        result["before_commit"] = BEFORE
        result["speedup_vs_before"] = {k: old[k]["run_s"] / new[k]["run_s"] for k in new}
        result["max_rel_diff_vs_before"] = {
            k: float(np.max(np.abs(new_amp[k] - old_amp[k]) / np.abs(old_amp[k]))) for k in new
        }
    write_result("trains", result)


if __name__ == "__main__":
    main()

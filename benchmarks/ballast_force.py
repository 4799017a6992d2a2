"""Benchmark: the ballast force (T13) with the transforms at the bay harmonics by the lattice
identity (T13a), against the previous implementation (commit ``PREVIOUS``: the closed form T11
with the bay operators, one transform per harmonic), extracted with ``git archive`` and
imported under its own name, in one process.

Timed in turn within each round, over 100 tracks x 64 speeds (5-100 m/s), N = 4, for one wheel
and a coach: ``ballast_force`` given the ``parametric_response`` (as the optimiser calls it, so
the solve is outside the timing), and the response itself beside it for scale; the largest
relative difference of the forces.

    python benchmarks/ballast_force.py    # writes benchmarks/results/ballast_force.json
"""

from __future__ import annotations

import pathlib
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import load_commit, write_result  # noqa: E402
from parametric import batch_of_tracks  # noqa: E402

#: The last commit with the ballast force's transforms by the closed form (T11).
PREVIOUS = "c68dfe9"
N_HARMONICS = 4
REPEATS = 5


def programs(lib, vehicle, speeds):
    """``(response, ballast force given it)``: two jitted programs of a batch of tracks."""

    def response(t, v):
        return lib.parametric_response(t, vehicle, v, n_harmonics=N_HARMONICS)

    def force(t, v, r):
        return lib.ballast_force(t, vehicle, v, n_harmonics=N_HARMONICS, response=r)

    over = lambda fn: jax.jit(jax.vmap(lambda t, *a: jax.vmap(lambda v, *b: fn(t, v, *b))(speeds, *a)))  # noqa: E731
    return over(response), over(force)


def main():
    speeds = jnp.linspace(5.0, 100.0, 64)
    libs = {"new": rv}
    previous = load_commit(PREVIOUS, "railvib_ballast_previous")
    if previous is not None:
        libs["previous"] = previous
    result = {
        "jax_version": jax.__version__,
        "machine": platform.platform(),
        "batch": "100 tracks x 64 speeds (5-100 m/s), N = 4",
        "timing": f"best of {REPEATS} rounds, every program timed once per round in turn",
        "previous_commit": PREVIOUS,
    }
    for name in ("wheel", "coach"):
        runs = {}
        for key, lib in libs.items():
            batch = batch_of_tracks(lib, 100)  # each implementation's own Track type
            wheel = lib.vehicles.seed_wheel()
            vehicle = wheel if name == "wheel" else lib.trains.coach(wheel)
            response, force = programs(lib, vehicle, speeds)
            r = jax.block_until_ready(response(batch))
            t0 = time.perf_counter()
            compiled = force.lower(batch, r).compile()
            runs[key] = (compiled, r, time.perf_counter() - t0, response, batch)
        times = {key: [] for key in runs}
        response_times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            jax.block_until_ready(runs["new"][3](runs["new"][4]))
            response_times.append(time.perf_counter() - t0)
            for key, (compiled, r, _, _, batch) in runs.items():
                t0 = time.perf_counter()
                jax.block_until_ready(compiled(batch, r))
                times[key].append(time.perf_counter() - t0)
        forces = {key: np.asarray(compiled(batch, r)) for key, (compiled, r, _, _, batch) in runs.items()}
        out = {
            "ballast_force_s": min(times["new"]),
            "compile_s": runs["new"][2],
            "parametric_response_s": min(response_times),
        }
        if "previous" in runs:
            out["previous_ballast_force_s"] = min(times["previous"])
            out["previous_compile_s"] = runs["previous"][2]
            out["speedup"] = min(times["previous"]) / min(times["new"])
            ref = forces["previous"]
            out["max_rel_diff"] = float(np.max(np.abs(forces["new"] - ref)) / np.max(np.abs(ref)))
        result[name] = out
    write_result("ballast_force", result)


if __name__ == "__main__":
    main()

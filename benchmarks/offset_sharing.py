"""Benchmark: equal wheel offsets computed once inside the optimiser's compiled programs.

A coach's six wheel pairs have four distinct offsets.  The public functions compute each once
where the train's positions are concrete; a program that takes the train as a traced argument
of its ``jit`` cannot see them and computes every pair.  The construction screen's programs now
take the positions as a static tuple (``optimise.problem.vehicle_parts``).  Timed here, in one
process and in turn within each round, on 100 tracks x 64 speeds (5-100 m/s), N = 4:

* ``construction_amplitudes``: ``optimise.construction._amplitudes`` (the parametric response
  and each wheel's ballast-force term at every speed), against the same computation with the
  train as a traced argument (the programs before this change);
* ``construction_levels``: the screen's objective levels (``optimise.construction.levels``,
  objective ``ballast_force``), against its program given the train itself.

Both pairs must agree to the last bit (the same arithmetic per pair).

    python benchmarks/offset_sharing.py    # writes benchmarks/results/offset_sharing.json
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
sys.path.insert(0, str(HERE.parent))
from _common import write_result  # noqa: E402
from parametric import batch_of_tracks  # noqa: E402

from optimise import construction, problem  # noqa: E402

N_HARMONICS = 4
REPEATS = 5


def _programs(coach, tracks, speeds):
    """``{name: (shared, every pair)}``: pairs of compiled programs with their arguments."""
    wheels, positions = problem.vehicle_parts(coach)

    def amplitudes_traced(t, train):
        def one(tt, v):
            r = rv.parametric_response(tt, train, v, n_harmonics=N_HARMONICS)
            pw = jnp.stack([r.rail_amplitude[:, 0], r.wheel_amplitude[:, 0], 2.0 * jnp.abs(r.contact_force[:, 0])])
            return pw, rv.ballast_force(tt, train, v, n_harmonics=N_HARMONICS, response=r, per_wheel=True)

        return construction._over_tracks(lambda tt: jax.vmap(lambda v: one(tt, v))(speeds), t)

    shared = jax.jit(lambda t, w: construction._amplitudes(t, w, speeds, n_harmonics=N_HARMONICS, positions=positions))
    load = jnp.ones(speeds.shape)
    levels_shared = construction._level_program("ballast_force", N_HARMONICS, positions)
    levels_traced = construction._level_program("ballast_force", N_HARMONICS, None)
    return {
        "construction_amplitudes": ((shared, (tracks, wheels)), (jax.jit(amplitudes_traced), (tracks, coach))),
        "construction_levels": (
            (levels_shared, (tracks, wheels, speeds, load)),
            (levels_traced, (tracks, coach, speeds, load)),
        ),
    }


def main():
    batch = batch_of_tracks(rv, 100)
    tracks = jax.tree_util.tree_map(lambda a: a.reshape((10, 10) + a.shape[1:]), batch)
    speeds = jnp.linspace(5.0, 100.0, 64)
    coach = rv.trains.coach(rv.vehicles.seed_wheel())
    result = {
        "jax_version": jax.__version__,
        "machine": platform.platform(),
        "batch": "a coach (4 wheels, 4 distinct offsets of 6 pairs), 100 tracks x 64 speeds (5-100 m/s), N = 4",
        "timing": f"best of {REPEATS} rounds, the two programs of each pair timed in turn within a round",
    }
    for name, pair in _programs(coach, tracks, speeds).items():
        compiled, compile_s = [], []
        for fn, args in pair:
            t0 = time.perf_counter()
            compiled.append((fn.lower(*args).compile(), args))
            compile_s.append(time.perf_counter() - t0)
        times = [[], []]
        outputs = [None, None]
        for _ in range(REPEATS):
            for k, (run, args) in enumerate(compiled):
                t0 = time.perf_counter()
                outputs[k] = jax.block_until_ready(run(*args))
                times[k].append(time.perf_counter() - t0)
        leaves = [jax.tree_util.tree_leaves(o) for o in outputs]
        diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) for a, b in zip(*leaves))
        result[name] = {
            "shared_offsets_s": min(times[0]),
            "every_pair_s": min(times[1]),
            "speedup": min(times[1]) / min(times[0]),
            "compile_shared_s": compile_s[0],
            "compile_every_pair_s": compile_s[1],
            "max_abs_diff": diff,
        }
    write_result("offset_sharing", result)


if __name__ == "__main__":
    main()

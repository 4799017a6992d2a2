"""Benchmark: the batched reverse-mode gradient (issue "Trains as fast as wheels", item 2).

The objective of benchmarks/parametric.py (the sum over 64 speeds of ``2|x_1|`` from
``sleeper_passing_amplitude`` for the seed's wheel), its forward pass and its gradient with
respect to every Track field, each under ``vmap`` over 200 tracks (pad and ballast stiffness
varied), with this implementation and with commit ``PREVIOUS`` (the complex square root
differentiated through its formula rather than by its rule), extracted with ``git archive`` and
imported under its own name, in one process: the compile times, the run times (best of 5
rounds, the four programs timed in turn within each round, since the machine's speed drifts
over minutes), the ratio of the gradient to the forward pass, and the largest difference of the
two gradients (relative to each field's largest component).

    python benchmarks/gradient.py     # writes benchmarks/results/gradient.json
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
from parametric import gradient_programs  # noqa: E402

#: The last commit before the complex square root's derivative rule.
PREVIOUS = "2eea329"
N_TRACKS = 200
SPEEDS = np.linspace(5.0, 100.0, 64)


def main():
    libs = {"new": rv}
    previous = load_commit(PREVIOUS, "railvib_gradient_previous")  # None without the git history
    if previous is not None:
        libs["previous"] = previous
    programs = {key: gradient_programs(lib, SPEEDS, N_TRACKS) for key, lib in libs.items()}
    times = {(key, part): [] for key in programs for part in ("forward", "gradient")}
    for _ in range(5):
        for key, (forward, gradient, batch, *_) in programs.items():
            for part, program in (("forward", forward), ("gradient", gradient)):
                t0 = time.perf_counter()
                jax.block_until_ready(program(batch))
                times[key, part].append(time.perf_counter() - t0)
    result = {
        "jax_version": jax.__version__,
        "machine": platform.platform(),
        "batch": f"{N_TRACKS} tracks x {SPEEDS.size} speeds (5-100 m/s), N = 4, the seed's wheel",
        "timing": "best of 5 rounds, the programs timed in turn within each round",
    }
    for key, (_, _, _, compile_forward, compile_gradient) in programs.items():
        forward, gradient = min(times[key, "forward"]), min(times[key, "gradient"])
        result[key] = {
            "forward_compile_s": compile_forward,
            "gradient_compile_s": compile_gradient,
            "forward_s": forward,
            "gradient_s": gradient,
            "ratio_gradient_to_forward": gradient / forward,
        }
    if "previous" in programs:
        new = programs["new"][1](programs["new"][2])
        old = programs["previous"][1](programs["previous"][2])
        differences = [
            float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(float(np.max(np.abs(np.asarray(b)))), 1e-300))
            for a, b in zip(jax.tree_util.tree_leaves(new), jax.tree_util.tree_leaves(old))
            if np.issubdtype(np.asarray(a).dtype, np.floating)
        ]
        result["previous_commit"] = PREVIOUS
        result["gradient_speedup_vs_previous"] = result["previous"]["gradient_s"] / result["new"]["gradient_s"]
        result["gradient_compile_speedup_vs_previous"] = (
            result["previous"]["gradient_compile_s"] / result["new"]["gradient_compile_s"]
        )
        result["max_rel_diff_of_gradients_vs_previous"] = max(differences)
    write_result("gradient", result)


if __name__ == "__main__":
    main()

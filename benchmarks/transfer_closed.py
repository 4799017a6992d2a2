"""Benchmark: the transfer coefficients c_n(omega; d) (T15) in closed form (T15a) against the
Gauss-Legendre quadrature of the two arcs.

In one process, closed form and quadrature side by side: ``transfer_coefficients`` under
``jit(vmap)`` over 64 frequencies (0-2 kHz) x 4 offsets (0.3, 1.2, 2.5, 17.5 m), ``n_max = 8``
(the ``2N`` of a train at the default ``N = 4``), Table 1: compile time, the median of 7 runs
after a warm-up, the agreement (relative to the largest ``|c_n|`` at that track and
frequency); and the same over a batch of 16 tracks (a larger batch: arithmetic rather than
per-operation overhead).

The trains that use these coefficients are timed against the previous implementation in
benchmarks/trains.py: the train system computes only the harmonic windows of ``c_n`` it needs,
in closed form, and the ``method=`` switch of ``transfer_coefficients`` does not reach it.

    python benchmarks/transfer_closed.py     # writes benchmarks/results/transfer_closed.json
"""

from __future__ import annotations

import functools
import platform
import statistics
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from _common import write_result  # noqa: E402
from parametric import batch_of_tracks  # noqa: E402

N_MAX = 8
OFFSETS = np.array([0.3, 1.2, 2.5, 17.5])


def median_time(fn, repeats):
    """Median wall time of ``repeats`` calls of ``fn`` [s], after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def compiled(fn, *args):
    t0 = time.perf_counter()
    out = jax.jit(fn).lower(*args).compile()
    return out, time.perf_counter() - t0


def transfer_benchmark(n_tracks=1, repeats=7):
    """64 frequencies x 4 offsets on Table 1 (``n_tracks = 1``, through the public function) or on
    a batch of tracks (``jit(vmap)`` over the tracks too: the arithmetic, not the per-operation
    overhead, sets the time)."""
    omegas = 2 * np.pi * np.linspace(0.0, 2000.0, 64)
    if n_tracks == 1:
        batch = rv.tracks.table1()
        fn = lambda t, m: jax.vmap(lambda w: rv.transfer_coefficients(t, w, OFFSETS, N_MAX, method=m))(omegas)  # noqa: E731
    else:
        batch = batch_of_tracks(rv, n_tracks)
        fn = lambda ts, m: jax.vmap(  # noqa: E731
            lambda t: jax.vmap(lambda w: rv.transfer_coefficients(t, w, OFFSETS, N_MAX, method=m))(omegas)
        )(ts)
    out, results = {}, {}
    for method in ("closed", "quadrature"):
        run, compile_s = compiled(functools.partial(fn, m=method), batch)
        results[method] = np.asarray(run(batch))
        run_s = median_time(lambda run=run: run(batch).block_until_ready(), repeats)
        sets = n_tracks * omegas.size * OFFSETS.size
        out[method] = {"compile_s": compile_s, "run_s": run_s, "coefficient_sets_per_s": sets / run_s}
    shape = (-1, omegas.size, OFFSETS.size * (2 * N_MAX + 1))
    closed, quad = results["closed"].reshape(shape), results["quadrature"].reshape(shape)
    scale = np.max(np.abs(quad), axis=-1)  # per track and frequency
    out["speedup_closed_vs_quadrature"] = out["quadrature"]["run_s"] / out["closed"]["run_s"]
    out["max_diff_closed_vs_quadrature_rel_to_max_abs_c"] = float(
        np.max(np.max(np.abs(closed - quad), axis=-1) / scale)
    )
    return out


def main():
    result = {
        "jax_version": jax.__version__,
        "devices": jax.device_count(),
        "machine": platform.platform(),
        "n_max": N_MAX,
        "offsets_m": OFFSETS.tolist(),
        "transfer_coefficients_64_omegas_x_4_offsets": transfer_benchmark(),
        "transfer_coefficients_16_tracks_x_64_omegas_x_4_offsets": transfer_benchmark(16),
    }
    write_result("transfer_closed", result)


if __name__ == "__main__":
    main()

"""Diagnostic: where the run time of a wheel, a bogie and a coach goes, kernel by kernel.

The programs of benchmarks/trains.py (``sleeper_passing_amplitude`` under ``jit(vmap(vmap))``
over 100 tracks x 64 speeds, N = 4) are run under ``jax.profiler`` and the time of every XLA
kernel is read from the trace (summed over the threads that ran it, averaged over the traced
calls).  Reported, in ``benchmarks/results/kernel_profile.json``, per vehicle:

* the wall time per call, the kernels' time summed, and that time by kind of kernel: loops
  (``while``: the Horner series of the jet propagators, the pivoted inverses), the block
  solve's products (XLA's ``ynn`` dot kernels), reductions (the 4x4 products and sums), stacks and
  copies (assembling 4x4 matrices and tables), and element-wise kernels;
* the largest kernels with their output shapes (the batch is the leading ``100, 64``);
* XLA's cost analysis per evaluation (floating-point operations, bytes accessed; a loop's body
  is counted once, so the operations are a lower bound) and the rates they imply;
* beside them, measured in the same process: the machine's streaming rate (a scaled copy of a
  256 MB array, bytes read and written) and its dense rate (a 2048 x 2048 float64 product), the
  two ceilings a kernel can approach.

    python benchmarks/kernel_profile.py    # writes benchmarks/results/kernel_profile.json
"""

from __future__ import annotations

import collections
import gzip
import json
import pathlib
import platform
import re
import sys
import tempfile

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import railvib_jax as rv  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _common import best_of, write_result  # noqa: E402
from trains import compile_vehicles  # noqa: E402

N_EVALUATIONS = 100 * 64
TRACED_CALLS = 3


def _kind(name):
    """The kind of an XLA kernel from its name (see the module docstring)."""
    if name.startswith("while"):
        return "loops"
    if name.startswith("ynn"):
        return "block solve products"
    if "reduce" in name:
        return "reductions"
    if "concatenate" in name or "copy" in name or "transpose" in name:
        return "stacks and copies"
    return "element-wise"


def _output_shapes(compiled):
    """``{instruction name: output shape}`` from the optimised HLO text."""
    shapes = {}
    for line in compiled.as_text().splitlines():
        m = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = (\(?[\w\[\],{}\s:]*?\)?) [\w\-]+\(", line)
        if m:
            shapes[m.group(1)] = m.group(2).split("{")[0]
    return shapes


def kernel_times(run, batch):
    """``{kernel name: seconds per call}`` from a profiler trace of ``TRACED_CALLS`` calls."""
    with tempfile.TemporaryDirectory() as folder:
        with jax.profiler.trace(folder, create_perfetto_trace=True):
            for _ in range(TRACED_CALLS):
                run(batch).block_until_ready()
        (path,) = pathlib.Path(folder).rglob("*.trace.json.gz")
        events = json.loads(gzip.decompress(path.read_bytes()))["traceEvents"]
    totals = collections.Counter()
    for event in events:
        if event.get("ph") == "X":
            totals[event["name"]] += event.get("dur", 0) * 1e-6 / TRACED_CALLS
    return totals


def machine_rates():
    """Streaming rate [bytes/s] and dense rate [flop/s] of this machine, in this process."""
    x = jnp.ones(2**25)  # 256 MB of float64
    scale = jax.jit(lambda a: 1.0001 * a + 1.0)
    scale(x).block_until_ready()
    stream = 2 * x.nbytes / best_of(lambda: scale(x).block_until_ready())
    a = jnp.ones((2048, 2048))
    product = jax.jit(lambda m: m @ m)
    product(a).block_until_ready()
    dense = 2 * 2048**3 / best_of(lambda: product(a).block_until_ready())
    return stream, dense


def profile(run, batch):
    shapes = _output_shapes(run)
    wall = best_of(lambda: run(batch).block_until_ready())
    times = kernel_times(run, batch)
    kernels = {k: v for k, v in times.items() if k in shapes}
    by_kind = collections.Counter()
    for k, v in kernels.items():
        by_kind[_kind(k)] += v
    total = sum(kernels.values())
    cost = run.cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    flops = float(cost.get("flops", 0.0)) / N_EVALUATIONS
    moved = float(cost.get("bytes accessed", 0.0)) / N_EVALUATIONS
    return {
        "wall_s": wall,
        "kernel_s": total,
        "kernel_s_by_kind": {k: v for k, v in by_kind.most_common()},
        "share_by_kind": {k: v / total for k, v in by_kind.most_common()},
        "largest_kernels": [
            {"name": k, "output": shapes[k], "s": v, "share": v / total}
            for k, v in sorted(kernels.items(), key=lambda kv: -kv[1])[:12]
        ],
        "flops_per_evaluation_lower_bound": flops,
        "bytes_accessed_per_evaluation": moved,
        "flop_rate": flops * N_EVALUATIONS / wall,
        "byte_rate": moved * N_EVALUATIONS / wall,
        "us_per_evaluation": 1e6 * wall / N_EVALUATIONS,
    }


def main():
    programs = compile_vehicles(rv)
    stream, dense = machine_rates()
    result = {
        "jax_version": jax.__version__,
        "machine": platform.platform(),
        "batch": "100 tracks x 64 speeds (5-100 m/s), N = 4, jit(vmap(vmap(sleeper_passing_amplitude)))",
        "timing": f"wall: best of 5 calls; kernels: a profiler trace of {TRACED_CALLS} calls, summed over threads",
        "machine_stream_bytes_per_s": stream,
        "machine_dense_flops_per_s": dense,
    }
    for name, (run, batch, _) in programs.items():
        result[name] = profile(run, batch)
    write_result("kernel_profile", result)


if __name__ == "__main__":
    main()

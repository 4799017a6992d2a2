"""Diagnostic: where XLA's CPU compiler spends the optimiser step's compile time.

The field-mode optimiser step (the default problem of ``benchmarks/optimiser.py``: 41 speeds,
5 variables, 4 starts, the command line's XLA flags) is compiled in a fresh process with XLA's
own timers on (``TF_CPP_VMODULE=cpu_compiler=2,ir_compiler=2``) and its LLVM modules dumped
(``--xla_dump_to``).  Reported, in ``benchmarks/results/compile_profile.json``:

* the wall time of the compile and its LLVM part: CPU seconds per LLVM module (XLA compiles
  the loop fusions in ``part_NN`` modules and every other kernel in a module of its own, on a
  thread pool), the largest modules, and the count of modules;
* the LLVM instructions (before optimisation) in all, and the largest functions (fused
  kernels) by instruction count, with their share of the whole.

Instructions, not bytes: every module's text carries a copy of the program's constant arrays
(a plain ``add`` kernel module is 46 kB of IR text, almost all of it constants), so the size
of the dumped IR overstates the code and misleads comparisons.

    python benchmarks/compile_profile.py    # writes benchmarks/results/compile_profile.json
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent

#: Run in the fresh process: the step compiled once (XLA_FLAGS set by the parent).
_CHILD = """
import time
import railvib_jax as rv
rv.fast_cpu_compilation(low_optimization=True)
import jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
from optimise.inputs import parse_speeds
from optimise.optimizer import projected_adam_init, projected_adam_step
from optimise.problem import DEFAULT_VARIABLES, make_problem
problem = make_problem(rv.tracks.table1(), rv.vehicles.seed_wheel(), parse_speeds("50:250:5"), variables=DEFAULT_VARIABLES)
u = jnp.full((4, len(DEFAULT_VARIABLES)), 0.5)
state = projected_adam_init(u, learning_rate=0.05)
lowered = projected_adam_step.lower(problem, u, state, learning_rate=0.05)
t = time.perf_counter()
lowered.compile()
print("COMPILE_S", time.perf_counter() - t, flush=True)
"""

_MODULE_TIME = re.compile(r"Compiled LLVM module: __compute_module_(\S+) time: .*?\((\d+) us\)")
_STEP = "jit_projected_adam_step"


def _instructions(path: pathlib.Path):
    """``{function: instructions}`` of one ``.ll`` file."""
    per_function, name, count = {}, None, 0
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("define "):
            name, count = line.split("@", 1)[1].split("(", 1)[0], 0
        elif name is not None and line.startswith("  ") and not line.startswith("  ;"):
            count += 1
        elif name is not None and line.startswith("}"):
            per_function[name] = count
            name = None
    return per_function


def main():
    with tempfile.TemporaryDirectory() as dump:
        env = dict(
            os.environ,
            TF_CPP_MIN_LOG_LEVEL="0",
            TF_CPP_VMODULE="cpu_compiler=2,ir_compiler=2",
            XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} --xla_dump_to={dump}".strip(),
            PYTHONPATH=os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")]),
        )
        run = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True)
        compile_s = float(next(line.split()[1] for line in run.stdout.splitlines() if line.startswith("COMPILE_S")))
        # The step is the last program compiled: its LLVM modules are compiled after XLA's last
        # "Compile LLVM module with N kernels" line (earlier lines belong to the set-up's programs).
        step_log = run.stderr[run.stderr.rfind("Compile LLVM module with") :]
        step_times = {}
        for module, us in _MODULE_TIME.findall(step_log):
            module = module.removesuffix("_elemental_kernel_module")
            step_times[module] = step_times.get(module, 0.0) + int(us) * 1e-6
        functions = []
        for path in sorted(pathlib.Path(dump).glob(f"*.{_STEP}.*ir-no-opt.ll")):
            module = (
                path.name.split(f".{_STEP}.", 1)[1]
                .removesuffix(".ir-no-opt.ll")
                .removesuffix("_elemental_kernel_module")
            )
            functions += [(count, name, module) for name, count in _instructions(path).items()]
    total_instructions = sum(c for c, _, _ in functions)
    functions.sort(reverse=True)
    llvm_cpu_s = sum(step_times.values())
    parts = {m: s for m, s in step_times.items() if m.startswith("part_")}
    result = {
        "jax_version": __import__("jax").__version__,
        "problem": "field-mode optimiser step, default problem (41 speeds, 5 variables, 4 starts), O1 + LLVM IR emitters",
        "compile_s_wall": compile_s,
        "llvm_cpu_s": llvm_cpu_s,
        "llvm_cpu_s_fusion_parts": sum(parts.values()),
        "llvm_cpu_s_other_kernels": llvm_cpu_s - sum(parts.values()),
        "llvm_modules": len(step_times),
        "largest_modules_cpu_s": sorted(((round(s, 3), m) for m, s in step_times.items()), reverse=True)[:8],
        "instructions_total": total_instructions,
        "functions": len(functions),
        "largest_kernels": [
            {"instructions": c, "share": round(c / total_instructions, 4), "kernel": n, "module": m}
            for c, n, m in functions[:8]
        ],
    }
    out = HERE / "results" / "compile_profile.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

"""Opt-in XLA setting that shortens CPU compilation (the results are the same).

XLA's CPU back end compiles elementwise fusions with MLIR "fusion emitters" by default.  For
this library's programs (small complex-valued matrix algebra, vmapped) the older LLVM IR
emitters compile the same fusions faster with the same run time (CHANGELOG.md, 0.6.2, gives
the numbers).  The switch is the XLA flag ``--xla_cpu_use_fusion_emitters=false``,
which XLA reads from ``XLA_FLAGS`` when JAX first creates its CPU client, so it must be set
before the first computation.  An unknown flag aborts the process, so it is only set on the
jaxlib versions where it was tested.

A second, optional setting trades run time for compile time: ``--xla_backend_optimization_level=1``
(LLVM's O1 pipeline instead of XLA's default O3): the optimiser's step compiles faster and runs
no slower, with results equal to rounding, while long vmapped sweeps run slower
(benchmarks/optimiser.py; CHANGELOG.md).  So it suits compile-bound runs (an optimisation, a
figure) and not long sweeps: ``railvib optimise`` asks for it, ``railvib sweep`` does not.

This is process-wide state, so the library never sets it by itself: the ``railvib`` command
line and the test suite call :func:`fast_cpu_compilation`; research code may.
"""

from __future__ import annotations

import os
from importlib import metadata

__all__ = ["fast_cpu_compilation", "FAST_COMPILATION_FLAG", "LOW_OPTIMIZATION_FLAG"]

#: The XLA flag (see the module docstring).
FAST_COMPILATION_FLAG = "--xla_cpu_use_fusion_emitters=false"
#: The optional flag of ``fast_cpu_compilation(low_optimization=True)`` (see the module docstring).
LOW_OPTIMIZATION_FLAG = "--xla_backend_optimization_level=1"
#: jaxlib versions ``[lo, hi)`` (major, minor) on which the flag exists and was measured.
_TESTED = ((0, 10), (0, 11))


def _jaxlib_version():
    try:
        parts = metadata.version("jaxlib").split(".")
        return int(parts[0]), int(parts[1])
    except (metadata.PackageNotFoundError, ValueError, IndexError):
        return None


def fast_cpu_compilation(environ=None, *, low_optimization: bool = False) -> bool:
    """Append :data:`FAST_COMPILATION_FLAG` to ``XLA_FLAGS`` (about 35 % shorter CPU
    compilation, same results), unless ``XLA_FLAGS`` already names ``xla_cpu_use_fusion_emitters``
    (the user's choice wins) or the installed jaxlib is not one where the flag was tested.
    With ``low_optimization`` also :data:`LOW_OPTIMIZATION_FLAG` (another 10-27 % off the
    compile, up to about 20 % on the run time of vectorised programs; see the module
    docstring), unless ``XLA_FLAGS`` already names ``xla_backend_optimization_level``.

    Call it before the first JAX computation of the process (later calls have no effect on
    the running process).  Returns True if :data:`FAST_COMPILATION_FLAG` is in ``XLA_FLAGS``
    afterwards.
    """
    from ._checks import boolean

    low_optimization = boolean("fast_cpu_compilation", "low_optimization", low_optimization)
    env = os.environ if environ is None else environ
    version = _jaxlib_version()
    if version is None or not (_TESTED[0] <= version < _TESTED[1]):
        return FAST_COMPILATION_FLAG in env.get("XLA_FLAGS", "").split()
    wanted = [(FAST_COMPILATION_FLAG, "xla_cpu_use_fusion_emitters")]
    if low_optimization:
        wanted.append((LOW_OPTIMIZATION_FLAG, "xla_backend_optimization_level"))
    for flag, option in wanted:
        flags = env.get("XLA_FLAGS", "")
        if option not in flags:
            env["XLA_FLAGS"] = f"{flags} {flag}".strip()
    return FAST_COMPILATION_FLAG in env["XLA_FLAGS"].split()

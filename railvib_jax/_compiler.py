"""Opt-in XLA setting that shortens CPU compilation at some cost in run time.

``--xla_backend_optimization_level=1`` compiles with LLVM's O1 pipeline instead of XLA's
default O3: an optimiser's step compiles faster and runs no slower, with results equal to
rounding (a few ulp), while long vmapped sweeps run slower (benchmarks/optimiser.py;
CHANGELOG.md).  So it suits compile-bound runs (an optimisation, a figure) and not long
sweeps: ``railvib optimise`` asks for it, ``railvib sweep`` does not.

XLA reads ``XLA_FLAGS`` when JAX first creates its CPU client, so the flag must be set before
the first computation; an unknown flag aborts the process, so it is only set on the jaxlib
versions where it was tested.  This is process-wide state, so the library never sets it by
itself: the ``railvib`` command line calls :func:`fast_cpu_compilation`; research code may.

XLA's older LLVM IR fusion emitters (``--xla_cpu_use_fusion_emitters=false``) compile faster
still but are not used: on jaxlib 0.10.2 at O1-O3 they computed a vmapped ``row @ matrix``
product of the Green's function wrongly (``tests/test_compiler.py`` keeps the case).
"""

from __future__ import annotations

import os
from importlib import metadata

__all__ = ["fast_cpu_compilation", "LOW_OPTIMIZATION_FLAG"]

#: The XLA flag (see the module docstring).
LOW_OPTIMIZATION_FLAG = "--xla_backend_optimization_level=1"
#: jaxlib versions ``[lo, hi)`` (major, minor) on which the flag was measured.
_TESTED = ((0, 10), (0, 11))


def _jaxlib_version():
    try:
        parts = metadata.version("jaxlib").split(".")
        return int(parts[0]), int(parts[1])
    except (metadata.PackageNotFoundError, ValueError, IndexError):
        return None


def fast_cpu_compilation(environ=None) -> bool:
    """Append :data:`LOW_OPTIMIZATION_FLAG` to ``XLA_FLAGS`` (LLVM's O1: 10-27 % shorter
    compiles, up to about 20 % longer run time of vectorised programs, results equal to a few
    ulp; see the module docstring), unless ``XLA_FLAGS`` already names
    ``xla_backend_optimization_level`` (the user's choice wins) or the installed jaxlib is not
    one where the flag was tested.

    Call it before the first JAX computation of the process (later calls have no effect on
    the running process).  ``environ`` is the mapping to change (default ``os.environ``).
    Returns True if :data:`LOW_OPTIMIZATION_FLAG` is in ``XLA_FLAGS`` afterwards.
    """
    env = os.environ if environ is None else environ
    flags = env.get("XLA_FLAGS", "")
    version = _jaxlib_version()
    if version is not None and _TESTED[0] <= version < _TESTED[1] and "xla_backend_optimization_level" not in flags:
        env["XLA_FLAGS"] = f"{flags} {LOW_OPTIMIZATION_FLAG}".strip()
    return LOW_OPTIMIZATION_FLAG in env.get("XLA_FLAGS", "").split()

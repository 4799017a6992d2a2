"""float64 policy: the application enables x64, the library checks it.

The bay-to-bay variation of the rail receptance is about 2 % of its mean and
the static limit involves differences of nearly equal numbers, so float32 is
not accurate enough.  Public entry points call :func:`require_x64` and
:func:`reject_low_precision` before any work.
"""

from __future__ import annotations

import jax
import numpy as np

__all__ = ["PrecisionError", "require_x64", "reject_low_precision", "is_concrete"]

_ENABLE_HINT = (
    "enable 64-bit floats before calling railvib_jax: "
    "`jax.config.update('jax_enable_x64', True)` at the start of your program "
    "(or set the environment variable JAX_ENABLE_X64=1)"
)

_LOW = {np.dtype(np.float16), np.dtype(np.float32), np.dtype(np.complex64)}


class PrecisionError(ValueError):
    """Raised when x64 is disabled or an input is in single precision."""


def require_x64(function_name: str) -> None:
    """Raise :class:`PrecisionError` unless ``jax_enable_x64`` is on."""
    if not jax.config.jax_enable_x64:
        raise PrecisionError(f"{function_name} needs float64, but JAX's x64 mode is off: {_ENABLE_HINT}.")


def _dtype_of(value):
    dtype = getattr(value, "dtype", None)
    if dtype is None:
        return None
    try:
        return np.dtype(dtype)
    except TypeError:  # bfloat16 and other extended dtypes
        return dtype


def reject_low_precision(function_name: str, **arrays) -> None:
    """Raise :class:`PrecisionError` if any named input (or pytree leaf) is float32/16."""
    for name, tree in arrays.items():
        for leaf in jax.tree_util.tree_leaves(tree):
            dtype = _dtype_of(leaf)
            if dtype is None:
                continue
            if dtype in _LOW or str(dtype) == "bfloat16":
                raise PrecisionError(
                    f"{function_name}: input {name!r} has dtype {dtype}; railvib_jax computes in "
                    f"float64/complex128 only. Pass float64 arrays and {_ENABLE_HINT}."
                )


def is_concrete(value) -> bool:
    """True for Python numbers (complex included), NumPy arrays and concrete JAX arrays (not tracers)."""
    if isinstance(value, jax.core.Tracer):
        return False
    return isinstance(value, (int, float, complex, np.ndarray, np.generic, jax.Array))

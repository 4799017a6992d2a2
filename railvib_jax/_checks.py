"""Input checks shared by the public entry points (run in Python, before tracing)."""

from __future__ import annotations

import numpy as np

from ._beam import K_X_MAX
from ._precision import is_concrete, reject_low_precision, require_x64
from .tracks import Track

__all__ = ["check_inputs", "max_frequency"]

#: Units of the named inputs in error messages (positions are metres).
_UNITS = {"speed": "m/s", "kappa": "1/m"}


def max_frequency(track: Track) -> float:
    """Highest frequency [Hz] of the validated range, where |k| l = K_X_MAX (concrete track)."""
    ei = float(track.rail_youngs_modulus) * float(track.rail_second_moment)
    m = float(track.rail_mass_per_length)
    l = float(track.sleeper_spacing)
    return float((K_X_MAX / l) ** 2 * np.sqrt(ei / m) / (2 * np.pi))


def _check_finite(function_name, name, value, unit):
    if is_concrete(value):
        arr = np.asarray(value)
        if arr.dtype.kind == "c":
            raise ValueError(f"{function_name}: {name} must be real [{unit}], got complex dtype {arr.dtype}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{function_name}: {name} must be finite [{unit}], got {arr.ravel()[~np.isfinite(arr.ravel())][0]}")


def check_inputs(function_name: str, track, omega=None, **positions) -> None:
    """x64 on, a Track, float64 inputs, finite values, omega within the validated range."""
    require_x64(function_name)
    if not isinstance(track, Track):
        raise TypeError(f"{function_name}: track must be a railvib_jax.Track, got {type(track).__name__}")
    reject_low_precision(function_name, track=track, omega=omega, **positions)
    for name, value in positions.items():
        _check_finite(function_name, name, value, _UNITS.get(name, "m"))
    if omega is None:
        return
    _check_finite(function_name, "omega", omega, "rad/s")
    leaves = (track.rail_youngs_modulus, track.rail_second_moment, track.rail_mass_per_length, track.sleeper_spacing)
    if is_concrete(omega) and all(is_concrete(v) and np.ndim(v) == 0 for v in leaves):
        f_max = max_frequency(track)
        f = float(np.max(np.abs(np.asarray(omega)))) / (2 * np.pi) if np.size(omega) else 0.0
        if f > f_max:
            raise ValueError(
                f"{function_name}: omega={2 * np.pi * f:.6g} rad/s ({f:.6g} Hz) is above the validated range "
                f"|omega| <= {2 * np.pi * f_max:.6g} rad/s ({f_max:.6g} Hz) for this track "
                f"(rail wavenumber times sleeper spacing |k| l <= {K_X_MAX:g})"
            )

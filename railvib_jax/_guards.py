"""Rules shared by the modulation entry points that :mod:`railvib_jax._checks` does not have.

Both tiers, as in ``_checks``: :func:`check_harmonics` is eager (Python, concrete values only);
the ``traced_*`` rules wrap :func:`railvib_jax._checks.traced` (``equinox.error_if``) and return
their value, to be threaded into the computation, so a speed, frequency or amplitude that is
only known under ``jax.jit``/``vmap``/``grad`` still stops the program with a message instead
of a silent NaN.  Call them once on whole arrays, before :func:`~railvib_jax._batching.batched`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks
from ._beam import K_X_MAX
from ._precision import is_concrete

__all__ = ["vehicle_limit_hz", "check_amplitude", "check_harmonics", "check_roughness_range", "traced_roughness_range", "traced_speed", "traced_frequency", "traced_finite"]


def vehicle_limit_hz(vehicle):
    """The vehicle's top frequency [Hz] as a Python float when concrete, else ``None``."""
    if vehicle is None:
        return None
    top = vehicle.max_frequency_hz()
    return float(top) if is_concrete(top) else None


def _concrete(*values) -> bool:
    leaves = jax.tree_util.tree_leaves(values)
    return all(is_concrete(v) for v in leaves)


def check_amplitude(function_name, amplitude, unit="m") -> None:
    """Eager: a finite real or complex number or array (not bool, str or None), float64."""
    if amplitude is None or isinstance(amplitude, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{function_name}: amplitude={amplitude!r} must be a (complex) number [{unit}]")
    _checks.reject_low_precision(function_name, amplitude=amplitude)
    if not is_concrete(amplitude):
        return
    arr = np.asarray(amplitude)
    if arr.dtype.kind not in "iufc":
        raise ValueError(f"{function_name}: amplitude must be a (complex) number [{unit}], got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{function_name}: amplitude={arr.ravel()[np.argmax(~np.isfinite(arr.ravel()))]} {unit} must be finite")


def check_harmonics(function_name, track, omega0, speed, n_max: int) -> None:
    """Eager: every frequency ``|w0| + n_max W_1``, ``W_1 = 2 pi v / l``, is within the track's
    validated range :func:`~railvib_jax._checks.max_frequency` (the harmonics of the modulated
    contact force are felt by the rail at ``w0 - W_n``).  Nothing for traced values."""
    if not (_concrete(track, omega0, speed) and all(np.ndim(v) == 0 for v in jax.tree_util.tree_leaves(track))):
        return
    w, v = np.broadcast_arrays(np.abs(np.asarray(omega0, dtype=np.float64)), np.asarray(speed, dtype=np.float64))
    if w.size == 0:
        return
    w, v = w.ravel(), v.ravel()
    shift = 2.0 * np.pi * n_max * v / float(track.sleeper_spacing)
    i = int(np.argmax(w + shift))
    f_track = float(_checks.max_frequency(track))
    if (w[i] + shift[i]) / (2 * np.pi) > f_track:
        raise ValueError(
            f"{function_name}: the excitation frequency {w[i] / (2 * np.pi):.6g} Hz plus n_max={n_max} sleeper-passing "
            f"harmonics ({shift[i] / (2 * np.pi):.6g} Hz at {v[i]:g} m/s) exceeds the validated range of this track, "
            f"{f_track:.6g} Hz (|k| l <= {K_X_MAX:g}): lower n_max, the speed or the frequency"
        )


def traced_speed(function_name, speed):
    """``speed`` [m/s], checked > 0 and finite at run time."""
    speed = jnp.asarray(speed)
    return _checks.traced(speed, jnp.all(jnp.isfinite(speed) & (speed > 0)), f"{function_name}: speed must be finite and > 0 m/s")


def traced_finite(function_name, name, value, unit):
    """``value``, checked finite at run time (complex allowed)."""
    value = jnp.asarray(value)
    return _checks.traced(value, jnp.all(jnp.isfinite(value)), f"{function_name}: {name} must be finite [{unit}]")


def traced_frequency(function_name, track, omega, *, name="omega", shift=None, vehicle=None):
    """``omega`` [rad/s], checked at run time: ``|omega| + shift`` within the track's validated
    range (``max_omega``; ``shift`` [rad/s] broadcasting with ``omega``, e.g.
    :func:`~railvib_jax._spectra.harmonic_shift`) and, with ``vehicle``, ``|omega|`` within its
    tabulated range."""
    omega = jnp.asarray(omega)
    what = f"the validated range of the track (|k| l <= {K_X_MAX:g})"
    reach = jnp.abs(omega)
    if shift is not None:
        reach = reach + shift
        what += " with its n_max sleeper-passing harmonics"
    ok = jnp.all(reach <= _checks.max_omega(track))  # False for NaN
    if vehicle is not None:
        limit = vehicle.max_frequency_hz()
        if not (isinstance(limit, float) and limit == math.inf):
            ok &= jnp.all(jnp.abs(omega) <= 2.0 * jnp.pi * limit)
            what += " or the vehicle's tabulated range"
    return _checks.traced(omega, ok, f"{function_name}: {name} is not finite or is above {what}")


def _wavenumber_message(function_name, lo, hi, k_lo, k_hi):
    return (
        f"{function_name}: roughness wavenumbers omega0/speed = {k_lo:.6g}..{k_hi:.6g} rad/m leave the "
        f"spectrum's range {lo:.6g}..{hi:.6g} rad/m (wavelengths {2 * np.pi / hi:.4g}..{2 * np.pi / lo:.4g} m)"
    )


def check_roughness_range(function_name, roughness, omega0, speed) -> None:
    """Eager: one-sided ``omega0 > 0`` [rad/s] and every roughness wavenumber ``omega0 / speed``
    [rad/m] within ``roughness.wavenumber_range()`` (to 1e-12 relative), where concrete."""
    _checks.check_roughness(function_name, roughness)
    w = _checks.real(function_name, "omega0", omega0, "rad/s")
    if w is not None and np.any(w <= 0):
        raise ValueError(f"{function_name}: omega0={w.ravel()[np.argmax(w.ravel() <= 0)]:g} rad/s must be > 0 (one-sided spectra)")
    v = _checks.real(function_name, "speed", speed, "m/s")
    lo, hi = roughness.wavenumber_range()
    if w is None or v is None or w.size == 0 or not (is_concrete(lo) and is_concrete(hi)):
        return
    k = w / v
    lo, hi = float(lo), float(hi)
    if np.any(k < lo * (1 - 1e-12)) or np.any(k > hi * (1 + 1e-12)):
        raise ValueError(_wavenumber_message(function_name, lo, hi, float(k.min()), float(k.max())))


def traced_roughness_range(function_name, roughness, omega0, speed):
    """``omega0`` [rad/s], checked at run time: > 0 and ``omega0 / speed`` within the spectrum's
    wavenumber range (to 1e-12 relative)."""
    omega0 = jnp.asarray(omega0)
    lo, hi = roughness.wavenumber_range()
    k = omega0 / speed
    ok = jnp.all((omega0 > 0) & (k >= lo * (1 - 1e-12)) & (k <= hi * (1 + 1e-12)))
    message = f"{function_name}: omega0 must be > 0 and omega0 / speed within the roughness spectrum's wavenumber_range()"
    return _checks.traced(omega0, ok, message)

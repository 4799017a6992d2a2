"""The checks of public functions' inputs that know the objects: tracks, vehicles, roughness
spectra and the validated frequency range of a track (generic rules: railvib_jax._checks).

Eager checks (``check_*``) raise a ``ValueError`` (``TypeError`` for a wrong kind of object)
on concrete values before any tracing; ``traced_*`` checks return their value carrying an
``equinox.error_if`` with the same rule, for values known only inside ``jit``/``vmap``/``grad``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, tracks
from ._beam import K_X_MAX
from ._precision import is_concrete, reject_low_precision
from ._rail import flexural_frequency
from .roughness import RoughnessSpectrum
from .trains import Train
from .vehicles import Vehicle


def check_vehicle(function_name: str, vehicle, name: str = "vehicle") -> None:
    if not isinstance(vehicle, (Vehicle, Train)):
        raise TypeError(
            f"{function_name}: {name} must be a railvib_jax.vehicles model or Train, got {type(vehicle).__name__}"
        )
    reject_low_precision(function_name, **{name: vehicle})


def check_roughness(function_name: str, spectrum) -> None:
    if not isinstance(spectrum, RoughnessSpectrum):
        raise TypeError(
            f"{function_name}: roughness must be a railvib_jax.roughness spectrum, got {type(spectrum).__name__}"
        )
    reject_low_precision(function_name, roughness=spectrum)


def check_positions(function_name: str, **positions) -> None:
    """Positions [m] (and other real inputs given with their unit as ``name=(value, unit)``)."""
    for name, value in positions.items():
        value, unit = value if isinstance(value, tuple) else (value, "m")
        reject_low_precision(function_name, **{name: value})
        _checks.real(function_name, name, value, unit)


@_checks.public
def max_frequency(track):
    """Top of the validated frequency range [Hz]: the rail wavenumber ``|k| l = K_X_MAX`` (12).

    ``(K_X_MAX / l)^2 sqrt(E I / m) / (2 pi)`` for the Euler rail; for the Timoshenko rail the
    frequency of its flexural wave of wavenumber ``K_X_MAX / l`` (lower: shear makes that wave
    shorter at a given frequency; docs/theory.md T23).  A float64 JAX array (traceable,
    differentiable).
    """
    return frequency_limit(track)


def frequency_limit(track):
    """:func:`max_frequency` [Hz] without its output check: the rules' limit, inside traced kernels."""
    if not isinstance(track, tracks.Track):
        raise TypeError(f"max_frequency: track must be a railvib_jax.Track, got {type(track).__name__}")
    if track.rail_model != "euler":
        return flexural_frequency(track, K_X_MAX / track.sleeper_spacing) / (2.0 * jnp.pi)
    return (
        (K_X_MAX / track.sleeper_spacing) ** 2
        * jnp.sqrt(track.rail_bending_stiffness / track.rail_mass_per_length)
        / (2.0 * jnp.pi)
    )


def concrete_max_frequency(track) -> float:
    """:func:`max_frequency` of a concrete, unbatched track as a Python float [Hz] (NumPy, so it
    also works while an enclosing ``jit`` traces other inputs)."""
    if track.rail_model != "euler":
        concrete = jax.tree_util.tree_map(lambda v: np.float64(v), track)
        return float(flexural_frequency(concrete, K_X_MAX / float(track.sleeper_spacing), xp=np) / (2 * math.pi))
    ei = float(track.rail_youngs_modulus) * float(track.rail_second_moment)
    return float(
        (K_X_MAX / float(track.sleeper_spacing)) ** 2
        * math.sqrt(ei / float(track.rail_mass_per_length))
        / (2 * math.pi)
    )


def max_omega(track):
    """:func:`max_frequency` in rad/s."""
    return 2.0 * jnp.pi * frequency_limit(track)


def _concrete_track(track) -> bool:
    return all(is_concrete(v) and np.ndim(v) == 0 for v in jax.tree_util.tree_leaves(track))


def check_frequency(function_name: str, track, omega, *, name: str = "omega", limit_hz=None) -> None:
    """``omega`` [rad/s] real, finite, ``|omega| <= 2 pi min(max_frequency(track), limit_hz)`` (eager part)."""
    reject_low_precision(function_name, **{name: omega})
    arr = _checks.real(function_name, name, omega, "rad/s")
    if arr is None or arr.size == 0 or not _concrete_track(track):
        return
    f_max = concrete_max_frequency(track)
    what = f"the validated range of this track (rail wavenumber times sleeper spacing |k| l <= {K_X_MAX:g})"
    if limit_hz is not None and limit_hz < f_max:
        f_max, what = float(limit_hz), "the vehicle's tabulated range"
    f = float(np.max(np.abs(arr))) / (2 * np.pi)
    if f > f_max:
        raise _checks.InputError(
            function_name,
            name,
            f"{2 * np.pi * f:.6g} rad/s ({f:.6g} Hz) is above {what}: "
            f"|{name}| <= {2 * np.pi * f_max:.6g} rad/s ({f_max:.6g} Hz)",
            separator="=",
        )


_UNITS = {"speed": "m/s", "kappa": "1/m", "amplitude": "m", "wavelength": "m"}


_NO_OMEGA = object()


def check_inputs(function_name: str, track, omega=_NO_OMEGA, **positions) -> None:
    """The common eager checks: x64 on, an unbatched float64 Track, real finite positions
    (units by name: ``speed`` m/s, ``kappa`` 1/m, else m) and ``omega`` [rad/s] in range."""
    tracks.check_track(function_name, track)
    check_positions(function_name, **{k: (v, _UNITS.get(k, "m")) for k, v in positions.items()})
    if omega is not _NO_OMEGA:
        check_frequency(function_name, track, omega)


def vehicle_limit_hz(vehicle):
    """The vehicle's top frequency [Hz] as a Python float when concrete, else ``None``."""
    if vehicle is None:
        return None
    top = vehicle.max_frequency_hz()
    return float(top) if is_concrete(top) else None


def check_harmonics(function_name, track, omega0, speed, n_max: int) -> None:
    """Every frequency ``|w0| + n_max W_1``, ``W_1 = 2 pi v / l``, is within the track's
    validated range :func:`max_frequency` (the harmonics of the modulated contact force are
    felt by the rail at ``w0 - W_n``).  Nothing for traced values."""
    if not (_concrete_track(track) and all(is_concrete(v) for v in jax.tree_util.tree_leaves((omega0, speed)))):
        return
    w, v = np.broadcast_arrays(np.abs(np.asarray(omega0, dtype=np.float64)), np.asarray(speed, dtype=np.float64))
    if w.size == 0:
        return
    w, v = w.ravel(), v.ravel()
    shift = 2.0 * np.pi * n_max * v / float(track.sleeper_spacing)
    i = int(np.argmax(w + shift))
    f_track = concrete_max_frequency(track)
    if (w[i] + shift[i]) / (2 * np.pi) > f_track:
        raise ValueError(
            f"{function_name}: the excitation frequency {w[i] / (2 * np.pi):.6g} Hz plus n_max={n_max} sleeper-passing "
            f"harmonics ({shift[i] / (2 * np.pi):.6g} Hz at {v[i]:g} m/s) exceeds the validated range of this track, "
            f"{f_track:.6g} Hz (|k| l <= {K_X_MAX:g}): lower n_max, the speed or the frequency"
        )


def _wavenumber_message(function_name, lo, hi, k_lo, k_hi):
    return (
        f"{function_name}: roughness wavenumbers omega0/speed = {k_lo:.6g}..{k_hi:.6g} rad/m leave the "
        f"spectrum's range {lo:.6g}..{hi:.6g} rad/m (wavelengths {2 * np.pi / hi:.4g}..{2 * np.pi / lo:.4g} m)"
    )


def check_roughness_range(function_name, roughness, omega0, speed) -> None:
    """One-sided ``omega0 > 0`` [rad/s] and every roughness wavenumber ``omega0 / speed``
    [rad/m] within ``roughness.wavenumber_range()`` (to 1e-12 relative), where concrete."""
    check_roughness(function_name, roughness)
    w = _checks.real(function_name, "omega0", omega0, "rad/s")
    if w is not None and np.any(w <= 0):
        raise _checks.InputError(
            function_name,
            "omega0",
            f"{w.ravel()[np.argmax(w.ravel() <= 0)]:g} rad/s must be > 0 (one-sided spectra)",
            separator="=",
        )
    v = _checks.real(function_name, "speed", speed, "m/s")
    lo, hi = roughness.wavenumber_range()
    if w is None or v is None or w.size == 0 or not (is_concrete(lo) and is_concrete(hi)):
        return
    k = w / v
    lo, hi = float(lo), float(hi)
    if np.any(k < lo * (1 - 1e-12)) or np.any(k > hi * (1 + 1e-12)):
        raise ValueError(_wavenumber_message(function_name, lo, hi, float(k.min()), float(k.max())))


def traced_frequency(function_name, track, omega, *, name="omega", shift=None, vehicle=None):
    """``omega`` [rad/s], checked at run time: ``|omega| + shift`` within the track's validated
    range (:func:`max_omega`; ``shift`` [rad/s] broadcasting with ``omega``, e.g.
    :func:`~railvib_jax._spectra.harmonic_shift`) and, with ``vehicle``, ``|omega|`` within its
    tabulated range."""
    omega = jnp.asarray(omega)
    what = f"the validated range of the track (|k| l <= {K_X_MAX:g})"
    reach = jnp.abs(omega)
    if shift is not None:
        reach = reach + shift
        what += (
            f" with its n_max sleeper-passing harmonics (|{name}| + 2 pi n_max speed / sleeper_spacing): lower the speed, "
            "n_max or the frequency"
        )
    ok = jnp.all(reach <= max_omega(track))  # False for NaN
    if vehicle is not None:
        limit = vehicle.max_frequency_hz()
        if not (isinstance(limit, float) and limit == math.inf):
            ok &= jnp.all(jnp.abs(omega) <= 2.0 * jnp.pi * limit)
            what += " or the vehicle's tabulated range"
    return _checks.traced(omega, ok, f"{function_name}: {name} is not finite or is above {what}")


def traced_roughness_range(function_name, roughness, omega0, speed):
    """``omega0`` [rad/s], checked at run time: > 0 and ``omega0 / speed`` within the spectrum's
    wavenumber range (to 1e-12 relative)."""
    omega0 = jnp.asarray(omega0)
    lo, hi = roughness.wavenumber_range()
    k = omega0 / speed
    ok = jnp.all((omega0 > 0) & (k >= lo * (1 - 1e-12)) & (k <= hi * (1 + 1e-12)))
    message = (
        f"{function_name}: omega0 must be > 0 and omega0 / speed within the roughness spectrum's wavenumber_range()"
    )
    return _checks.traced(omega0, ok, message)

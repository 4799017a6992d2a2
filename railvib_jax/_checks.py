"""Input checks shared by every public entry point: one module, a few rules.

Two tiers (docs/theory.md, "Conventions"):

* **Eager** checks run in Python before any tracing, on whatever is concrete (Python numbers,
  NumPy arrays, concrete JAX arrays): a ``ValueError`` (``TypeError`` for a wrong kind of
  object) naming the function, the parameter, its value, its unit and the allowed range.
* **Traced** checks survive ``jax.jit``, ``jax.vmap`` and ``jax.grad``: :func:`traced` wraps
  ``equinox.error_if``, so a value that is only known inside a transformation (a speed, a
  frequency, a track field) still stops the program with the same message instead of giving
  a silent NaN or a meaningless number.  They cost one comparison and one reduction.
  The ``traced_*`` rules return their value, to be threaded into the computation; call them
  once on whole arrays, before :func:`~railvib_jax._batching.batched`.
  :func:`traced_rule` (and :func:`traced_in_range`, :func:`checked_in_range` built on it)
  also names the offending value, in the eager message's words, and runs under ``grad`` even
  where the result is linear in the value: the vehicle and roughness constructors use it.

Every rule takes ``function_name`` first so that messages say where they come from.
"""

from __future__ import annotations

import dataclasses
import decimal
import math
import re
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._beam import K_X_MAX
from ._precision import is_concrete, reject_low_precision, require_x64

__all__ = [
    "interval",
    "real",
    "positive",
    "in_range",
    "integer",
    "one_of",
    "boolean",
    "scalar",
    "check_track",
    "check_vehicle",
    "check_roughness",
    "check_frequency",
    "check_positions",
    "check_inputs",
    "vehicle_limit_hz",
    "check_amplitude",
    "check_harmonics",
    "check_roughness_range",
    "traced",
    "traced_speed",
    "traced_finite",
    "traced_frequency",
    "traced_roughness_range",
    "traced_track",
    "is_traced",
    "range_message",
    "traced_rule",
    "traced_in_range",
    "checked_in_range",
    "checked_positive",
    "max_frequency",
    "max_omega",
    "concrete_max_frequency",
    "require_x64",
    "reject_low_precision",
]


# --------------------------------------------------------------------------------------------
# eager: Python, concrete values only
# --------------------------------------------------------------------------------------------


def interval(lo, lo_inclusive, hi, hi_inclusive) -> str:
    """``[lo, hi)`` and the like, with ``inf`` spelled out."""
    fmt = lambda v: ("inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:g}")  # noqa: E731
    return f"{'[' if lo_inclusive else '('}{fmt(lo)}, {fmt(hi)}{']' if hi_inclusive else ')'}"


def _first_bad(arr, bad):
    return arr.ravel()[int(np.argmax(np.ravel(bad)))]


def real(function_name: str, name: str, value, unit: str):
    """A real number or array (not bool, None, str, complex or other objects), finite where
    concrete.  Lists and tuples of numbers count as arrays.

    Returns the value as a float64 NumPy array when concrete, else ``None``.
    """
    if value is None or isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{function_name}: {name}={value!r:.60} must be a real number [{unit}]")
    leaves = jax.tree_util.tree_leaves(value) if isinstance(value, (list, tuple)) else [value]
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        try:
            dtype = jnp.result_type(*leaves)
        except (TypeError, ValueError):
            raise ValueError(f"{function_name}: {name} must be a real number or array [{unit}]") from None
        if not jnp.issubdtype(dtype, jnp.number) or jnp.issubdtype(dtype, jnp.complexfloating):
            raise ValueError(f"{function_name}: {name} must be real [{unit}], got dtype {dtype}")
        return None
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - ragged lists, objects that are no numbers
        raise ValueError(f"{function_name}: {name}={value!r:.60} must be a real number or array [{unit}]") from None
    if arr.dtype.kind not in "iuf":
        kind = "complex" if arr.dtype.kind == "c" else "bool" if arr.dtype.kind == "b" else f"dtype {arr.dtype}"
        raise ValueError(f"{function_name}: {name} must be a real number [{unit}], got {kind} ({value!r:.60})")
    arr = arr.astype(np.float64)
    finite = np.isfinite(arr)
    if not np.all(finite):
        raise ValueError(f"{function_name}: {name}={_first_bad(arr, ~finite):g} {unit} must be finite")
    return arr


def in_range(function_name, name, value, unit, lo, hi, *, lo_inclusive=True, hi_inclusive=True):
    """Every element of a real ``value`` in the interval (eager; nothing for traced values)."""
    arr = real(function_name, name, value, unit)
    if arr is None:
        return
    bad = (arr < lo) if lo_inclusive else (arr <= lo)
    bad |= (arr > hi) if hi_inclusive else (arr >= hi)
    if np.any(bad):
        raise ValueError(
            f"{function_name}: {name}={_first_bad(arr, bad):g} {unit} is outside the allowed range "
            f"{interval(lo, lo_inclusive, hi, hi_inclusive)} {unit}"
        )


def positive(function_name, name, value, unit, *, allow_zero=False):
    """``value > 0`` (``>= 0`` with ``allow_zero``) and finite, element-wise."""
    in_range(function_name, name, value, unit, 0.0, math.inf, lo_inclusive=allow_zero, hi_inclusive=False)


def integer(function_name, name, value, lo, hi=None) -> int:
    """A Python/NumPy integer (not bool) in ``[lo, hi]``; returns it as ``int``."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok or value < lo or (hi is not None and value > hi):
        raise ValueError(f"{function_name}: {name}={value!r} must be an integer in [{lo}, {'inf' if hi is None else hi}]")
    return int(value)


def one_of(function_name, name, value, choices):
    if value not in choices:
        raise ValueError(f"{function_name}: {name}={value!r} is not one of {', '.join(map(repr, choices))}")
    return value


def boolean(function_name, name, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{function_name}: {name}={value!r} must be True or False")
    return bool(value)


def scalar(function_name, name, value):
    """``value`` must be 0-d (batch with ``jax.vmap``)."""
    if np.ndim(value) != 0:
        raise ValueError(f"{function_name}: {name} must be a scalar, got shape {np.shape(value)}; use jax.vmap for several")


def check_track(function_name: str, track, *, unbatched: bool = True) -> None:
    """A :class:`~railvib_jax.Track` of float64 leaves, not a stacked batch (unless allowed)."""
    from .tracks import Track

    require_x64(function_name)
    if not isinstance(track, Track):
        raise TypeError(f"{function_name}: track must be a railvib_jax.Track, got {type(track).__name__}")
    reject_low_precision(function_name, track=track)
    _check_concrete_fields(function_name, track)
    if unbatched:
        shapes = {np.shape(leaf) for leaf in jax.tree_util.tree_leaves(track)}
        if shapes != {()}:
            raise ValueError(
                f"{function_name}: track has array fields (shape {max(shapes, key=len)}), e.g. from tracks.stack: "
                "use jax.vmap over the tracks"
            )


def _check_concrete_fields(function_name: str, track) -> None:
    """Every concrete float field in its range (also for a Track rebuilt by ``jax.tree_util``
    functions, which bypass ``Track.__init__``)."""
    rules = _track_rules()
    values = {}
    for name, (unit, lo, lo_inc, hi, hi_inc) in rules.items():
        value = getattr(track, name)
        if not is_concrete(value):
            continue
        arr = real(function_name, f"track.{name}", value, unit)
        values[name] = arr
        bad = ((arr < lo) if lo_inc else (arr <= lo)) | ((arr > hi) if hi_inc else (arr >= hi))
        if np.any(bad):
            raise ValueError(f"{function_name}: track.{name}={_first_bad(arr, bad):g} {unit} is outside the allowed range "
                             f"{interval(lo, lo_inc, hi, hi_inc)} {unit}")
    if "rail_seat" in values and "sleeper_length" in values and np.any(np.abs(values["rail_seat"]) > 0.5 * values["sleeper_length"]):
        raise ValueError(f"{function_name}: track.rail_seat lies outside the sleeper: |rail_seat| <= sleeper_length/2")


def check_vehicle(function_name: str, vehicle, name: str = "vehicle") -> None:
    from .vehicles import Train, Vehicle

    if not isinstance(vehicle, (Vehicle, Train)):
        raise TypeError(f"{function_name}: {name} must be a railvib_jax.vehicles model or Train, got {type(vehicle).__name__}")
    reject_low_precision(function_name, **{name: vehicle})


def check_roughness(function_name: str, spectrum) -> None:
    from .roughness import RoughnessSpectrum

    if not isinstance(spectrum, RoughnessSpectrum):
        raise TypeError(f"{function_name}: roughness must be a railvib_jax.roughness spectrum, got {type(spectrum).__name__}")
    reject_low_precision(function_name, roughness=spectrum)


def check_positions(function_name: str, **positions) -> None:
    """Positions [m] (and other real inputs given with their unit as ``name=(value, unit)``)."""
    for name, value in positions.items():
        value, unit = value if isinstance(value, tuple) else (value, "m")
        reject_low_precision(function_name, **{name: value})
        real(function_name, name, value, unit)


def max_frequency(track):
    """Top of the validated frequency range [Hz]: the rail wavenumber ``|k| l = K_X_MAX`` (12).

    ``(K_X_MAX / l)^2 sqrt(E I / m) / (2 pi)`` for the Euler rail; for the Timoshenko rail the
    frequency of its flexural wave of wavenumber ``K_X_MAX / l`` (lower: shear makes that wave
    shorter at a given frequency; docs/theory.md T23).  A float64 JAX array (traceable,
    differentiable).
    """
    from .tracks import Track

    if not isinstance(track, Track):
        raise TypeError(f"max_frequency: track must be a railvib_jax.Track, got {type(track).__name__}")
    if track.rail_model != "euler":
        from ._rail import flexural_frequency

        return flexural_frequency(track, K_X_MAX / track.sleeper_spacing) / (2.0 * jnp.pi)
    return (K_X_MAX / track.sleeper_spacing) ** 2 * jnp.sqrt(track.rail_bending_stiffness / track.rail_mass_per_length) / (2.0 * jnp.pi)


def concrete_max_frequency(track) -> float:
    """:func:`max_frequency` of a concrete, unbatched track as a Python float [Hz] (NumPy, so it
    also works while an enclosing ``jit`` traces other inputs)."""
    if track.rail_model != "euler":
        from ._rail import flexural_frequency

        concrete = jax.tree_util.tree_map(lambda v: np.float64(v), track)
        return float(flexural_frequency(concrete, K_X_MAX / float(track.sleeper_spacing), xp=np) / (2 * math.pi))
    ei = float(track.rail_youngs_modulus) * float(track.rail_second_moment)
    return float((K_X_MAX / float(track.sleeper_spacing)) ** 2 * math.sqrt(ei / float(track.rail_mass_per_length)) / (2 * math.pi))


def max_omega(track):
    """:func:`max_frequency` in rad/s."""
    return 2.0 * jnp.pi * max_frequency(track)


def _concrete_track(track) -> bool:
    return all(is_concrete(v) and np.ndim(v) == 0 for v in jax.tree_util.tree_leaves(track))


def check_frequency(function_name: str, track, omega, *, name: str = "omega", limit_hz=None) -> None:
    """``omega`` [rad/s] real, finite, ``|omega| <= 2 pi min(max_frequency(track), limit_hz)`` (eager part)."""
    reject_low_precision(function_name, **{name: omega})
    arr = real(function_name, name, omega, "rad/s")
    if arr is None or arr.size == 0 or not _concrete_track(track):
        return
    f_max = concrete_max_frequency(track)
    what = f"the validated range of this track (rail wavenumber times sleeper spacing |k| l <= {K_X_MAX:g})"
    if limit_hz is not None and limit_hz < f_max:
        f_max, what = float(limit_hz), "the vehicle's tabulated range"
    f = float(np.max(np.abs(arr))) / (2 * np.pi)
    if f > f_max:
        raise ValueError(
            f"{function_name}: {name}={2 * np.pi * f:.6g} rad/s ({f:.6g} Hz) is above {what}: "
            f"|{name}| <= {2 * np.pi * f_max:.6g} rad/s ({f_max:.6g} Hz)"
        )


_UNITS = {"speed": "m/s", "kappa": "1/m", "amplitude": "m", "wavelength": "m"}


_NO_OMEGA = object()


def check_inputs(function_name: str, track, omega=_NO_OMEGA, **positions) -> None:
    """The common eager checks: x64 on, an unbatched float64 Track, real finite positions
    (units by name: ``speed`` m/s, ``kappa`` 1/m, else m) and ``omega`` [rad/s] in range."""
    check_track(function_name, track)
    check_positions(function_name, **{k: (v, _UNITS.get(k, "m")) for k, v in positions.items()})
    if omega is not _NO_OMEGA:
        check_frequency(function_name, track, omega)


def vehicle_limit_hz(vehicle):
    """The vehicle's top frequency [Hz] as a Python float when concrete, else ``None``."""
    if vehicle is None:
        return None
    top = vehicle.max_frequency_hz()
    return float(top) if is_concrete(top) else None


def check_amplitude(function_name, amplitude, unit="m") -> None:
    """A finite real or complex number or array (not bool, str or None), float64."""
    if amplitude is None or isinstance(amplitude, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{function_name}: amplitude={amplitude!r:.60} must be a (complex) number [{unit}]")
    reject_low_precision(function_name, amplitude=amplitude)
    leaves = jax.tree_util.tree_leaves(amplitude) if isinstance(amplitude, (list, tuple)) else [amplitude]
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        return
    try:
        arr = np.asarray(amplitude)
    except Exception:  # noqa: BLE001
        raise ValueError(f"{function_name}: amplitude={amplitude!r:.60} must be a (complex) number or array [{unit}]") from None
    if arr.dtype.kind not in "iufc":
        raise ValueError(f"{function_name}: amplitude must be a (complex) number [{unit}], got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{function_name}: amplitude={arr.ravel()[np.argmax(~np.isfinite(arr.ravel()))]} {unit} must be finite")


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
    w = real(function_name, "omega0", omega0, "rad/s")
    if w is not None and np.any(w <= 0):
        raise ValueError(f"{function_name}: omega0={w.ravel()[np.argmax(w.ravel() <= 0)]:g} rad/s must be > 0 (one-sided spectra)")
    v = real(function_name, "speed", speed, "m/s")
    lo, hi = roughness.wavenumber_range()
    if w is None or v is None or w.size == 0 or not (is_concrete(lo) and is_concrete(hi)):
        return
    k = w / v
    lo, hi = float(lo), float(hi)
    if np.any(k < lo * (1 - 1e-12)) or np.any(k > hi * (1 + 1e-12)):
        raise ValueError(_wavenumber_message(function_name, lo, hi, float(k.min()), float(k.max())))


# --------------------------------------------------------------------------------------------
# traced: survive jit / vmap / grad (equinox.error_if); return the checked value
# --------------------------------------------------------------------------------------------


def traced(value, ok, message: str):
    """``value``, with a runtime check that ``ok`` holds (``equinox.error_if``).

    Use on values that may be traced: the check survives ``jit``, ``vmap`` and ``grad`` and
    raises (at run time) with ``message``.  Thread the returned value into the computation.
    """
    return eqx.error_if(jnp.asarray(value), ~jnp.asarray(ok), message)


def traced_speed(function_name, speed):
    """``speed`` [m/s], checked > 0 and finite at run time."""
    speed = jnp.asarray(speed)
    return traced(speed, jnp.all(jnp.isfinite(speed) & (speed > 0)), f"{function_name}: speed must be finite and > 0 m/s")


def traced_finite(function_name, name, value, unit):
    """``value``, checked finite at run time (complex allowed)."""
    value = jnp.asarray(value)
    return traced(value, jnp.all(jnp.isfinite(value)), f"{function_name}: {name} must be finite [{unit}]")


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
        what += (f" with its n_max sleeper-passing harmonics (|{name}| + 2 pi n_max speed / sleeper_spacing): lower the speed, "
                 "n_max or the frequency")
    ok = jnp.all(reach <= max_omega(track))  # False for NaN
    if vehicle is not None:
        limit = vehicle.max_frequency_hz()
        if not (isinstance(limit, float) and limit == math.inf):
            ok &= jnp.all(jnp.abs(omega) <= 2.0 * jnp.pi * limit)
            what += " or the vehicle's tabulated range"
    return traced(omega, ok, f"{function_name}: {name} is not finite or is above {what}")


def traced_roughness_range(function_name, roughness, omega0, speed):
    """``omega0`` [rad/s], checked at run time: > 0 and ``omega0 / speed`` within the spectrum's
    wavenumber range (to 1e-12 relative)."""
    omega0 = jnp.asarray(omega0)
    lo, hi = roughness.wavenumber_range()
    k = omega0 / speed
    ok = jnp.all((omega0 > 0) & (k >= lo * (1 - 1e-12)) & (k <= hi * (1 + 1e-12)))
    message = f"{function_name}: omega0 must be > 0 and omega0 / speed within the roughness spectrum's wavenumber_range()"
    return traced(omega0, ok, message)


def _track_rules():
    from .tracks import _RULES

    return _RULES


def _order_key(x):
    """An int64 that orders float64 values as the reals do, exactly, with -0.0 equal to 0.0:
    comparisons of keys are integer comparisons, so they hold for subnormal values too (XLA's
    CPU code may treat a subnormal float as zero in a float comparison: ``jax.jit(lambda x: x <
    0.0)(-5e-324)`` is False there).  NaN gets some key: test finiteness separately.  Works
    on NumPy values (the bounds, at trace time) and on traced ones alike."""
    xp = jnp if isinstance(x, jax.Array) else np
    bits = xp.asarray(x, dtype=xp.float64).view(xp.int64) if xp is np else jax.lax.bitcast_convert_type(x, jnp.int64)
    key = bits ^ ((bits >> 63) & np.int64(0x7FFFFFFFFFFFFFFF))  # negative floats: reversed, below every positive one
    return xp.where(bits == np.iinfo(np.int64).min, np.int64(0), key)  # -0.0 -> the key of +0.0


def traced_track(function_name: str, track):
    """``track``, its float fields checked against their allowed ranges (``railvib_jax.Track``).

    Traced fields (``jit``, ``vmap``, ``grad``) are checked at run time with one
    ``equinox.branched_error_if`` whose message names the first field out of range; a track of
    concrete fields is returned as it is (:func:`check_track` checks those eagerly).  Thread the
    returned track into the computation.

    The comparisons with the bounds are on :func:`_order_key` (exact integer comparisons), so
    a subnormal value just outside a bound of 0 (``-5e-324`` for a mass) is refused under
    every transformation, as eagerly; all fields' values are compared at once (one small vector
    program instead of one per field).
    """
    check = track_check(function_name, track)
    if check is None:
        return track  # checked by check_track
    arrays = [leaf for leaf in jax.tree_util.tree_leaves(track) if isinstance(leaf, jax.Array)]
    checked = eqx.branched_error_if(arrays, *check)
    it = iter(checked)
    return jax.tree_util.tree_map(lambda leaf: next(it) if isinstance(leaf, jax.Array) else leaf, track)


def traced_with_track(function_name: str, track, value, ok, message: str):
    """``value`` carrying the run-time check of ``track``'s traced fields (as
    :func:`traced_track`, same messages) instead of the track's leaves, and that ``ok`` holds
    (``message`` if not; the track's message first).

    For a kernel whose every result depends on ``value`` (thread the returned value in).  A
    check on the track's leaves makes each leaf depend on every field's flag: under ``vmap``
    over designs the fields that are the same for all of them become batched like the rest,
    and the optimiser step compiled 51 more kernels (about 1 s of its 6 s).  Only ``ok`` is
    checked if every field is concrete (those are checked eagerly by :func:`check_track`)."""
    value = jnp.asarray(value)
    check = track_check(function_name, track)
    if check is None:
        return traced(value, ok, message)
    bad, index, messages = check
    fail = ~jnp.asarray(ok)
    # Under vmap equinox reports the largest index of the batch: 0 where nothing fails, so a
    # failing element's message wins.
    index = jnp.where(bad, index, jnp.where(fail, len(messages), 0))
    return eqx.branched_error_if(value, bad | fail, index, messages + (message,))


def track_check(function_name: str, track):
    """``(bad, index, messages)`` of ``track``'s traced fields for ``equinox.branched_error_if``
    (``bad`` a boolean, ``index`` the first field out of range), or None if every field is
    concrete."""
    rules = _track_rules()
    leaves = {name: getattr(track, name) for name in rules}
    if all(is_concrete(v) for v in leaves.values()):
        return None
    messages = [f"{function_name}: track.{name} is not finite or outside its allowed range {interval(lo, lo_inc, hi, hi_inc)} {unit}"
                for name, (unit, lo, lo_inc, hi, hi_inc) in rules.items()]
    messages.append(f"{function_name}: track.rail_seat lies outside the sleeper: |rail_seat| <= sleeper_length/2")
    # Every field's values in one vector, each against its own bounds; then one flag per field.
    values = [jnp.ravel(jnp.asarray(v, dtype=jnp.float64)) for v in leaves.values()]
    sizes = [v.size for v in values]
    v = jnp.concatenate(values)
    _, lo, lo_inc, hi, hi_inc = (np.repeat(np.array(c), sizes) for c in zip(*rules.values()))
    key, lo_key, hi_key = _order_key(v), _order_key(lo), _order_key(hi)
    bad = ~jnp.isfinite(v) | jnp.where(lo_inc, key < lo_key, key <= lo_key) | jnp.where(hi_inc, key > hi_key, key >= hi_key)
    if any(n != 1 for n in sizes):  # a field with an array value (not one track): any of its values
        bad = jax.ops.segment_max(bad.astype(jnp.int32), np.repeat(np.arange(len(sizes)), sizes), num_segments=len(sizes)) > 0
    seat = _order_key(jnp.abs(jnp.asarray(track.rail_seat, dtype=jnp.float64)))
    outside = jnp.any(seat > _order_key(0.5 * jnp.asarray(track.sleeper_length, dtype=jnp.float64)))
    bad = jnp.concatenate([bad, outside[None]])
    return jnp.any(bad), jnp.argmax(bad), tuple(messages)


_OVERFLOW = ("the result is not finite (NaN or inf): the inputs are beyond what the model can represent in float64 "
             "(a track field, load or frequency many orders of magnitude from any real track)")


def finite_output(function_name: str, out):
    """``out`` (any pytree), its floating and complex leaves checked finite: at once when they are
    concrete (``ValueError``), at run time when traced (``equinox.error_if``).  The last line of
    defence of every public function: no NaN or infinity reaches a user silently."""
    leaves, treedef = jax.tree_util.tree_flatten(out)
    picked = [i for i, leaf in enumerate(leaves) if hasattr(leaf, "dtype") and jnp.issubdtype(leaf.dtype, jnp.inexact)]
    if not picked:
        return out
    if all(is_concrete(leaves[i]) for i in picked):
        if not all(np.all(np.isfinite(np.asarray(leaves[i]))) for i in picked):
            raise ValueError(f"{function_name}: {_OVERFLOW}")
        return out
    arrays = [leaves[i] for i in picked]
    ok = jnp.all(jnp.stack([jnp.all(jnp.isfinite(a)) for a in arrays]))
    checked = eqx.error_if(arrays, ~ok, f"{function_name}: {_OVERFLOW}")
    for i, a in zip(picked, checked):
        leaves[i] = a
    return jax.tree_util.tree_unflatten(treedef, leaves)


def checked_output(fn):
    """``fn`` with :func:`finite_output` applied to its result (the public functions of the package)."""
    import functools

    name = fn.__name__

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        return finite_output(name, fn(*args, **kwargs))

    return wrapper


# --------------------------------------------------------------------------------------------
# traced, with the eager message: the offending value travels in equinox's message index
# --------------------------------------------------------------------------------------------
#
# ``equinox.branched_error_if`` raises ``msgs[index]`` for a run-time int64 ``index``.  The
# index below is the bit pattern of the offending float64 value (order-preserving, so that under
# ``vmap``, where equinox takes the largest index of the batch, it is a bad element's value) and
# ``msgs`` a small object that writes the message for that value when one is raised: a traced
# check says what the eager one says, value included, at the cost of one comparison per
# element, a reduction and one ``lax.cond`` per rule (no host callback unless it fails).

_SIGN_MASK = np.int64(0x7FFFFFFFFFFFFFFF)
_NO_VALUE = np.iinfo(np.int64).min  # the index of a good element: below every value's key
_INF_BITS = np.float64(np.inf).view(np.int64)  # larger magnitude bits: NaN
_NAN_BITS = np.float64(np.nan).view(np.int64)


def is_traced(value) -> bool:
    """True if ``value`` or any leaf of it (a list or tuple of numbers) is a JAX tracer."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(value))


def _value_key(x):
    """int64 keys of float64 ``x`` (traced) in the order of the values, every value its own key
    (-0.0 below 0.0; unlike :func:`_order_key`, which is for comparisons).  NaN is made the
    one positive quiet NaN first, so that no key is :data:`_NO_VALUE`."""
    bits = jax.lax.bitcast_convert_type(x, jnp.int64)  # integers from here: no float operation flushes a subnormal
    bits = jnp.where((bits & _SIGN_MASK) > _INF_BITS, _NAN_BITS, bits)
    return bits ^ ((bits >> 63) & _SIGN_MASK)


def _key_value(key) -> float:
    """The float64 value of a :func:`_value_key` key (a Python or NumPy int)."""
    key = np.int64(key)
    return float(np.array(key ^ ((key >> np.int64(63)) & _SIGN_MASK), dtype=np.int64).view(np.float64))


@dataclasses.dataclass(frozen=True)
class _ValueMessages:
    """``msgs`` of ``equinox.branched_error_if``: entry ``i`` is ``describe(value, *args)`` for the
    value whose :func:`_value_key` is ``i``.  Hashable and equal for equal rules (equinox jits
    its check with ``msgs`` static), so ``describe`` is a module-level function."""

    describe: Callable[..., str]
    args: tuple

    def __getitem__(self, index) -> str:
        return self.describe(_Reported(_key_value(index)), *self.args)


class _Reported(float):
    """A value named in a run-time message: formats a subnormal exactly.  The message is
    written on an XLA thread, whose floating-point unit treats subnormals as zero (so
    ``f"{5e-324:g}"`` there is ``0``); the decimal module computes with integers."""

    def __format__(self, spec):
        bits = int(np.float64(self).view(np.int64))  # a copy of the bits: no float operation
        mantissa = bits & ((1 << 52) - 1)
        if (bits >> 52) & 0x7FF or not mantissa or not spec.endswith("g"):  # not subnormal ("g" is what messages use)
            return float.__format__(self, spec)
        context = decimal.Context(prec=800)  # 2^-1074 has 751 significant digits: exact
        exact = context.multiply(-mantissa if bits < 0 else mantissa, context.power(2, -1074))
        text = format(exact, (spec[:-1] or ".6") + "g")
        return re.sub(r"\.?0+(?=e)", "", text)  # as float's "g": no trailing zeros


def range_message(value, function_name, name, unit, lo, lo_inclusive, hi, hi_inclusive) -> str:
    """The message of :func:`real` and :func:`in_range` for one bad ``value``: ``must be
    finite`` or ``is outside the allowed range``.  :func:`traced_in_range` writes the same."""
    if not math.isfinite(value):
        return f"{function_name}: {name}={value:g} {unit} must be finite"
    return (f"{function_name}: {name}={value:g} {unit} is outside the allowed range "
            f"{interval(lo, lo_inclusive, hi, hi_inclusive)} {unit}")


@jax.custom_jvp
def _with_gate(value, gate):
    """``value``, whose derivative is ``gate`` (exactly 1.0) times the tangent: ``jax.grad``
    then needs ``gate``, so the check that computes it runs even where it needs no ``value``."""
    del gate
    return value


@_with_gate.defjvp
def _with_gate_jvp(primals, tangents):
    value, gate = primals
    return value, tangents[0] * gate


def traced_rule(function_name: str, value, bad, reported, describe: Callable[..., str], *args):
    """``value``, checked at run time: if any element of ``bad`` holds, raise the message
    ``describe(v, function_name, *args)``, ``v`` the element of ``reported`` (``bad``'s shape,
    float64) at the first bad one (under ``vmap``, the largest such element of the batch).

    One ``equinox.branched_error_if`` on ``value`` (as float64; passed through bit for bit) and
    on a gate of exactly 1.0 that the derivative of the result is multiplied by: so the check
    also runs under ``jax.grad`` where the result is linear in ``value`` (a static load, a
    roughness level): ``grad`` needs no primal value there, and a check threaded through
    ``value`` alone would be dropped with it.  Thread the returned value into the computation.
    """
    require_x64(function_name)
    value = jnp.asarray(value, dtype=jnp.float64)
    bad = jnp.ravel(jnp.asarray(bad))
    if bad.size == 0:
        return value
    reported = jnp.ravel(jnp.asarray(reported, dtype=jnp.float64))
    failed = jnp.any(bad)
    index = jnp.where(failed, _value_key(reported[jnp.argmax(bad)]), _NO_VALUE)
    value, gate = eqx.branched_error_if((value, jnp.ones((), dtype=jnp.float64)), failed, index,
                                        _ValueMessages(describe, (function_name, *args)))
    return _with_gate(value, gate)


def _outside(value, lo, lo_inclusive, hi, hi_inclusive):
    """Element-wise "not finite or outside the interval", exact (:func:`_order_key`)."""
    key, lo_key, hi_key = _order_key(value), _order_key(np.float64(lo)), _order_key(np.float64(hi))
    below = (key < lo_key) if lo_inclusive else (key <= lo_key)
    above = (key > hi_key) if hi_inclusive else (key >= hi_key)
    return ~jnp.isfinite(value) | below | above


def traced_in_range(function_name, name, value, unit, lo, hi, *, lo_inclusive=True, hi_inclusive=True):
    """``value`` (traced; float64), every element checked finite and in the interval at run time,
    with :func:`in_range`'s message naming the first bad element's value (:func:`traced_rule`)."""
    value = jnp.asarray(value, dtype=jnp.float64)
    bad = _outside(value, lo, lo_inclusive, hi, hi_inclusive)
    return traced_rule(function_name, value, bad, value, range_message, name, unit, lo, lo_inclusive, hi, hi_inclusive)


def checked_in_range(function_name, name, value, unit, lo, hi, *, lo_inclusive=True, hi_inclusive=True):
    """``value`` in the interval: checked now if concrete (:func:`in_range`; returned as it is),
    at run time if traced (:func:`traced_in_range`; returned carrying the check): the same
    message either way."""
    if is_traced(value):
        real(function_name, name, value, unit)  # the dtype of a tracer: real, not bool or complex
        return traced_in_range(function_name, name, value, unit, lo, hi, lo_inclusive=lo_inclusive, hi_inclusive=hi_inclusive)
    in_range(function_name, name, value, unit, lo, hi, lo_inclusive=lo_inclusive, hi_inclusive=hi_inclusive)
    return value


def checked_positive(function_name, name, value, unit, *, allow_zero=False):
    """``value > 0`` (``>= 0`` with ``allow_zero``) and finite, as :func:`checked_in_range`."""
    return checked_in_range(function_name, name, value, unit, 0.0, math.inf, lo_inclusive=allow_zero, hi_inclusive=False)

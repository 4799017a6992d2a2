"""Generic input rules: one module of validators that know no physics object.

Two tiers (docs/theory.md, "Conventions"):

* **Eager** rules (:func:`real`, :func:`in_range`, :func:`integer`, ...) run in Python before any
  tracing, on whatever is concrete: a ``ValueError`` naming the function, the parameter, its
  value, its unit and the allowed range.
* **Traced** rules survive ``jax.jit``, ``jax.vmap`` and ``jax.grad``: :func:`traced` wraps
  ``equinox.error_if``, so a value known only inside a transformation still stops the program
  with the same rule.  :func:`traced_rule` (and :func:`traced_in_range`,
  :func:`checked_in_range` built on it) also names the offending value in the eager message's
  words, and runs under ``grad`` even where the result is linear in the value.
  :func:`checked_rule` applies one rule (a predicate and the text it refuses with) to concrete
  and traced values alike: an object's rule is written once.

:func:`public` wraps every public function: its result is refused if not finite.  The rules of
the objects (a track's fields, vehicles, roughness, a track's validated frequency range) are in
railvib_jax.tracks and railvib_jax._inputs.  Every rule takes ``function_name`` first so that
messages say where they come from.
"""

from __future__ import annotations

import dataclasses
import decimal
import functools
import math
import re
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._precision import is_concrete, reject_low_precision, require_x64

__all__ = [
    "InputError",
    "interval",
    "real",
    "positive",
    "in_range",
    "integer",
    "one_of",
    "boolean",
    "scalar",
    "check_amplitude",
    "traced",
    "traced_speed",
    "traced_finite",
    "is_traced",
    "range_message",
    "traced_rule",
    "traced_in_range",
    "checked_in_range",
    "checked_positive",
    "checked_rule",
    "finite_output",
    "public",
    "require_x64",
    "reject_low_precision",
]


# --------------------------------------------------------------------------------------------
# eager: Python, concrete values only
# --------------------------------------------------------------------------------------------


class InputError(ValueError):
    """A refused argument: a ``ValueError`` that also carries ``function``, ``parameter`` (the
    argument's name) and ``detail`` (the message after the name), so that a caller with names of
    its own (the command line's flags) can report it under them."""

    def __init__(self, function: str, parameter: str, detail: str, *, separator: str = ": "):
        self.function, self.parameter, self.detail = function, parameter, detail
        super().__init__(f"{function}: {parameter}{separator}{detail}")


def interval(lo, lo_inclusive, hi, hi_inclusive) -> str:
    """``[lo, hi)`` and the like, with ``inf`` spelled out."""
    fmt = lambda v: "inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:g}"  # noqa: E731
    return f"{'[' if lo_inclusive else '('}{fmt(lo)}, {fmt(hi)}{']' if hi_inclusive else ')'}"


def _first_bad(arr, bad):
    return arr.ravel()[int(np.argmax(np.ravel(bad)))]


def _number_array(function_name, name, value, unit, complex_ok: bool):
    """``value`` as a finite NumPy array of numbers when concrete (else ``None``, its dtype
    checked): the one rule behind :func:`real` and :func:`check_amplitude`."""
    what = "a (complex) number" if complex_ok else "a real number"
    kinds = "iufc" if complex_ok else "iuf"
    if value is None or isinstance(value, (bool, np.bool_, str, bytes)):
        raise InputError(function_name, name, f"{value!r:.60} must be {what} [{unit}]", separator="=")
    leaves = jax.tree_util.tree_leaves(value) if isinstance(value, (list, tuple)) else [value]
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        try:
            dtype = jnp.result_type(*leaves)
        except (TypeError, ValueError):
            raise InputError(function_name, name, f"must be {what} or array [{unit}]", separator=" ") from None
        if np.dtype(dtype).kind not in kinds:
            raise InputError(function_name, name, f"must be {what} [{unit}], got dtype {dtype}", separator=" ")
        return None
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - ragged lists, objects that are no numbers
        raise InputError(
            function_name, name, f"{value!r:.60} must be {what} or array [{unit}]", separator="="
        ) from None
    if arr.dtype.kind not in kinds:
        kind = "complex" if arr.dtype.kind == "c" else "bool" if arr.dtype.kind == "b" else f"dtype {arr.dtype}"
        raise InputError(function_name, name, f"must be {what} [{unit}], got {kind} ({value!r:.60})", separator=" ")
    finite = np.isfinite(arr)
    if not np.all(finite):
        raise InputError(function_name, name, f"{_first_bad(arr, ~finite):g} {unit} must be finite", separator="=")
    return arr


def real(function_name: str, name: str, value, unit: str):
    """A real number or array (not bool, None, str, complex or other objects), finite where
    concrete.  Lists and tuples of numbers count as arrays.

    Returns the value as a float64 NumPy array when concrete, else ``None``.
    """
    arr = _number_array(function_name, name, value, unit, complex_ok=False)
    return None if arr is None else arr.astype(np.float64)


def in_range(function_name, name, value, unit, lo, hi, *, lo_inclusive=True, hi_inclusive=True):
    """Every element of a real ``value`` in the interval (eager; nothing for traced values)."""
    arr = real(function_name, name, value, unit)
    if arr is None:
        return
    bad = (arr < lo) if lo_inclusive else (arr <= lo)
    bad |= (arr > hi) if hi_inclusive else (arr >= hi)
    if np.any(bad):
        raise InputError(
            function_name,
            name,
            separator="=",
            detail=f"{_first_bad(arr, bad):g} {unit} is outside the allowed range "
            f"{interval(lo, lo_inclusive, hi, hi_inclusive)} {unit}",
        )


def positive(function_name, name, value, unit, *, allow_zero=False):
    """``value > 0`` (``>= 0`` with ``allow_zero``) and finite, element-wise."""
    in_range(function_name, name, value, unit, 0.0, math.inf, lo_inclusive=allow_zero, hi_inclusive=False)


def integer(function_name, name, value, lo, hi=None) -> int:
    """A Python/NumPy integer (not bool) in ``[lo, hi]``; returns it as ``int``."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok or value < lo or (hi is not None and value > hi):
        raise InputError(
            function_name,
            name,
            separator="=",
            detail=f"{value!r} must be an integer in [{lo}, {'inf' if hi is None else hi}]",
        )
    return int(value)


def one_of(function_name, name, value, choices):
    """Return ``value`` if it is one of ``choices``, else raise an :class:`InputError` that names
    ``function_name``, the parameter ``name``, the value and the choices."""
    if value not in choices:
        raise InputError(function_name, name, f"{value!r} is not one of {', '.join(map(repr, choices))}", separator="=")
    return value


def boolean(function_name, name, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(function_name, name, f"{value!r} must be True or False", separator="=")
    return bool(value)


def scalar(function_name, name, value):
    """``value`` must be 0-d (batch with ``jax.vmap``)."""
    if np.ndim(value) != 0:
        raise InputError(
            function_name,
            name,
            separator=" ",
            detail=f"must be a scalar, got shape {np.shape(value)}; use jax.vmap for several",
        )


def check_amplitude(function_name, amplitude, unit="m") -> None:
    """A finite real or complex number or array (not bool, str or None), float64."""
    reject_low_precision(function_name, amplitude=amplitude)
    _number_array(function_name, "amplitude", amplitude, unit, complex_ok=True)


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
    return traced(
        speed, jnp.all(jnp.isfinite(speed) & (speed > 0)), f"{function_name}: speed must be finite and > 0 m/s"
    )


def traced_finite(function_name, name, value, unit):
    """``value``, checked finite at run time (complex allowed)."""
    value = jnp.asarray(value)
    return traced(value, jnp.all(jnp.isfinite(value)), f"{function_name}: {name} must be finite [{unit}]")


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


_OVERFLOW = (
    "the result is not finite (NaN or inf): the inputs are beyond what the model can represent in float64 "
    "(a track field, load or frequency many orders of magnitude from any real track)"
)


def finite_output(function_name: str, out):
    """``out`` (any pytree), its floating and complex leaves checked finite: at once when they are
    concrete (``ValueError``; the reduction runs where the arrays live and one flag comes to the
    host), at run time when traced (``equinox.error_if``).  The last line of defence of every
    public function: no NaN or infinity reaches a user silently."""
    leaves, treedef = jax.tree_util.tree_flatten(out)
    picked = [i for i, leaf in enumerate(leaves) if hasattr(leaf, "dtype") and jnp.issubdtype(leaf.dtype, jnp.inexact)]
    if not picked:
        return out
    arrays = [leaves[i] for i in picked]
    if all(is_concrete(a) for a in arrays):
        flags = [jnp.isfinite(a).all() if isinstance(a, jax.Array) else np.isfinite(a).all() for a in arrays]
        if not all(bool(f) for f in flags):
            raise ValueError(f"{function_name}: {_OVERFLOW}")
        return out
    ok = jnp.all(jnp.stack([jnp.all(jnp.isfinite(a)) for a in arrays]))
    checked = eqx.error_if(arrays, ~ok, f"{function_name}: {_OVERFLOW}")
    for i, a in zip(picked, checked):
        leaves[i] = a
    return jax.tree_util.tree_unflatten(treedef, leaves)


def public(fn):
    """The decorator of every public computing function: ``fn`` with :func:`finite_output`
    applied to its result, under ``fn``'s name."""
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
    return (
        f"{function_name}: {name}={value:g} {unit} is outside the allowed range "
        f"{interval(lo, lo_inclusive, hi, hi_inclusive)} {unit}"
    )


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
    value, gate = eqx.branched_error_if(
        (value, jnp.ones((), dtype=jnp.float64)), failed, index, _ValueMessages(describe, (function_name, *args))
    )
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
        return traced_in_range(
            function_name, name, value, unit, lo, hi, lo_inclusive=lo_inclusive, hi_inclusive=hi_inclusive
        )
    in_range(function_name, name, value, unit, lo, hi, lo_inclusive=lo_inclusive, hi_inclusive=hi_inclusive)
    return value


def checked_positive(function_name, name, value, unit, *, allow_zero=False):
    """``value > 0`` (``>= 0`` with ``allow_zero``) and finite, as :func:`checked_in_range`."""
    return checked_in_range(
        function_name, name, value, unit, 0.0, math.inf, lo_inclusive=allow_zero, hi_inclusive=False
    )


def _rule_message(value, function_name, name, separator, detail) -> str:
    """The :class:`InputError` text of a :func:`checked_rule` for the offending ``value``."""
    return f"{function_name}: {name}{separator}{detail(value)}"


def checked_rule(function_name, name, value, bad, reported, detail: Callable[[float], str], *, separator=" "):
    """``value``, refused if any element of ``bad`` holds: one rule for concrete and traced values.

    Concrete ``bad``: :class:`InputError` ``(function_name, name, detail(v), separator)`` now, ``v``
    the element of ``reported`` at the first bad one, and ``value`` returned as it is.  Traced:
    the same message at run time (:func:`traced_rule`), and ``value`` returned carrying the check.
    Write ``bad`` with :func:`_order_key` (which takes NumPy and traced values alike) so that both
    compare exactly; ``detail`` is a module-level function (the run-time messages are hashed).
    """
    if is_traced((bad, reported)):
        return traced_rule(function_name, value, bad, reported, _rule_message, name, separator, detail)
    bad = np.ravel(np.asarray(bad))
    if np.any(bad):
        offending = _Reported(float(np.ravel(np.asarray(reported, dtype=np.float64))[np.argmax(bad)]))
        raise InputError(function_name, name, detail(offending), separator=separator)
    return value

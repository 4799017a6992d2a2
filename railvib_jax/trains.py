"""Trains: several wheels rolling together at one speed, coupled through the rail
(docs/theory.md section 10).

A :class:`Train` holds its wheels (any :class:`railvib_jax.vehicles.Vehicle`) and their
distances behind the leading wheel; :func:`single`, :func:`bogie`, :func:`coach` and
:func:`train` build the usual arrangements of identical wheels.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax.numpy as jnp
import numpy as np

from . import _checks
from ._precision import is_concrete
from ._pytree import register_bypassing_init
from .vehicles import Vehicle

__all__ = ["Train", "single", "bogie", "coach", "train", "AXLE_SPACING", "BOGIE_SPACING", "COACH_LENGTH"]

#: Default axle spacing of a bogie [m], distance between the bogie centres of a coach [m] and
#: coach length over couplers [m]: a typical passenger coach.
AXLE_SPACING = 2.5
BOGIE_SPACING = 17.5
COACH_LENGTH = 24.5

_TRAIN = "trains.Train"
_POSITIONS_DETAIL = "must start at 0 m (the leading wheel) and increase strictly [m]"
_POSITIONS_RULE = f"positions {_POSITIONS_DETAIL}"


@dataclasses.dataclass(frozen=True)
class Train:
    """Several wheels rolling together at one speed, coupled through the rail.

    Wheel ``i`` is at ``x = v t - positions[i]``: ``positions`` [m] are distances behind the
    leading wheel (``positions[0] = 0``, increasing), a pytree leaf, so ``jax.grad`` with
    respect to an axle spacing works.  Each wheel is any :class:`railvib_jax.vehicles.Vehicle`
    with its own static load and dynamic stiffness.  A one-wheel train gives the one-wheel
    answers (with a leading wheel axis of length 1 on the results).

    Attributes:
        wheels: tuple of :class:`railvib_jax.vehicles.Vehicle`, leading wheel first.
        positions: (W,) distances behind the leading wheel [m].
    """

    wheels: tuple
    positions: Any

    def __post_init__(self):
        wheels = tuple(self.wheels)
        object.__setattr__(self, "wheels", wheels)
        if not wheels or not all(isinstance(w, Vehicle) for w in wheels):
            raise _checks.InputError(
                _TRAIN, "wheels", "must be a non-empty sequence of railvib_jax.vehicles wheel models", separator=" "
            )
        # Shapes are static: checked at trace time too.  Values: now, or at run time if traced.
        p = _checks.real(_TRAIN, "positions", self.positions, "m")  # None if traced (its dtype checked)
        if p is None:
            p = _checks.traced_in_range(
                _TRAIN, "positions", self.positions, "m", -math.inf, math.inf, lo_inclusive=False, hi_inclusive=False
            )
        if np.shape(p) != (len(wheels),):
            raise _checks.InputError(
                _TRAIN, "positions", _positions_shape_detail(np.shape(p), len(wheels)), separator=" "
            )
        key = _checks._order_key
        p = _checks.checked_rule(
            _TRAIN, "positions", p, key(p[:1]) != key(0.0), p[:1], _first_position_detail, separator="[0]="
        )
        p = _checks.checked_rule(_TRAIN, "positions", p, key(p[1:]) <= key(p[:-1]), p[1:], _position_order_detail)
        object.__setattr__(self, "positions", p)

    @property
    def n_wheels(self) -> int:
        return len(self.wheels)

    @property
    def static_load(self):
        """(W,) static loads [N]."""
        return jnp.stack([jnp.asarray(w.static_load, dtype=jnp.float64) for w in self.wheels])

    @property
    def total_static_load(self):
        """Sum of the static loads [N]."""
        return jnp.sum(self.static_load)

    def dynamic_stiffness(self, omega):
        """(W,) contact-point dynamic stiffnesses ``1/alpha_veh`` [N/m] at ``omega`` [rad/s] (scalar)."""
        return jnp.stack([w.dynamic_stiffness(omega) + 0j for w in self.wheels])

    @property
    def contact_compliance(self):
        """(W,) ``1/k_H`` [m/N] (0 for a rigid contact)."""
        return jnp.stack([jnp.asarray(w.contact_compliance, dtype=jnp.float64) for w in self.wheels])

    def max_frequency_hz(self):
        """The lowest of the wheels' :meth:`railvib_jax.vehicles.Vehicle.max_frequency_hz` [Hz]."""
        values = [w.max_frequency_hz() for w in self.wheels]
        if all(isinstance(v, float) for v in values):
            return min(values)
        return functools.reduce(jnp.minimum, [jnp.asarray(v) for v in values])


register_bypassing_init(Train, ["wheels", "positions"], [])


# The text of each train rule after "function: parameter" (railvib_jax.InputError's ``detail``),
# from the offending value: the same eagerly and at run time (railvib_jax._checks.checked_rule).


def _positions_shape_detail(shape, n_wheels):
    if len(shape) == 1:
        return (
            f"has {shape[0]} distances [m] but there are {n_wheels} wheels: "
            "give one position per wheel (positions and wheels of the same length)"
        )
    return f"must be a 1-d array of {n_wheels} distances [m] (one per wheel), got shape {shape}"


def _first_position_detail(value):  # after "positions[0]="
    return f"{value:g} m, but {_POSITIONS_RULE}"


def _position_order_detail(value):  # after "positions "
    return f"{_POSITIONS_DETAIL}: positions={value:g} m does not exceed the position before it"


def _axle_order_detail(value):  # after "axle_spacing="
    return (
        f"{value:g} m must be less than bogie_spacing "
        "(a bogie's wheelbase is shorter than the distance between the bogie centres)"
    )


def _coach_overlap_detail(value):  # after "bogie_spacing "
    return f"+ axle_spacing = {value:g} m must be less than coach_length (or the coaches overlap)"


def single(wheel: Vehicle) -> Train:
    """The one-wheel train."""
    return Train((wheel,), np.zeros(1))


def bogie(wheel: Vehicle, axle_spacing=AXLE_SPACING) -> Train:
    """Two identical wheels ``axle_spacing`` [m] apart (one rail of one bogie); a traced spacing
    (``jax.grad``, ``jax.jit``) is checked at run time with the eager message."""
    a = _checks.checked_positive("trains.bogie", "axle_spacing", axle_spacing, "m")
    xp = np if is_concrete(a) else jnp
    return Train((wheel, wheel), xp.stack([xp.zeros(()), xp.asarray(a, dtype=xp.float64)]))


def coach(wheel: Vehicle, axle_spacing=AXLE_SPACING, bogie_spacing=BOGIE_SPACING) -> Train:
    """Four identical wheels: two bogies of wheelbase ``axle_spacing`` [m] whose centres are
    ``bogie_spacing`` [m] apart (positions 0, a, s, s + a)."""
    return train(wheel, 1, axle_spacing=axle_spacing, bogie_spacing=bogie_spacing, coach_length=COACH_LENGTH)


def train(
    wheel: Vehicle,
    n_coaches: int = 2,
    *,
    axle_spacing=AXLE_SPACING,
    bogie_spacing=BOGIE_SPACING,
    coach_length=COACH_LENGTH,
) -> Train:
    """``n_coaches`` identical coaches coupled ``coach_length`` [m] apart (4 n_coaches wheels).

    Traced spacings (``jax.grad``, ``jax.jit``) are checked at run time with the eager messages."""
    name = "trains.train"
    if not isinstance(n_coaches, int) or isinstance(n_coaches, bool) or not 1 <= n_coaches <= 64:
        raise _checks.InputError(name, "n_coaches", f"{n_coaches!r} must be an integer in [1, 64]", separator="=")
    a, s, c = (
        _checks.checked_positive(name, n, v, "m")
        for n, v in (("axle_spacing", axle_spacing), ("bogie_spacing", bogie_spacing), ("coach_length", coach_length))
    )
    key = _checks._order_key
    a = _checks.checked_rule(name, "axle_spacing", a, key(a) >= key(s), a, _axle_order_detail, separator="=")
    if n_coaches > 1:
        c = _checks.checked_rule(name, "bogie_spacing", c, key(s + a) >= key(c), s + a, _coach_overlap_detail)
    xp = np if all(is_concrete(v) for v in (a, s, c)) else jnp
    a, s, c = (xp.asarray(v, dtype=xp.float64) for v in (a, s, c))
    one = xp.stack([xp.zeros(()), a, s, s + a])
    positions = (xp.arange(n_coaches)[:, None] * c + one[None, :]).ravel()
    return Train((wheel,) * (4 * n_coaches), positions)

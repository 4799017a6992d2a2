"""Vehicle models: static load and dynamic receptance at the wheel/rail contact point.

Each vehicle is an immutable pytree with

* ``static_load`` ``P = M_veh g`` [N], the weight felt by the track (Nordborg 2.2.1: the
  static load is separate from the dynamics);
* ``dynamic_stiffness(omega)`` = ``1/alpha_veh(omega)`` [N/m], the contact-point dynamic
  stiffness including the contact spring, written so that it is finite (zero) at
  ``omega = 0``;
* ``contact_compliance`` = ``1/k_H`` [m/N] (0 for a rigid contact), so that the wheel
  displacement is ``y_w = y_r + F / k_H`` for a contact force ``F`` on the rail.

Conventions: exp(-i w t), y upwards, receptance = displacement / force on the body
(a free mass has ``alpha = -1/(M w^2)``).
"""

from __future__ import annotations

import abc
import functools
import csv
import dataclasses
import math
import pathlib
from typing import Any

import jax.numpy as jnp
import numpy as np

from . import _checks
from ._precision import is_concrete
from ._pytree import register_bypassing_init

__all__ = [
    "Vehicle",
    "RigidWheel",
    "WheelBogie",
    "TabulatedVehicle",
    "rigid_wheel",
    "wheel_with_bogie",
    "tabulated",
    "from_csv",
    "hertz_contact_stiffness",
    "seed_wheel",
    "light_traffic_wheel",
    "GRAVITY",
    "Train",
    "single",
    "bogie",
    "coach",
    "train",
    "AXLE_SPACING",
    "BOGIE_SPACING",
    "COACH_LENGTH",
]

#: Standard gravity [m/s^2] (CGPM 1901), for converting masses to static loads.
GRAVITY = 9.80665


def _check_fields(obj, fields):
    """Each ``(field, unit, allow_zero)`` of ``obj`` finite and > 0 (>= 0): checked now if
    concrete, at run time if traced (the field is replaced by its checked value; same message)."""
    for name, unit, allow_zero in fields:
        object.__setattr__(obj, name, _checks.checked_positive(_OWNER, name, getattr(obj, name), unit, allow_zero=allow_zero))


def _contact_field(obj):
    return () if obj.rigid_contact else (("contact_stiffness", "N/m", False),)


_OWNER = "vehicles"


def _series_contact(wheel_stiffness, contact_stiffness, rigid_contact):
    """Wheel dynamic stiffness in series with the contact spring (finite at w = 0)."""
    if rigid_contact:
        return wheel_stiffness
    return wheel_stiffness * contact_stiffness / (wheel_stiffness + contact_stiffness)


_register = register_bypassing_init


class Vehicle(abc.ABC):
    """What every vehicle model provides (subclass it for a model of your own).

    Subclasses are frozen dataclasses registered as pytrees with the fields ``static_load``
    [N], ``contact_stiffness`` [N/m] and the static ``rigid_contact``, and implement
    :meth:`wheel_dynamic_stiffness`.
    """

    static_load: Any
    contact_stiffness: Any
    rigid_contact: bool

    @abc.abstractmethod
    def wheel_dynamic_stiffness(self, omega):
        """``1/alpha_wheel`` [N/m] at the wheel without the contact spring; 0 at ``omega = 0``."""

    def dynamic_stiffness(self, omega):
        """``1/alpha_veh`` [N/m] at the contact point, the contact spring included (0 at w = 0)."""
        return _series_contact(self.wheel_dynamic_stiffness(omega), self.contact_stiffness, self.rigid_contact)

    @property
    def contact_compliance(self):
        """``1/k_H`` [m/N] (0 for a rigid contact)."""
        return 0.0 if self.rigid_contact else 1.0 / self.contact_stiffness

    def max_frequency_hz(self):
        """Highest frequency [Hz] at which the model is defined (``inf`` unless tabulated)."""
        return math.inf


@dataclasses.dataclass(frozen=True)
class RigidWheel(Vehicle):
    """Rigid wheel of mass ``mass`` [kg], optionally with a linearised contact spring.

    ``1/alpha_veh = -M w^2`` (rigid contact) or ``(-M w^2) k_H / (k_H - M w^2)``.
    """

    mass: Any
    static_load: Any
    contact_stiffness: Any = 1.0  # [N/m]; ignored when rigid_contact
    rigid_contact: bool = True

    def __post_init__(self):
        _check_fields(self, (("mass", "kg", False), ("static_load", "N", False), *_contact_field(self)))

    def wheel_dynamic_stiffness(self, omega):
        """``1/alpha_wheel`` [N/m] without the contact spring."""
        return -self.mass * omega**2 + 0j


_register(RigidWheel, ["mass", "static_load", "contact_stiffness"], ["rigid_contact"])


@dataclasses.dataclass(frozen=True)
class WheelBogie(Vehicle):
    """Wheel mass, primary suspension (spring and viscous damper) and a bogie mass above it.

    ``1/alpha_wheel = -w^2 [M_w + Z_1 M_b / (Z_1 - M_b w^2)]``, ``Z_1 = k_1 - i w c_1``
    (two degrees of freedom; the secondary suspension isolates the car body and is
    omitted).  Optionally in series with a contact spring.
    """

    wheel_mass: Any
    primary_stiffness: Any
    primary_damping: Any
    bogie_mass: Any
    static_load: Any
    contact_stiffness: Any = 1.0
    rigid_contact: bool = True

    def __post_init__(self):
        _check_fields(self, (("wheel_mass", "kg", False), ("primary_stiffness", "N/m", False), ("primary_damping", "N s/m", True),
                             ("bogie_mass", "kg", False), ("static_load", "N", False), *_contact_field(self)))

    def wheel_dynamic_stiffness(self, omega):
        z1 = self.primary_stiffness - 1j * omega * self.primary_damping
        return -(omega**2) * (self.wheel_mass + z1 * self.bogie_mass / (z1 - self.bogie_mass * omega**2))


_register(
    WheelBogie,
    ["wheel_mass", "primary_stiffness", "primary_damping", "bogie_mass", "static_load", "contact_stiffness"],
    ["rigid_contact"],
)


@dataclasses.dataclass(frozen=True)
class TabulatedVehicle(Vehicle):
    """A measured contact-point receptance, tabulated against frequency.

    The dynamic stiffness ``D = 1/alpha`` is interpolated with a C1 cubic Hermite spline
    (Catmull-Rom slopes, one-sided at the ends) in frequency, which is smooth and
    differentiable in ``omega`` and in the table values.  Below the first tabulated
    frequency ``f_1`` the wheel is taken as mass-like, ``D(w) = D(w_1) (w / w_1)^2``, so
    ``D(0) = 0``; above the last one the public solvers refuse to evaluate.

    Attributes:
        frequencies_hz: tabulated frequencies [Hz], strictly increasing, > 0.
        receptance_real, receptance_imag: the receptance [m/N] at those frequencies.
        static_load: [N].
    """

    frequencies_hz: Any
    receptance_real: Any
    receptance_imag: Any
    static_load: Any
    contact_stiffness: Any = 1.0
    rigid_contact: bool = True

    def __post_init__(self):
        _check_fields(self, (("static_load", "N", False), *_contact_field(self)))
        f = _checks.real(_OWNER, "frequencies_hz", self.frequencies_hz, "Hz")
        re = _checks.real(_OWNER, "receptance (real part)", self.receptance_real, "m/N")
        im = _checks.real(_OWNER, "receptance (imaginary part)", self.receptance_imag, "m/N")
        if f is not None and re is not None and im is not None:
            if f.ndim != 1 or f.size < 2 or re.shape != f.shape or im.shape != f.shape:
                raise ValueError(f"{_OWNER}: tabulated receptance: need at least 2 frequencies_hz and a receptance of the same length")
            if f[0] <= 0 or np.any(np.diff(f) <= 0):
                raise ValueError(f"{_OWNER}: tabulated receptance: frequencies_hz must be > 0 and strictly increasing, got {f[:4]}...")
            if np.any(re**2 + im**2 == 0):
                raise ValueError(f"{_OWNER}: tabulated receptance: a receptance of exactly 0 m/N cannot be inverted")

    def wheel_dynamic_stiffness(self, omega):
        f_tab = jnp.asarray(self.frequencies_hz)
        d_tab = 1.0 / (jnp.asarray(self.receptance_real) + 1j * jnp.asarray(self.receptance_imag))
        f = jnp.abs(omega) / (2 * jnp.pi)
        # Catmull-Rom slopes (one-sided at the ends).
        df = jnp.diff(f_tab)
        dd = jnp.diff(d_tab) / df
        slopes = jnp.concatenate([dd[:1], 0.5 * (dd[1:] + dd[:-1]), dd[-1:]])
        i = jnp.clip(jnp.searchsorted(f_tab, f, side="right") - 1, 0, f_tab.size - 2)
        h = df[i]
        t = (jnp.clip(f, f_tab[0], f_tab[-1]) - f_tab[i]) / h
        h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
        inside = h00 * d_tab[i] + h10 * h * slopes[i] + h01 * d_tab[i + 1] + h11 * h * slopes[i + 1]
        below = d_tab[0] * (f / f_tab[0]) ** 2
        d = jnp.where(f < f_tab[0], below, inside)
        return jnp.where(omega < 0, jnp.conj(d), d)


    def max_frequency_hz(self):
        """The last tabulated frequency [Hz]: a float for a concrete table, a JAX scalar when
        the table is traced (under jit, vmap or grad with respect to the vehicle)."""
        if is_concrete(self.frequencies_hz):
            return float(np.max(np.asarray(self.frequencies_hz)))
        return jnp.max(self.frequencies_hz)


_register(
    TabulatedVehicle,
    ["frequencies_hz", "receptance_real", "receptance_imag", "static_load", "contact_stiffness"],
    ["rigid_contact"],
)


def _contact_fields(contact_stiffness):
    if contact_stiffness is None:
        return {"contact_stiffness": 1.0, "rigid_contact": True}
    return {"contact_stiffness": contact_stiffness, "rigid_contact": False}


def rigid_wheel(mass, static_load, contact_stiffness=None) -> RigidWheel:
    """Rigid wheel: mass [kg], static load [N], contact stiffness [N/m] (``None`` = rigid contact).

    Example:
        >>> from railvib_jax import vehicles
        >>> w = vehicles.rigid_wheel(600.0, 100e3)
        >>> complex(w.dynamic_stiffness(0.0)) == 0, float(w.dynamic_stiffness(10.0).real)  # [N/m]
        (True, -60000.0)
    """
    return RigidWheel(mass=mass, static_load=static_load, **_contact_fields(contact_stiffness))


def wheel_with_bogie(
    wheel_mass, primary_stiffness, primary_damping, bogie_mass, static_load, contact_stiffness=None
) -> WheelBogie:
    """Wheel [kg] + primary suspension [N/m, N s/m] + bogie mass [kg] (per wheel), static load [N]."""
    return WheelBogie(
        wheel_mass=wheel_mass,
        primary_stiffness=primary_stiffness,
        primary_damping=primary_damping,
        bogie_mass=bogie_mass,
        static_load=static_load,
        **_contact_fields(contact_stiffness),
    )


def tabulated(frequencies_hz, receptance, static_load, contact_stiffness=None) -> TabulatedVehicle:
    """A vehicle from a table of complex contact-point receptances [m/N] at frequencies [Hz]."""
    f = _checks.real(_OWNER, "frequencies_hz", frequencies_hz, "Hz")
    if f is None:
        raise ValueError(f"{_OWNER}.tabulated: frequencies_hz must be concrete numbers [Hz] (a table, not traced)")
    if receptance is None or isinstance(receptance, (bool, str, bytes)):
        raise ValueError(f"{_OWNER}.tabulated: receptance={receptance!r:.40} must be an array of (complex) numbers [m/N]")
    try:
        rec = np.asarray(receptance)
    except Exception:  # noqa: BLE001
        raise ValueError(f"{_OWNER}.tabulated: receptance must be an array of (complex) numbers [m/N]") from None
    if rec.dtype.kind not in "iufc" or not np.all(np.isfinite(rec)):
        raise ValueError(f"{_OWNER}.tabulated: receptance must be an array of finite (complex) numbers [m/N]")
    return TabulatedVehicle(
        frequencies_hz=f,
        receptance_real=np.ascontiguousarray(rec.real, dtype=np.float64),
        receptance_imag=np.ascontiguousarray(rec.imag, dtype=np.float64),
        static_load=static_load,
        **_contact_fields(contact_stiffness),
    )


def from_csv(path, static_load, contact_stiffness=None) -> TabulatedVehicle:
    """Read a measured receptance from CSV with header
    ``frequency_hz,receptance_real_m_per_N,receptance_imag_m_per_N`` (one row per frequency)."""
    path = pathlib.Path(path)
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            need = {"frequency_hz", "receptance_real_m_per_N", "receptance_imag_m_per_N"}
            if reader.fieldnames is None or not need <= set(reader.fieldnames):
                raise ValueError(f"{path}: the CSV header must contain {', '.join(sorted(need))}")
            rows = [(float(r["frequency_hz"]), float(r["receptance_real_m_per_N"]), float(r["receptance_imag_m_per_N"])) for r in reader]
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    except (TypeError, KeyError) as exc:
        raise ValueError(f"{path}: malformed row ({exc})") from None
    if not rows:
        raise ValueError(f"{path}: no data rows")
    f, re, im = (np.array(c) for c in zip(*rows))
    return tabulated(f, re + 1j * im, static_load, contact_stiffness)


def hertz_contact_stiffness(static_load, wheel_radius=0.46, rail_head_radius=0.30, youngs_modulus=2.1e11, poisson_ratio=0.3):
    """Linearised Hertz contact stiffness ``k_H = dP/d(delta) = 3 P / (2 delta)`` [N/m].

    Hertz point contact (K. L. Johnson, *Contact Mechanics*, 1985, section 4.2) of a wheel
    of rolling radius ``R_w`` on a rail head of transverse radius ``R_r`` [m], both steel,
    in the circular-contact approximation with the equivalent radius ``R_e = sqrt(R_w R_r)``
    (Johnson section 4.2, with the ellipticity correction set to 1; within a few per cent for
    ``1/3 < R_w/R_r < 3``):

        delta = (9 P^2 / (16 E*^2 R_e))^(1/3),   E* = E / (2 (1 - nu^2)).

    Example (100 kN, 0.46 m wheel, 0.30 m rail head):
        >>> round(float(hertz_contact_stiffness(100e3)) / 1e9, 3)
        1.437
    """
    static_load, wheel_radius, rail_head_radius, youngs_modulus = (
        _checks.checked_positive(_OWNER, name, value, unit)
        for name, value, unit in (
            ("static_load", static_load, "N"),
            ("wheel_radius", wheel_radius, "m"),
            ("rail_head_radius", rail_head_radius, "m"),
            ("youngs_modulus", youngs_modulus, "Pa"),
        )
    )
    poisson_ratio = _checks.checked_in_range(_OWNER, "poisson_ratio", poisson_ratio, "-", 0.0, 0.5, hi_inclusive=False)
    e_star = youngs_modulus / (2.0 * (1.0 - poisson_ratio**2))
    r_e = jnp.sqrt(wheel_radius * rail_head_radius)
    delta = (9.0 * static_load**2 / (16.0 * e_star**2 * r_e)) ** (1.0 / 3.0)
    return 1.5 * static_load / delta


def seed_wheel(contact_stiffness=None) -> RigidWheel:
    """The seed's vehicle: a rigid 600 kg wheel under P = 100 kN (Nordborg section 3)."""
    return rigid_wheel(600.0, 100e3, contact_stiffness)


def light_traffic_wheel(contact_stiffness=None) -> RigidWheel:
    """The seed's light (local) traffic case: a rigid 600 kg wheel under P = 25 kN (Fig. 13)."""
    return rigid_wheel(600.0, 25e3, contact_stiffness)


# --- Trains: several wheels rolling together (docs/theory.md section 10) -----------------------

#: Default axle spacing of a bogie [m] and distance between the bogie centres of a coach [m]
#: (a typical passenger coach: 2.5 m wheelbase, 17.5 m bogie centres, 24.5 m over couplers).
AXLE_SPACING = 2.5
BOGIE_SPACING = 17.5
COACH_LENGTH = 24.5


@dataclasses.dataclass(frozen=True)
class Train:
    """Several wheels rolling together at one speed, coupled through the rail.

    Wheel ``i`` is at ``x = v t - positions[i]``: ``positions`` [m] are distances behind the
    leading wheel (``positions[0] = 0``, increasing), a pytree leaf, so ``jax.grad`` with
    respect to an axle spacing works.  Each wheel is any :class:`Vehicle` with its own static
    load and dynamic stiffness.  A one-wheel train gives the one-wheel answers (with a
    leading wheel axis of length 1 on the results).

    Attributes:
        wheels: tuple of :class:`Vehicle`, leading wheel first.
        positions: (W,) distances behind the leading wheel [m].
    """

    wheels: tuple
    positions: Any

    def __post_init__(self):
        wheels = tuple(self.wheels)
        object.__setattr__(self, "wheels", wheels)
        if not wheels or not all(isinstance(w, Vehicle) for w in wheels):
            raise ValueError(f"{_TRAIN}: wheels must be a non-empty sequence of railvib_jax.vehicles wheel models")
        # Shapes are static: checked at trace time too.  Values: now, or at run time if traced.
        p = _checks.real(_TRAIN, "positions", self.positions, "m")  # None if traced (its dtype checked)
        traced = p is None
        if traced:
            p = jnp.asarray(self.positions, dtype=jnp.float64)
        if np.shape(p) != (len(wheels),):
            raise ValueError(_positions_shape_message(np.shape(p), len(wheels)))
        if traced:
            p = _checks.traced_in_range(_TRAIN, "positions", p, "m", -math.inf, math.inf, lo_inclusive=False, hi_inclusive=False)
            p = _checks.traced_rule(_TRAIN, p, _checks._order_key(p[:1]) != _checks._order_key(0.0), p[:1], _first_position_message)
            p = _checks.traced_rule(_TRAIN, p, _checks._order_key(p[1:]) <= _checks._order_key(p[:-1]), p[1:], _position_order_message)
        else:
            if p[0] != 0.0:
                raise ValueError(_first_position_message(p[0], _TRAIN))
            behind = p[1:] <= p[:-1]
            if np.any(behind):
                raise ValueError(_position_order_message(p[1:][np.argmax(behind)], _TRAIN))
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
        """The lowest of the wheels' :meth:`Vehicle.max_frequency_hz` [Hz]."""
        values = [w.max_frequency_hz() for w in self.wheels]
        if all(isinstance(v, float) for v in values):
            return min(values)
        return functools.reduce(jnp.minimum, [jnp.asarray(v) for v in values])


_register(Train, ["wheels", "positions"], [])

_TRAIN = "vehicles.Train"
_POSITIONS_RULE = "positions must start at 0 m (the leading wheel) and increase strictly [m]"


# The messages of the train checks, one value each: the same text eagerly and at run time
# (railvib_jax._checks.traced_rule writes them from the offending value).


def _positions_shape_message(shape, n_wheels):
    if len(shape) == 1:
        return (f"{_TRAIN}: positions has {shape[0]} distances [m] but there are {n_wheels} wheels: "
                "give one position per wheel (positions and wheels of the same length)")
    return f"{_TRAIN}: positions must be a 1-d array of {n_wheels} distances [m] (one per wheel), got shape {shape}"


def _first_position_message(value, function_name):
    return f"{function_name}: positions[0]={value:g} m, but {_POSITIONS_RULE}"


def _position_order_message(value, function_name):
    return f"{function_name}: {_POSITIONS_RULE}: positions={value:g} m does not exceed the position before it"


def _axle_order_message(value, function_name):
    return (f"{function_name}: axle_spacing={value:g} m must be less than bogie_spacing "
            "(a bogie's wheelbase is shorter than the distance between the bogie centres)")


def _coach_overlap_message(value, function_name):
    return f"{function_name}: bogie_spacing + axle_spacing = {value:g} m must be less than coach_length (or the coaches overlap)"


def single(wheel: Vehicle) -> Train:
    """The one-wheel train."""
    return Train((wheel,), np.zeros(1))


def bogie(wheel: Vehicle, axle_spacing=AXLE_SPACING) -> Train:
    """Two identical wheels ``axle_spacing`` [m] apart (one rail of one bogie); a traced spacing
    (``jax.grad``, ``jax.jit``) is checked at run time with the eager message."""
    axle_spacing = _checks.checked_positive("vehicles.bogie", "axle_spacing", axle_spacing, "m")
    if is_concrete(axle_spacing):
        return Train((wheel, wheel), np.array([0.0, float(axle_spacing)]))
    return Train((wheel, wheel), jnp.stack([jnp.zeros(()), jnp.asarray(axle_spacing, dtype=jnp.float64)]))


def coach(wheel: Vehicle, axle_spacing=AXLE_SPACING, bogie_spacing=BOGIE_SPACING) -> Train:
    """Four identical wheels: two bogies of wheelbase ``axle_spacing`` [m] whose centres are
    ``bogie_spacing`` [m] apart (positions 0, a, s, s + a)."""
    return train(wheel, 1, axle_spacing=axle_spacing, bogie_spacing=bogie_spacing, coach_length=COACH_LENGTH)


def train(wheel: Vehicle, n_coaches: int = 2, *, axle_spacing=AXLE_SPACING, bogie_spacing=BOGIE_SPACING, coach_length=COACH_LENGTH) -> Train:
    """``n_coaches`` identical coaches coupled ``coach_length`` [m] apart (4 n_coaches wheels).

    Traced spacings (``jax.grad``, ``jax.jit``) are checked at run time with the eager messages."""
    name = "vehicles.train"
    if not isinstance(n_coaches, int) or isinstance(n_coaches, bool) or not 1 <= n_coaches <= 64:
        raise ValueError(f"{name}: n_coaches={n_coaches!r} must be an integer in [1, 64]")
    a, s, c = (_checks.checked_positive(name, n, v, "m") for n, v in
               (("axle_spacing", axle_spacing), ("bogie_spacing", bogie_spacing), ("coach_length", coach_length)))
    if all(is_concrete(v) for v in (a, s, c)):
        a, s, c = float(a), float(s), float(c)
        if not a < s:
            raise ValueError(_axle_order_message(a, name))
        if n_coaches > 1 and not s + a < c:
            raise ValueError(_coach_overlap_message(s + a, name))
        one = np.array([0.0, a, s, s + a])
        positions = (np.arange(n_coaches)[:, None] * c + one[None, :]).ravel()
    else:
        a, s, c = (jnp.asarray(v, dtype=jnp.float64) for v in (a, s, c))
        key = _checks._order_key
        a = _checks.traced_rule(name, a, key(a) >= key(s), a, _axle_order_message)
        if n_coaches > 1:
            c = _checks.traced_rule(name, c, key(s + a) >= key(c), s + a, _coach_overlap_message)
        one = jnp.stack([jnp.zeros(()), a, s, s + a])
        positions = (jnp.arange(n_coaches)[:, None] * c + one[None, :]).ravel()
    return Train((wheel,) * (4 * n_coaches), positions)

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
(a free mass has ``alpha = -1/(M w^2)``).  Several wheels rolling together: :mod:`railvib_jax.trains`.
"""

from __future__ import annotations

import abc
import dataclasses
import math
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
    "hertz_contact_stiffness",
    "seed_wheel",
    "light_traffic_wheel",
    "GRAVITY",
]

#: Standard gravity [m/s^2] (CGPM 1901), for converting masses to static loads.
GRAVITY = 9.80665


def _check_fields(obj, fields):
    """Each ``(field, unit, allow_zero)`` of ``obj`` finite and > 0 (>= 0): checked now if
    concrete, at run time if traced (the field is replaced by its checked value; same message)."""
    for name, unit, allow_zero in fields:
        object.__setattr__(
            obj, name, _checks.checked_positive(_OWNER, name, getattr(obj, name), unit, allow_zero=allow_zero)
        )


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
        _check_fields(
            self,
            (
                ("wheel_mass", "kg", False),
                ("primary_stiffness", "N/m", False),
                ("primary_damping", "N s/m", True),
                ("bogie_mass", "kg", False),
                ("static_load", "N", False),
                *_contact_field(self),
            ),
        )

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
                raise ValueError(
                    f"{_OWNER}: tabulated receptance: need at least 2 frequencies_hz and a receptance of the same length"
                )
            if f[0] <= 0 or np.any(np.diff(f) <= 0):
                raise ValueError(
                    f"{_OWNER}: tabulated receptance: frequencies_hz must be > 0 and strictly increasing, got {f[:4]}..."
                )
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
        raise _checks.InputError(
            f"{_OWNER}.tabulated",
            "frequencies_hz",
            "must be concrete numbers [Hz] (a table, not traced)",
            separator=" ",
        )
    if receptance is None or isinstance(receptance, (bool, str, bytes)):
        raise _checks.InputError(
            f"{_OWNER}.tabulated",
            "receptance",
            f"{receptance!r:.40} must be an array of (complex) numbers [m/N]",
            separator="=",
        )
    try:
        rec = np.asarray(receptance)
    except Exception:  # noqa: BLE001
        raise _checks.InputError(
            f"{_OWNER}.tabulated", "receptance", "must be an array of (complex) numbers [m/N]", separator=" "
        ) from None
    if rec.dtype.kind not in "iufc" or not np.all(np.isfinite(rec)):
        raise _checks.InputError(
            f"{_OWNER}.tabulated", "receptance", "must be an array of finite (complex) numbers [m/N]", separator=" "
        )
    return TabulatedVehicle(
        frequencies_hz=f,
        receptance_real=np.ascontiguousarray(rec.real, dtype=np.float64),
        receptance_imag=np.ascontiguousarray(rec.imag, dtype=np.float64),
        static_load=static_load,
        **_contact_fields(contact_stiffness),
    )


def hertz_contact_stiffness(
    static_load, wheel_radius=0.46, rail_head_radius=0.30, youngs_modulus=2.1e11, poisson_ratio=0.3
):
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

"""Response to a sinusoidal rail roughness ('corrugation'), Nordborg section 3.1 and Fig. 5.

A profile of peak amplitude ``r0`` [m] and wavelength ``lambda0`` [m] on the rail head,
passed at speed ``v``, excites at ``f0 = v / lambda0``.  With the compressive contact force
``F0`` (positive pushing wheel and rail apart), the rail moves ``y_r = -alpha_r F0`` and the
wheel ``y_w = alpha_w F0``, and contact compatibility ``F0 / k_H = y_r + r0 - y_w`` gives

    F0 = r0 / (alpha_r + alpha_w + 1/k_H)                                    (seed eq. 19)

with ``alpha_r = a_0(w0)`` the bay-averaged rail receptance (the seed's comparison; the
variation through the bay is the modulation of section 2.3) and ``alpha_w`` the wheel's
receptance without the contact spring.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_inputs
from ._coefficients import _coefficients_scalar, default_nodes
from ._precision import is_concrete

__all__ = ["RoughnessResponse", "roughness_response"]


class RoughnessResponse(NamedTuple):
    """Peak amplitudes and complex phasors at ``f0 = v / lambda0`` (SI units).

    Attributes:
        frequency_hz: ``f0`` [Hz].
        contact_force: compressive dynamic contact force ``F0`` [N] (complex).
        rail: rail displacement ``-a_0(w0) F0`` [m] (complex, y upwards).
        wheel: wheel displacement ``alpha_w F0`` [m] (complex).
        rail_amplitude, wheel_amplitude: ``|rail|``, ``|wheel|`` [m] (peak, like ``r0``).
    """

    frequency_hz: jax.Array
    contact_force: jax.Array
    rail: jax.Array
    wheel: jax.Array
    rail_amplitude: jax.Array
    wheel_amplitude: jax.Array


@jax.jit
def _roughness(track, vehicle, amplitude, wavelength, speed):
    omega = 2 * jnp.pi * speed / wavelength
    a0 = _coefficients_scalar(track, omega, 0, default_nodes(0))[0]
    alpha_w = 1.0 / vehicle.wheel_dynamic_stiffness(omega)
    force = amplitude / (a0 + alpha_w + vehicle.contact_compliance)
    rail = -a0 * force
    wheel = alpha_w * force
    return RoughnessResponse(omega / (2 * jnp.pi), force, rail, wheel, jnp.abs(rail), jnp.abs(wheel))


def roughness_response(track, vehicle, amplitude, wavelength, speed) -> RoughnessResponse:
    """Wheel and rail response to a sinusoidal roughness of peak ``amplitude`` [m] and
    ``wavelength`` [m] passed at ``speed`` [m/s] (seed eq. 19; scalars, vmap for arrays).

    Identity (seed 3.1, tested): with ``amplitude = 2 P |a_1(0)|`` (the static deflection
    variation), no contact spring and a rigid wheel, the wheel amplitude equals the
    three-term parametric amplitude ``2|x_1|`` (eq. 17) at ``f0 = f_s``.
    """
    check_inputs("roughness_response", track, None, amplitude=amplitude, wavelength=wavelength, speed=speed)
    for name, value, unit in (("amplitude", amplitude, "m"), ("wavelength", wavelength, "m"), ("speed", speed, "m/s")):
        if is_concrete(value) and np.any(np.asarray(value) <= 0):
            raise ValueError(f"roughness_response: {name}={float(np.min(value)):g} {unit} must be > 0")
    return _roughness(track, vehicle, amplitude, wavelength, speed)

"""The parametric solver against an independent time-domain simulation (tests/references/timedomain.py)."""

import functools

import jax
import numpy as np
import pytest
from references import timedomain as td

import railvib_jax as rv

#: A track the time-domain model represents exactly: viscous damping only, mass sleepers.
TRACK = rv.Track(
    sleeper_model="mass", rail_loss_factor=0.0, pad_loss_factor=0.0, pad_damping=1e5, sleeper_loss_factor=0.0
)
K_H = 1.4e9


@functools.cache
def _time_domain(speed, elements_per_bay=8, steps_per_bay=128):
    """(wheel x_1, rail x_1, ballast force x_1) of the time-domain model, once per module."""
    return td.moving_wheel_harmonic(
        TRACK,
        600.0,
        100e3,
        K_H,
        speed,
        elements_per_bay=elements_per_bay,
        steps_per_bay=steps_per_bay,
        return_ballast=True,
    )


@pytest.mark.slow
@pytest.mark.parametrize("speed", [15.0, 30.0])  # f_s = 23 and 46 Hz (resonance near 60 Hz)
def test_moving_wheel_time_domain(speed):
    """The time-domain discretisation error is estimated by refinement (8 -> 16 elements per
    bay, 128 -> 256 steps per bay) and is below 2e-4.  Stated tolerance: 1e-3 relative on
    the complex x_1 with the velocity-dependent coefficients, and on |x_1| with the default
    low-velocity ones, whose phase misses the lag of the deflection bowl behind the moving
    load (first order in v: 2 % at 15 m/s, 4 % at 30 m/s for this track)."""
    veh = rv.vehicles.rigid_wheel(600.0, 100e3, contact_stiffness=K_H)
    n = rv.DEFAULT_HARMONICS
    coarse_w, coarse_r, _ = _time_domain(speed)
    fine_w, fine_r, _ = _time_domain(speed, 16, 256)
    assert abs(fine_r - coarse_r) < 2e-4 * abs(fine_r) and abs(fine_w - coarse_w) < 2e-4 * abs(fine_w)
    exact = rv.parametric_response(TRACK, veh, speed, low_velocity=False)
    x1 = complex(exact.x[n + 1])
    y1 = x1 + complex(exact.contact_force[0]) / K_H
    assert abs(fine_r - x1) < 1e-3 * abs(x1)
    assert abs(fine_w - y1) < 1e-3 * abs(y1)
    low = rv.parametric_response(TRACK, veh, speed)
    assert abs(2 * abs(fine_r) / float(low.rail_amplitude[0]) - 1) < 1e-3
    assert abs(2 * abs(fine_w) / float(low.wheel_amplitude[0]) - 1) < 1e-3
    phase_lag = abs(np.angle(complex(low.x[n + 1]) / fine_r))
    assert phase_lag > 0.01  # the velocity effect is real and the time-domain model sees it


@pytest.mark.slow
@pytest.mark.parametrize("speed", [15.0, 30.0])
def test_ballast_force_time_domain(speed):
    """The total force into the ballast at f_s (T13) against the time-domain sum of the bed
    spring and damper forces of every sleeper.  Tolerance 2e-3 on |B_1|: the model's
    discretisation error (below 2e-4, see above) plus the low-velocity approximation's
    amplitude error (below 1e-3 at these speeds)."""
    from railvib_jax._ballast import ballast_force_harmonics

    veh = rv.vehicles.rigid_wheel(600.0, 100e3, contact_stiffness=K_H)
    _, _, b_td = _time_domain(speed)
    b = np.asarray(
        jax.jit(ballast_force_harmonics, static_argnums=(3, 4))(TRACK, veh, speed, rv.DEFAULT_HARMONICS, 1)
    )  # one program
    assert abs(abs(b[1]) / abs(b_td) - 1) < 2e-3
    assert abs(np.angle(b[1] / b_td)) < 0.1  # same phase but for the low-velocity lag
    assert abs(b[0] + 100e3) < 1e-6 * 100e3  # B_0 = -P: static equilibrium of the support reactions

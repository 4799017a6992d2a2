"""The critical speed (railvib_jax._kinematics): its growth towards the free rail's and its tracing
under jit."""

import dataclasses

import jax
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv

TABLE1 = rv.tracks.table1()


#: The moving-force tests evaluate eq. 3 on arrays of this one shape, so that they share one
#: compiled program (jax.jit compiles once per input shape).
_MOVING_POINTS = 24_000


def _moving_force(track, x0, omega, omega0, speed):
    """`moving_force_spectrum` with every argument broadcast to (_MOVING_POINTS,)."""
    args = [np.ascontiguousarray(a, dtype=np.float64) for a in np.broadcast_arrays(x0, omega, omega0, speed)]
    assert args[0].shape == (_MOVING_POINTS,)
    return np.asarray(rv.moving_force_spectrum(track, *args))


@pytest.mark.slow
def test_critical_speed_growth():
    """A moving constant load's spectrum grows as v approaches the critical speed."""
    v_cr, f_cr = rv.critical_speed(TABLE1)
    assert 500 < float(v_cr) < 2000 and float(f_cr) > 0
    fracs = np.array([0.3, 0.6, 0.95])
    w = 2 * np.pi * np.linspace(1.0, 2500.0, _MOVING_POINTS // fracs.size)  # 0.3 Hz steps
    y = np.abs(_moving_force(TABLE1, 0.0, np.tile(w, fracs.size), 0.0, np.repeat(fracs, w.size) * float(v_cr)))
    peaks = np.max(y.reshape(fracs.size, -1), axis=1) * fracs
    assert peaks[0] < peaks[1] < peaks[2]


@pytest.mark.slow
def test_critical_speed_is_traceable():
    """critical_speed returns JAX arrays (no Python floats; the old code returned floats and
    failed under jit), works under jax.jit and agrees with the eager value; its speed is
    differentiable (finite gradient at the fixed grid point)."""
    eager = rv.critical_speed(TABLE1)
    assert isinstance(eager.speed, jax.Array) and isinstance(eager.frequency_hz, jax.Array)
    jitted = jax.jit(rv.critical_speed)(TABLE1)
    assert_close(float(jitted.speed), float(eager.speed), rtol=1e-14)
    assert_close(float(jitted.frequency_hz), float(eager.frequency_hz), rtol=1e-14)
    grad = jax.grad(lambda k: rv.critical_speed(dataclasses.replace(TABLE1, pad_stiffness=k)).speed)(500e6)
    assert np.isfinite(float(grad))

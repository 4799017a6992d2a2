"""Benchmark: the wavenumber rules of the velocity-dependent coefficients, cost and accuracy.

For each node budget, at 220 km/h, n_max = 3, on Table 1 at 940 Hz and on soft viscous pads
(60 MN/m) on a lossless rail at 940 Hz (the moving-load integrand's poles 0.007 /m from the
real line):

* (T12) ``moving_receptance_coefficients``: seconds per call (compiled, best of 3) and the
  error against the same rule at 4096 nodes, relative to max |a_n|;
* (T16) the velocity correction of the transfer coefficients (trains at speed) at offsets 0,
  2.5 and 17.5 m: seconds per call and the error against 6144 nodes, relative to max |c_n(0)|;
  and at offset 0 against (T12) at 4096 nodes (an independent rule: tan-mapped, no
  subtraction).

* the public functions on the Euler rail (Table 1, 60 Hz, 60 m/s, n_max = 8, the sizes of a
  train's coefficient table): ``moving_receptance_coefficients`` at 1024 nodes,
  ``moving_transfer_coefficients`` at 3072 and ``parametric_response(low_velocity=False)`` for
  a wheel and a bogie, with the lattice form of the integrand (T12c) and the frozen term's
  poles in closed form (this implementation), and with the support form (T12b), the
  bay-quadrature form at the 128 nodes nearest 0 and the frozen poles by Newton's method
  (commit ``PREVIOUS``, extracted with ``git archive`` and imported under its own name, in the
  same process): seconds per call and their ratio.

* the Timoshenko rail's (T16) (60E1 on Table 1's supports, n_max = 3, offsets 0 and 2.5 m):
  seconds per call at 60 Hz and 60 m/s (n_max = 8, the train's size) and the error at d = 0
  against (T12) at 4096 nodes at 300, 940 and 2000 Hz (100 and 300 km/h), this implementation
  (support form, reach 120/m, twice the nodes, the free rail's tail by contours) against commit
  ``TIMOSHENKO_PREVIOUS`` (bay-quadrature form, reach 80/m, no tail) in the same process.

The trapezoid checks of the rules against independent dense grids are in the tests
(tests/test_velocity.py, tests/test_trains.py); this script records what each budget costs.

    python benchmarks/velocity_rule.py     # writes benchmarks/results/velocity_rule.json
    python benchmarks/velocity_rule.py --timoshenko     # that section alone, the rest kept
"""

from __future__ import annotations

import datetime
import json
import pathlib
import sys

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _common import RESULTS, best_of, load_commit, write_result  # noqa: E402

SPEED = 220 / 3.6  # [m/s]
OMEGA = 2 * np.pi * 940.0  # [rad/s]
N_MAX = 3
OFFSETS = jnp.array([0.0, 2.5, 17.5])  # [m]


def cases():
    soft = rv.tracks.table1(
        sleeper_model="mass",
        pad_stiffness=60e6,
        pad_loss_factor=0.0,
        pad_damping=0.15 * 60e6 / OMEGA,
        rail_loss_factor=0.0,
    )
    return {"table1_940hz": rv.tracks.table1(), "soft_lossless_940hz": soft}


def point_rule(n_kappa):
    return jax.jit(lambda t: rv.moving_receptance_coefficients(t, OMEGA, SPEED, N_MAX, n_kappa=n_kappa))


def transfer_rule(n_kappa):
    return jax.jit(lambda t: rv.moving_transfer_coefficients(t, OMEGA, SPEED, OFFSETS, N_MAX, n_kappa=n_kappa))


#: The last commit before the lattice form (T12c): the support form (T12b), the bay-quadrature
#: form near kappa = 0, the frozen term's poles by Newton's method.
PREVIOUS = "0f5f5b1"


def public_calls(lib):
    """Seconds per call (compiled, best of 3) of the public velocity-dependent functions of
    ``lib`` at the sizes of a train's coefficient table (Table 1, 60 Hz, 60 m/s, n_max = 8), and
    of ``parametric_response(low_velocity=False)`` at 60 km/h for one wheel and a bogie."""
    track, omega, speed, n_max = lib.tracks.table1(), 2 * np.pi * 60.0, 60.0, 8
    wheel = lib.vehicles.seed_wheel()
    calls = {
        "t12_1024_s_per_call": lambda t: lib.moving_receptance_coefficients(t, omega, speed, n_max, n_kappa=1024),
        "t16_3072_s_per_call": lambda t: lib.moving_transfer_coefficients(
            t, omega, speed, jnp.array([-2.5, 2.5]), n_max, n_kappa=3072
        ),
        "wheel_60kmh_s_per_call": lambda t: (
            lib.parametric_response(t, wheel, 60 / 3.6, low_velocity=False).rail_amplitude
        ),
        "bogie_60kmh_s_per_call": lambda t: (
            lib.parametric_response(t, lib.trains.bogie(wheel), 60 / 3.6, low_velocity=False).rail_amplitude
        ),
    }
    out = {}
    for label, fn in calls.items():
        f = jax.jit(fn)
        f(track).block_until_ready()
        out[label] = best_of(lambda f=f: f(track).block_until_ready(), 5)
    out["bogie_over_wheel"] = out["bogie_60kmh_s_per_call"] / out["wheel_60kmh_s_per_call"]
    return out


def integrand_forms():
    """The public functions with the lattice form (this implementation) and as at commit
    ``PREVIOUS`` (imported under its own name), timed in turn in the same process."""
    out = {"frequency_hz": 60.0, "speed_m_per_s": 60.0, "n_max": 8, "lattice_T12c": public_calls(rv)}
    prev = load_commit(PREVIOUS, "railvib_velocity_prev")  # None without the git history
    if prev is not None:
        old = out["previous"] = public_calls(prev)
        out["previous_commit"] = PREVIOUS
        out["speedup"] = {k: old[k] / v for k, v in out["lattice_T12c"].items() if k.endswith("s_per_call")}
    return out


#: The last commit whose Timoshenko (T16) correction stops at 80/m with no tail.
TIMOSHENKO_PREVIOUS = "dc3d9b5"


def timoshenko_transfer(lib):
    """Seconds per call and error at d = 0 against (T12) of ``lib``'s Timoshenko (T16)."""
    track = lib.tracks.timoshenko_60e1()
    offsets = jnp.array([0.0, 2.5])
    f = jax.jit(lambda t, w, v: lib.moving_transfer_coefficients(t, w, v, offsets, 8))
    f(track, 2 * np.pi * 60.0, 60.0).block_until_ready()
    out = {"s_per_call_60hz_60ms_nmax8": best_of(lambda: f(track, 2 * np.pi * 60.0, 60.0).block_until_ready(), 3)}
    errors = {}
    for f_hz, kmh in ((300.0, 100.0), (300.0, 300.0), (940.0, 100.0), (940.0, 300.0), (2000.0, 100.0), (2000.0, 300.0)):
        omega, v = 2 * np.pi * f_hz, kmh / 3.6
        point = np.asarray(lib.moving_receptance_coefficients(track, omega, v, 3, n_kappa=4096))
        c = np.asarray(lib.moving_transfer_coefficients(track, omega, v, offsets, 3))[0]
        errors[f"{f_hz:g}hz_{kmh:g}kmh"] = float(np.max(np.abs(c - point)) / np.max(np.abs(point)))
    out["offset_0_vs_t12_4096"] = errors
    return out


def timoshenko_section():
    out = {"now": timoshenko_transfer(rv)}
    prev = load_commit(TIMOSHENKO_PREVIOUS, "railvib_timoshenko_prev")
    if prev is not None:
        out[TIMOSHENKO_PREVIOUS] = timoshenko_transfer(prev)
        key = "s_per_call_60hz_60ms_nmax8"
        out["speedup"] = out[TIMOSHENKO_PREVIOUS][key] / out["now"][key]
    return out


def main():
    if "--timoshenko" in sys.argv:  # that section alone, into the results as they are
        out = json.loads((RESULTS / "velocity_rule.json").read_text())
        out["timoshenko_t16"] = {"date": str(datetime.date.today()), **timoshenko_section()}
        write_result("velocity_rule", out)
        return
    out = {"jax_version": jax.__version__, "speed_m_per_s": SPEED, "frequency_hz": 940.0, "n_max": N_MAX}
    out["timoshenko_t16"] = {"date": str(datetime.date.today()), **timoshenko_section()}
    out["integrand_forms"] = integrand_forms()
    for name, track in cases().items():
        ref_point = np.asarray(point_rule(4096)(track))
        ref_transfer = np.asarray(transfer_rule(6144)(track))
        scale_a, scale_c = np.max(np.abs(ref_point)), np.max(np.abs(ref_transfer[0]))
        t12, t16 = {}, {}
        for n in (512, 1024, 2048):
            f = point_rule(n)
            got = np.asarray(f(track))
            t12[n] = {
                "s_per_call": best_of(lambda: f(track).block_until_ready(), 3),
                "error_vs_4096": float(np.max(np.abs(got - ref_point)) / scale_a),
            }
        for n in (1024, 2048, 3072):
            f = transfer_rule(n)
            got = np.asarray(f(track))
            t16[n] = {
                "s_per_call": best_of(lambda: f(track).block_until_ready(), 3),
                "error_vs_6144_by_offset": [
                    float(np.max(np.abs(got[i] - ref_transfer[i])) / scale_c) for i in range(OFFSETS.size)
                ],
                "offset_0_vs_t12_4096": float(np.max(np.abs(got[0] - ref_point)) / scale_a),
            }
        out[name] = {"t12": t12, "t16": t16}
    write_result("velocity_rule", out)


if __name__ == "__main__":
    main()

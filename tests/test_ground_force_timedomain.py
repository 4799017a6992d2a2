"""The roughness-excited force into the ground, ``railvib_jax._ground.ground_transfer``, against
the independent time-domain model of tests/references/timedomain_roughness.py (FE rail on discrete mass
sleepers, Newmark, a wheel on a moving contact spring over a sinusoidal roughness).

Track: Table 1 with mass sleepers, one-rail loading, no hysteretic loss, viscous pads
``c_p w0 = 0.15 K_p`` (the time-domain model is viscous; the bed's ``c_b`` is viscous in both),
500 MN/m pads; a rigid 600 kg wheel, P = 100 kN, k_H = 1.4 GN/m.  One wheel at 5 m/s over
``lambda0 = l / q``, q = 4, 8, 14, 26: f0 = 30.8, 61.5, 107.7, 200 Hz.

What the library leaves out, and how each part is measured here (relative complex errors):

* Sidebands (its stated approximation): the bay-averaged model uses ``F = 1/(<alpha> + alpha_w +
  1/k_H)`` and ``B = -<s> F`` where the exact low-velocity answer is the bay mean of ``F(x) = 1 /
  (alpha(x) + ...)`` and of ``-s(x) F(x)``.  With the bay Fourier coefficients ``a_n``, ``s_n``
  of ``alpha(x)`` and of the bed force per unit force ``s(x)``, ``D = a_0 + alpha_w + 1/k_H``,
  the exact values are the averaged ones times ``1 + eps`` with, to second order,
  ``eps_F = sum_{n != 0} a_n a_{-n} / D^2`` and ``eps_B = eps_F - sum_{n != 0} s_n a_{-n} /
  (s_0 D)``; the next order is ``O(delta)`` smaller, ``delta = max |a_n| / |D|`` (bound used:
  ``2 delta |eps|``).  ``a_n``, ``s_n`` come from a frequency-domain solve of the time-domain
  model's own matrices (``tdr.quasi_static_ground_transfer``), not from the library.
* Velocity (order v/c): the time-domain model keeps it; bounded by the change from 10 to 5 m/s,
  ``|X(5) - X(10)|`` (the error at 5 m/s if it is at least first order in v; measured: second
  order, slow test below).
* The time-domain model's own errors: mesh (8 elements per bay), bounded by twice the change of
  the same FE problem in the frequency domain from 8 to 16 elements (any order >= 1; the slow
  test shows the time-domain change equals it); time step: the Richardson remainder
  ``|R(dt) - R(2 dt)| / 15`` (``O(dt^4)``; the slow test confirms the factor 16); absorbers,
  settling, far mesh: below 1e-6 (slow test).

Measured (5 m/s; phase of TD over library; 1 + 2 delta |eps| ... bounds in the tests):

    f0 [Hz]  |B| lib     |B| TD      dphase(B)   |F| lib     |F| TD      |B/F| rel. err
     30.8    2.81056e7   2.81060e7   +0.0003 deg 2.61232e7   2.61235e7   4e-7
     61.5    2.69690e8   2.69820e8   +0.0426 deg 2.02720e8   2.02816e8   8e-6
    107.7    3.42924e8   3.42757e8   -0.0150 deg 1.89567e8   1.89473e8   3e-5
    200.0    4.04280e8   3.98998e8   +1.0021 deg 5.35760e8   5.28622e8   6e-4 (+0.031 deg)

At 200 Hz the library's B and F are 2.2 % off: its sideband omission (eps_B = 2.2 %: near the
wheel-on-track resonance ``|D|`` is small, delta = 0.10); corrected by ``1 + eps`` the library
agrees with the time-domain model to 7e-4 (the third-order remainder and the velocity effect),
B/F to 1e-5.  Below, the differences are the sidebands (1.5e-5..9e-4) and the velocity effect
at 5 m/s (1e-5..4e-4, second order in v).  The library also equals its stated model built from
the FE matrices to the FE mesh error (1e-7 at 32 elements per bay).
"""

import functools
import math

import numpy as np
import pytest
from references import timedomain_roughness as tdr

import railvib_jax as rv
from railvib_jax._ground import ground_transfer

L = 0.65  # Table 1 sleeper spacing [m]
WHEEL_MASS, LOAD, K_H, R0 = 600.0, 100e3, 1.4e9, 1e-6
SPEED = 5.0
Q_AT_SPEED = (4, 8, 14, 26)  # lambda0 = l / q at 5 m/s: f0 = 30.8, 61.5, 107.7, 200 Hz


def _omega0(q, speed=SPEED):
    return 2 * math.pi * speed / L * q


def _track(omega0):
    """Table 1 with mass sleepers, no hysteretic loss, viscous pads with c_p w0 = 0.15 K_p."""
    return rv.tracks.table1(
        sleeper_model="mass",
        sleeper_loading="one-rail",
        rail_loss_factor=0.0,
        pad_loss_factor=0.0,
        pad_stiffness=500e6,
        pad_damping=0.15 * 500e6 / omega0,
    )


def _library(track, omega0, speed):
    """(F, B) [N/m] per metre of roughness amplitude."""
    g = ground_transfer(track, rv.vehicles.rigid_wheel(WHEEL_MASS, LOAD, K_H), omega0, speed)
    return complex(g.contact_force[0]), complex(g.ballast_force)


@functools.cache
def _time_domain(track, speed, q, **kw):
    """The time-domain run, once per module: each of the tests below reads some of the same runs."""
    return tdr.ground_force_over_roughness(
        track, WHEEL_MASS, LOAD, K_H, speed, R0, L / q, n_harmonics=1, steps_per_period=40, **kw
    )


@functools.cache
def _low_velocity(track, omega0, elements_per_bay=8):
    """The exact low-velocity limit of the FE model and the second-order sideband estimate."""
    qs = tdr.quasi_static_ground_transfer(track, WHEEL_MASS, K_H, omega0, elements_per_bay=elements_per_bay)
    m = qs["alpha"].size
    a, s = np.fft.fft(qs["alpha"]) / m, np.fft.fft(qs["s"]) / m  # bay coefficients of e^{+2 pi i n x / l}
    d = a[0] - 1 / (WHEEL_MASS * omega0**2) + 1 / K_H
    n = np.arange(1, m)
    eps_f = np.sum(a[n] * a[m - n]) / d**2
    eps_b = eps_f - np.sum(s[n] * a[m - n]) / (s[0] * d)
    return dict(qs, eps_f=complex(eps_f), eps_b=complex(eps_b), delta=float(np.max(np.abs(a[1:])) / abs(d)))


def _rel(a, b):
    return abs(a / b - 1)


def test_bed_force_static_equilibrium():
    """No roughness, the static load integrated: the mean total bed force over whole bays is -P
    (the sign of a force on the rail, upward positive: the sleepers sink).  The pinned far ends
    36 bays away carry ~e^{-30} of it and the inertia and damping forces average out over whole
    bays of the quasi-static run: 5e-11 measured, tolerance 1e-6.  The roughness-only run's bed
    force has the mean 0 (its record carries -P added back)."""
    q = 8
    track = _track(_omega0(q))
    static = tdr.ground_force_over_roughness(
        track,
        WHEEL_MASS,
        LOAD,
        K_H,
        SPEED,
        0.0,
        L / q,
        n_harmonics=1,
        steps_per_period=10,
        richardson=False,
        include_static_response=True,
    )
    assert static["bed_mean"] == pytest.approx(-LOAD, rel=1e-6)
    assert static["mean"] == pytest.approx(LOAD, rel=1e-6)
    rough = tdr.ground_force_over_roughness(
        track, WHEEL_MASS, LOAD, K_H, SPEED, R0, L / q, n_harmonics=1, steps_per_period=10, richardson=False
    )
    assert abs(rough["bed_mean"] + LOAD) < 1e-3 * abs(rough["bed"][1])
    # Quasi-static at 30 Hz: the bed gives back (minus) the contact force, as B/F ~ -1.08 says.
    assert np.real(rough["ballast_transfer"] / rough["contact_transfer"]) < -0.9


@pytest.mark.parametrize("q", [4, 26])
@pytest.mark.slow
def test_library_is_its_stated_model_on_fe_matrices(q):
    """The library's bay-averaged F and B equal the same model built from the time-domain
    module's FE matrices (bay means of the point receptance and of the bed force per unit force,
    32 load positions), converging with the mesh: measured 1e-5 / 1.4e-6 / 4e-9 (30.8 Hz) and
    2e-4 / 3e-5 / 1e-7 (200 Hz) at 8 / 16 / 32 elements per bay.  Tolerance at 32: the last
    change 16 -> 32 (the remaining error of a method of order >= 1 is below it).  And the
    second-order sideband estimate matches the exact bay mean to its third-order bound."""
    w0 = _omega0(q)
    track = _track(w0)
    f_lib, b_lib = _library(track, w0, SPEED)
    fe = {epb: _low_velocity(track, w0, epb) for epb in (16, 32)}
    for key, lib in (("contact_averaged", f_lib), ("ballast_averaged", b_lib)):
        change = _rel(fe[16][key], fe[32][key])
        assert change < 1e-4
        assert _rel(fe[32][key], lib) < change, key
    lv = fe[32]
    for exact, avg, eps in (("contact", "contact_averaged", "eps_f"), ("ballast", "ballast_averaged", "eps_b")):
        assert abs(lv[exact] / lv[avg] - 1 - lv[eps]) < 2 * lv["delta"] * abs(lv[eps])


@pytest.mark.parametrize("q", [q if q < 10 else pytest.param(q, marks=pytest.mark.slow) for q in Q_AT_SPEED])
@pytest.mark.slow
def test_ground_force_matches_time_domain(q):
    """The library's B, F and B/F at 5 m/s against the time-domain model (module docstring: the
    tolerance is the sum of the sideband, velocity, mesh and time-step terms, each computed
    here).  Plain: within the sideband omission bound.  Corrected by the second-order sideband
    estimate: within the third-order remainder and the rest."""
    w0 = _omega0(q)
    track = _track(w0)
    f_lib, b_lib = _library(track, w0, SPEED)
    td = _time_domain(track, SPEED, q, time_step_check=True)
    td10 = _time_domain(track, 2 * SPEED, q // 2, time_step_check=True)  # the run the next tests read too
    lv8, lv16 = _low_velocity(track, w0, 8), _low_velocity(track, w0, 16)
    t_f = td["b_time_error"][1] / abs(td["b"][1])
    t_b = td["bed_time_error"][1] / abs(td["bed"][1])
    cases = {
        "F": (
            f_lib,
            td["contact_transfer"],
            td10["contact_transfer"],
            lv8["eps_f"],
            2 * _rel(lv8["contact"], lv16["contact"]),
            t_f,
        ),
        "B": (
            b_lib,
            td["ballast_transfer"],
            td10["ballast_transfer"],
            lv8["eps_b"],
            2 * _rel(lv8["ballast"], lv16["ballast"]),
            t_b,
        ),
        "B/F": (
            b_lib / f_lib,
            td["ballast_transfer"] / td["contact_transfer"],
            td10["ballast_transfer"] / td10["contact_transfer"],
            lv8["eps_b"] - lv8["eps_f"],
            2 * _rel(lv8["ballast"] / lv8["contact"], lv16["ballast"] / lv16["contact"]),
            t_f + t_b,
        ),
    }
    for name, (lib, x5, x10, eps, e_mesh, e_time) in cases.items():
        e_speed = _rel(x5, x10)
        rest = e_speed + e_mesh + e_time
        msg = (
            f"{name} at {w0 / 2 / math.pi:.1f} Hz: |lib| {abs(lib):.5e} |TD| {abs(x5):.5e} dphase {np.angle(x5 / lib, deg=True):+.4f} deg, "
            f"err {_rel(x5, lib):.2e}, corrected {_rel(lib * (1 + eps), x5):.2e}; sideband {abs(eps):.2e} (delta {lv8['delta']:.3f}), "
            f"speed {e_speed:.1e}, mesh {e_mesh:.1e}, time {e_time:.1e}"
        )
        print(msg)
        assert _rel(lib, x5) < abs(eps) * (1 + 2 * lv8["delta"]) + rest, msg
        assert _rel(lib * (1 + eps), x5) < 2 * lv8["delta"] * abs(eps) + rest, msg


@pytest.mark.slow
@pytest.mark.parametrize("q", [8, 26])
def test_time_domain_ground_force_converges(q):
    """The error terms the test above uses, checked at 61.5 and 200 Hz (5 m/s), relative to
    |B| and |F|: Newmark 40 + 80 -> 80 + 160 steps per period changes the extrapolation by 2.6e-5
    and 9e-6 (its own estimate |R(40) - R(20)| / 15: 2.9e-5 and 1e-5; tolerance twice it); a
    single run at 80 steps is off by 2.8e-3 and 1.3e-3 (the extrapolation is needed); 16
    elements per bay change it by 7.7e-5 and 1.8e-4, the same as the frequency-domain change
    of the same FE problem (tolerance twice that, as used above); absorbers and margins twice
    as long, twice the settling and the record, and 4 instead of 8 elements per bay far from
    the wheel change it by < 2e-10 (below 20 Hz..300 Hz the rail's waves decay within a few
    bays here; tolerance 1e-6, negligible against the terms above)."""
    w0 = _omega0(q)
    track = _track(w0)
    ref = _time_domain(track, SPEED, q, time_step_check=True)
    lv8, lv16 = _low_velocity(track, w0, 8), _low_velocity(track, w0, 16)

    def change(other):
        return (
            _rel(other["ballast_transfer"], ref["ballast_transfer"]),
            _rel(other["contact_transfer"], ref["contact_transfer"]),
        )

    fine = tdr.ground_force_over_roughness(
        track, WHEEL_MASS, LOAD, K_H, SPEED, R0, L / q, n_harmonics=1, steps_per_period=80
    )
    d_b, d_f = change(fine)
    assert d_b < 2 * ref["bed_time_error"][1] / abs(ref["bed"][1])
    assert d_f < 2 * ref["b_time_error"][1] / abs(ref["b"][1])
    assert abs(ref["bed_fine"][1] - ref["bed"][1]) > 10 * ref["bed_time_error"][1]
    d_b, d_f = change(_time_domain(track, SPEED, q, elements_per_bay=16))
    assert d_b < 2 * _rel(lv8["ballast"], lv16["ballast"])
    assert d_f < 2 * _rel(lv8["contact"], lv16["contact"])
    for kw in (
        dict(margin_bays=24, absorber_bays=48),
        dict(settle_bays=8, measure_bays=4),
        dict(far_elements_per_bay=4),
    ):
        assert max(change(_time_domain(track, SPEED, q, **kw))) < 1e-6, kw


@pytest.mark.slow
def test_velocity_effect_shrinks_with_speed():
    """The time-domain B and F tend to the exact low-velocity limit of the same FE model (bay
    means with all sidebands, same mesh) as v -> 0, and the library's difference from the
    time-domain result tends to its sideband omission alone.  10, 5, 2.5 m/s at the four
    frequencies: |B_TD - B_lowvel| / |B| = 3.5e-5 / 1.0e-5 / 4.3e-6 (30.8 Hz), 1.2e-3 / 3.8e-4 /
    8.3e-5 (61.5), 1.7e-3 / 4.3e-4 / 1.1e-4 (107.7), 1.4e-3 / 3.7e-4 / 8.9e-5 (200): second order
    in v (ratios 3-4; 2.3 at 30.8 Hz where it nears the time-step remainder).  Asserted: at
    least first order, err(v/2) < err(v)/2 + the time-step remainders."""
    for q5 in Q_AT_SPEED:
        w0 = _omega0(q5)
        track = _track(w0)
        lv, lv16 = _low_velocity(track, w0, 8), _low_velocity(track, w0, 16)
        f_lib, b_lib = _library(track, w0, SPEED)
        err, tol = {}, {}
        for speed, q, bays in (
            (10.0, q5 // 2, {}),
            (5.0, q5, {}),
            (2.5, 2 * q5, dict(ramp_bays=1, settle_bays=2, measure_bays=1)),
        ):
            if q < 2:
                continue
            td = _time_domain(track, speed, q, time_step_check=True, **bays)
            err[speed] = (_rel(td["ballast_transfer"], lv["ballast"]), _rel(td["contact_transfer"], lv["contact"]))
            tol[speed] = (td["bed_time_error"][1] / abs(td["bed"][1]), td["b_time_error"][1] / abs(td["b"][1]))
            last = td
        print(f"{w0 / 2 / math.pi:.1f} Hz: |X_TD(v) - X_lowvel| / |X| (B, F) by speed", err)
        speeds = sorted(err, reverse=True)
        for fast, slow in zip(speeds[:-1], speeds[1:]):
            for i in range(2):
                assert err[slow][i] < 0.5 * err[fast][i] + tol[slow][i] + tol[fast][i], (q5, fast, slow, i)
        # At 2.5 m/s the library's difference is its sideband omission, within the remainder.
        # (velocity: err[2.5] itself; mesh: twice the FE change 8 -> 16 elements per bay).
        for lib, x, eps, key in (
            (b_lib, last["ballast_transfer"], lv["eps_b"], "ballast"),
            (f_lib, last["contact_transfer"], lv["eps_f"], "contact"),
        ):
            rest = max(err[2.5]) + max(tol[2.5]) + 2 * _rel(lv[key], lv16[key])
            assert _rel(lib * (1 + eps), x) < 2 * lv["delta"] * abs(eps) + rest, (q5, key)

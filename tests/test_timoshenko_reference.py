"""The Timoshenko rail's Green's function against an independent finite-support direct solve
(tests/references/timoshenko.py: the free Timoshenko beam's closed-form Green's function with
its roots chosen by the radiation condition, a finite number of discrete supports, solved
directly; no Floquet waves, no transfer matrices), from the static case to 3 kHz, over a
sleeper, at mid-span and as transfer receptances, and the pinned-pinned frequency."""

import numpy as np
import pytest
from references import timoshenko as ref

import railvib_jax as rv
from railvib_jax import tracks

MASS = tracks.timoshenko_60e1(sleeper_model="mass")  # the judged case: a mass-sleeper track
SOFT = tracks.timoshenko_60e1(sleeper_model="mass", pad_stiffness=60e6)
BEAM = tracks.timoshenko_60e1()  # beam sleepers, stiff pads


def _rail(track):
    return dict(
        E=float(track.rail_youngs_modulus),
        I=float(track.rail_second_moment),
        m=float(track.rail_mass_per_length),
        eta=float(track.rail_loss_factor),
        G=float(track.rail_shear_modulus),
        kappa=float(track.rail_shear_coefficient),
        rho=float(track.rail_density),
    )


F_HZ = [0.0, 10.0, 50.0, 120.0, 300.0, 600.0, 900.0, 1000.0, 1300.0, 2000.0, 3000.0]


@pytest.mark.parametrize(
    "track",
    [
        pytest.param(MASS, id="mass sleepers"),
        pytest.param(SOFT, id="mass sleepers, soft pads", marks=pytest.mark.slow),
        pytest.param(BEAM, id="beam sleepers", marks=pytest.mark.slow),
    ],
)
@pytest.mark.slow
def test_against_finite_support_direct_solve(track):
    """G(x|x0) for receivers over a sleeper, at mid-span, a quarter bay and up to 5 bays away, and
    sources over a sleeper and at mid-span.  Tolerance: the reference's own truncation error,
    estimated by doubling its supports (400 -> 800; 40 -> 80 statically, where the cubic costs
    digits), times 3, plus 1e-9 of the largest value for its rounding.  With stiff pads the
    reference converges to better than 1e-6 at every frequency and so must we; with soft pads
    the pass-band waves above 300 Hz decay by 0.1-0.2 dB/m and reflect from the ends of its
    supported stretch (its estimate 1e-4..1e-2 there), and ours lies within it (measured: 30x
    closer to the 800-support answer than the 400-support one is)."""
    l = float(track.sleeper_spacing)
    x = l * np.array([0.0, 0.25, 0.5, 1.0, 1.5, 3.0, 5.0])
    x0 = l * np.array([0.0, 0.5])
    worst = 0.0
    for f in F_HZ:
        w = 2 * np.pi * f
        alpha = complex(rv.support_receptance(track, w))
        n = 40 if f == 0.0 else 400
        g_n, g_2n, _ = ref.finite_support_convergence(
            **_rail(track), l=l, alpha=alpha, omega=w, x=x, x0=x0, n_supports=n
        )
        ours = np.asarray(rv.receptance(track, x[:, None], x0[None, :], w))
        scale = np.max(np.abs(g_2n))
        tol = 3 * np.abs(g_n - g_2n) + 1e-9 * scale
        assert np.all(np.abs(ours - g_2n) <= tol), (f, np.max(np.abs(ours - g_2n) / scale), np.max(tol / scale))
        worst = max(worst, float(np.max(np.abs(ours - g_2n) / scale)))
    if track is not SOFT:
        assert worst < 1e-6, worst


def test_euler_rail_differs_where_shear_matters():
    """Not a tautology: with the same I the Euler rail misses the reference by 5-15 % statically
    and near the track resonance (shear flexibility of the bowl) and by far more near the
    Timoshenko pinned-pinned frequency, which the Euler model puts 22 % higher."""
    l = float(MASS.sleeper_spacing)
    euler = tracks.Track(**{**MASS.as_dict(), "rail_model": "euler"})
    miss = []
    for f in (0.0, 50.0, float(rv.pinned_pinned_frequency(MASS))):
        w = 2 * np.pi * f
        alpha = complex(rv.support_receptance(MASS, w))
        n = 40 if f == 0.0 else 400
        g = ref.finite_support_green_timoshenko(
            **_rail(MASS), l=l, alpha=alpha, omega=w, x=np.array([0.5 * l]), x0=0.5 * l, n_supports=n
        )[0]
        miss.append(abs(complex(rv.receptance(euler, 0.5 * l, 0.5 * l, w)) - g) / abs(g))
    assert 0.02 < miss[0] < 0.15 and 0.02 < miss[1] < 0.15 and miss[2] > 3 * max(miss[:2]), miss


def test_pinned_pinned_frequency_against_reference():
    """f_pp of the library against the reference's (the lossless k = pi / l wave of its own
    dispersion relation), and the reference's mid-span receptance peaks there: |G(l/2|l/2)| at
    f_pp is larger than 5 Hz either side (stiff pads: the pinned-pinned resonance)."""
    l = float(MASS.sleeper_spacing)
    r = _rail(MASS)
    f_ref = ref.pinned_pinned_frequency(r["E"], r["I"], r["m"], r["G"], r["kappa"], r["rho"], l) / (2 * np.pi)
    f_pp = float(rv.pinned_pinned_frequency(MASS))
    assert f_pp == pytest.approx(f_ref, rel=1e-12)
    peak = []
    for f in (f_pp - 5.0, f_pp, f_pp + 5.0):
        w = 2 * np.pi * f
        alpha = complex(rv.support_receptance(MASS, w))
        peak.append(
            abs(
                ref.finite_support_green_timoshenko(
                    **r, l=l, alpha=alpha, omega=w, x=np.array([0.5 * l]), x0=0.5 * l, n_supports=400
                )[0]
            )
        )
    assert peak[1] > peak[0] and peak[1] > peak[2], peak

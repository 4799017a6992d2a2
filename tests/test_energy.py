"""green_energy (railvib_jax._energy) against a dense spatial quadrature and Parseval through the
closed-form transform. Tolerances are the reference method's error estimates, stated next to
them."""

import dataclasses

import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv

L = 0.65


TABLE1 = rv.tracks.table1()


SOFT = dataclasses.replace(TABLE1, pad_stiffness=60e6)


def _beta(track, omega):
    """Decay of the least-decaying free wave [Np/m] (decay_rate is in dB/m)."""
    return np.asarray(rv.decay_rate(track, omega)) * np.log(10) / 20


# Fast lane: one case per regime (static, at a support, another bay, f_pp); the rest are slow.
_FAST_ENERGY_CASES = {(0.0, 0.3), (100.0, 0.0), (500.0, 0.3 + 2 * L), (927.0, 0.3)}


@pytest.mark.parametrize(
    "f_hz,x0",
    [
        pytest.param(f, x0, marks=() if (f, x0) in _FAST_ENERGY_CASES else pytest.mark.slow)
        for f in (0.0, 100.0, 500.0, 927.0)
        for x0 in (0.0, 0.3, 0.3 + 2 * L)
    ],
)
@pytest.mark.slow
def test_green_energy_against_spatial_quadrature(f_hz, x0):
    """int |G|^2 dx (T14) against the trapezoid rule on |G|^2 from `receptance` over +-M bays.
    The omitted tails are below |G(M l)|^2 / (2 beta) (beta: decay in Np/m); the trapezoid
    error (kinks of G' at supports and the load: O(h^2)) is estimated by halving h; 1e-10
    relative allows for the rounding of G far out (mu^N as exp(N log mu), N up to 300)."""
    omega = 2 * np.pi * f_hz
    ours = float(rv.green_energy(TABLE1, x0, omega))
    beta = float(_beta(TABLE1, omega))
    span = 300 * L if f_hz > 800 else 80 * L

    def quad(n):
        x = np.linspace(x0 - span, x0 + span, n)
        return np.trapezoid(np.abs(np.asarray(rv.receptance(TABLE1, x, x0, omega))) ** 2, x)

    coarse, fine = quad(200_001), quad(400_001)
    edge = np.abs(np.asarray(rv.receptance(TABLE1, np.array([x0 - span, x0 + span]), x0, omega))) ** 2
    tail = edge.sum() / (2 * beta)
    assert abs(ours - fine) <= abs(fine - coarse) + tail + 1e-10 * ours


@pytest.mark.slow
@pytest.mark.parametrize("track", [TABLE1, SOFT], ids=["stiff", "soft"])
def test_green_energy_parseval_through_transform(track):
    """int |G|^2 dx = (1/2 pi) int |G^(kappa)|^2 dkappa with the closed-form transform (T11):
    independent algebra (no bay Gram sums).  Trapezoid in kappa on +-60/m (the integrand falls
    like kappa^-8 beyond), step 3e-4/m resolving the narrowest peak (half-width = the decay
    rate, >= 0.01 Np/m here)."""
    omega = 2 * np.pi * 927.0
    k = np.linspace(-60.0, 60.0, 400_001)
    g = np.asarray(rv.receptance_transform(track, k, 0.5 * L, omega))
    numeric = np.trapezoid(np.abs(g) ** 2, k) / (2 * np.pi)
    assert_close(float(rv.green_energy(track, 0.5 * L, omega)), numeric, rtol=1e-8)


@pytest.mark.slow
def test_energy_node_convergence():
    """The Gauss-Legendre rule of each bay interval: the default against 40 nodes up to 6 kHz
    (the measured table of DEFAULT_ENERGY_NODES: 16 nodes within 5e-15)."""
    for track in (TABLE1, SOFT):
        f = np.array([50.0, 927.0, 3000.0, 6000.0])
        a = np.asarray(rv.green_energy(track, 0.1, 2 * np.pi * f))
        b = np.asarray(rv.green_energy(track, 0.1, 2 * np.pi * f, n_nodes=40))
        assert_close(a, b, rtol=1e-13)

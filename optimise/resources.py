"""Resource estimates checked before a sweep or an optimisation starts.

The time estimate is the number of model evaluations (one track at one speed, every wheel of
the train) over a rate: the rate measured for the sweep's compiled program on the reference
machine (:data:`REFERENCE_RATE`), scaled by a quick calibration (:func:`machine_speed`: a fixed
NumPy workload of small complex solves, a few milliseconds, timed here against its time on the
reference machine) and by the number of CPU cores.  It is an estimate (within a factor of about
two); the sweep's progress lines report the rate actually reached and the time left.

A run whose estimate exceeds ``--max-time`` [min], or whose largest batch would take more
than half the machine's memory, is refused before any work with a line saying by how much and
how to raise the limit.
"""

from __future__ import annotations

import functools
import math
import os
import time

import numpy as np

__all__ = ["machine_speed", "evaluation_rate", "check_sweep", "check_optimise", "memory_bytes"]

#: Evaluations/s of the sweep's program for one wheel (level at f_s and static deflection,
#: 5 harmonics) on the reference machine (2 cores), measured with ``railvib sweep --vehicle wheel``
#: over 64 x 32 tracks x 21 speeds (4.8e4/s; a bogie 6.3e3/s).
REFERENCE_RATE = 4.5e4
#: Cores and calibration time [s] of the reference machine (:func:`_calibration_workload`).
REFERENCE_CORES = 2
REFERENCE_CALIBRATION_S = 5.1e-3
#: Bytes of intermediates per evaluation (per wheel) in a forward batch; reverse mode (the
#: optimiser) keeps about 4 times as much.
BYTES_PER_EVALUATION = 50e3
GRADIENT_FACTOR = 4.0


def _calibration_workload() -> float:
    rng = np.random.default_rng(0)
    a = rng.standard_normal((4096, 4, 4)) + 1j * rng.standard_normal((4096, 4, 4)) + 4 * np.eye(4)
    b = rng.standard_normal((4096, 4, 1)) + 0j
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        np.linalg.solve(a, b)
        np.exp(a)
        best = min(best, time.perf_counter() - t0)
    return best


@functools.cache
def machine_speed() -> float:
    """This machine's speed relative to the reference machine (> 1: faster), from a quick
    calibration (a few ms) and the core count."""
    single = REFERENCE_CALIBRATION_S / max(_calibration_workload(), 1e-6)
    return single * max(1, os.cpu_count() or 1) / REFERENCE_CORES


def train_factor(n_wheels: int) -> float:
    """Cost of a train of ``n_wheels`` wheels relative to one wheel: the wheels' coupling
    through the track grows as ``n^2`` (measured: a bogie 7.6 times one wheel)."""
    return 1.0 if n_wheels <= 1 else 1.9 * n_wheels**2


def evaluation_rate(n_wheels: int = 1) -> float:
    """Expected (track, speed) evaluations/s of a train of ``n_wheels`` wheels on this machine."""
    return REFERENCE_RATE * machine_speed() / train_factor(n_wheels)


def memory_bytes() -> float:
    """Physical memory of this machine [bytes] (inf when unknown)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def _wheels(vehicle) -> int:
    wheels = getattr(vehicle, "wheels", None)
    return len(wheels) if wheels is not None else 1


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _limit(option: str, evaluations: float, seconds: float, memory: float, max_minutes: float, what: str) -> str:
    budget = 0.5 * memory_bytes()
    if memory > budget:
        raise ValueError(f"{what}: a batch would need about {memory / 2**30:.1f} GiB, more than half this machine's memory "
                         f"({budget / 2**30:.1f} GiB): make the grid, --starts or the speeds smaller")
    if seconds > 60 * max_minutes:
        raise ValueError(f"{what}: {evaluations:.3g} model evaluations, expected to take about {_duration(seconds)} on this machine, "
                         f"above --max-time {max_minutes:g} min: make it smaller or raise --max-time")
    return f"{evaluations:.3g} evaluations, expected ~{_duration(seconds)} after compilation"


def check_sweep(n_points: int, vehicle, max_minutes: float, evaluations_per_batch: int) -> str:
    """Refuse a sweep of ``n_points`` (design, speed) points past the limits; return the estimate."""
    n = _wheels(vehicle)
    seconds = n_points / evaluation_rate(n)
    memory = evaluations_per_batch * train_factor(n) * BYTES_PER_EVALUATION
    return _limit("--max-time", n_points, seconds, memory, max_minutes, "sweep")


def check_optimise(n_evaluations: float, batch: int, vehicle, max_minutes: float, what: str = "optimise") -> str:
    """Refuse an optimisation of ``n_evaluations`` gradient evaluations (``batch`` at a time)."""
    n = _wheels(vehicle)
    seconds = GRADIENT_FACTOR * n_evaluations / evaluation_rate(n)
    memory = GRADIENT_FACTOR * batch * train_factor(n) * BYTES_PER_EVALUATION
    return _limit("--max-time", n_evaluations, seconds, memory, max_minutes, what)

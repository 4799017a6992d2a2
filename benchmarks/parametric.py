"""Benchmark: the parametric response (seed eq. 15) over speeds and over a batch of tracks.

Pinned to one CPU core (``os.sched_setaffinity`` before JAX starts).  In one process:

* one track (Table 1, 600 kg / 100 kN), 200 speeds: compile time, run time, evaluations/s;
* 1000 tracks (pad and ballast stiffness varied) x 64 speeds: run time, evaluations/s;
* reverse-mode gradient of the summed amplitude over the 200 speeds with respect to every
  track field, as a ratio to the forward pass;
* a NumPy baseline of the same method (benchmarks/numpy_baseline.py coefficients, then a
  batched dense solve) on the 200 speeds.

    python benchmarks/parametric.py        # writes benchmarks/results/parametric.json
"""

from __future__ import annotations

import os
import pathlib
import sys
import time

os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import numpy_baseline as npb  # noqa: E402
from _common import best_of, write_result  # noqa: E402

N = rv._parametric.DEFAULT_HARMONICS


def numpy_parametric(track, mass, load, speeds):
    """Same method in NumPy: a_j(W_n) by the half-bay quadrature, A, then a batched solve."""
    n_coef, nodes = 2 * N, rv.default_nodes(2 * N)
    w1 = 2 * np.pi * speeds / track.sleeper_spacing
    omegas = (w1[:, None] * np.arange(N + 1)[None, :]).ravel()
    table = npb.coefficients(track, omegas, n_coef, nodes).T.reshape(speeds.size, N + 1, 2 * n_coef + 1)
    static = npb.coefficients(track, np.array([0.0]), n_coef, nodes)[:, 0]
    full = np.concatenate([np.conj(table[:, :0:-1, ::-1]), table], axis=1)
    m = np.arange(-N, N + 1)
    d = -mass * (w1[:, None] * m[None, :]) ** 2
    idx = (m[:, None] - m[None, :]) + 2 * N
    a_mn = full[:, np.broadcast_to(np.arange(2 * N + 1)[None, :], idx.shape), idx]
    amat = -a_mn * d[:, None, :]
    b = -load * static[N : 3 * N + 1]
    x = np.linalg.solve(np.eye(2 * N + 1)[None] - amat, np.broadcast_to(b, (speeds.size, 2 * N + 1))[..., None])[..., 0]
    return 2 * np.abs(x[:, N + 1])


def main():
    track = rv.tracks.table1()
    veh = rv.vehicles.seed_wheel()
    speeds = np.linspace(3.0, 100.0, 200)

    one = jax.jit(jax.vmap(lambda t, v: rv.parametric_response(t, veh, v).rail_amplitude[0], in_axes=(None, 0)))
    t0 = time.perf_counter()
    one_c = one.lower(track, speeds).compile()
    compile_one = time.perf_counter() - t0
    amp = np.asarray(one_c(track, speeds))
    amp_np = numpy_parametric(track, veh.mass, veh.static_load, speeds)
    agreement = float(np.max(np.abs(amp_np / amp - 1)))
    assert agreement < 1e-10, agreement
    t_one = best_of(lambda: one_c(track, speeds).block_until_ready())
    t_np = best_of(lambda: numpy_parametric(track, veh.mass, veh.static_load, speeds), 3)

    rng = np.random.default_rng(0)
    n_tracks, n_speeds = 1000, 64
    batch = rv.tracks.stack(
        [rv.Track(pad_stiffness=kp, ballast_stiffness=kb) for kp, kb in zip(rng.uniform(20e6, 1e9, n_tracks), rng.uniform(15e6, 2e8, n_tracks))]
    )
    sp64 = np.linspace(5.0, 100.0, n_speeds)
    many = jax.jit(jax.vmap(lambda t: jax.vmap(lambda v: rv.parametric_response(t, veh, v).rail_amplitude[0])(sp64)))
    t0 = time.perf_counter()
    many_c = many.lower(batch).compile()
    compile_many = time.perf_counter() - t0
    out = np.asarray(many_c(batch))
    assert np.all(np.isfinite(out))
    t_many = best_of(lambda: many_c(batch).block_until_ready(), 2)

    total = lambda t: jnp.sum(jax.vmap(lambda v: rv.parametric_response(t, veh, v).rail_amplitude[0])(speeds))  # noqa: E731
    fwd = jax.jit(total).lower(track).compile()
    grad = jax.jit(jax.grad(total)).lower(track).compile()
    t_fwd = best_of(lambda: fwd(track).block_until_ready())
    t_grad = best_of(lambda: jax.block_until_ready(grad(track)))

    result = {
        "jax_version": jax.__version__,
        "cpu_cores_used": len(os.sched_getaffinity(0)),
        "harmonics": N,
        "one_track_200_speeds": {
            "compile_s": compile_one,
            "run_s": t_one,
            "evaluations_per_s": speeds.size / t_one,
            "numpy_run_s": t_np,
            "speedup_vs_numpy": t_np / t_one,
            "numpy_vs_jax_max_rel_diff": agreement,
        },
        "batch_1000_tracks_x_64_speeds": {
            "compile_s": compile_many,
            "run_s": t_many,
            "evaluations_per_s": n_tracks * n_speeds / t_many,
        },
        "gradient_all_track_fields_200_speeds": {
            "forward_s": t_fwd,
            "reverse_grad_s": t_grad,
            "ratio_grad_to_forward": t_grad / t_fwd,
        },
    }
    write_result("parametric", result)


if __name__ == "__main__":
    main()

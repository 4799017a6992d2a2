"""Benchmark: the public parametric response (seed eq. 15) over a batch of tracks x speeds.

In one process, on all cores of the machine (2 here):

* the public ``sleeper_passing_amplitude`` at its defaults under ``jit(vmap(vmap))`` over
  1000 tracks (pad and ballast stiffness varied) x 64 speeds: compile time, evaluations/s;
* the same call on the previous implementation (commit ``PREVIOUS``: Gauss-Legendre bay
  quadrature, N = 5, LAPACK solve and eigenvalues), extracted with ``git archive`` and
  imported under its own name, on the same batch: the speed-up and the agreement;
* a NumPy baseline of the quadrature method (benchmarks/numpy_baseline.py) on 200 speeds of
  one track, against the public function on the same speeds;
* the reverse-mode gradient of a 64-speed objective with respect to every track field, as a
  ratio to the forward pass, and its compile time: for one track, and batched (``vmap`` over 200
  tracks of ``grad``) with this implementation and the one before (commit ``GRADIENT_PREVIOUS``,
  same process, same batch);
* the accuracy of the default truncation: 2|x_1| at N = 4 against N = 12 on the tracks of the
  seed's Figs. 6-13 at f_s = 5-150 Hz.

    python benchmarks/parametric.py        # writes benchmarks/results/parametric.json
"""

from __future__ import annotations

import pathlib
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import railvib_jax as rv  # noqa: E402
from railvib_jax import trains  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import numpy_baseline as npb  # noqa: E402
from _common import best_of, load_commit, write_result  # noqa: E402

#: The last commit of the previous implementation (quadrature coefficients, LAPACK, eigenvalues).
PREVIOUS = "e349410"
#: The last commit before the derivative rules of the Krylov series and the band's tangent.
GRADIENT_PREVIOUS = "676fe83"


def batch_of_tracks(lib, n_tracks, seed=0):
    rng = np.random.default_rng(seed)
    kp, kb = rng.uniform(20e6, 1e9, n_tracks), rng.uniform(15e6, 2e8, n_tracks)
    return lib.tracks.stack([lib.Track(pad_stiffness=a, ballast_stiffness=b) for a, b in zip(kp, kb)])


def time_batch(lib, n_tracks, speeds, repeats=3):
    veh = lib.vehicles.seed_wheel()
    batch = batch_of_tracks(lib, n_tracks)
    fn = jax.jit(jax.vmap(lambda t: jax.vmap(lambda v: lib.sleeper_passing_amplitude(t, veh, v))(speeds)))
    t0 = time.perf_counter()
    compiled = fn.lower(batch).compile()
    compile_s = time.perf_counter() - t0
    out = np.asarray(compiled(batch))
    run_s = best_of(lambda: compiled(batch).block_until_ready(), repeats)
    return out, compile_s, run_s


def numpy_parametric(track, mass, load, speeds, n=5):
    """The quadrature method in NumPy: a_j(W_n) by the half-bay rule, A, a batched solve."""
    n_coef, nodes = 2 * n, 12 + 2 * n
    w1 = 2 * np.pi * speeds / track.sleeper_spacing
    omegas = (w1[:, None] * np.arange(n + 1)[None, :]).ravel()
    table = npb.coefficients(track, omegas, n_coef, nodes).T.reshape(speeds.size, n + 1, 2 * n_coef + 1)
    static = npb.coefficients(track, np.array([0.0]), n_coef, nodes)[:, 0]
    full = np.concatenate([np.conj(table[:, :0:-1, ::-1]), table], axis=1)
    m = np.arange(-n, n + 1)
    d = -mass * (w1[:, None] * m[None, :]) ** 2
    idx = (m[:, None] - m[None, :]) + 2 * n
    a_mn = full[:, np.broadcast_to(np.arange(2 * n + 1)[None, :], idx.shape), idx]
    amat = -a_mn * d[:, None, :]
    b = -load * static[n : 3 * n + 1]
    x = np.linalg.solve(np.eye(2 * n + 1)[None] - amat, np.broadcast_to(b, (speeds.size, 2 * n + 1))[..., None])[..., 0]
    return 2 * np.abs(x[:, n + 1])


def truncation_accuracy():
    """Worst relative change of 2|x_1| between the default N and N = 12 (Figs. 6-13 tracks)."""
    tracks = [t for fig in range(6, 14) for t in rv.tracks.figure_variants(fig).values()]
    batch = rv.tracks.stack(tracks)
    speeds = np.array([float(t.sleeper_spacing) for t in tracks])[:, None] * np.linspace(5.0, 150.0, 30)[None, :]
    veh = rv.vehicles.seed_wheel()  # the relative truncation error does not depend on the load

    def amplitudes(n):
        f = lambda t, sp: jax.vmap(lambda v: rv.parametric_response(t, veh, v, n_harmonics=n).rail_amplitude[0])(sp)  # noqa: E731
        return np.asarray(jax.jit(jax.vmap(f))(batch, speeds))

    return float(np.max(np.abs(amplitudes(rv.DEFAULT_HARMONICS) / amplitudes(12) - 1)))


def gradient_programs(lib, speeds, n_tracks=200):
    """``(forward, gradient, batch, forward compile [s], gradient compile [s])``: the compiled
    forward pass and reverse-mode gradient with respect to every track field of ``sum over speeds
    of 2|x_1|`` (the seed's wheel), each under ``vmap`` over ``n_tracks`` tracks."""
    veh = lib.vehicles.seed_wheel()
    batch = batch_of_tracks(lib, n_tracks)
    total = lambda t: jnp.sum(jax.vmap(lambda v: lib.sleeper_passing_amplitude(t, veh, v))(speeds))  # noqa: E731
    t0 = time.perf_counter()
    fwd = jax.jit(jax.vmap(total)).lower(batch).compile()
    compile_fwd = time.perf_counter() - t0
    t0 = time.perf_counter()
    grad = jax.jit(jax.vmap(jax.grad(total))).lower(batch).compile()
    compile_grad = time.perf_counter() - t0
    return fwd, grad, batch, compile_fwd, compile_grad


def batched_gradient(lib, speeds, n_tracks=200, repeats=5):
    """:func:`gradient_programs` timed: compile times, run times, their ratio, and the values
    (for the agreement of two implementations)."""
    fwd, grad, batch, compile_fwd, compile_grad = gradient_programs(lib, speeds, n_tracks)
    values = jax.tree_util.tree_map(np.asarray, grad(batch))
    t_fwd = best_of(lambda: fwd(batch).block_until_ready(), repeats)
    t_grad = best_of(lambda: jax.block_until_ready(grad(batch)), repeats)
    out = {
        "forward_compile_s": compile_fwd,
        "grad_compile_s": compile_grad,
        "forward_s": t_fwd,
        "reverse_grad_s": t_grad,
        "ratio_grad_to_forward": t_grad / t_fwd,
    }
    return out, values


def trains_benchmark(speeds, n_tracks=100):
    """(track, speed) evaluations per second of the public function for one wheel, a bogie and a
    coach (every wheel's 2|x_1|), the same batch, the same process."""
    wheel = rv.vehicles.seed_wheel()
    batch = batch_of_tracks(rv, n_tracks)
    out = {}
    for name, vehicle in (("wheel", wheel), ("bogie", trains.bogie(wheel)), ("coach", trains.coach(wheel))):
        fn = jax.jit(jax.vmap(lambda t: jax.vmap(lambda v: rv.sleeper_passing_amplitude(t, vehicle, v))(speeds)))
        t0 = time.perf_counter()
        compiled = fn.lower(batch).compile()
        compile_s = time.perf_counter() - t0
        run_s = best_of(lambda: compiled(batch).block_until_ready(), 3)
        out[name] = {"compile_s": compile_s, "run_s": run_s, "evaluations_per_s": n_tracks * speeds.size / run_s}
    for name in ("bogie", "coach"):
        out[name]["slowdown_vs_wheel"] = out["wheel"]["evaluations_per_s"] / out[name]["evaluations_per_s"]
    return out


def main():
    n_tracks, speeds = 1000, np.linspace(5.0, 100.0, 64)
    out, compile_s, run_s = time_batch(rv, n_tracks, speeds)
    assert np.all(np.isfinite(out))
    result = {
        "jax_version": jax.__version__,
        "devices": jax.device_count(),
        "default_harmonics": rv.DEFAULT_HARMONICS,
        "public_sleeper_passing_amplitude_1000_tracks_x_64_speeds": {
            "compile_s": compile_s,
            "run_s": run_s,
            "evaluations_per_s": n_tracks * speeds.size / run_s,
        },
    }

    prev = load_commit(PREVIOUS, "railvib_prev")  # None without the git history
    if prev is not None:
        out_prev, compile_prev, run_prev = time_batch(prev, n_tracks, speeds, repeats=2)
        result["previous_implementation_same_batch"] = {
            "commit": PREVIOUS,
            "harmonics": 5,
            "compile_s": compile_prev,
            "run_s": run_prev,
            "evaluations_per_s": n_tracks * speeds.size / run_prev,
            "speedup_of_public_function": run_prev / run_s,
            "max_rel_diff_default_vs_previous": float(np.max(np.abs(out / out_prev - 1))),
        }

    track, veh = rv.tracks.table1(), rv.vehicles.seed_wheel()
    sp200 = np.linspace(3.0, 100.0, 200)
    one = jax.jit(jax.vmap(lambda v: rv.sleeper_passing_amplitude(track, veh, v)))
    amp = np.asarray(one(sp200))
    amp_np = numpy_parametric(track, 600.0, 100e3, sp200)
    t_one = best_of(lambda: one(sp200).block_until_ready())
    t_np = best_of(lambda: numpy_parametric(track, 600.0, 100e3, sp200), 3)
    result["one_track_200_speeds_vs_numpy"] = {
        "run_s": t_one,
        "numpy_quadrature_N5_run_s": t_np,
        "speedup_vs_numpy": t_np / t_one,
        "max_rel_diff_default_vs_numpy_N5": float(np.max(np.abs(amp / amp_np - 1))),
    }

    total = lambda t: jnp.sum(jax.vmap(lambda v: rv.sleeper_passing_amplitude(t, veh, v))(speeds))  # noqa: E731
    t0 = time.perf_counter()
    fwd = jax.jit(total).lower(track).compile()
    compile_fwd = time.perf_counter() - t0
    t0 = time.perf_counter()
    grad = jax.jit(jax.grad(total)).lower(track).compile()
    compile_grad = time.perf_counter() - t0
    t_fwd = best_of(lambda: fwd(track).block_until_ready(), 20)
    t_grad = best_of(lambda: jax.block_until_ready(grad(track)), 20)
    result["gradient_all_track_fields_64_speeds"] = {
        "forward_compile_s": compile_fwd,
        "grad_compile_s": compile_grad,
        "forward_s": t_fwd,
        "reverse_grad_s": t_grad,
        "ratio_grad_to_forward": t_grad / t_fwd,
    }
    batched, values = batched_gradient(rv, speeds)
    result["batched_gradient_200_tracks_x_64_speeds"] = {"new": batched}
    before = load_commit(GRADIENT_PREVIOUS, "railvib_grad_prev")
    if before is not None:
        old, old_values = batched_gradient(before, speeds)
        worst = max(
            float(np.max(np.abs(getattr(values, f) - getattr(old_values, f))) / np.max(np.abs(getattr(old_values, f))))
            for f in rv.tracks.FLOAT_FIELDS
            if np.max(np.abs(getattr(old_values, f))) > 0
        )
        result["batched_gradient_200_tracks_x_64_speeds"].update(
            previous=old,
            previous_commit=GRADIENT_PREVIOUS,
            speedup_of_gradient_vs_previous=old["reverse_grad_s"] / batched["reverse_grad_s"],
            max_rel_diff_vs_previous=worst,
        )
    result["trains_100_tracks_x_64_speeds"] = trains_benchmark(speeds)
    result["default_accuracy"] = {
        "quantity": "max relative change of 2|x_1|, default N vs N = 12, Figs. 6-13 tracks, f_s = 5-150 Hz",
        "value": truncation_accuracy(),
        "stated": 1e-5,
    }
    write_result("parametric", result)


if __name__ == "__main__":
    main()

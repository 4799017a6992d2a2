"""The track-design optimiser and `railvib optimise`."""

import contextlib
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv
from optimise import optimizer
from optimise.cli import main
from optimise.problem import ProblemError, make_problem
from railvib_jax import InputError

SPEEDS = np.arange(80.0, 161.0, 10.0) / 3.6


def _problem(**kw):
    # The fast tests share one problem shape (2 variables, 9 speeds, 2 starts): one compile.
    kw.setdefault("variables", ("pad_stiffness", "ballast_stiffness"))
    return make_problem(rv.tracks.table1(), rv.vehicles.seed_wheel(), SPEEDS, **kw)


def _counting(monkeypatch, name, calls, fail=False):
    """Replace rv.NAME by a wrapper that records each call (a trace, inside jit) or fails."""
    real = getattr(rv, name)

    def wrapper(*args, **kwargs):
        if fail:
            raise AssertionError(f"rv.{name} was called")
        calls.append(name)
        return real(*args, **kwargs)

    monkeypatch.setattr(rv, name, wrapper)


@contextlib.contextmanager
def _backend_compiles():
    """Names of the programs XLA compiles inside the block (jax.monitoring events)."""
    names = []

    def listener(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            names.append(kwargs.get("fun_name", "?"))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield names
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


@pytest.mark.slow
def test_step_compiles_once(monkeypatch):
    """The model is traced once, and the step compiled once, for all steps and the final
    sensitivities (the first call's arguments are committed to the device like the later
    ones); not again for a problem that differs only in its numbers (bounds, limit, speeds,
    base track)."""
    calls = []
    _counting(monkeypatch, "parametric_response", calls)
    optimizer.projected_adam_step.clear_cache()
    with _backend_compiles() as compiled:
        result = optimizer.optimise(_problem(), n_starts=2, max_steps=12, patience=100)
    assert result.steps == 12
    assert calls == ["parametric_response"]
    assert sum("projected_adam_step" in name for name in compiled) == 1, compiled
    other = make_problem(
        rv.tracks.table1(pad_stiffness=300e6),
        rv.vehicles.light_traffic_wheel(),
        SPEEDS * 1.1,
        variables=("pad_stiffness", "ballast_stiffness"),
        bounds={"ballast_stiffness": (20e6, 150e6)},
        max_deflection=3e-3,
    )
    optimizer.optimise(other, n_starts=2, max_steps=3)
    assert calls == ["parametric_response"]


def test_make_problem_validates_without_the_model(monkeypatch):
    """make_problem checks every objective, noise model and the frequency range with arithmetic
    only; its errors name its own parameters, never a command-line flag."""
    for name in ("parametric_response", "ballast_force", "band_level", "rolling_noise_proxy", "static_deflection"):
        _counting(monkeypatch, name, [], fail=True)
    track, wheel = rv.tracks.table1(), rv.vehicles.seed_wheel()
    for objective in ("displacement", "wheel", "force", "ballast_force"):
        for noise in ("decay", "esd"):
            make_problem(track, wheel, SPEEDS, objective=objective, noise=noise)
    cases = [
        (dict(bounds={"pad_stiffness": (-5e6, 8e8)}), "bounds", "0 < LOW < HIGH"),
        (dict(variables=("pad_stifness",)), "variables", "unknown track field 'pad_stifness'"),
        (dict(variables=()), "variables", "at least one"),
        (dict(objective="noise"), "objective", "'noise' is not one of"),
        (dict(aggregation="max"), "aggregation", "'max' is not one of"),
        (dict(noise="loud"), "noise", "'loud' is not one of"),
        (dict(max_deflection=-1.0), "max_deflection", "must be a finite number > 0"),
        (dict(weights=np.zeros(SPEEDS.size)), "weights", "not all zero"),
        (dict(n_harmonics=0), "n_harmonics", r"integer in \[1, 20\]"),
    ]
    for kwargs, parameter, message in cases:
        with pytest.raises(InputError, match=message) as exc:
            make_problem(track, wheel, SPEEDS, **kwargs)
        assert exc.value.function == "make_problem" and exc.value.parameter == parameter
        assert str(exc.value).startswith(f"make_problem: {parameter}") and exc.value.detail in str(exc.value)
        assert "--" not in str(exc.value)
    # A table that ends below the esd band: rejected before any work.
    table = rv.vehicles.tabulated(np.array([10.0, 1000.0]), np.array([-1e-9, -1e-12]) + 0j, 100e3)
    with pytest.raises(ProblemError, match="'esd' needs the wheel receptance up to 1400 Hz"):
        make_problem(track, table, np.array([20.0]), noise="esd", variables=("pad_stiffness",))


def test_frequency_range_is_checked_at_the_worst_corner_of_the_box():
    """N f_s / max_frequency grows with the sleeper spacing (max_frequency ~ 1/l^2): at
    2800 m/s the longest spacing in the bounds (0.75 m) leaves the validated range, although the
    base (0.65 m) and the shortest spacing (0.5 m) do not."""
    track, wheel = rv.tracks.table1(), rv.vehicles.seed_wheel()
    v = np.array([2800.0])
    for l in (0.5, 0.65):
        assert 3 * v[0] / l < float(rv.max_frequency(dataclasses.replace(track, sleeper_spacing=l)))
    make_problem(track, wheel, v, variables=("pad_stiffness",))
    with pytest.raises(ProblemError, match=r"sleeper_spacing=0.75 m \(a bound\), above the valid range of the track"):
        make_problem(track, wheel, v, variables=("pad_stiffness", "sleeper_spacing"))


@pytest.mark.slow
def test_optimum_against_brute_force_grid():
    """Two variables: within 0.2 dB of a 48 x 48 grid's best (same objective), with fewer evaluations."""
    problem = _problem(variables=("ballast_stiffness", "ballast_damping"))
    result = optimizer.optimise(problem, n_starts=2, max_steps=150)
    g = np.linspace(0.0, 1.0, 48)
    grid = jnp.asarray(np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2))
    values = np.asarray(jax.jit(jax.vmap(lambda u: problem.aggregate(problem.levels(problem.to_track(u)))))(grid))
    feasible = np.asarray(jax.jit(jax.vmap(lambda u: problem.deflection_ratio(problem.to_track(u))))(grid)) <= 1
    best = np.min(np.where(feasible, values, np.inf))
    assert result.objective_db <= best + 0.2
    assert result.evaluations * 10 < grid.shape[0] * SPEEDS.size


@pytest.mark.slow
def test_deflection_limit_never_violated_and_binds():
    problem = _problem(max_deflection=1.2e-3)
    result = optimizer.optimise(problem, n_starts=2, max_steps=60)
    ratio = float(rv.static_deflection(problem.to_track(jnp.asarray(result.u)), 100e3)) / 1.2e-3
    assert result.deflection_ratio == pytest.approx(ratio, rel=1e-12)
    assert ratio <= 1.0 and ratio > 0.97  # softening is limited by the deflection: it binds
    with pytest.raises(ValueError, match="no design within the bounds meets"):
        optimizer.optimise(_problem(max_deflection=1e-5), n_starts=2, max_steps=3)


@pytest.mark.slow
def test_sensitivities_against_finite_differences():
    """The reported dB per doubling against central differences (one-sided at a bound) of the
    penalised objective, evaluated by the same compiled step (two designs per call: no other
    program to compile)."""
    problem = _problem()
    result = optimizer.optimise(problem, n_starts=2, max_steps=1)
    u = result.u
    assert result.deflection_ratio < 0.99  # feasible, away from the limit: the penalty is 0 near u
    span = np.log(problem.upper) - np.log(problem.lower)
    init, step = optimizer.make_step(problem, 0.05)
    device = jax.local_devices()[0]

    def values(a, b):
        rows = jax.device_put(np.stack([a, b]), device)
        return np.asarray(step(rows, jax.device_put(init(rows), device))[2])

    for i, name in enumerate(problem.variables):
        h = 1e-4
        lo, hi = u.copy(), u.copy()
        lo[i], hi[i] = max(u[i] - h, 0.0), min(u[i] + h, 1.0)
        f_lo, f_hi = values(lo, hi)
        fd = np.log(2.0) * (f_hi - f_lo) / (hi[i] - lo[i]) / span[i]
        assert result.sensitivities_db_per_doubling[name] == pytest.approx(fd, rel=1e-3, abs=1e-4)


@pytest.mark.slow
def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [
        "optimise",
        "--speeds",
        "80:160:10",
        "--vary",
        "pad_stiffness,ballast_stiffness",
        "--steps",
        "25",
        "--starts",
        "2",
        "--out",
        str(out),
        "--json",
    ]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    for key in (
        "baseline_track",
        "recommended_track",
        "vehicle",
        "speeds_m_per_s",
        "baseline_levels_db",
        "recommended_levels_db",
        "objective",
        "constraints",
        "sensitivities_db_per_doubling",
        "noise_db",
    ):
        assert key in report
    # The noise level names its model (with --noise esd it is no proxy).
    assert "noise_proxy_db" not in report and report["noise_db"]["model"] == "decay"
    assert report["noise_db"]["baseline"] == pytest.approx(float(rv.rolling_noise_proxy(rv.tracks.design())), abs=1e-9)
    # The default vehicle is a bogie of seed wheels on the both-rails design track.
    assert report["vehicle"]["model"] == "Train" and report["vehicle"]["positions_m"] == [0.0, 2.5]
    assert report["baseline_track"]["sleeper_loading"] == "both-rails"
    assert set(report["recommended_track"]) >= set(rv.tracks.FLOAT_FIELDS)
    assert len(report["recommended_levels_db"]) == len(report["speeds_m_per_s"]) == 9
    assert report["objective"]["reduction_db"] >= 0
    defl = [c for c in report["constraints"] if c["name"] == "static_rail_deflection"][0]
    assert defl["value"] <= defl["limit"]
    assert json.loads((out / "report.json").read_text()) == report
    for name in ("levels.csv", "levels.png", "convergence.png"):
        assert (out / name).stat().st_size > 0
    # The recommendation really is better when re-evaluated with the full default solver.
    rec = rv.Track(**{k: v for k, v in report["recommended_track"].items()})
    base = rv.tracks.design()
    bogie = rv.trains.bogie(rv.vehicles.seed_wheel())

    def levels(t):  # the smooth maximum (1 dB) over the bogie's two wheels of 2|x_1| [dB re 1 um]
        amp = np.array([np.asarray(rv.sleeper_passing_amplitude(t, bogie, v)) for v in report["speeds_m_per_s"]])
        return 1.0 * np.log(np.mean(np.exp(20 * np.log10(amp / 1e-6) / 1.0), axis=1))

    assert np.max(levels(rec)) < np.max(levels(base))
    # The report's levels (from the optimiser's compiled step) are those of the tracks it names.
    assert_close(report["recommended_levels_db"], levels(rec), rtol=0, atol=2e-3)  # N = 3 against the default N
    assert_close(report["baseline_levels_db"], levels(base), rtol=0, atol=2e-3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--bounds", "pad_stiffness=-5e6:800e6"], "--bounds 'pad_stiffness=-5e6:800e6': need finite 0 < LOW < HIGH"),
        (["--speeds", "250:50:5"], "reversed"),
        (["--speeds", "50:250:0"], "STEP must be > 0"),
        (["--speeds", "fast"], "START:STOP:STEP"),
        (["--vary", "pad_stifness"], "--vary: unknown track field 'pad_stifness'"),
        (["--track", "missing.toml"], "cannot read"),
        (["--max-deflection", "-1"], "--max-deflection -1 mm must be in [0.01, 100] mm"),
        (["--aggregate", "traffic"], "needs --traffic"),
        (["--traffic", "nofile.csv", "--aggregate", "traffic"], "cannot read"),
        (["--load", "-3"], "--load -3 N is outside the allowed range [100, 1e+06] N"),
        (["--speeds", "50:12000:50"], "--speeds '50:12000:50': speeds must be in [1, 1000] km/h"),
        (["--pareto", "1"], "--pareto 1: 0 (off) or 2 to 33 points"),
        (
            [
                "--vary",
                "sleeper_spacing",
                "--bounds",
                "sleeper_spacing=0.5:2",
                "--pareto",
                "3",
                "--noise",
                "esd",
                "--speeds",
                "50:100:50",
            ],
            "--noise: 'esd' needs the track's receptance up to",
        ),
    ],
)
def test_cli_bad_input(tmp_path, capsys, monkeypatch, argv, message):
    """One line, exit code 2, no output folder, and no model evaluation (nothing compiled)."""
    for name in ("parametric_response", "ballast_force", "band_level", "rolling_noise_proxy", "static_deflection"):
        _counting(monkeypatch, name, [], fail=True)
    out = tmp_path / "never"
    if "--vary" not in argv:  # field mode (construction mode's refusals: tests/test_recommend.py)
        argv = ["--vary", "pad_stiffness"] + argv
    assert main(["optimise", "--out", str(out)] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err and "make_problem" not in err
    assert not out.exists()


def test_traffic_aggregation(tmp_path):
    """The traffic CSV gives speeds, shares and loads; the aggregate is the share-weighted
    energy mean of the levels, each scaled by its load (the response is linear in the load)."""
    from optimise.inputs import read_traffic

    f = tmp_path / "traffic.csv"
    f.write_text("speed_km_per_h,share,static_load_N\n80,0.5,100000\n120,0.3,100000\n160,0.2,60000\n")
    speeds, shares, loads = read_traffic(str(f))
    assert_close(speeds, np.array([80.0, 120.0, 160.0]) / 3.6, rtol=1e-15)
    problem = make_problem(
        rv.tracks.table1(),
        rv.vehicles.seed_wheel(),
        speeds,
        aggregation="traffic",
        weights=shares,
        load_scale=loads / 100e3,
    )
    levels = np.array([20.0, 26.0, 23.0])
    expected = 10 * np.log10(0.5 * 10**2.0 + 0.3 * 10**2.6 + 0.2 * 10**2.3)
    assert float(problem.aggregate(jnp.asarray(levels))) == pytest.approx(expected, abs=1e-12)
    assert_close(problem.load_scale, [1.0, 1.0, 0.6], rtol=1e-15)


@pytest.mark.slow
def test_traffic_mix(tmp_path, capsys):
    f = tmp_path / "traffic.csv"
    f.write_text("speed_km_per_h,share,static_load_N\n80,0.5,100000\n120,0.3,100000\n160,0.2,60000\n")
    out = tmp_path / "t"
    assert (
        main(
            [
                "optimise",
                "--aggregate",
                "traffic",
                "--traffic",
                str(f),
                "--vary",
                "ballast_damping",
                "--steps",
                "10",
                "--starts",
                "1",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["objective"]["aggregation"] == "traffic" and len(report["speeds_m_per_s"]) == 3


@pytest.mark.slow
def test_research_use_grad_and_vmap():
    """The README's research example: grad of the objective w.r.t. the track, vmap over designs."""
    problem = make_problem(rv.tracks.table1(), rv.vehicles.seed_wheel(), jnp.arange(80.0, 161.0, 20.0) / 3.6)
    objective = jax.jit(lambda t: problem.aggregate(problem.levels(t)))
    g = jax.grad(lambda t: problem.aggregate(problem.levels(t)))(rv.tracks.table1())
    assert all(np.isfinite(float(v)) for v in jax.tree_util.tree_leaves(g))
    pads = (60e6, 500e6)
    batched = jax.vmap(lambda t: problem.aggregate(problem.levels(t)))(
        rv.tracks.stack([rv.Track(pad_stiffness=k) for k in pads])
    )
    for i, k in enumerate(pads):
        assert float(batched[i]) == pytest.approx(float(objective(rv.Track(pad_stiffness=k))), rel=1e-12)
    h = 1e-4
    fd = (
        float(objective(rv.Track(pad_stiffness=500e6 * (1 + h))))
        - float(objective(rv.Track(pad_stiffness=500e6 * (1 - h))))
    ) / (2 * h * 500e6)
    assert float(g.pad_stiffness) == pytest.approx(fd, rel=1e-4)


@pytest.mark.slow
def test_ballast_force_objective(tmp_path, capsys):
    out = tmp_path / "b"
    argv = [
        "optimise",
        "--objective",
        "ballast_force",
        "--vehicle",
        "wheel",
        "--vary",
        "ballast_stiffness",
        "--speeds",
        "80:160:40",
        "--steps",
        "15",
        "--starts",
        "1",
        "--out",
        str(out),
        "--json",
    ]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["objective"]["unit"] == "dB re 1 N" and report["objective"]["reduction_db"] >= 0
    b = rv.ballast_force(rv.tracks.table1(), rv.vehicles.seed_wheel(), 100 / 3.6)
    assert np.isfinite(complex(b))
    with pytest.raises(ValueError, match="speed"):
        rv.ballast_force(rv.tracks.table1(), rv.vehicles.seed_wheel(), -1.0)


@pytest.mark.slow
def test_pareto_front_vibration_vs_noise():
    """Soft pads lower the vibration at f_s but raise the rolling-noise proxy (lower decay
    rate): the front runs from soft to stiff pads, non-dominated, the end points optimal for
    each objective alone (the proxy itself is checked in tests/test_design.py)."""
    from optimise.pareto import pareto_front

    problem = make_problem(
        rv.tracks.table1(), rv.vehicles.seed_wheel(), np.arange(150.0, 251.0, 25.0) / 3.6, variables=("pad_stiffness",)
    )
    front, base = pareto_front(problem, n_points=5, max_steps=80)
    assert len(front) >= 2
    vib = [p["vibration_db"] for p in front]
    noise = [p["noise_db"] for p in front]
    assert vib == sorted(vib) and noise == sorted(noise, reverse=True)  # a trade-off, non-dominated
    pads = [float(problem.to_track(jnp.asarray(p["u"])).pad_stiffness) for p in front]
    assert pads[0] < pads[-1]  # soft pads for vibration, stiff pads for noise
    assert base["noise_db"] == pytest.approx(float(rv.rolling_noise_proxy(rv.tracks.table1())), abs=1e-10)


@pytest.mark.slow
def test_esd_noise_objective_matches_public_band_level():
    """noise="esd": the problem's noise level is the public band level (seed eq. 24) of the
    rail at mid-span, top speed, 700-1400 Hz, seed spectrum, the wheel on a Hertz contact at its
    static load; its gradient is finite."""
    from optimise.problem import ESD_BAND_HZ, ESD_HARMONICS, ESD_POINTS

    track, wheel = rv.tracks.table1(), rv.vehicles.seed_wheel()
    problem = make_problem(track, wheel, np.array([100.0, 200.0]) / 3.6, noise="esd", variables=("pad_stiffness",))
    hertz = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))
    direct = rv.band_level(
        track,
        hertz,
        rv.roughness.seed_spectrum(),
        0.325,
        200 / 3.6,
        band_hz=ESD_BAND_HZ,
        n_max=ESD_HARMONICS,
        points_per_band=ESD_POINTS,
        n_panels=4,
        n_nodes=12,
    )
    assert float(problem.noise_level(track)) == pytest.approx(float(direct), abs=1e-9)
    grad = jax.grad(lambda u: problem.noise_level(problem.to_track(u)))(jnp.array([0.5]))
    assert np.all(np.isfinite(np.asarray(grad)))


def test_stored_programs_skip_tracing_on_later_runs(tmp_path):
    """optimise.aot: the first call compiles and stores the jitted function, the same numbers
    come back, and a later run (its in-process memo cleared) loads and calls the stored program
    without tracing the function; other shapes or keys get programs of their own; off, it is the
    plain function."""
    from optimise import aot

    traces = []

    @jax.jit
    def fn(problem, u):
        traces.append(1)
        return {"a": problem.aggregate(u), "b": (u * problem.max_deflection, problem.speeds.sum())}

    problem = _problem()
    levels = jnp.linspace(20.0, 30.0, SPEEDS.size)
    out_tree = jax.tree_util.tree_structure({"a": 0, "b": (0, 0)})
    plain = fn(problem, levels)
    assert len(traces) == 1
    try:
        aot.enable(tmp_path)
        first = aot.call(fn, "test", (problem, levels), out_tree, key="k")
        assert len(list(tmp_path.iterdir())) == 1
        aot._LOADED.clear()  # as in a new process
        fn.clear_cache()
        traces.clear()
        again = aot.call(fn, "test", (_problem(max_deflection=3e-3), levels + 1.0), out_tree, key="k")
        assert traces == []  # loaded, not traced
        aot.call(fn, "test", (problem, levels[:4]), out_tree, key="k")
        aot.call(fn, "test", (problem, levels), out_tree, key="other")
        assert len(list(tmp_path.iterdir())) == 3
        # A damaged file is never a failure: the plain function answers, the file goes.
        stored = sorted(tmp_path.iterdir(), key=lambda p: p.stat().st_mtime)[0]
        stored.write_bytes(b"damaged")
        aot._LOADED.clear()
        assert aot.call(fn, "test", (problem, levels), out_tree, key="k")["a"] == plain["a"]
        assert not stored.exists()
    finally:
        aot.disable()
    for got, want in zip(jax.tree_util.tree_leaves(first), jax.tree_util.tree_leaves(plain)):
        assert_close(got, want, rtol=1e-15)
    assert_close(again["b"][0], (levels + 1.0) * 3e-3, rtol=1e-15)
    assert aot.call(fn, "test", (problem, levels), out_tree)["a"] == plain["a"]


def test_programs_calling_library_kernels_are_not_stored(tmp_path):
    """A program with a custom call (LAPACK's LU, used by a train's coupled system) crashed when
    reloaded from its serialized form (the second `railvib optimise --vehicle bogie` died with a
    segmentation fault): it is compiled but not stored, and later calls still work."""
    from optimise import aot

    fn = jax.jit(lambda a, b: jnp.linalg.solve(a, b))
    a, b = jnp.eye(3) * 2.0 + 0.1, jnp.ones(3)
    try:
        aot.enable(tmp_path)
        first = aot.call(fn, "lapack", (a, b), jax.tree_util.tree_structure(0))
        assert list(tmp_path.iterdir()) == []
        aot._LOADED.clear()
        again = aot.call(fn, "lapack", (a, b), jax.tree_util.tree_structure(0))
    finally:
        aot.disable()
        aot._LOADED.clear()
    assert_close(first, np.linalg.solve(np.asarray(a), np.asarray(b)), rtol=1e-14)
    assert_close(again, first, rtol=0)


_AOT_SCRIPT = """
import os, sys
os.environ["EQX_ON_ERROR"] = "nan"
import railvib_jax as rv
rv.fast_cpu_compilation()
import jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
from optimise import aot, cache
cache.enable_compilation_cache(sys.argv[1])
fn = jax.jit(jax.vmap(lambda v: rv.sleeper_passing_amplitude(rv.tracks.table1(), rv.vehicles.seed_wheel(), v)))
speeds = jnp.linspace(10.0, 60.0, 8)
if sys.argv[2] == "plain":
    print(repr(float(fn(speeds)[3])))  # into JAX's own compilation cache
else:  # aot under a key (a new key: as after a change of the source, which is in the file's key)
    print(repr(float(aot.call(fn, "spa", (speeds,), jax.tree_util.tree_structure(0), key=sys.argv[2])[3])))
"""


@pytest.mark.slow
def test_stored_program_is_a_fresh_compilation(tmp_path):
    """A program JAX's compilation cache holds already is compiled afresh for optimise.aot (an
    executable loaded from that cache serializes without its machine code: the next run's
    reload failed, 'Function multiply_negate_fusion not found'); the stored one then runs in a
    new process and stays."""
    import subprocess
    import sys

    def run(mode):
        return subprocess.run(
            [sys.executable, "-c", _AOT_SCRIPT, str(tmp_path / "jax"), mode],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()

    plain = run("plain")
    assert run("k1") == plain  # compiles and stores
    assert run("k2") == plain  # the same program under a new key: compiled again (not from JAX's cache)
    assert run("k2") == plain  # loads and runs the stored program
    stored = sorted((tmp_path / "jax-programs").iterdir())
    assert len(stored) == 2  # a program that failed to run would have been removed

"""The track-design optimiser and `railvib optimise`."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railvib_jax as rv
from optimise import optimizer
from optimise.cli import main
from optimise.problem import make_problem

SPEEDS = np.arange(80.0, 161.0, 10.0) / 3.6


def _problem(**kw):
    kw.setdefault("variables", ("ballast_stiffness", "ballast_damping"))
    return make_problem(rv.tracks.table1(), rv.vehicles.seed_wheel(), SPEEDS, **kw)


def test_step_compiles_once():
    problem = _problem()
    before = optimizer.TRACE_COUNT["step"]
    result = optimizer.optimise(problem, n_starts=2, max_steps=12, patience=100)
    assert result.steps == 12
    assert optimizer.TRACE_COUNT["step"] - before == 1


@pytest.mark.slow
def test_optimum_against_brute_force_grid():
    """Two variables: within 0.2 dB of a 48 x 48 grid's best (same objective), with fewer evaluations."""
    problem = _problem()
    result = optimizer.optimise(problem, n_starts=2, max_steps=150)
    g = np.linspace(0.0, 1.0, 48)
    grid = jnp.asarray(np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2))
    values = np.asarray(jax.jit(jax.vmap(lambda u: problem.aggregate(problem.levels(problem.to_track(u)))))(grid))
    feasible = np.asarray(jax.jit(jax.vmap(lambda u: problem.deflection_ratio(problem.to_track(u))))(grid)) <= 1
    best = np.min(np.where(feasible, values, np.inf))
    assert result.objective_db <= best + 0.2
    assert result.evaluations * 10 < grid.shape[0] * SPEEDS.size


def test_deflection_limit_never_violated_and_binds():
    problem = _problem(variables=("pad_stiffness", "ballast_stiffness"), max_deflection=1.2e-3)
    result = optimizer.optimise(problem, n_starts=2, max_steps=60)
    ratio = float(problem.deflection_ratio(problem.to_track(jnp.asarray(result.u))))
    assert ratio <= 1.0 and ratio > 0.97  # softening is limited by the deflection: it binds
    with pytest.raises(ValueError, match="no design within the bounds meets"):
        optimizer.optimise(_problem(max_deflection=1e-5), n_starts=1, max_steps=3)


def test_sensitivities_against_finite_differences():
    problem = _problem()
    result = optimizer.optimise(problem, n_starts=1, max_steps=1)
    u = result.u
    span = np.log(problem.upper) - np.log(problem.lower)
    f = jax.jit(lambda u: problem.aggregate(problem.levels(problem.to_track(u))))
    for i, name in enumerate(problem.variables):
        h = 1e-4
        du = np.zeros_like(u)
        du[i] = h
        lo = max(u[i] - h, 0.0)
        hi = min(u[i] + h, 1.0)
        d = (float(f(jnp.asarray(u - (u[i] - lo) * (du / h)))) - float(f(jnp.asarray(u + (hi - u[i]) * (du / h))))) / (lo - hi)
        fd = np.log(2.0) * d / span[i]
        assert result.sensitivities_db_per_doubling[name] == pytest.approx(fd, rel=1e-3, abs=1e-4)


def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["optimise", "--speeds", "80:160:20", "--vary", "pad_stiffness,ballast_damping", "--steps", "25", "--starts", "2", "--out", str(out), "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    for key in (
        "baseline_track", "recommended_track", "vehicle", "speeds_m_per_s", "baseline_levels_db",
        "recommended_levels_db", "objective", "constraints", "sensitivities_db_per_doubling",
    ):
        assert key in report
    assert set(report["recommended_track"]) >= set(rv.tracks.FLOAT_FIELDS)
    assert len(report["recommended_levels_db"]) == len(report["speeds_m_per_s"]) == 5
    assert report["objective"]["reduction_db"] >= 0
    defl = [c for c in report["constraints"] if c["name"] == "static_rail_deflection"][0]
    assert defl["value"] <= defl["limit"]
    assert json.loads((out / "report.json").read_text()) == report
    for name in ("levels.csv", "levels.png", "convergence.png"):
        assert (out / name).stat().st_size > 0
    # The recommendation really is better when re-evaluated with the full default solver.
    rec = rv.Track(**{k: v for k, v in report["recommended_track"].items()})
    base = rv.tracks.table1()
    amp = lambda t: np.array([float(rv.sleeper_passing_amplitude(t, rv.vehicles.seed_wheel(), v)) for v in report["speeds_m_per_s"]])  # noqa: E731
    assert np.max(amp(rec)) < np.max(amp(base))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--bounds", "pad_stiffness=-5e6:800e6"], "0 < LOW < HIGH"),
        (["--speeds", "250:50:5"], "reversed"),
        (["--speeds", "50:250:0"], "STEP must be > 0"),
        (["--speeds", "fast"], "START:STOP:STEP"),
        (["--vary", "pad_stifness"], "unknown track field 'pad_stifness'"),
        (["--track", "missing.toml"], "cannot read"),
        (["--max-deflection", "-1"], "--max-deflection must be > 0"),
        (["--aggregate", "traffic"], "needs --traffic"),
        (["--traffic", "nofile.csv", "--aggregate", "traffic"], "cannot read"),
        (["--load", "-3"], "--load -3 N must be > 0"),
        (["--speeds", "50:9000:50"], "above the valid range"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert main(["optimise", "--out", str(out)] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_traffic_mix(tmp_path, capsys):
    f = tmp_path / "traffic.csv"
    f.write_text("speed_km_per_h,share,static_load_N\n80,0.5,100000\n120,0.3,100000\n160,0.2,60000\n")
    out = tmp_path / "t"
    assert main(["optimise", "--aggregate", "traffic", "--traffic", str(f), "--vary", "ballast_damping", "--steps", "10", "--starts", "1", "--out", str(out), "--json"]) == 0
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
    batched = jax.vmap(lambda t: problem.aggregate(problem.levels(t)))(rv.tracks.stack([rv.Track(pad_stiffness=k) for k in pads]))
    for i, k in enumerate(pads):
        assert float(batched[i]) == pytest.approx(float(objective(rv.Track(pad_stiffness=k))), rel=1e-12)
    h = 1e-4
    fd = (float(objective(rv.Track(pad_stiffness=500e6 * (1 + h)))) - float(objective(rv.Track(pad_stiffness=500e6 * (1 - h))))) / (2 * h * 500e6)
    assert float(g.pad_stiffness) == pytest.approx(fd, rel=1e-4)


@pytest.mark.slow
def test_ballast_force_objective(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["optimise", "--objective", "ballast_force", "--vary", "ballast_stiffness", "--speeds", "80:160:40", "--steps", "15", "--starts", "1", "--out", str(out), "--json"]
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
    each objective alone; the noise proxy matches decay_rate directly."""
    from optimise.pareto import pareto_front

    problem = make_problem(rv.tracks.table1(), rv.vehicles.seed_wheel(), np.arange(150.0, 251.0, 25.0) / 3.6, variables=("pad_stiffness",))
    front, base = pareto_front(problem, n_points=5, max_steps=80)
    assert len(front) >= 2
    vib = [p["vibration_db"] for p in front]
    noise = [p["noise_db"] for p in front]
    assert vib == sorted(vib) and noise == sorted(noise, reverse=True)  # a trade-off, non-dominated
    pads = [float(problem.to_track(jnp.asarray(p["u"])).pad_stiffness) for p in front]
    assert pads[0] < pads[-1]  # soft pads for vibration, stiff pads for noise
    bands = np.array([250.0, 315.0, 400.0, 500.0, 630.0, 800.0, 1000.0, 1250.0, 1600.0, 2000.0])
    direct = 10 * np.log10(np.mean(1 / np.asarray(rv.decay_rate(rv.tracks.table1(), 2 * np.pi * bands))))
    assert base["noise_db"] == pytest.approx(direct, abs=1e-10)


def test_esd_noise_objective_matches_public_band_level():
    """--noise esd: the problem's noise level is the public band level (seed eq. 24) of the
    rail at mid-span, top speed, 700-1400 Hz, seed spectrum, the wheel on a Hertz contact at its
    static load; its gradient is finite; a bad --noise is rejected before any work."""
    from optimise.problem import ESD_BAND_HZ, ESD_HARMONICS, ESD_POINTS

    track, wheel = rv.tracks.table1(), rv.vehicles.seed_wheel()
    problem = make_problem(track, wheel, np.array([100.0, 200.0]) / 3.6, noise="esd", variables=("pad_stiffness",))
    hertz = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))
    direct = rv.band_level(track, hertz, rv.roughness.seed_spectrum(), 0.325, 200 / 3.6, band_hz=ESD_BAND_HZ,
                           n_max=ESD_HARMONICS, points_per_band=ESD_POINTS, n_panels=4, n_nodes=12)
    assert float(problem.noise_level(track)) == pytest.approx(float(direct), abs=1e-9)
    grad = jax.grad(lambda u: problem.noise_level(problem.to_track(u)))(jnp.array([0.5]))
    assert np.all(np.isfinite(np.asarray(grad)))
    with pytest.raises(ValueError, match="--noise 'loud'"):
        make_problem(track, wheel, np.array([100.0]) / 3.6, noise="loud")

"""`railvib optimise` in construction mode: catalogues, site vs construction, constraints, cost,
the ranking against brute force, and its refusals."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from references import static_checks as reference

import railvib_jax as rv
from optimise import catalogue as cat_mod
from optimise.catalogue import Construction, Site, build_track, cost_per_km, load_catalogue
from optimise.cli import main
from optimise.construction import Limits, eisenmann_factor, search

SMALL_SLEEPERS = """
[RFI-240]
model = "beam"
mass = 348.0
length = 2.4
bending_stiffness = 9.85e6
bearing_area = 0.72
rail_seat_moment = 19.0e3
centre_negative_moment = 19.0e3
centre_positive_moment = 13.3e3
cost = 1.0
"""


@pytest.fixture
def small_catalogue(tmp_path):
    """Two rails (shipped), two pads, one sleeper, two under-sleeper pads (+ none): 12 combinations."""
    folder = tmp_path / "cat"
    folder.mkdir()
    pads = (cat_mod.SHIPPED / "pads.toml").read_text()
    keep = []
    for block in pads.split("\n["):
        if block.startswith(("medium-eva]", "soft-rubber]")) or block.startswith("#"):
            keep.append(block)
    (folder / "pads.toml").write_text("\n[".join(keep))
    (folder / "sleepers.toml").write_text(SMALL_SLEEPERS)
    usps = (cat_mod.SHIPPED / "usps.toml").read_text()
    (folder / "usps.toml").write_text("\n[".join(b for b in usps.split("\n[") if not b.startswith("stiff]")))
    rails = (cat_mod.SHIPPED / "rails.toml").read_text()
    (folder / "rails.toml").write_text("\n[".join(b for b in rails.split("\n[") if not b.startswith("49E1]")))
    return folder


def test_catalogue_items_and_sources():
    """Every shipped item parses, every value carries a source comment in its file, and the
    construction's track puts the site's bed under the chosen sleeper (the site is not chosen)."""
    cat = load_catalogue()
    assert {"60E1", "54E1", "49E1"} <= set(cat.rails) and "none" in cat.choices("usps")
    for kind in cat_mod.KINDS:
        text = (cat_mod.SHIPPED / f"{kind}.toml").read_text()
        assert text.lstrip().startswith("#") and "Source" in text or "EN " in text
    site = Site(bed_modulus=0.15e9, scenarios=(0.5, 1.0, 2.0))
    c = Construction("60E1", "medium-rubber", "RFI-240", "medium", 0.6)
    for e in site.scenarios:
        t = build_track(cat, site, c, e)
        width = cat.sleepers["RFI-240"].bearing_area / cat.sleepers["RFI-240"].length
        assert t.ballast_stiffness == pytest.approx(0.15e9 * e * width, rel=1e-15)
        assert t.ballast_damping == pytest.approx(site.damping_time * t.ballast_stiffness, rel=1e-15)
        assert t.usp_compliance == pytest.approx(1.0 / (cat.usps["medium"].bedding_modulus * width), rel=1e-15)
        assert t.pad_static_stiffness == pytest.approx(cat.pads["medium-rubber"].static_stiffness, rel=1e-15)
    # A three-layer site: ballast mass per metre of sleeper and the subgrade under it follow the sleeper's width.
    layered = Site(ballast_mass=1500.0, subgrade_modulus=0.4e9)
    t = build_track(cat, layered, c, 2.0)
    assert t.ballast_mass_per_length == pytest.approx(1500.0 * width, rel=1e-15)
    assert t.subgrade_compliance == pytest.approx(1.0 / (0.4e9 * 2.0 * width), rel=1e-15)
    # Cost per km: two rails, 1000/l sleepers with two pads and the USPs of each.
    per = cat.sleepers["RFI-240"].cost + 2 * cat.pads["medium-rubber"].cost + cat.usps["medium"].cost
    assert cost_per_km(cat, c) == pytest.approx(2000 * cat.rails["60E1"].cost + per * 1000 / 0.6, rel=1e-15)


def test_eisenmann_factor():
    # 1 + 3 x 0.1 x (1 + (V - 60)/140): 1.3 up to 60 km/h, 1.6 at 200 km/h; above 200 km/h the
    # speed term extrapolated (default) or held; poor track (s = 0.3) at 95.5 % (t = 2).
    assert eisenmann_factor(40) == pytest.approx(1.3)
    assert eisenmann_factor(200) == pytest.approx(1.6)
    assert eisenmann_factor(300) == pytest.approx(1 + 0.3 * (1 + 240 / 140))
    assert eisenmann_factor(300, above_200="hold") == pytest.approx(1.6)
    assert eisenmann_factor(130, "poor", "95.5") == pytest.approx(1 + 2 * 0.3 * 1.5)


def _brute_force(cat, site, combos, baseline, train, speeds, limits, spacings):
    """Every combination at every spacing with the whole train, through public functions only:
    robust objective (1 dB smooth maxima over wheels, speeds, scenarios), every constraint."""
    level = jax.jit(
        lambda t: jax.vmap(lambda v: rv.sleeper_passing_amplitude(t, train, v, n_harmonics=3))(jnp.asarray(speeds))
    )
    static = jax.jit(lambda t: (rv.static_response(t, train), rv.rolling_noise_proxy(t)))
    smax = lambda x, axis: np.log(np.mean(np.exp(x), axis=axis))  # noqa: E731 (tau = 1 dB)

    def assess(c):
        objs, ok = [], True
        for e in site.scenarios:
            t = build_track(cat, site, c, e)
            db = 20 * np.log10(np.asarray(level(t)) / 1e-6)  # (S, W)
            objs.append(smax(smax(db, 1), 0))
            noise = static(t)[1]
            b_noise = float(static(build_track(cat, site, baseline, e))[1])
            ok &= float(noise) <= b_noise + limits.noise_margin_db + 1e-12
        ok &= reference.all_hold(*reference.checks(cat, site, c, train, limits, site.scenarios))
        ok &= cost_per_km(cat, c) <= limits.max_cost
        return np.array(objs), ok

    base_objs = assess(baseline)[0]  # a recommendation lowers the level in every scenario
    best = {}
    for combo in combos:
        for x in spacings:
            objs, ok = assess(Construction(*combo, float(x)))
            ok &= bool(np.all(objs <= base_objs + 1e-9))
            obj = smax(objs, 0)
            if ok and (combo not in best or obj < best[combo][0]):
                best[combo] = (obj, float(x))
    return sorted(best.items(), key=lambda kv: kv[1][0])


@pytest.mark.slow
def test_ranking_matches_brute_force(small_catalogue):
    """The search (screen on a 5 cm grid with one wheel, refine on 1 cm with the bogie) ranks
    the small catalogue's 12 combinations as an enumeration of every construction does."""
    cat = load_catalogue(small_catalogue)
    site = Site()
    combos, _ = cat_mod.combinations(cat)
    assert len(combos) == 12
    baseline = Construction("54E1", "medium-eva", "RFI-240", "none", 0.65)
    train = rv.trains.bogie(rv.vehicles.seed_wheel())
    speeds = np.array([80.0, 120.0, 160.0]) / 3.6
    # A 3 dB noise margin and 1.5 x the baseline's cost: with the defaults (0 dB, 1.25 x) this
    # small catalogue leaves fewer than three combinations to rank.
    limits = Limits(
        dynamic_factor=eisenmann_factor(160), max_cost=1.5 * cost_per_km(cat, baseline), noise_margin_db=3.0
    )
    ranking, base, info = search(
        cat, site, train, speeds, combos=combos, baseline=baseline, spacing_bounds=(0.56, 0.63), limits=limits
    )
    spacings = np.round(np.arange(0.56, 0.63 + 1e-9, 0.01), 6)
    brute = _brute_force(cat, site, combos, baseline, train, speeds, limits, spacings)
    got = [
        ((c.rail, c.pad, c.sleeper, c.usp), c.spacing, o) for c, o in zip(ranking.constructions, ranking.objective_db)
    ]
    assert len(got) == len(brute) >= 3
    for (combo, spacing, obj), (b_combo, (b_obj, b_spacing)) in zip(got[:3], brute[:3]):
        assert combo == b_combo and spacing == pytest.approx(b_spacing)
        # The same model (N = 3): the only difference is the order of the smooth maxima's sums.
        assert obj == pytest.approx(b_obj, abs=1e-9)


@pytest.mark.slow
def test_cli_construction_end_to_end(small_catalogue, tmp_path, capsys):
    """The default mode recommends catalogue items meeting every constraint on every site
    scenario, ranks the top three, and reports every metric for baseline and recommendation;
    the constraint values it reports agree with the public static response."""
    out = tmp_path / "run"
    decay = _write(tmp_path / "decay.csv", "band_hz,min_decay_db_per_m\n500,0.5\n1000,0.8\n")
    argv = [
        "optimise",
        "--catalogue",
        str(small_catalogue),
        "--speeds",
        "80:160:40",
        "--out",
        str(out),
        "--json",
        "--pareto",
        "2",
        "--noise-margin",
        "3",
        "--min-decay",
        str(decay),
        "--wheel-mass-range",
        "500:900",
        "--custom-pad",
        "100:150",
        "--custom-pad-like",
        "soft-rubber",
    ]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    # Robust over three unsprung masses; the decay-rate limit is checked (worst shortfall <= 0).
    assert [w["wheels"][0]["mass"] for w in report["unsprung_mass_variants"]] == [500.0, 700.0, 900.0]
    assert "unsprung masses" in report["objective"]["robust_over"]
    decay_row = [x for x in report["recommendation"]["constraints"] if x["name"] == "decay"][0]
    assert decay_row["holds"] and decay_row["limit"] == 0.0
    # Custom pads on a 15 % log grid between 100 and 150 MN/m joined the catalogue's pads.
    # (100 to 150 MN/m in 15 % steps: 4 pads), so 2 rails x 6 pads x 1 sleeper x 3 USP choices.
    assert report["search"]["combinations"] == 36
    assert report["mode"] == "construction" and len(report["ranking"]) == 3
    from optimise.inputs import _with_specified

    cat = _with_specified(load_catalogue(small_catalogue), "pads", "100:150", "soft-rubber")
    rec = report["recommendation"]["construction"]
    assert (
        rec["rail"]["name"] in cat.rails
        and rec["rail_pad"]["name"] in cat.pads
        and rec["sleeper"]["name"] in cat.sleepers
    )
    assert all(c["holds"] for t in report["ranking"] for c in t["constraints"])
    assert report["objective"]["reduction_db"] > 0
    for m in report["metrics"].values():
        assert len(m["baseline_db"]) == 3 and len(m["baseline_db"][0]) == 3
    # Levels fall in every site scenario (the robust objective's quantity).
    d = report["metrics"]["displacement"]
    assert all(r < b for r, b in zip(d["max_over_speeds_recommended_db"], d["max_over_speeds_baseline_db"]))
    # Reported constraints against the public static response of the named construction.
    c = Construction(
        rec["rail"]["name"],
        rec["rail_pad"]["name"],
        rec["sleeper"]["name"],
        (rec["under_sleeper_pad"] or {"name": "none"})["name"],
        rec["sleeper_spacing_m"],
    )
    train = rv.trains.bogie(rv.vehicles.seed_wheel())
    values = {x["name"]: x for x in report["recommendation"]["constraints"]}
    limits = Limits(
        dynamic_factor=report["loads"]["dynamic_factor"],
        track_stiffness=report["loads"]["track_stiffness_window_N_per_m"],
    )
    worst, limit = reference.checks(cat, Site(), c, train, limits)
    for k, v in worst.items():
        assert values[k]["value"] == pytest.approx(v, rel=1e-12) and values[k]["limit"] == pytest.approx(
            limit[k], rel=1e-15
        ), k
        assert values[k]["load_combination"], k
    for name in report["files"]:
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "report.json").read_text())["ranking"] == report["ranking"]


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "case, message",
    [
        ("unknown-pad", "--pads 'nosuch' is not in the catalogue"),
        ("pad-without-stiffness", "needs static_stiffness [N/m]"),
        ("binary-toml", "not a text (UTF-8) TOML file"),
        pytest.param("infeasible", "no construction of the catalogue meets every constraint", marks=pytest.mark.slow),
        ("baseline", "--baseline 'x,y': expected RAIL,PAD,SLEEPER,USP,SPACING_m"),
        ("spacing", "--spacing '0.7:0.5': need 0.3 <= LOW <= HIGH <= 1.2 m"),
        ("bounds", "--bounds applies to field mode"),
        ("scenarios", "--site-scenarios '0.5,-1'"),
        (
            "axle-rating",
            "--pads: no pad in the catalogue is rated for this line: medium-eva: fastening category D (EN 13481-2)",
        ),
        ("speed-rating", "--rails: no rail in the catalogue is rated for this line: 54E1: rated for 160 km/h"),
    ],
)
def test_construction_bad_input(case, message, tmp_path, capsys, small_catalogue):
    """One line naming the option or file, exit code 2, nothing written."""
    out = tmp_path / "never"
    argv = ["optimise", "--out", str(out), "--speeds", "80:160:40", "--catalogue", str(small_catalogue)]
    if case == "unknown-pad":
        argv += ["--pads", "nosuch"]
    elif case == "pad-without-stiffness":
        _write(small_catalogue / "pads.toml", "[odd]\nloss_factor = 0.2\n")
    elif case == "binary-toml":
        (small_catalogue / "sleepers.toml").write_bytes(b"\xff\xfe\x00binary")
    elif case == "infeasible":
        argv += ["--max-deflection", "0.05"]
    elif case == "baseline":
        argv += ["--baseline", "x,y"]
    elif case == "spacing":
        argv += ["--spacing", "0.7:0.5"]
    elif case == "bounds":
        argv += ["--bounds", "pad_stiffness=1e8:2e8"]
    elif case == "scenarios":
        argv += ["--site-scenarios", "0.5,-1"]
    elif case == "axle-rating":
        argv += ["--axle-load", "30"]
    elif case == "speed-rating":  # a railway's own rating in the user's rails file
        rails = (small_catalogue / "rails.toml").read_text().replace("[54E1]\n", "[54E1]\nmax_speed = 160.0\n")
        _write(small_catalogue / "rails.toml", rails)
        argv += ["--rails", "54E1", "--speeds", "200:300:50"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("railvib: error:") and message in err[-1] and not any("Traceback" in line for line in err)
    assert not out.exists()


@pytest.mark.slow
def test_ground_objective_and_band_constraint_end_to_end(small_catalogue, tmp_path, capsys):
    """--objective ground-force with --band-margin: every ranked construction's bands stay within
    the margin of the baseline's, and rank 1's objective is what the public
    ground_force_bands gives for its tracks (energy over the bands, 1 dB smooth maxima over
    speeds and scenarios); the report says what decided and lists the tie group by cost."""
    from optimise.inputs import DEFAULT_ROUGHNESS
    from optimise.tables import read_roughness_csv

    argv = [
        "optimise",
        "--catalogue",
        str(small_catalogue),
        "--speeds",
        "80:160:40",
        "--out",
        str(tmp_path / "g"),
        "--json",
        "--noise-margin",
        "3",
        "--objective",
        "ground-force",
        "--bands",
        "20:100",
        "--band-margin",
        "3",
    ]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    for t in report["ranking"]:
        band = [x for x in t["constraints"] if x["name"] == "ground_bands"][0]
        assert band["holds"] and band["limit"] == 3.0
    rec = report["recommendation"]["construction"]
    cat = load_catalogue(small_catalogue)
    c = Construction(
        rec["rail"]["name"],
        rec["rail_pad"]["name"],
        rec["sleeper"]["name"],
        (rec["under_sleeper_pad"] or {"name": "none"})["name"],
        rec["sleeper_spacing_m"],
    )
    train = rv.trains.bogie(rv.vehicles.seed_wheel())
    rough = read_roughness_csv(DEFAULT_ROUGHNESS)
    speeds = np.array([80.0, 120.0, 160.0]) / 3.6
    bands = rv.third_octave_bands(20, 100)
    radius = (3.0 * 100e3 * math.sqrt(0.46 * 0.30) / (4.0 * 2.1e11 / (2.0 * (1.0 - 0.3**2)))) ** (1.0 / 3.0)
    smax = lambda x: np.log(np.mean(np.exp(x)))  # noqa: E731 (tau = 1 dB)
    per_scenario = []
    for e in (0.5, 1.0, 2.0):
        g = rv.ground_force_bands(
            build_track(cat, Site(), c, e),
            train,
            rough,
            speeds,
            bands,
            spread=rv.train_spread(train, 0.03, 0.03),
            spacing_half_width=0.01,
            contact_radius=radius,
        )
        per_scenario.append(smax(10 * np.log10(np.sum(np.asarray(g.total), axis=-1))))
    assert report["recommendation"]["objective_db"] == pytest.approx(smax(np.array(per_scenario)), abs=1e-6)
    d = report["decision"]
    assert (
        d["decided_by"] in ("the physics", "the spacing bound", "the cost cap", "a constraint", "nothing better")
        and d["text"]
    )
    costs = [t["cost_per_km"] for t in d["tie_group"]]
    assert costs == sorted(costs) and any(t["construction"] == c.label() for t in d["tie_group"])


@pytest.mark.slow
def test_train_ballast_force_no_longer_gains_from_one_exact_geometry():
    """The issue's metro coach on a soft site: bogie centres 12.6 m on 0.56 m sleepers are 22.5
    bays, so at that exact geometry the two bogies' ballast forces cancel.  Summed as the
    fleet's expected energy at the worst laid spacing (T29), the level at 12.6 m and at 12.3 m
    differ by less than the 3 dB two equal incoherent bogies can swing, while the coherent
    sums at the exact geometries differ by far more."""
    from optimise.construction import Ground

    cat = load_catalogue()
    site = Site(bed_modulus=0.1e9)
    c = Construction("60E1", "hard-hdpe", "M248", "none", 0.56)
    track = build_track(cat, site, c, 1.0)
    wheel = rv.vehicles.rigid_wheel(600.0, 65e3)
    ground = Ground(roughness=None, bands_hz=None)
    levels, exact = [], []
    for centres in (12.6, 12.3):
        coach = rv.trains.coach(wheel, 2.1, centres)
        terms = jax.jit(lambda t, v: rv.ballast_force(t, coach, v, n_harmonics=3, per_wheel=True))(track, 60 / 3.6)
        spread = ground.spread(coach)
        chi = np.asarray(rv.position_coherence(spread, 2 * np.pi / 0.56)) * np.ones((4, 4))
        from railvib_jax._ground import laid_spacing_energy

        levels.append(
            10 * np.log10(float(laid_spacing_energy(terms, coach.positions, 0.56, ground.spacing_half_width, chi)))
        )
        exact.append(20 * np.log10(abs(complex(np.sum(terms)))))
    assert abs(levels[0] - levels[1]) < 3.0, levels
    assert abs(exact[0] - exact[1]) > 10.0, exact


@pytest.mark.slow
def test_gradient_spacing_optimum_against_a_dense_grid(small_catalogue):
    """The gradient-driven continuous spacing optimum (polish_continuous) of the screen objective
    against a dense 1 mm grid of the same objective through public functions (sleeper_passing
    amplitude of the heaviest wheel, 1 dB smooth maxima over speeds and scenarios), and its slope
    against central finite differences (step 0.1 mm: error ~ h^2 J''' / 6 < 1e-6 dB/m)."""
    from optimise.construction import Start, polish_continuous

    cat = load_catalogue(small_catalogue)
    site = Site()
    wheel = rv.vehicles.seed_wheel()
    speeds = np.array([80.0, 120.0, 160.0]) / 3.6
    combo = ("60E1", "soft-rubber", "RFI-240", "none")
    lo, hi = 0.58, 0.70
    level = jax.jit(
        lambda t: jax.vmap(lambda v: rv.sleeper_passing_amplitude(t, wheel, v, n_harmonics=3))(jnp.asarray(speeds))
    )
    smax = lambda x: np.log(np.mean(np.exp(x)))  # noqa: E731

    def objective(x):
        per = [
            smax(20 * np.log10(np.asarray(level(build_track(cat, site, Construction(*combo, float(x)), e))) / 1e-6))
            for e in site.scenarios
        ]
        return smax(np.array(per))

    grid = np.round(np.arange(lo, hi + 1e-9, 0.001), 6)
    values = np.array([objective(x) for x in grid])
    x_grid = grid[np.argmin(values)]
    w, scale = np.full(3, 1 / 3), np.ones(3)
    coarse = np.round(np.arange(lo, hi + 1e-9, 0.05), 6)  # the search starts from the best screened (5 cm) spacing
    start = float(coarse[np.argmin([objective(x) for x in coarse])])
    p = polish_continuous(
        cat,
        site,
        [Start(combo, start, (lo, hi))],
        wheel,
        speeds,
        objective="displacement",
        aggregation="smoothmax",
        weights=w,
        load_scale=scale,
    )
    x, fx = p.spacing, p.objective_db
    assert fx[0] == pytest.approx(objective(x[0]), abs=1e-9)
    assert fx[0] <= values.min() + 1e-3  # as good as the 1 mm grid's best, to its resolution
    assert abs(x[0] - x_grid) <= 2e-3 or min(abs(x[0] - lo), abs(x[0] - hi)) < 1e-9
    assert np.isnan(p.pad_static_stiffness[0]) and np.isnan(p.usp_bedding_modulus[0])  # catalogue products: not free
    h = 1e-4
    x0 = 0.62
    g = polish_continuous(
        cat,
        site,
        [Start(combo, x0, (x0, x0))],
        wheel,
        speeds,
        objective="displacement",
        aggregation="smoothmax",
        weights=w,
        load_scale=scale,
        iterations=0,
    ).slope_spacing
    fd = (objective(x0 + h) - objective(x0 - h)) / (2 * h)
    assert g[0] == pytest.approx(fd, rel=1e-5, abs=1e-4)


@pytest.mark.slow
def test_gradient_pad_stiffness_and_spacing_against_a_dense_grid():
    """A specified pad's static stiffness and the spacing chosen together by the gradient
    (polish_continuous) against a brute-force grid of the same objective (2 mm x 4 % over the
    box, then 0.25 mm x 0.5 % around its best), built through the catalogue and public functions.
    At 80-120 km/h the displacement at f_s has an interior optimum in the pad stiffness (a flat
    one: the location is checked against the grid's set within 5 mdB of its best).  The slopes
    against central finite differences (step 1e-4: error ~1e-8)."""
    import dataclasses

    from optimise.catalogue import specified_pad
    from optimise.construction import CUSTOM_STEP, Start, polish_continuous

    cat = load_catalogue()
    pad = lambda k: specified_pad(cat.pads["soft-rubber"], k)  # noqa: E731
    start_pad, other = pad(150e6), pad(80e6)
    cat = dataclasses.replace(cat, pads={**cat.pads, start_pad.name: start_pad, other.name: other})
    site = Site()
    wheel = rv.vehicles.seed_wheel()
    speeds = np.array([80.0, 100.0, 120.0]) / 3.6
    combo = ("60E1", start_pad.name, "RFI-240", "none")
    box_l, box_k = (0.64, 0.70), (40e6, 600e6)
    bases = [build_track(cat, site, Construction(*combo, 0.6), e) for e in site.scenarios]
    amp = jax.jit(
        jax.vmap(
            lambda l, k, t: jax.vmap(
                lambda v: rv.sleeper_passing_amplitude(
                    dataclasses.replace(t, sleeper_spacing=l, pad_stiffness=k * start_pad.dynamic_ratio),
                    wheel,
                    v,
                    n_harmonics=3,
                )
            )(jnp.asarray(speeds)),
            in_axes=(0, 0, None),
        )
    )
    smax = lambda x, axis: np.log(np.mean(np.exp(x), axis=axis))  # noqa: E731

    def objective(ls, ks):
        per = np.stack(
            [smax(20 * np.log10(np.asarray(amp(jnp.asarray(ls), jnp.asarray(ks), t)) / 1e-6), -1) for t in bases],
            axis=-1,
        )
        return smax(per, -1)

    # One grid point as a construction of its own through the catalogue: the field replacement is that construction.
    direct = [
        np.asarray(
            jax.vmap(
                lambda v: rv.sleeper_passing_amplitude(
                    build_track(cat, site, Construction("60E1", other.name, "RFI-240", "none", 0.63), e),
                    wheel,
                    v,
                    n_harmonics=3,
                )
            )(jnp.asarray(speeds))
        )
        for e in site.scenarios
    ]
    expected = smax(np.stack([smax(20 * np.log10(d / 1e-6), -1) for d in direct]), 0)
    assert objective(np.array([0.63]), np.array([80e6]))[0] == pytest.approx(expected, abs=1e-9)
    L, K = np.meshgrid(np.arange(box_l[0], box_l[1] + 1e-9, 0.002), np.geomspace(*box_k, 60), indexing="ij")
    coarse = objective(L.ravel(), K.ravel())
    i = int(np.argmin(coarse))
    l0, k0 = L.ravel()[i], K.ravel()[i]
    L, K = np.meshgrid(
        np.clip(l0 + 0.00025 * np.arange(-8, 9), *box_l),
        np.clip(k0 * 1.005 ** np.arange(-16, 17), *box_k),
        indexing="ij",
    )
    fine = objective(L.ravel(), K.ravel())
    f_grid = fine.min()
    near = fine <= f_grid + 5e-3
    k_near, l_near = K.ravel()[near], L.ravel()[near]
    assert box_k[0] * 1.2 < k_near.min() and k_near.max() < box_k[1] / 1.2  # the optimum in the stiffness is interior
    w, scale = np.full(3, 1 / 3), np.ones(3)
    # The start as the screen gives it (a 5 cm spacing, a 15 % grid pad): 0.65 m, 150 MN/m.
    p = polish_continuous(
        cat,
        site,
        [Start(combo, 0.65, box_l, box_k)],
        wheel,
        speeds,
        objective="displacement",
        aggregation="smoothmax",
        weights=w,
        load_scale=scale,
        iterations=8,
    )
    assert p.objective_db[0] == pytest.approx(objective(p.spacing, p.pad_static_stiffness)[0], abs=1e-9)
    assert p.objective_db[0] <= f_grid + 2e-3  # as good as the grid's best, to its resolution
    assert k_near.min() / 1.005 <= p.pad_static_stiffness[0] <= k_near.max() * 1.005
    assert l_near.min() - 2.5e-4 <= p.spacing[0] <= l_near.max() + 2.5e-4
    # The slopes at an interior point against central differences (the pad's per factor CUSTOM_STEP).
    x0, k_0 = 0.63, 80e6
    q = polish_continuous(
        cat,
        site,
        [Start(("60E1", other.name, "RFI-240", "none"), x0, (0.5, 0.8), (k_0 / 10, k_0 * 10))],
        wheel,
        speeds,
        objective="displacement",
        aggregation="smoothmax",
        weights=w,
        load_scale=scale,
        iterations=0,
    )
    h = 1e-4
    fd_l = (objective(np.array([x0 + h]), np.array([k_0]))[0] - objective(np.array([x0 - h]), np.array([k_0]))[0]) / (
        2 * h
    )
    f_k = objective(np.array([x0, x0]), k_0 * np.exp(np.array([h, -h])))
    fd_k = (f_k[0] - f_k[1]) / (2 * h) * math.log(CUSTOM_STEP)
    assert q.slope_spacing[0] == pytest.approx(fd_l, rel=1e-5, abs=1e-4)
    assert q.slope_pad[0] == pytest.approx(fd_k, rel=1e-5, abs=1e-6)


FLEET = """
[[vehicle]]
name = "metro-A"
share = 0.7
configuration = "bogie"
load = 65000.0
axle_spacing = 2.1

[[vehicle]]
name = "metro-B"
share = 0.3
configuration = "bogie"
load = 90000.0
axle_spacing = 2.5
"""


def _fleet_args(**kw):
    import argparse

    base = dict(
        vehicle="bogie",
        wheel="seed",
        wheel_mass=None,
        load=None,
        contact_stiffness=None,
        axle_spacing=2.5,
        bogie_spacing=17.5,
    )
    return argparse.Namespace(**(base | kw))


@pytest.mark.parametrize(
    "text, match",
    [
        ('[[vehicle]]\nname = "a"\nshare = -1\n', "share"),
        ('[[vehicle]]\nname = "a"\nshare = 1\nspeed = 3\n', "unknown key 'speed'"),
        ('[[vehicle]]\nname = "a"\nshare = 1\n[[vehicle]]\nname = "a"\nshare = 1\n', "unique"),
        ('[[vehicle]]\nname = "a"\nshare = 1\naxle_spacing = "2"\n', "axle_spacing"),
        ('[[vehicle]]\nname = "a"\nshare = 1\nconfiguration = "tram"\n', "configuration"),
        ("vehicle = 3\n", r"\[\[vehicle\]\]"),
        ("[[vehicle\n", "not valid TOML"),
    ],
)
def test_fleet_file_refusals_name_the_vehicle_and_key(tmp_path, text, match):
    from optimise.inputs import read_fleet

    path = tmp_path / "fleet.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_fleet(_fleet_args(), str(path))
    with pytest.raises(ValueError, match="--load and --fleet"):
        path.write_text(FLEET)
        read_fleet(_fleet_args(load=1e5), str(path))


@pytest.mark.slow
def test_fleet_levels_are_the_share_weighted_energy_mean_and_constraints_hold_for_each(small_catalogue, tmp_path):
    """evaluate() with a fleet against each vehicle alone: the levels combine as the energy mean
    weighted by the shares, each vehicle's levels are kept, and each static constraint is the
    worse of the two vehicles'."""
    from optimise.construction import evaluate
    from optimise.inputs import read_fleet

    path = tmp_path / "fleet.toml"
    path.write_text(FLEET)
    vehicles, shares = read_fleet(_fleet_args(), str(path))
    assert shares == pytest.approx([0.7, 0.3])
    cat = load_catalogue(small_catalogue)
    site = Site()
    cs = [
        Construction("60E1", "medium-eva", "RFI-240", "none", 0.6),
        Construction("54E1", "soft-rubber", "RFI-240", "none", 0.65),
    ]
    base = Construction("54E1", "medium-eva", "RFI-240", "none", 0.65)
    speeds = np.array([80.0, 120.0]) / 3.6
    limits = Limits(max_cost=1e9)
    both, _ = evaluate(
        cat,
        site,
        cs,
        vehicles[0],
        speeds,
        baseline=base,
        limits=limits,
        level_vehicles=vehicles,
        shares=shares,
        constraint_vehicles=vehicles,
    )
    alone = [evaluate(cat, site, cs, v, speeds, baseline=base, limits=limits)[0] for v in vehicles]
    expected = 10 * np.log10(0.7 * 10 ** (alone[0].levels_db / 10) + 0.3 * 10 ** (alone[1].levels_db / 10))
    np.testing.assert_allclose(both.levels_db, expected, rtol=0, atol=1e-10)
    # Each vehicle's own levels are kept (one block of scenarios per vehicle): the search's check that none gets louder.
    np.testing.assert_allclose(
        both.vehicle_levels_db, np.concatenate([a.levels_db for a in alone], axis=1), rtol=0, atol=1e-10
    )
    for name in ("deflection", "sleeper_rail_seat_moment", "ballast_pressure", "formation_pressure", "rail_stress"):
        np.testing.assert_allclose(
            both.values[name], np.maximum(alone[0].values[name], alone[1].values[name]), rtol=1e-13
        )


def test_kb_weighting_is_din_4150_2s():
    """|H_KB|^2 = 1/(1 + (5.6/f)^2) at the band centres: -3 dB at 5.6 Hz, 0.1 dB at 50 Hz."""
    from optimise.construction import Ground

    g = Ground(
        roughness=None, bands_hz=np.array([[5.6 / 1.0001, 5.6 * 1.0001], [50 / 1.0001, 50 * 1.0001]]), weighting="kb"
    )
    db = 10 * np.log10(g.band_weights())
    assert db[0] == pytest.approx(-3.0103, abs=1e-3) and db[1] == pytest.approx(
        -10 * np.log10(1 + (5.6 / 50) ** 2), abs=1e-6
    )
    assert np.all(Ground(roughness=None, bands_hz=g.bands_hz).band_weights() == 1.0)


@pytest.mark.slow
def test_cli_fleet_and_specified_products(small_catalogue, tmp_path, capsys):
    """The CLI with a fleet and with a specified pad and USP (--custom-pad, --custom-usp): no
    vehicle type of the fleet gets louder at rank 1 (each one's level change per scenario is
    reported and <= 0), and every ranked specified product is what can be ordered (two
    significant figures) and meets the static limits at both ends of its +-15 % tolerance and of
    the +-10 mm laying tolerance (the public static response of the named track, every vehicle)."""
    import dataclasses

    from optimise.catalogue import specified_pad, specified_usp
    from optimise.construction import SPECIFIED_TOLERANCE
    from optimise.inputs import read_fleet

    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    out = tmp_path / "run"
    argv = [
        "optimise",
        "--catalogue",
        str(small_catalogue),
        "--speeds",
        "60:100:20",
        "--out",
        str(out),
        "--json",
        "--fleet",
        str(fleet),
        "--rails",
        "60E1",
        "--pads",
        "medium-eva",
        "--custom-pad",
        "80:300",
        "--custom-pad-like",
        "soft-rubber",
        "--usps",
        "none",
        "--custom-usp",
        "0.1:0.2",
        "--custom-usp-like",
        "soft",
        "--noise-margin",
        "3",
        "--max-cost",
        "1e9",
    ]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    fleet_rows = report["fleet"]
    assert [f["share"] for f in fleet_rows] == pytest.approx([0.7, 0.3])
    assert (
        all(d <= 1e-9 for f in fleet_rows for d in f["level_change_db"]) and len(fleet_rows[0]["level_change_db"]) == 3
    )
    rise = [x for x in report["recommendation"]["constraints"] if x["name"] == "level_vs_baseline"][0]
    assert (
        rise["value"] == pytest.approx(max(max(f["level_change_db"]) for f in fleet_rows), abs=1e-9)
        or rise["value"] <= 0
    )
    vehicles, _ = read_fleet(_fleet_args(), str(fleet))
    cat = load_catalogue(small_catalogue)
    specified = 0
    for t in report["ranking"]:
        c = t["construction"]
        pad, usp = c["rail_pad"], c["under_sleeper_pad"]
        pads = [cat.pads[pad["name"]]] if pad["name"] in cat.pads else None
        if pads is None:
            k = pad["static_stiffness"]
            assert float(f"{k:.2g}") == pytest.approx(k, rel=1e-12)  # what can be ordered
            pads = [
                specified_pad(cat.pads["soft-rubber"], k * f)
                for f in (1 - SPECIFIED_TOLERANCE, 1 + SPECIFIED_TOLERANCE)
            ]
            specified += 1
        usps = [None] if usp is None else [cat.usps[usp["name"]]] if usp["name"] in cat.usps else None
        if usps is None:
            m = usp["bedding_modulus"]
            assert float(f"{m:.2g}") == pytest.approx(m, rel=1e-12)
            usps = [specified_usp(cat.usps["soft"], m * f) for f in (1 - SPECIFIED_TOLERANCE, 1 + SPECIFIED_TOLERANCE)]
            specified += 1
        for p in pads:
            for u in usps:
                extra = {p.name: p}
                cat2 = dataclasses.replace(
                    cat, pads={**cat.pads, **extra}, usps={**cat.usps, **({} if u is None else {u.name: u})}
                )
                for dx in (-0.01, 0.0, 0.01):
                    x = round(c["sleeper_spacing_m"] + dx, 6)
                    if not 0.55 - 1e-9 <= x <= 0.70 + 1e-9:
                        continue
                    construction = Construction("60E1", p.name, "RFI-240", "none" if u is None else u.name, x)
                    for e in (0.5, 1.0, 2.0):
                        for v in vehicles:
                            r = rv.static_response(build_track(cat2, Site(), construction, e), v)
                            assert float(r.deflection) <= 2e-3 * (1 + 1e-9)
                            q = 2.5 * float(r.rail_seat_load)  # AS 1085.14's impact factor
                            assert q * (2.4 - 1.5) / 8 <= cat.sleepers["RFI-240"].rail_seat_moment * (1 + 1e-9)
    assert specified, "no specified product ranked: the case does not test them"
    spec = report["specification"]
    assert "kN/mm" in spec["text"] and "sleeper spacing" in spec["text"]

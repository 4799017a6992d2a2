"""The catalogues as the standards and data sheets state them: a pad's quoted dynamic stiffness
matched at its test frequency, retired keys refused by name, the line's ratings (EN 13481-2
fastening categories, EN 15528 axle loads), and a sleeper too weak for the line refused by the
check that refuses it."""

import math

import numpy as np
import pytest

from optimise import catalogue as cat_mod
from optimise.catalogue import Construction, Site, build_track, combinations, load_catalogue
from optimise.cli import main
from railvib_jax._supports import pad_dynamic_stiffness


def test_pad_dynamic_stiffness_is_the_quoted_one_at_its_test_frequency():
    """|K_pad(2 pi f_test)| of the model (T19, hysteretic loss included) equals the dynamic
    stiffness pads.toml quotes at that frequency, for every shipped pad (rounding only: the ratio
    r is the closed-form inverse of |Z|)."""
    import tomllib

    quoted = tomllib.loads((cat_mod.SHIPPED / "pads.toml").read_text())
    cat = load_catalogue()
    for name, table in quoted.items():
        c = Construction("60E1", name, "RFI-240", "none", 0.6)
        t = build_track(cat, Site(), c)
        k = complex(pad_dynamic_stiffness(t, 2 * np.pi * table["test_frequency"]))
        assert abs(k) == pytest.approx(table["dynamic_stiffness"], rel=1e-12), name
        assert float(t.pad_stiffness) / float(t.pad_dynamic_ratio) == pytest.approx(
            table["static_stiffness"], rel=1e-15
        )
        # The CNOSSOS-EU class in the name: soft 150-250, medium 250-800, hard 800-1000 MN/m.
        low, high = {"soft": (150e6, 250e6), "medium": (250e6, 800e6), "hard": (800e6, 1000e6), "very": (0.0, 150e6)}[
            name.split("-")[0]
        ]
        assert low <= table["dynamic_stiffness"] <= high, name


@pytest.mark.parametrize(
    "kind, text, message",
    [
        (
            "pads.toml",
            "[p]\nstatic_stiffness = 1e8\nloss_factor = 0.2\ntransition_hz = 2.0\n",
            "transition_hz is not used",
        ),
        (
            "sleepers.toml",
            '[s]\nmodel = "beam"\nmass = 300.0\nlength = 2.6\nbending_stiffness = 5e6\nbearing_area = 0.78\n'
            "max_rail_seat_load = 250e3\n",
            "max_rail_seat_load is not used: a sleeper is rated by its characteristic",
        ),
        (
            "sleepers.toml",
            '[s]\nmodel = "beam"\nmass = 300.0\nlength = 2.6\nbending_stiffness = 5e6\nbearing_area = 0.78\n',
            "needs rail_seat_moment [N m]",
        ),
        (
            "sleepers.toml",
            '[s]\nmodel = "beam"\nmass = 300.0\nlength = 2.6\nbending_stiffness = 5e6\nbearing_area = 0.78\n'
            "rail_seat_moment = 19.0\ncentre_negative_moment = 19e3\ncentre_positive_moment = 13e3\n",
            "did you give kN m?",
        ),
        (
            "pads.toml",
            '[p]\nstatic_stiffness = 1e8\nloss_factor = 0.2\ncategory = "F"\n',
            "category='F' must be one of A, B, C, D, E",
        ),
        (
            "pads.toml",
            "[p]\nstatic_stiffness = 1e8\nloss_factor = 0.2\nstatic_test_loads = [68e3, 18e3]\n",
            "static_test_loads=",
        ),
        ("pads.toml", "[p]\nstatic_stiffness = 1e8\nloss_factor = 0.2\ndynamic_stiffness = 2e8\n", "go together"),
        (
            "pads.toml",
            "[p]\nstatic_stiffness = 1e8\nloss_factor = 0.2\ndynamic_stiffness = 2e8\ntest_frequency = 10.0\ndynamic_ratio = 2.0\n",
            "not both",
        ),
    ],
)
def test_catalogue_refusals(tmp_path, kind, text, message):
    (tmp_path / kind).write_text(text)
    with pytest.raises(ValueError, match=None) as err:
        load_catalogue(tmp_path)
    assert message in str(err.value)


def test_line_ratings_gate_the_catalogue():
    """EN 13481-2: a category C/D fastening is tested to 260 kN axles (C from 150 m radius, D from
    400 m), E to 350 kN; the reason names the category and the line's load or radius."""
    cat = load_catalogue()
    _, excluded = combinations(cat, axle_load_t=25.0, curve_radius=math.inf)
    assert not excluded  # 245 kN: every shipped fastening
    combos, excluded = combinations(cat, axle_load_t=30.0)
    assert {c[1] for c in combos} == {"hard-hdpe"} and "category D (EN 13481-2)" in excluded["medium-eva"]
    _, excluded = combinations(cat, axle_load_t=20.0, curve_radius=300.0)
    assert set(excluded) == {"medium-eva"} and "curve radii from 400 m" in excluded["medium-eva"]
    with pytest.raises(ValueError, match="--pads: no pad in the catalogue is rated for this line"):
        combinations(cat, pads=["medium-eva"], axle_load_t=30.0)
    # Nothing shipped refuses a 320 km/h line: no standard rates a rail section or these sleepers by speed.
    combos, excluded = combinations(cat, top_speed_kmh=320.0)
    assert not excluded and len(combos) == len(cat.rails) * len(cat.pads) * len(cat.sleepers) * len(cat.choices("usps"))


LIGHT_SLEEPER = """
[light]
model = "beam"
mass = 200.0
length = 2.0
bending_stiffness = 3.0e6
bearing_area = 0.52
rail_seat_moment = 6.0e3
centre_negative_moment = 6.0e3
centre_positive_moment = 4.0e3
cost = 0.7
"""


@pytest.mark.slow
def test_a_sleeper_too_weak_for_the_line_is_refused_by_its_moment_check(tmp_path, capsys):
    """A light sleeper (2.0 m, M_k,r,pos 6 kN m) under 25 t axles: the AS 1085.14 rail-seat moment
    of 2.5 x the rail-seat load exceeds its characteristic moment, and the refusal names the check."""
    (tmp_path / "sleepers.toml").write_text(LIGHT_SLEEPER)
    argv = [
        "optimise",
        "--out",
        str(tmp_path / "out"),
        "--speeds",
        "60:100:20",
        "--catalogue",
        str(tmp_path),
        "--baseline",
        "54E1,medium-eva,light,none,0.65",
        "--load",
        "122600",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "no construction of the catalogue meets every constraint" in err and "sleeper_rail_seat_moment" in err


def _inputs(*extra):
    from optimise.arguments import build_parser
    from optimise.inputs import build_vehicle, construction_inputs, parse_speeds

    args = build_parser().parse_args(["optimise", *extra])
    vehicle = build_vehicle(args)
    return construction_inputs(args, vehicle, parse_speeds(args.speeds)), vehicle


def test_the_line_sets_the_loads():
    """Eisenmann's factor from --track-quality/--load-confidence at the top speed, the curve
    increment 2 h_d h_cg / s^2, the P2/P0 ratio of the heaviest wheel at the top speed (Jenkins et
    al. 1974, evaluated here from its published form), the axle load from the vehicle, and the
    high-speed stiffness window from 250 km/h only."""
    inputs, vehicle = _inputs(
        "--speeds",
        "60:160:50",
        "--track-quality",
        "poor",
        "--load-confidence",
        "95.5",
        "--cant-deficiency",
        "100",
        "--cg-height",
        "2.0",
        "--dip-angle",
        "20",
    )
    lim, line = inputs["limits"], inputs["line"]
    assert lim.dynamic_factor == pytest.approx(1 + 2 * 0.3 * (1 + 100 / 140))
    assert lim.curve_increment == pytest.approx(2 * 0.1 * 2.0 / 1.5**2)
    wheel = vehicle.wheels[0]
    p0, mu, v = float(wheel.static_load), float(wheel.mass), 160 / 3.6  # the seed wheel: a rigid unsprung mass
    mt, kt, ct = 245.0, 150e6, 55.4e3
    p2 = p0 + 0.02 * v * math.sqrt(mu / (mu + mt)) * (1 - ct * math.pi / (4 * math.sqrt(kt * (mu + mt)))) * math.sqrt(
        kt * mu
    )
    assert lim.impact_ratio == pytest.approx(p2 / p0, rel=1e-12)
    assert lim.strength_factor == pytest.approx(max(lim.dynamic_factor, p2 / p0) * (1 + lim.curve_increment))
    assert lim.sleeper_factor == pytest.approx(max(2.5, p2 / p0) * (1 + lim.curve_increment))
    assert line["axle_load_t"] == pytest.approx(2 * p0 / 9806.65) and lim.track_stiffness is None
    assert _inputs("--speeds", "200:300:50")[0]["limits"].track_stiffness == (70e6, 80e6)
    assert _inputs("--speeds", "200:300:50", "--track-stiffness", "off")[0]["limits"].track_stiffness is None
    assert _inputs("--line-category", "D")[0]["line"]["axle_load_t"] == 22.5
    assert _inputs("--rail-grade", "R350HT")[0]["limits"].rail_allowable == pytest.approx(420 / 880 * 1175e6)


def test_min_decay_bands_above_the_validated_range_are_left_out():
    """ISO 3095's 5 kHz band reaches 5612 Hz, above 54E1's validated range at 0.70 m
    (railvib_jax.max_frequency of the Timoshenko rail): it is left out of --min-decay for every
    construction alike and named in the report's loads, instead of turning the batch into NaN."""
    import railvib_jax as rv
    from optimise.inputs import ISO3095_MIN_DECAY, read_min_decay

    inputs, _ = _inputs("--min-decay", "iso3095")
    bands, _ = read_min_decay(str(ISO3095_MIN_DECAY))
    kept = inputs["limits"].min_decay[0]
    cat = inputs["catalogue"]
    top = min(
        float(rv.max_frequency(build_track(cat, Site(), Construction(r, "medium-eva", "RFI-240", "none", 0.70))))
        for r in cat.rails
    )
    assert set(kept) == {b for b in bands if b * 2 ** (1 / 6) <= top} and 5000.0 not in kept
    assert inputs["line"]["decay_bands_not_checked_hz"] == [5000.0]

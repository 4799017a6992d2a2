"""Trains, wheels and roughness spectra built from traced values: the eager message at run time.

A value known only inside ``jax.jit``/``jax.grad``/``jax.vmap`` (an axle spacing, a static load,
a roughness level being optimised) is checked when the object is built, by the rule that checks
it eagerly (railvib_jax._checks.traced_rule): the error names the function, the parameter, its
value, its unit and the allowed range in the same words as the eager ``ValueError``.  Each case
below takes the eager message as the reference and asserts that the traced run raises with
exactly that text.  Under ``grad`` the check also runs where the result is linear in the value
(a static load, a roughness level), whose primal value ``grad`` does not need.  Good values give
the same numbers (the check multiplies by exactly 1.0) and finite gradients.

Also the roughness CSV reader: a file over 1 MB, cells that are no numbers, implausible levels
and wavelengths, wavelengths out of order.
"""

from __future__ import annotations

import math
import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railvib_jax as rv
from optimise.tables import read_roughness_csv
from railvib_jax import roughness, tracks, trains, vehicles

TRACK = tracks.table1()
WHEEL = vehicles.seed_wheel()


def eager_message(call) -> str:
    """The ``ValueError`` text of ``call()``."""
    with pytest.raises(ValueError) as info:
        call()
    return str(info.value)


def assert_raises_eager_message(call, message):
    """``call()`` (a transformed function) raises, the text containing ``message`` verbatim."""
    with pytest.raises(Exception, match=re.escape(message)):
        jax.block_until_ready(call())


def grad_of(fn):
    """``jit(grad)`` of a real scalar of ``fn``."""
    return jax.jit(jax.grad(lambda q: jnp.sum(fn(q))))


# ------------------------------------------------------------------------------------------
# one bad value, built eagerly and traced
# ------------------------------------------------------------------------------------------

#: (id, build(value) -> object, read(object) -> array to compute with, bad value, what the eager
#: message must say, differentiable?).  ``read`` is what a consumer computes from the object.
CASES = [
    (
        "Train-decreasing",
        lambda p: trains.Train((WHEEL,) * 3, p),
        lambda t: t.positions,
        np.array([0.0, 2.5, 1.0]),
        r"trains.Train: positions must start at 0 m .* increase strictly \[m\]: positions=1 m",
        True,
    ),
    (
        "Train-repeated",
        lambda p: trains.Train((WHEEL,) * 2, p),
        lambda t: t.positions,
        np.array([0.0, 0.0]),
        r"positions=0 m does not exceed",
        True,
    ),
    (
        "Train-not-at-zero",
        lambda p: trains.Train((WHEEL,) * 2, p),
        lambda t: t.positions,
        np.array([1.0, 2.5]),
        r"positions\[0\]=1 m, but positions must start at 0 m",
        True,
    ),
    (
        "Train-nan",
        lambda p: trains.Train((WHEEL,) * 2, p),
        lambda t: t.positions,
        np.array([0.0, math.nan]),
        r"trains.Train: positions=nan m must be finite",
        True,
    ),
    (
        "bogie-negative",
        lambda a: trains.bogie(WHEEL, a),
        lambda t: t.positions,
        -1.5,
        r"trains.bogie: axle_spacing=-1.5 m is outside the allowed range \(0, inf\) m",
        True,
    ),
    (
        "bogie-zero",
        lambda a: trains.bogie(WHEEL, a),
        lambda t: t.positions,
        -0.0,
        r"axle_spacing=-0 m is outside the allowed range \(0, inf\) m",
        True,
    ),
    (
        "coach-axle-negative",
        lambda a: trains.coach(WHEEL, axle_spacing=a),
        lambda t: t.positions,
        -2.5,
        r"trains.train: axle_spacing=-2.5 m is outside the allowed range \(0, inf\) m",
        True,
    ),
    (
        "coach-axle-too-long",
        lambda a: trains.coach(WHEEL, axle_spacing=a),
        lambda t: t.positions,
        20.0,
        r"trains.train: axle_spacing=20 m must be less than bogie_spacing",
        True,
    ),
    (
        "coach-bogie-inf",
        lambda s: trains.coach(WHEEL, bogie_spacing=s),
        lambda t: t.positions,
        math.inf,
        r"trains.train: bogie_spacing=inf m must be finite",
        True,
    ),
    (
        "train-coaches-overlap",
        lambda c: trains.train(WHEEL, 3, coach_length=c),
        lambda t: t.positions,
        19.0,
        r"bogie_spacing \+ axle_spacing = 20 m must be less than coach_length",
        True,
    ),
    (
        "rigid_wheel-static_load",
        lambda p: vehicles.rigid_wheel(600.0, p),
        lambda w: w.static_load,
        -1e5,
        r"vehicles: static_load=-100000 N is outside the allowed range \(0, inf\) N",
        True,
    ),
    (
        "rigid_wheel-mass",
        lambda m: vehicles.rigid_wheel(m, 1e5),
        lambda w: w.dynamic_stiffness(100.0).real,
        0.0,
        r"vehicles: mass=0 kg is outside the allowed range \(0, inf\) kg",
        True,
    ),
    (
        "seed_wheel-contact_stiffness",
        lambda k: vehicles.seed_wheel(k),
        lambda w: w.contact_compliance,
        -1.4e9,
        r"vehicles: contact_stiffness=-1.4e\+09 N/m is outside the allowed range \(0, inf\) N/m",
        True,
    ),
    (
        "wheel_with_bogie-static_load",
        lambda p: vehicles.wheel_with_bogie(600.0, 1e6, 1e4, 1000.0, p),
        lambda w: w.static_load,
        math.nan,
        r"vehicles: static_load=nan N must be finite",
        True,
    ),
    (
        "wheel_with_bogie-primary_damping",
        lambda c: vehicles.wheel_with_bogie(600.0, 1e6, c, 1000.0, 1e5),
        lambda w: w.dynamic_stiffness(100.0).imag,
        -1.0,
        r"primary_damping=-1 N s/m is outside the allowed range \[0, inf\) N s/m",
        True,
    ),
    (
        "hertz-static_load",
        lambda p: vehicles.hertz_contact_stiffness(p),
        lambda k: k,
        -1e5,
        r"vehicles: static_load=-100000 N is outside the allowed range \(0, inf\) N",
        True,
    ),
    (
        "hertz-poisson_ratio",
        lambda nu: vehicles.hertz_contact_stiffness(1e5, poisson_ratio=nu),
        lambda k: k,
        0.5,
        r"poisson_ratio=0.5 - is outside the allowed range \[0, 0.5\) -",
        True,
    ),
    (
        "PowerLaw-level",
        lambda v: roughness.PowerLaw(level=v, reference_wavenumber=100.0),
        lambda s: s.psd(50.0),
        -1e-12,
        r"PowerLaw: level=-1e-12 m\^3 is outside the allowed range \(0, inf\) m\^3",
        True,
    ),
    (
        "PowerLaw-reference_wavenumber",
        lambda v: roughness.PowerLaw(level=1e-12, reference_wavenumber=v),
        lambda s: s.psd(50.0),
        0.0,
        r"PowerLaw: reference_wavenumber=0 rad/m is outside the allowed range \(0, inf\) rad/m",
        True,
    ),
    (
        "PowerLaw-exponent",
        lambda v: roughness.PowerLaw(level=1e-12, reference_wavenumber=100.0, exponent=v),
        lambda s: s.psd(50.0),
        -math.inf,
        r"PowerLaw: exponent=-inf - must be finite",
        True,
    ),
    (
        "ThirdOctave-levels_db",
        lambda v: roughness.ThirdOctaveSpectrum(np.array([0.1, 0.05, 0.025]), v),
        lambda s: s.psd(100.0),
        np.array([1.0, math.nan, 2.0]),
        r"ThirdOctaveSpectrum: levels_db=nan dB re 1 um must be finite",
        True,
    ),
    (
        "ThirdOctave-wavelength-negative",
        lambda v: roughness.ThirdOctaveSpectrum(v, np.array([1.0, 2.0, 3.0])),
        lambda s: s.psd(100.0),
        np.array([0.1, -0.05, 0.025]),
        r"ThirdOctaveSpectrum: wavelengths=-0.05 m is outside the allowed range \(0, inf\) m",
        True,
    ),
    (
        "ThirdOctave-wavelength-repeated",
        lambda v: roughness.ThirdOctaveSpectrum(v, np.array([1.0, 2.0, 3.0])),
        lambda s: s.wavenumber_range()[0],
        np.array([0.1, 0.05, 0.1]),
        r"ThirdOctaveSpectrum: wavelengths must be distinct \[m\]: 0.1 m appears more than once",
        True,
    ),
    (
        "third_octave_levels-wavelengths",
        lambda v: roughness.third_octave_levels(roughness.seed_spectrum(), v),
        lambda x: x,
        np.array([0.1, -0.05]),
        r"third_octave_levels: wavelengths=-0.05 m is outside the allowed range \(0, inf\) m",
        True,
    ),
]
IDS = [c[0] for c in CASES]
#: Under jit every case runs in the inner loop; under grad and for the good values a
#: representative subset (the rules are the same code, railvib_jax._checks.traced_rule).
CHEAP = {"Train-decreasing", "bogie-negative", "rigid_wheel-static_load", "PowerLaw-level", "ThirdOctave-levels_db"}


def params(cases):
    return [pytest.param(c, id=c[0], marks=() if c[0] in CHEAP else (pytest.mark.slow,)) for c in cases]


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_eager_message_names_parameter_value_and_range(case):
    _, build, _, bad, pattern, _ = case
    assert re.search(pattern, eager_message(lambda: build(bad))), eager_message(lambda: build(bad))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_same_message_under_jit(case):
    _, build, read, bad, _, _ = case
    message = eager_message(lambda: build(bad))
    assert_raises_eager_message(lambda: jax.jit(lambda q: read(build(q)))(jnp.asarray(bad)), message)


@pytest.mark.parametrize("case", params([c for c in CASES if c[5]]))
def test_same_message_under_grad(case):
    _, build, read, bad, _, _ = case
    message = eager_message(lambda: build(bad))
    assert_raises_eager_message(lambda: grad_of(lambda q: read(build(q)))(jnp.asarray(bad)), message)


def test_same_message_under_vmap():
    """The bad element of a batch is named (equinox raises if any element fails)."""
    message = eager_message(lambda: trains.bogie(WHEEL, -1.5))
    f = jax.jit(jax.vmap(lambda a: trains.bogie(WHEEL, a).positions))
    assert_raises_eager_message(lambda: f(jnp.array([2.5, -1.5, 3.0])), message)
    assert np.array_equal(f(jnp.array([2.5, 3.0])), [[0.0, 2.5], [0.0, 3.0]])


@pytest.mark.slow
def test_grad_checks_a_load_the_result_is_linear_in():
    """The static deflection is linear in the wheels' loads, so its gradient does not depend on
    their values: the load's check still runs under grad (its gate is in the derivative)."""

    def deflection(load):
        return rv.static_deflection(TRACK, trains.bogie(vehicles.rigid_wheel(600.0, load)))

    message = eager_message(lambda: vehicles.rigid_wheel(600.0, -1e5))
    grad = jax.jit(jax.grad(deflection))
    assert_raises_eager_message(lambda: grad(-1e5), message)
    assert_raises_eager_message(lambda: jax.jit(deflection)(-1e5), message)
    good = float(grad(1e5))
    assert math.isfinite(good) and good > 0
    assert good == pytest.approx(float(deflection(1e5)) / 1e5, rel=1e-12)  # linear: w / P


def test_train_positions_shape_is_checked_at_trace_time():
    """Shapes are static: a ValueError while tracing, naming positions and both lengths."""
    with pytest.raises(ValueError, match=r"positions has 3 distances \[m\] but there are 2 wheels"):
        jax.jit(lambda p: trains.Train((WHEEL, WHEEL), p).positions)(jnp.array([0.0, 2.5, 5.0]))
    with pytest.raises(ValueError, match=r"positions has 1 distances \[m\] but there are 2 wheels"):
        trains.Train((WHEEL, WHEEL), np.array([0.0]))
    with pytest.raises(ValueError, match=r"positions must be a 1-d array of 2 distances .* got shape \(1, 2\)"):
        jax.grad(lambda a: jnp.sum(trains.Train((WHEEL, WHEEL), jnp.stack([0.0, a])[None, :]).positions))(2.5)
    with pytest.raises(ValueError, match=r"need at least 2 bands.* got shapes \(3,\) and \(2,\)"):
        jax.jit(lambda v: roughness.ThirdOctaveSpectrum(v, jnp.zeros(2)).psd(50.0))(jnp.array([0.1, 0.05, 0.025]))


# ------------------------------------------------------------------------------------------
# good values: the same numbers, finite gradients
# ------------------------------------------------------------------------------------------

GOOD = {
    "Train-decreasing": np.array([0.0, 2.5, 7.1]),
    "bogie-negative": 2.7,
    "coach-axle-too-long": 2.6,
    "train-coaches-overlap": 25.0,
    "rigid_wheel-static_load": 9e4,
    "seed_wheel-contact_stiffness": 1.2e9,
    "wheel_with_bogie-primary_damping": 2e4,
    "hertz-static_load": 8e4,
    "PowerLaw-level": 2e-12,
    "PowerLaw-exponent": -2.0,
    "ThirdOctave-levels_db": np.array([1.0, 5.0, 2.0]),
    "ThirdOctave-wavelength-negative": np.array([0.1, 0.04, 0.025]),
    "third_octave_levels-wavelengths": np.array([0.1, 0.05]),
}
GOOD_CASES = [c for c in CASES if c[0] in GOOD]


@pytest.mark.parametrize("case", params(GOOD_CASES))
def test_good_values_same_numbers_and_finite_gradients(case):
    name, build, read, _, _, differentiable = case
    good = GOOD[name]
    eager = np.asarray(read(build(good)))
    traced = np.asarray(jax.jit(lambda q: read(build(q)))(jnp.asarray(good)))
    # Two XLA programs may round differently (fusion); the check itself multiplies by exactly 1.
    np.testing.assert_allclose(traced, eager, rtol=4 * np.finfo(np.float64).eps, atol=0.0)
    if differentiable:
        grad = np.asarray(grad_of(lambda q: read(build(q)))(jnp.asarray(good)))
        assert np.all(np.isfinite(grad)), grad


@pytest.mark.slow
def test_checked_fields_are_bit_identical():
    """The checked field of a traced build equals the value given, bit for bit (x * 1.0), and
    a deflection through the checked load equals the unchecked one (the wheel given to jit as
    an argument, whose leaves JAX rebuilds without the construction check)."""
    for value in (2.5, 1e-300, 5e-324, 1e300):
        positions = jax.jit(lambda a: trains.bogie(WHEEL, a).positions)(value)
        assert np.asarray(positions)[1] == value
    level = jax.jit(lambda v: roughness.PowerLaw(v, 100.0).level)(3e-13)
    assert float(level) == 3e-13
    checked = jax.jit(lambda p: rv.static_deflection(TRACK, trains.bogie(vehicles.rigid_wheel(600.0, p))))(9e4)
    unchecked = jax.jit(lambda w: rv.static_deflection(TRACK, trains.bogie(w)))(
        vehicles.rigid_wheel(600.0, jnp.float64(9e4))
    )
    assert float(checked) == float(unchecked)


def test_subnormal_values_are_judged_as_eagerly():
    """Comparisons are exact integer comparisons of order keys: XLA's CPU code may treat a
    subnormal as zero in a float comparison."""
    tiny = 5e-324
    f = jax.jit(lambda a: trains.bogie(WHEEL, a).positions)
    assert np.asarray(f(tiny))[1] == tiny  # accepted, as eagerly
    assert_raises_eager_message(lambda: f(-tiny), eager_message(lambda: trains.bogie(WHEEL, -tiny)))
    g = jax.jit(lambda p: trains.Train((WHEEL, WHEEL), p).positions)
    assert_raises_eager_message(
        lambda: g(jnp.array([tiny, 1.0])), eager_message(lambda: trains.Train((WHEEL, WHEEL), [tiny, 1.0]))
    )


# ------------------------------------------------------------------------------------------
# roughness CSV reader
# ------------------------------------------------------------------------------------------

HEADER = "wavelength_m,level_dB_re_1um\n"


def write(tmp_path, text, name="rough.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_reads_either_order_and_the_catalogue(tmp_path):
    down = read_roughness_csv(write(tmp_path, HEADER + "0.1,5\n0.05,3\n0.025,1\n"))
    up = read_roughness_csv(write(tmp_path, "\ufeff" + HEADER + "0.025,1\n0.05,3\n0.1,5\n", "up.csv"))  # with a BOM
    assert float(down.psd(100.0)) == float(up.psd(100.0))
    catalogue = pathlib.Path(__file__).resolve().parents[1] / "optimise" / "catalogue" / "roughness_default.csv"
    assert read_roughness_csv(catalogue).wavelengths.size >= 20  # 25 m down to 3.15 mm


def test_csv_over_the_size_limit_refused_before_parsing(tmp_path):
    path = tmp_path / "huge.csv"
    path.write_bytes(HEADER.encode() + b"x" * 1_000_000)  # not even a valid table: never parsed
    with pytest.raises(ValueError, match=re.escape(str(path)) + r": the file is larger than 1,000,000 bytes \(1 MB\)"):
        read_roughness_csv(path)


@pytest.mark.parametrize(
    "rows, pattern",
    [
        ("0.1,5\n0.05,abc\n", r"row 2 \(line 3\), column level_dB_re_1um: 'abc' is not a number \[dB re 1 um\]"),
        ("0.1,5\n0.05\n", r"row 2 \(line 3\), column level_dB_re_1um: no value \[dB re 1 um\]"),
        (
            "0.1,5\n-0.05,3\n",
            r"row 2 \(line 3\), column wavelength_m: -0.05 m is outside the allowed range \(0, 1000\] m$",
        ),
        (
            "500,5\n3150,3\n",
            r"row 2 \(line 3\), column wavelength_m: 3150 m is outside the allowed range \(0, 1000\] m \(in millimetres\? ",
        ),
        (
            "0.1,5\n0.05,-130\n",
            r"row 2 \(line 3\), column level_dB_re_1um: -130 dB re 1 um is outside the plausible range "
            r"\[-60, 60\] dB re 1 um \(in dB re 1 m\? re 1 um the level is 120 dB higher\)",
        ),
        (
            "0.1,75\n0.05,3\n",
            r"row 1 \(line 2\), column level_dB_re_1um: 75 dB re 1 um is outside the plausible range \[-60, 60\] dB re 1 um$",
        ),
        (
            "0.1,nan\n0.05,3\n",
            r"row 1 \(line 2\), column level_dB_re_1um: nan dB re 1 um is outside the plausible range",
        ),
        ("0.1,5\n0.1,3\n", r"row 2 \(line 3\), column wavelength_m: 0.1 m repeats the wavelength of row 1"),
        (
            "0.1,5\n0.05,3\n0.08,2\n",
            r"row 3 \(line 4\), column wavelength_m: 0.08 m after 0.05 m in row 2 breaks the decreasing order",
        ),
        (
            "0.01,5\n0.05,3\n0.05,2\n",
            r"row 3 \(line 4\), column wavelength_m: 0.05 m after 0.05 m in row 2 breaks the increasing order",
        ),
        ("0.1,5\n", r"need at least 2 bands"),
    ],
)
def test_csv_bad_cell_named_by_file_row_column_value_unit_range(tmp_path, rows, pattern):
    path = write(tmp_path, HEADER + rows)
    with pytest.raises(ValueError, match=re.escape(str(path)) + ": " + pattern):
        read_roughness_csv(path)


def test_csv_unreadable(tmp_path):
    with pytest.raises(ValueError, match=r"missing.csv: cannot read the file"):
        read_roughness_csv(tmp_path / "missing.csv")
    path = tmp_path / "latin1.csv"
    path.write_bytes(HEADER.encode() + b"0.1,5\xb5\n")
    with pytest.raises(ValueError, match=r"latin1.csv: not a UTF-8 text file"):
        read_roughness_csv(path)
    with pytest.raises(ValueError, match=r"the CSV header must contain wavelength_m, level_dB_re_1um"):
        read_roughness_csv(write(tmp_path, "lambda,level\n0.1,3\n"))

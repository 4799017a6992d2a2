"""Each refused argument raises railvib_jax.InputError naming the function and parameter its message names."""

import numpy as np
import pytest

import railvib_jax as rv

TABLE1 = rv.tracks.table1()
WHEEL = rv.vehicles.seed_wheel()
LAW = rv.roughness.seed_spectrum()
# A response of the right type for n_harmonics=2 (x of shape (5,)): ballast_force looks at the shape only.
RESPONSE = rv.ParametricResponse._make([np.zeros(5, complex)] + [None] * (len(rv.ParametricResponse._fields) - 1))


CASES = [
    # (call, function, parameter, message fragment)
    (
        lambda: rv.ballast_force(TABLE1, WHEEL, 20.0, response=RESPONSE),
        "ballast_force",
        "response.x",
        "response.x has shape (5,), but n_harmonics=4",
    ),
    (
        lambda: rv.third_octave_bands(200.0, 100.0),
        "third_octave_bands",
        "f_low_hz",
        "f_low_hz=200 Hz must be <= f_high_hz=100 Hz",
    ),
    (
        lambda: rv.check_band_level_inputs(TABLE1, WHEEL, LAW, 0.0, 10.0, (300.0, 400.0), points_per_band=100),
        "band_levels",
        "points_per_band",
        "points_per_band=100 cannot be split",
    ),
    (
        lambda: rv.check_band_level_inputs(TABLE1, WHEEL, LAW, 0.0, 10.0, np.ones((2, 3))),
        "band_levels",
        "bands_hz",
        "bands_hz must have shape (bands, 2) [Hz]",
    ),
    (
        lambda: rv.check_band_level_inputs(TABLE1, WHEEL, LAW, 0.0, 10.0, [[400.0, 300.0]]),
        "band_levels",
        "bands_hz",
        "bands_hz: every band needs 0 < lower < upper",
    ),
    (
        lambda: rv.check_band_level_inputs(TABLE1, WHEEL, LAW, 0.0, 10.0, [[300.0, 1e5]]),
        "band_levels",
        "bands_hz",
        "bands_hz reach 100000 Hz, above the validated range",
    ),
    (
        lambda: rv.band_level(TABLE1, WHEEL, LAW, 0.0, 10.0, [[300.0, 400.0], [400.0, 500.0]]),
        "band_level",
        "band_hz",
        "band_hz must be one band (lo, hi) [Hz], got shape (2, 2)",
    ),
    (
        lambda: rv.en15461_decay_rate(TABLE1, np.full((2, 2), 100.0)),
        "en15461_decay_rate",
        "bands_hz",
        "bands_hz must be a number or a 1-d array",
    ),
    (
        lambda: rv.en15461_decay_rate(TABLE1, np.array([])),
        "en15461_decay_rate",
        "bands_hz",
        "bands_hz is empty",
    ),
    (
        lambda: rv.en15461_decay_rate(TABLE1, 20000.0),
        "en15461_decay_rate",
        "bands_hz",
        "bands_hz=20000 Hz has its upper band edge",
    ),
    (
        lambda: rv.en15461_decay_rate(TABLE1, 100.0, positions=[0.0]),
        "en15461_decay_rate",
        "positions",
        "positions must be a 1-d array of at least 2 distances",
    ),
    (
        lambda: rv.en15461_decay_rate(TABLE1, 100.0, positions=[1.0, 2.0]),
        "en15461_decay_rate",
        "positions",
        "positions must start at 0 m (the response point)",
    ),
    (
        lambda: rv.bending_wave_speed(TABLE1, 1e7),
        "bending_wave_speed",
        "omega",
        "omega=1e+07 rad/s (1.59155e+06 Hz) is above the validated range",
    ),
    (
        lambda: rv.contact_psd(TABLE1, WHEEL, LAW, -100.0, 10.0),
        "contact_psd",
        "omega0",
        "omega0=-100 rad/s must be > 0 (one-sided spectra)",
    ),
    (
        lambda: rv.bending_wave_speed(TABLE1, 0.0),
        "bending_wave_speed",
        "omega",
        "omega=0 rad/s has no phase speed",
    ),
    (
        lambda: rv.parametric_response(TABLE1, rv.trains.bogie(WHEEL), 10.0, solver="three-term"),
        "parametric_response",
        "solver",
        "solver='three-term' (seed eq. 17) is for one wheel",
    ),
    (
        lambda: rv.parametric_response(TABLE1, WHEEL, 1000.0, n_harmonics=20),
        "parametric_response",
        "speed",
        "speed=1000 m/s with n_harmonics=20 needs the receptances",
    ),
    (
        lambda: rv.passage_energy(TABLE1, WHEEL, 0.0, 100.0, 10.0, 1e-6, cross_terms=True, doppler=True),
        "passage_energy",
        "cross_terms",
        "cross_terms=True and doppler=True are two different energies",
    ),
    (
        lambda: rv.moving_transfer_coefficients(TABLE1, 100.0, 10.0, np.zeros((2, 2)), 2),
        "moving_transfer_coefficients",
        "offsets",
        "offsets must be a 1-d array of offsets [m], got shape (2, 2)",
    ),
    (
        lambda: rv.Track(rail_seat=1.3),
        "Track",
        "rail_seat",
        "rail_seat=1.3 m lies outside the sleeper",
    ),
    (
        lambda: rv.static_deflection(rv.tracks.stack([TABLE1, TABLE1]), 1e5),
        "static_deflection",
        "track",
        "track has array fields (shape (2,))",
    ),
    (
        lambda: rv.tracks.stack([]),
        "stack",
        "tracks",
        "tracks must be a non-empty sequence of Track",
    ),
    (
        lambda: rv.trains.Train((), []),
        "trains.Train",
        "wheels",
        "wheels must be a non-empty sequence",
    ),
    (
        lambda: rv.trains.Train((WHEEL, WHEEL), [0.0]),
        "trains.Train",
        "positions",
        "positions has 1 distances [m] but there are 2 wheels",
    ),
    (
        lambda: rv.trains.Train((WHEEL, WHEEL), [[0.0, 1.0]]),
        "trains.Train",
        "positions",
        "positions must be a 1-d array of 2 distances [m] (one per wheel), got shape (1, 2)",
    ),
    (
        lambda: rv.trains.Train((WHEEL, WHEEL), [1.0, 2.0]),
        "trains.Train",
        "positions",
        "positions[0]=1 m, but positions must start at 0 m (the leading wheel)",
    ),
    (
        lambda: rv.trains.Train((WHEEL, WHEEL), [0.0, 0.0]),
        "trains.Train",
        "positions",
        "increase strictly [m]: positions=0 m does not exceed the position before it",
    ),
    (
        lambda: rv.trains.train(WHEEL, 0),
        "trains.train",
        "n_coaches",
        "n_coaches=0 must be an integer in [1, 64]",
    ),
    (
        lambda: rv.trains.train(WHEEL, axle_spacing=20.0),
        "trains.train",
        "axle_spacing",
        "axle_spacing=20 m must be less than bogie_spacing",
    ),
    (
        lambda: rv.trains.train(WHEEL, 2, coach_length=10.0),
        "trains.train",
        "bogie_spacing",
        "bogie_spacing + axle_spacing = 20 m must be less than coach_length",
    ),
    (
        lambda: rv.vehicles.tabulated([100.0, 200.0], None, 1e5),
        "vehicles.tabulated",
        "receptance",
        "receptance=None must be an array of (complex) numbers",
    ),
    (
        lambda: rv.vehicles.tabulated([100.0, 200.0], [[1e-9], [1e-9, 2e-9]], 1e5),
        "vehicles.tabulated",
        "receptance",
        "receptance must be an array of (complex) numbers",
    ),
    (
        lambda: rv.vehicles.tabulated([100.0, 200.0], [np.nan, 1e-9], 1e5),
        "vehicles.tabulated",
        "receptance",
        "receptance must be an array of finite (complex) numbers",
    ),
    (
        lambda: rv.roughness.ThirdOctaveSpectrum([0.1, 0.1, 0.05], [0.0, 1.0, 2.0]),
        "ThirdOctaveSpectrum",
        "wavelengths",
        "wavelengths must be distinct [m]: 0.1 m appears more than once",
    ),
    (
        lambda: rv.roughness.third_octave_wavelengths(0.005, 0.5),
        "third_octave_wavelengths",
        "shortest",
        "shortest=0.5 m must be <= longest=0.005 m",
    ),
]


@pytest.mark.parametrize(
    "call, function, parameter, fragment", CASES, ids=[f"{c[1]}-{c[2]}-{i}" for i, c in enumerate(CASES)]
)
def test_input_error_names_function_and_parameter(call, function, parameter, fragment):
    with pytest.raises(rv.InputError) as info:
        call()
    exc = info.value
    assert (exc.function, exc.parameter) == (function, parameter)
    assert str(exc).startswith(f"{function}: {parameter}")
    assert fragment in str(exc)

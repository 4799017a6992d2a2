"""The modulation chain end to end (roughness -> contact force -> spectra): its gradient with
respect to the spectrum and the track against finite differences, and its input checks, eagerly
and under jit/vmap."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv

TABLE1 = rv.tracks.table1()


WHEEL = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))


LAW = rv.roughness.seed_spectrum()


@pytest.mark.slow
def test_gradient_wrt_spectrum_and_track():
    """jax.grad (under jit) of the contact-force PSD with respect to the whole
    ThirdOctaveSpectrum pytree (its wavelengths traced too: the old wavenumber_range and the
    table's sort used NumPy and failed) and to log pad stiffness and log ballast damping, against
    central differences: h = 1e-3 dB for the levels (the PSD is exp of a linear interpolation in
    them: relative truncation (h ln10/10)^2/6 ~ 1e-8) and h = 1e-4 in the log-parameters
    (relative truncation ~ h^2 = 1e-8 for a response that varies on the scale of its parameters)."""
    lam = rv.roughness.third_octave_wavelengths(0.2, 0.02)
    levels = np.linspace(8.0, -4.0, lam.size) + np.sin(np.arange(lam.size))
    spectrum = rv.roughness.ThirdOctaveSpectrum(lam, levels)
    w0, v = 2 * np.pi * np.array([300.0, 410.0]), 40.0  # k0 = 47 and 64 rad/m: inside the table
    logs = np.log([500e6, 60e3])

    def total(s, x):
        t = dataclasses.replace(TABLE1, pad_stiffness=jnp.exp(x[0]), ballast_damping=jnp.exp(x[1]))
        return jnp.sum(rv.contact_psd(t, WHEEL, s, w0, v, n_panels=2).force)

    grad_s, grad_x = jax.jit(jax.grad(total, argnums=(0, 1)))(spectrum, logs)
    table = lambda lev: rv.roughness.ThirdOctaveSpectrum(lam, lev)  # noqa: E731
    h = 1e-3
    fd = np.array(
        [
            (float(total(table(levels + h * e), logs)) - float(total(table(levels - h * e), logs))) / (2 * h)
            for e in np.eye(lam.size)
        ]
    )
    scale = np.max(np.abs(fd))
    assert_close(np.asarray(grad_s.levels_db), fd, rtol=1e-6, atol=1e-9 * scale)
    assert np.count_nonzero(np.abs(fd) > 1e-6 * scale) >= 3  # the PSD depends on neighbouring bands
    h = 1e-4
    fd = np.array(
        [(float(total(spectrum, logs + h * e)) - float(total(spectrum, logs - h * e))) / (2 * h) for e in np.eye(2)]
    )
    assert_close(np.asarray(grad_x), fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(fd)))


def test_modulation_bad_inputs():
    with pytest.raises(ValueError, match="speed=-1"):
        rv.passage_energy(TABLE1, WHEEL, 0.0, 2 * np.pi * 900.0, -1.0)
    with pytest.raises(ValueError, match="n_max"):
        rv.contact_force_coefficients(TABLE1, WHEEL, 100.0, n_max=-1)
    with pytest.raises(ValueError, match="validated range"):
        rv.passage_energy(TABLE1, WHEEL, 0.0, 2 * np.pi * 13000.0, 60.0)
    with pytest.raises(ValueError, match="wavenumbers"):
        table = rv.roughness.ThirdOctaveSpectrum(np.array([0.1, 0.05]), np.array([0.0, 0.0]))
        rv.rail_esd(TABLE1, WHEEL, table, 0.0, 2 * np.pi * 900.0, 10.0)
    with pytest.raises(ValueError, match="omega0"):
        rv.rail_esd(TABLE1, WHEEL, LAW, 0.0, 0.0, 10.0)
    with pytest.raises(ValueError, match="every band"):
        rv.band_levels(TABLE1, WHEEL, LAW, 0.0, 10.0, np.array([[100.0, 50.0]]))
    with pytest.raises(ValueError, match="scalar"):
        rv.band_level(TABLE1, WHEEL, LAW, np.zeros(2), 10.0)
    with pytest.raises(ValueError, match="level"):
        rv.roughness.PowerLaw(level=-1.0, reference_wavenumber=1.0)
    with pytest.raises(TypeError, match="vehicle"):
        rv.contact_force(TABLE1, object(), 0.0, 100.0)
    with pytest.raises(ValueError, match="n_nodes"):
        rv.green_energy(TABLE1, 0.0, 100.0, n_nodes=1)
    with pytest.raises(ValueError, match="n_frequencies"):
        rv.critical_speed(TABLE1, n_frequencies=3)


@pytest.mark.slow
def test_traced_checks_survive_jit_and_vmap():
    """Values known only under a transformation are still checked (equinox.error_if): a negative
    speed, a frequency above the track's validated range, a non-finite amplitude."""
    w = 2 * np.pi * 300.0
    rough = jax.jit(jax.vmap(lambda v: rv.roughness_response(TABLE1, WHEEL, 1e-5, 0.05, v)))
    assert_close(np.asarray(rough(jnp.array([20.0, 40.0])).frequency_hz), [400.0, 800.0], rtol=1e-14)
    with pytest.raises(Exception, match="speed must be finite and > 0"):
        jax.block_until_ready(rough(jnp.array([20.0, -40.0])))
    too_high = 2 * np.pi * 1.1 * float(rv.max_frequency(TABLE1))
    with pytest.raises(Exception, match="above the validated range"):
        jax.block_until_ready(rough(jnp.array([20.0, 0.05 * too_high / (2 * np.pi)])))
    with pytest.raises(Exception, match="amplitude must be finite"):
        jax.block_until_ready(jax.jit(lambda r: rv.contact_force(TABLE1, WHEEL, 0.1, w, r))(jnp.nan))

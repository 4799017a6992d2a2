"""Roughness spectra (railvib_jax.roughness): conversions against their definitions, the
third-octave series, the base class."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import assert_close

import railvib_jax as rv
from optimise.tables import read_roughness_csv
from railvib_jax.roughness import RoughnessSpectrum

TABLE1 = rv.tracks.table1()


WHEEL = rv.vehicles.seed_wheel(float(rv.vehicles.hertz_contact_stiffness(100e3)))


LAW = rv.roughness.seed_spectrum()


@pytest.mark.slow
def test_roughness_conversions(tmp_path):
    """Third-octave levels <-> spectral density: a table made from a power law returns its own
    levels (log-log interpolation is exact for a power law), the seed spectrum's 66 mm band
    holds the mean square of a 10 um sinusoid, and the CSV reader."""
    law = LAW
    assert abs(float(rv.roughness.third_octave_levels(law, np.array([0.066]))[0]) - 10 * np.log10(0.5 * 10.0**2)) < 1e-9
    lam = rv.roughness.third_octave_wavelengths(0.2, 0.01)
    levels = np.asarray(rv.roughness.third_octave_levels(law, lam))
    table = rv.roughness.ThirdOctaveSpectrum(lam, levels)
    assert_close(np.asarray(rv.roughness.third_octave_levels(table, lam[1:-1])), levels[1:-1], rtol=0, atol=1e-9)
    k = 2 * np.pi / 0.05
    ratio = float(table.psd(k)) / float(law.psd(k))
    assert abs(ratio / float(table.psd(2 * k)) * float(law.psd(2 * k)) - 1) < 1e-9  # same slope
    shuffled = rv.roughness.ThirdOctaveSpectrum(lam[::-1], levels[::-1])  # any order
    assert_close(np.asarray(shuffled.psd(k)), np.asarray(table.psd(k)), rtol=1e-14)
    path = tmp_path / "rough.csv"
    path.write_text("wavelength_m,level_dB_re_1um\n" + "".join(f"{a},{b}\n" for a, b in zip(lam, levels)))
    read = read_roughness_csv(path)
    assert_close(np.asarray(read.psd(k)), np.asarray(table.psd(k)), rtol=1e-12)
    with pytest.raises(ValueError, match="wavelength_m"):
        (tmp_path / "bad.csv").write_text("lambda,level\n0.1,3\n")
        read_roughness_csv(tmp_path / "bad.csv")


def test_third_octave_series_one_implementation():
    """Frequencies and wavelengths come from the one base-10 series, and nominal limits select
    their bands: 100 Hz - 3.15 kHz is 16 bands, the last centred on 10^3.5 = 3162 Hz (the old
    code stopped at 2512 Hz), and 0.5 m - 5 mm is 21 wavelengths from 10^-0.3 = 0.501 m."""
    bands = rv.third_octave_bands(100.0, 3150.0)
    centres = np.sqrt(bands[:, 0] * bands[:, 1])
    assert bands.shape == (16, 2)
    assert_close(centres, 10.0 ** (np.arange(20, 36) / 10), rtol=1e-14)
    assert_close(bands[:, 1] / bands[:, 0], np.full(16, 10**0.1), rtol=1e-14)
    lam = rv.roughness.third_octave_wavelengths(0.5, 0.005)
    assert lam.size == 21 and np.all(np.diff(lam) < 0)
    assert_close(lam, 10.0 ** (np.arange(-3, -24, -1) / 10), rtol=1e-14)
    assert_close(np.sqrt(np.prod(rv.third_octave_bands(0.005, 0.5), axis=1)), lam[::-1], rtol=1e-14)


class _Flat(RoughnessSpectrum):
    """A user's own spectrum: white in k on a finite range (a pytree with no leaves)."""

    def psd(self, wavenumber):
        return 1e-12 * jnp.ones_like(wavenumber)

    def wavenumber_range(self):
        return jnp.asarray(1.0), jnp.asarray(1000.0)


jax.tree_util.register_pytree_node(_Flat, lambda s: ((), None), lambda aux, ch: _Flat())


@pytest.mark.slow
def test_roughness_spectrum_base_class():
    """Spectra are RoughnessSpectrum subclasses (the check is isinstance, not hasattr): a user's
    subclass drives contact_psd as Phi/v times the bay mean square; a look-alike with a `psd`
    method is refused; the base class cannot be instantiated."""
    assert isinstance(LAW, RoughnessSpectrum)
    assert isinstance(rv.roughness.ThirdOctaveSpectrum(np.array([0.1, 0.05]), np.zeros(2)), RoughnessSpectrum)
    with pytest.raises(TypeError):
        RoughnessSpectrum()
    w, v = 2 * np.pi * 300.0, 40.0
    flat = rv.contact_psd(TABLE1, WHEEL, _Flat(), w, v).force
    seed = rv.contact_psd(TABLE1, WHEEL, LAW, w, v).force
    assert_close(float(flat) / float(seed), 1e-12 / float(LAW.psd(w / v)), rtol=1e-14)

    class LookAlike:
        def psd(self, k):
            return k

        def wavenumber_range(self):
            return 0.0, np.inf

    with pytest.raises(TypeError, match="roughness must be a railvib_jax.roughness spectrum"):
        rv.contact_psd(TABLE1, WHEEL, LookAlike(), w, v)

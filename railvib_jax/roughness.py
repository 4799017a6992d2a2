"""Rail roughness spectra: the inputs of the modulation model (seed 3.3).

Convention (docs/theory.md, section 9): ``Phi(k)`` is the **one-sided** wavenumber power
spectral density of the real roughness profile ``r(x)`` [m^3 = m^2 / (rad/m)], with ``k``
[rad/m] > 0, so that the mean-square roughness is ``int_0^inf Phi(k) dk``.  The wavelength is
``lambda = 2 pi / k``; a wheel at speed ``v`` meets it at ``w0 = v k`` [rad/s].

Measured rail roughness is exchanged as third-octave band levels in dB re 1 um against the
band-centre wavelength (EN 15610, ISO 3095):

    L_r = 10 log10(r_rms^2 / (1 um)^2),    r_rms^2 = int_band Phi(k) dk,

with the band edges at ``k_c 2^(-1/6)`` and ``k_c 2^(1/6)``.  Converted back
(:class:`ThirdOctaveSpectrum`), the density at the band centre is

    Phi(k_c) = r_rms^2 / (k_c I(p)),   I(p) = (2^((p+1)/6) - 2^(-(p+1)/6)) / (p + 1),

the band integral of a power law ``(k/k_c)^p`` whose slope ``p`` is the local slope of the
table (central differences of ``log r_rms^2`` against ``log k_c``, minus 1); for a flat
spectrum in ``Phi k`` (p = -1), ``I = ln 2 / 3``, and ``I(p) ~ 2^(1/6) - 2^(-1/6) = 0.2316``
(the band-average density) for any realistic slope (0.998 of it for p = -1.83).  Between
band centres ``log Phi`` is interpolated linearly in ``log k``, so a power law is reproduced
exactly and the band levels of the interpolated spectrum return the table.

Every spectrum is a :class:`RoughnessSpectrum` (subclass it for a model of your own): a pytree
whose numbers pass through ``jax.jit``, ``jax.vmap`` and ``jax.grad``, with ``psd(k)`` and
``wavenumber_range()`` written in ``jax.numpy`` (docs/theory.md section 9).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any

import jax.numpy as jnp
import numpy as np

from . import _checks
from ._pytree import register_bypassing_init
from ._quadrature import MAX_NODES, gauss_legendre

__all__ = [
    "RoughnessSpectrum",
    "PowerLaw",
    "ThirdOctaveSpectrum",
    "seed_spectrum",
    "third_octave_levels",
    "third_octave_wavelengths",
    "REFERENCE_ROUGHNESS",
    "THIRD_OCTAVE_BANDWIDTH",
]

#: Reference roughness of the dB levels [m] (1 um).
REFERENCE_ROUGHNESS = 1e-6
#: Relative width of a third-octave band, ``(k_hi - k_lo) / k_c = 2^(1/6) - 2^(-1/6)``.
THIRD_OCTAVE_BANDWIDTH = 2.0 ** (1.0 / 6.0) - 2.0 ** (-1.0 / 6.0)
_HALF_BAND = 2.0 ** (1.0 / 6.0)
#: Tolerance [tenths of a decade] when reading band limits as nominal third-octave centres: the
#: nominal values (IEC 61260-1: 160, 1600, 3150 Hz, 500 mm, ...) differ from the exact
#: ``10^(n/10)`` by at most 0.041 tenths (160 vs 158.49), a band is 1.
_NOMINAL_TOLERANCE = 0.05


def base10_third_octaves(low, high):
    """The base-10 third-octave series ``10^(n/10)`` [any unit], ascending, from ``low`` to
    ``high`` > 0, the limits read as nominal band centres (``3150`` selects ``10^3.5 = 3162.3``).

    The one implementation behind :func:`third_octave_wavelengths` and
    :func:`railvib_jax.third_octave_bands`.
    """
    low, high = float(low), float(high)
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low <= high):
        raise ValueError(f"third-octave series: need finite limits 0 < low <= high, got {low:g}, {high:g}")
    n = np.arange(
        np.ceil(10 * np.log10(low) - _NOMINAL_TOLERANCE), np.floor(10 * np.log10(high) + _NOMINAL_TOLERANCE) + 1
    )
    return 10.0 ** (n / 10.0)


class RoughnessSpectrum(abc.ABC):
    """What every roughness spectrum provides: a one-sided wavenumber PSD and its range.

    Subclasses are frozen dataclasses registered as pytrees (physical values as leaves), with
    both methods written in ``jax.numpy`` so that they trace under ``jit``/``vmap``/``grad``.
    """

    @abc.abstractmethod
    def psd(self, wavenumber):
        """``Phi(k)`` [m^3] (one-sided) at ``wavenumber`` k [rad/m] > 0, any shape."""

    @abc.abstractmethod
    def wavenumber_range(self):
        """``(k_min, k_max)`` [rad/m]: where :meth:`psd` is defined (JAX scalars)."""


def _power_band_integral(exponent):
    """``int_band (k/k_c)^p dk / k_c`` over one third-octave band centred on ``k_c`` (any p)."""
    q = jnp.asarray(exponent, dtype=jnp.float64) + 1.0
    a = jnp.log(_HALF_BAND)
    small = jnp.abs(q) < 1e-6
    qs = jnp.where(small, 1.0, q)
    # 2 sinh(q a) / q, with its series 2a (1 + (q a)^2 / 6) near q = 0.
    return jnp.where(small, 2.0 * a * (1.0 + (q * a) ** 2 / 6.0), 2.0 * jnp.sinh(qs * a) / qs)


@dataclasses.dataclass(frozen=True)
class PowerLaw(RoughnessSpectrum):
    """``Phi(k) = level (k / reference_wavenumber)^exponent`` [m^3] (the seed: exponent -1.83).

    Attributes:
        level: ``Phi`` at the reference wavenumber [m^3], > 0.
        reference_wavenumber: [rad/m], > 0.
        exponent: spectral slope [-] (-1.83: about 18 dB per decade, seed 3.3).
    """

    level: Any
    reference_wavenumber: Any
    exponent: Any = -1.83

    def __post_init__(self):
        # Checked now if concrete, at run time (same messages) if traced: the checked value
        # replaces a traced field.
        for name, unit in (("level", "m^3"), ("reference_wavenumber", "rad/m")):
            object.__setattr__(self, name, _checks.checked_positive("PowerLaw", name, getattr(self, name), unit))
        object.__setattr__(
            self,
            "exponent",
            _checks.checked_in_range(
                "PowerLaw", "exponent", self.exponent, "-", -np.inf, np.inf, lo_inclusive=False, hi_inclusive=False
            ),
        )

    def psd(self, wavenumber):
        """``Phi(k)`` [m^3] at ``wavenumber`` k [rad/m] > 0."""
        return self.level * (wavenumber / self.reference_wavenumber) ** self.exponent

    def wavenumber_range(self):
        """``(0, inf)`` [rad/m]: a power law is defined for every ``k > 0``."""
        return jnp.asarray(0.0), jnp.asarray(jnp.inf)


register_bypassing_init(PowerLaw, ["level", "reference_wavenumber", "exponent"], [])


@dataclasses.dataclass(frozen=True)
class ThirdOctaveSpectrum(RoughnessSpectrum):
    """A roughness spectrum from third-octave band levels.

    Attributes:
        wavelengths: band-centre wavelengths [m], distinct, > 0 (any order).
        levels_db: band levels [dB re 1 um].

    Defined from the lower edge of the longest-wavenumber band to the upper edge of the
    shortest (``k_c,min 2^(-1/6) <= k <= k_c,max 2^(1/6)``), the end segments extended by half
    a band at their slope.
    """

    wavelengths: Any
    levels_db: Any

    def __post_init__(self):
        # Shapes are static (checked at trace time too); values now if concrete, at run time
        # (same messages) if traced, where the checked value replaces the field.
        name = "ThirdOctaveSpectrum"
        lam = _checks.real(name, "wavelengths", self.wavelengths, "m")  # None if traced (its dtype checked)
        lev = _checks.real(name, "levels_db", self.levels_db, "dB re 1 um")
        traced_lam, traced_lev = lam is None, lev is None
        lam = jnp.asarray(self.wavelengths, dtype=jnp.float64) if traced_lam else lam
        lev = jnp.asarray(self.levels_db, dtype=jnp.float64) if traced_lev else lev
        if np.ndim(lam) != 1 or np.size(lam) < 2 or np.shape(lev) != np.shape(lam):
            raise ValueError(
                f"{name}: need at least 2 bands, and wavelengths and levels_db 1-d of equal length: got shapes "
                f"{np.shape(lam)} and {np.shape(lev)}"
            )
        lam = _checks.checked_positive(name, "wavelengths", lam, "m")
        ordered = jnp.sort(lam) if traced_lam else np.sort(lam)
        key = _checks._order_key
        lam = _checks.checked_rule(
            name, "wavelengths", lam, key(ordered[1:]) == key(ordered[:-1]), ordered[1:], _repeated_wavelength_detail
        )
        if traced_lam:
            object.__setattr__(self, "wavelengths", lam)
        if traced_lev:
            object.__setattr__(
                self,
                "levels_db",
                _checks.traced_in_range(
                    name, "levels_db", lev, "dB re 1 um", -np.inf, np.inf, lo_inclusive=False, hi_inclusive=False
                ),
            )

    def _table(self):
        lam = jnp.asarray(self.wavelengths)
        order = jnp.argsort(-lam)  # traceable: the wavelengths may be traced (grad w.r.t. the spectrum)
        lam, lev = lam[order], jnp.asarray(self.levels_db)[order]
        k_c = 2.0 * jnp.pi / lam  # ascending
        log_k = jnp.log(k_c)
        log_ms = jnp.log(REFERENCE_ROUGHNESS**2) + lev * (jnp.log(10.0) / 10.0)  # band mean squares
        slope = jnp.gradient(log_ms, log_k)  # d log(r_rms^2) / d log k = p + 1
        log_phi = log_ms - log_k - jnp.log(_power_band_integral(slope - 1.0))
        return log_k, log_phi

    def psd(self, wavenumber):
        """``Phi(k)`` [m^3], log-log interpolation of the band-average densities."""
        log_k, log_phi = self._table()
        x = jnp.log(wavenumber)
        i = jnp.clip(jnp.searchsorted(log_k, x, side="right") - 1, 0, log_k.shape[0] - 2)
        t = (x - log_k[i]) / (log_k[i + 1] - log_k[i])
        return jnp.exp(log_phi[i] + t * (log_phi[i + 1] - log_phi[i]))

    def wavenumber_range(self):
        """``(k_c,min 2^(-1/6), k_c,max 2^(1/6))`` [rad/m], JAX scalars (traceable)."""
        k = 2.0 * jnp.pi / jnp.asarray(self.wavelengths)
        return jnp.min(k) / _HALF_BAND, jnp.max(k) * _HALF_BAND


register_bypassing_init(ThirdOctaveSpectrum, ["wavelengths", "levels_db"], [])


def _repeated_wavelength_detail(value):  # after "wavelengths "
    return f"must be distinct [m]: {value:g} m appears more than once"


def third_octave_wavelengths(longest=0.5, shortest=0.005):
    """Standard third-octave band-centre wavelengths [m] from ``longest`` to ``shortest``, both
    read as nominal centres (base-10 series ``10^(n/10)`` m, as in EN 15610; descending).

    Example:
        >>> lam = third_octave_wavelengths(0.5, 0.005)
        >>> lam.size, round(float(lam[0]), 4), round(float(lam[-1]), 5)  # 500 mm ... 5 mm
        (21, 0.5012, 0.00501)
    """
    for name, value in (("longest", longest), ("shortest", shortest)):
        _checks.scalar("third_octave_wavelengths", name, value)
        _checks.positive("third_octave_wavelengths", name, value, "m")
    if not float(shortest) <= float(longest):
        raise _checks.InputError(
            "third_octave_wavelengths",
            "shortest",
            f"{float(shortest):g} m must be <= longest={float(longest):g} m",
            separator="=",
        )
    return base10_third_octaves(shortest, longest)[::-1]


def third_octave_levels(spectrum, wavelengths, n_nodes: int = 16):
    """Band levels [dB re 1 um] of ``spectrum`` in the third-octave bands centred on
    ``wavelengths`` [m] (Gauss-Legendre in ``log k`` over each band)."""
    if not isinstance(spectrum, RoughnessSpectrum):
        raise TypeError(
            f"third_octave_levels: spectrum must be a railvib_jax.roughness spectrum, got {type(spectrum).__name__}"
        )
    wavelengths = _checks.checked_positive("third_octave_levels", "wavelengths", wavelengths, "m")
    u, w = gauss_legendre(_checks.integer("third_octave_levels", "n_nodes", n_nodes, 1, MAX_NODES))
    k_c = 2.0 * jnp.pi / jnp.atleast_1d(jnp.asarray(wavelengths))
    log_half = np.log(_HALF_BAND)
    k = k_c[:, None] * jnp.exp(log_half * (2.0 * u - 1.0))[None, :]  # (bands, nodes) over [k_c 2^-1/6, k_c 2^1/6]
    mean_square = jnp.sum(spectrum.psd(k) * k * (2.0 * log_half * w)[None, :], axis=-1)  # int Phi dk = int Phi k dlogk
    return 10.0 * jnp.log10(mean_square / REFERENCE_ROUGHNESS**2)


def seed_spectrum(amplitude=10e-6, wavelength=0.066, exponent=-1.83) -> PowerLaw:
    """The seed's spectrum ``Phi ~ k^-1.83`` (Fig. 15), whose level the OCR does not keep.

    Normalised here so that the third-octave band centred on ``wavelength`` [m] carries the
    mean square ``amplitude^2 / 2`` of the Fig. 14 sinusoid (peak ``amplitude`` [m]): 10 um at
    66 mm, a band level of 17.0 dB re 1 um.
    """
    for name, value, unit in (("amplitude", amplitude, "m"), ("wavelength", wavelength, "m")):
        _checks.scalar("seed_spectrum", name, value)
        _checks.positive("seed_spectrum", name, value, unit)
    _checks.scalar("seed_spectrum", "exponent", exponent)
    _checks.in_range("seed_spectrum", "exponent", exponent, "-", -10.0, 10.0)
    amplitude, wavelength, exponent = float(amplitude), float(wavelength), float(exponent)
    k_c = 2.0 * np.pi / wavelength
    q = exponent + 1.0  # NumPy here: the constants must stay concrete inside jit
    band = 2.0 * np.log(_HALF_BAND) if abs(q) < 1e-12 else 2.0 * np.sinh(q * np.log(_HALF_BAND)) / q
    level = 0.5 * amplitude**2 / (k_c * band)
    return PowerLaw(level=level, reference_wavenumber=k_c, exponent=exponent)

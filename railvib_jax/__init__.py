"""railvib-jax: a differentiable model of vertical rail vibration on discrete sleepers.

Pure functions of a :class:`Track` pytree, in SI units, time dependence
``exp(-i omega t)``, displacement positive upwards (docs/theory.md, Conventions).
Enable float64 before use: ``jax.config.update("jax_enable_x64", True)``.

Every computing function refuses a non-finite result (NaN, inf) instead of returning it: at once
eagerly, at run time under jit/vmap/grad (``railvib_jax._checks.public``).
"""

from . import roughness, tracks, trains, vehicles
from ._ballast import ballast_force
from ._bands import BandLevels, band_level, band_levels, check_band_level_inputs, third_octave_bands
from ._checks import InputError
from ._checks import one_of as check_choice
from ._coefficients import default_nodes, receptance_coefficients
from ._compiler import fast_cpu_compilation
from ._contact import (
    ContactCoefficients,
    RoughnessResponse,
    contact_force,
    contact_force_coefficients,
    roughness_response,
)
from ._decay import en15461_decay_rate
from ._design import StaticResponse, rolling_noise_proxy, static_deflection, static_response
from ._energy import green_energy
from ._green import FloquetWaves
from ._ground import (
    GroundForceBands,
    GroundTransfer,
    PositionSpread,
    expected_energy,
    ground_force_bands,
    laid_spacing_energy,
    spacing_samples,
    train_spread,
)
from ._ground import coherence as position_coherence
from ._inputs import max_frequency
from ._kinematics import CriticalSpeed, bending_wave_speed, bending_wavenumber, critical_speed
from ._parametric import DEFAULT_HARMONICS, ParametricResponse, parametric_response, sleeper_passing_amplitude
from ._precision import PrecisionError
from ._receptance import (
    decay_rate,
    floquet_waves,
    pinned_pinned_frequency,
    point_receptance,
    receptance,
    support_receptance,
)
from ._sidebands import SidebandForce, sideband_contact_force
from ._spectra import ContactPSD, contact_psd, modulation_spectrum, moving_force_spectrum, passage_energy, rail_esd
from ._supports import ELASTOMER_TRANSITION_HZ, bed_impedance, zener_factor
from ._transfer import transfer_coefficients
from ._velocity import moving_receptance_coefficients, moving_transfer_coefficients, receptance_transform
from .tracks import Track

__all__ = [
    "Track",
    "tracks",
    "vehicles",
    "trains",
    "parametric_response",
    "sleeper_passing_amplitude",
    "ballast_force",
    "ParametricResponse",
    "DEFAULT_HARMONICS",
    "roughness_response",
    "RoughnessResponse",
    "receptance_transform",
    "moving_receptance_coefficients",
    "moving_transfer_coefficients",
    "moving_force_spectrum",
    "critical_speed",
    "bending_wave_speed",
    "bending_wavenumber",
    "green_energy",
    "contact_force",
    "contact_force_coefficients",
    "ContactCoefficients",
    "sideband_contact_force",
    "SidebandForce",
    "modulation_spectrum",
    "passage_energy",
    "rail_esd",
    "contact_psd",
    "ContactPSD",
    "band_levels",
    "band_level",
    "BandLevels",
    "third_octave_bands",
    "check_band_level_inputs",
    "CriticalSpeed",
    "roughness",
    "PrecisionError",
    "InputError",
    "check_choice",
    "FloquetWaves",
    "support_receptance",
    "receptance",
    "point_receptance",
    "receptance_coefficients",
    "transfer_coefficients",
    "default_nodes",
    "floquet_waves",
    "decay_rate",
    "en15461_decay_rate",
    "pinned_pinned_frequency",
    "max_frequency",
    "static_deflection",
    "static_response",
    "StaticResponse",
    "bed_impedance",
    "zener_factor",
    "ELASTOMER_TRANSITION_HZ",
    "rolling_noise_proxy",
    "fast_cpu_compilation",
    "ground_force_bands",
    "GroundForceBands",
    "GroundTransfer",
    "PositionSpread",
    "position_coherence",
    "expected_energy",
    "laid_spacing_energy",
    "spacing_samples",
    "train_spread",
]

__version__ = "0.7.0.dev0"  # the one version: pyproject.toml reads it (CHANGELOG.md, 0.7)

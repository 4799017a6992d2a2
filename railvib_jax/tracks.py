"""Track parameters as an immutable pytree, their validation, and named presets.

All values are SI: Pa, m^4, kg/m, m, N/m, N s/m, N m^2, and for the ballast bed
per metre of sleeper N/m^2 and N s/m^2.  Loss factors are dimensionless.

The float fields are pytree leaves (so ``jax.grad`` and ``jax.vmap`` see them);
``sleeper_model`` and ``sleeper_loading`` are static (part of the tree
structure).  ``dataclasses.replace(track, pad_stiffness=60e6)`` works and
re-validates.

Every float field has one rule in :data:`_RULES` (unit and allowed interval), plus the
relation ``|rail_seat| <= sleeper_length / 2``.  :func:`field_errors` applies them to concrete
values (on construction and ``dataclasses.replace``, and in :func:`check_track` for a track
that ``jax.tree_util`` rebuilt, bypassing ``__init__``); :func:`traced_track` applies the same
table at run time to traced fields (``jit``, ``vmap``, ``grad``) through
``equinox.branched_error_if``.  JAX's unflattening bypasses ``__init__``, so transformations
never meet the construction check (as for an ``equinox.Module``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _checks
from ._precision import is_concrete, reject_low_precision, require_x64
from ._pytree import register_bypassing_init

__all__ = [
    "Track",
    "FLOAT_FIELDS",
    "SLEEPER_MODELS",
    "SLEEPER_LOADINGS",
    "RAIL_MODELS",
    "table1",
    "uic60",
    "timoshenko_60e1",
    "short_spacing",
    "light_traffic",
    "figure_variants",
    "stack",
    "design",
    "DESIGN_RAIL_LOSS_FACTOR",
    "DESIGN_SLEEPER_LOSS_FACTOR",
]

#: The sleeper models a Track names (their receptances: railvib_jax._supports).
SLEEPER_MODELS = ("beam", "rigid", "mass")
#: How a sleeper is loaded: one rail seat, or both in phase (a wheelset).
SLEEPER_LOADINGS = ("one-rail", "both-rails")
#: The rail beam models: Euler-Bernoulli (the seed) and Timoshenko (T22).
RAIL_MODELS = ("euler", "timoshenko")

#: The rule of every float field: (unit, lower, lower inclusive?, upper, upper inclusive?).  The
#: finite upper limits lie orders of magnitude beyond any real track; they keep every float64
#: result finite (beyond them cosh(k L) of the sleeper or the bay, or the bed's stiffness,
#: overflow): checked in tests/test_fuzz_api.py.
_RULES: dict[str, tuple[str, float, bool, float, bool]] = {
    "rail_youngs_modulus": ("Pa", 0.0, False, 1e15, True),
    "rail_loss_factor": ("-", 0.0, True, 1.0, True),
    "rail_second_moment": ("m^4", 0.0, False, 1.0, True),
    "rail_mass_per_length": ("kg/m", 0.0, False, math.inf, False),
    "sleeper_spacing": ("m", 0.0, False, 100.0, True),
    "pad_stiffness": ("N/m", 0.0, False, math.inf, False),
    "pad_loss_factor": ("-", 0.0, True, 1.0, True),
    "pad_damping": ("N s/m", 0.0, True, math.inf, False),
    "sleeper_length": ("m", 0.0, False, 50.0, True),
    "sleeper_mass_per_length": ("kg/m", 0.0, False, 1e6, True),
    "sleeper_bending_stiffness": ("N m^2", 0.0, False, 1e15, True),
    "sleeper_loss_factor": ("-", 0.0, True, 1.0, True),
    "rail_seat": ("m", -math.inf, False, math.inf, False),  # checked against sleeper_length below
    "ballast_stiffness": ("N/m^2", 0.0, False, 1e15, True),
    "ballast_damping": ("N s/m^2", 0.0, True, 1e12, True),
    "pad_dynamic_ratio": ("-", 1.0, True, 10.0, True),
    "sleeper_bearing_area": ("m^2", 0.0, False, math.inf, False),
    "usp_compliance": ("m^2/N", 0.0, True, 1.0, True),
    "usp_loss_factor": ("-", 0.0, True, 1.0, True),
    "usp_dynamic_ratio": ("-", 1.0, True, 10.0, True),
    "ballast_mass_per_length": ("kg/m", 0.0, True, math.inf, False),
    "subgrade_compliance": ("m^2/N", 0.0, True, 1.0, True),
    "subgrade_loss_factor": ("-", 0.0, True, 1.0, True),
    # Timoshenko rail only (rail_model="timoshenko"); unused by the Euler rail.
    "rail_shear_modulus": ("Pa", 0.0, False, 1e15, True),
    "rail_shear_coefficient": ("-", 0.0, False, 1.0, True),
    "rail_density": ("kg/m^3", 0.0, False, 1e6, True),
}


@dataclasses.dataclass(frozen=True)
class Track:
    """Vertical track model: an Euler-Bernoulli or Timoshenko rail on periodic discrete supports.

    Each support is a rail pad in series with a sleeper on a ballast bed
    (docs/theory.md sections 1-2; Nordborg, Table 1).  Defaults are Table 1.

    Every float field is checked against its range on construction (``ValueError`` naming the
    field; ranges in ``railvib_jax.tracks._RULES``): moduli, masses, lengths and stiffnesses > 0,
    loss factors in [0, 1], dynamic ratios in [1, 10], and finite upper limits far beyond real
    tracks where float64 results stay finite (E <= 1e15 Pa, I <= 1 m^4, l <= 100 m,
    L_s <= 50 m, m_s <= 1e6 kg/m, B_s <= 1e15 N m^2, k_b <= 1e15 N/m^2, c_b <= 1e12 N s/m^2,
    compliances <= 1 m^2/N).

    Attributes (SI units):
        rail_youngs_modulus: E [Pa].
        rail_loss_factor: eta_r [-], bending stiffness E I (1 - i eta_r sign w).
        rail_second_moment: I [m^4].
        rail_mass_per_length: m [kg/m].
        sleeper_spacing: l [m]; supports at x = n l.
        pad_stiffness: K_p [N/m], the pad's dynamic stiffness (what the vibration sees, above
            the elastomer transition; docs/theory.md section 11).
        pad_loss_factor: eta_p [-].
        pad_damping: viscous c_p [N s/m] in parallel with the pad spring.
        sleeper_length: L_s [m].
        sleeper_mass_per_length: m_s [kg/m].
        sleeper_bending_stiffness: B_s [N m^2].
        sleeper_loss_factor: eta_s [-].
        rail_seat: z0 [m], rail seat measured from the sleeper centre, |z0| <= L_s/2.
        ballast_stiffness: k_b [N/m^2], Winkler bed stiffness per metre of sleeper.
        ballast_damping: c_b [N s/m^2], bed viscous damping per metre of sleeper.
        pad_dynamic_ratio: r_p >= 1 [-], dynamic / static pad stiffness: the static stiffness
            (static deflection, rail-seat load, pad compression) is ``K_p / r_p``, and the
            stiffness rises to ``K_p`` through a standard-linear-solid (Zener) transition at
            :data:`railvib_jax.ELASTOMER_TRANSITION_HZ` (T19).  1 (default): one stiffness.
        sleeper_bearing_area: A_b [m^2], the sleeper's area on the ballast (ballast pressure).
        usp_compliance: 1 / k_u [m^2/N], static compliance of an under-sleeper pad per metre
            of sleeper (k_u = bedding modulus [N/m^3] x bearing area / sleeper length); 0
            (default): no pad.  In series with the ballast (T20).
        usp_loss_factor: eta_u [-] of the under-sleeper pad.
        usp_dynamic_ratio: r_u >= 1 [-], its dynamic / static stiffness (Zener, as the pad).
        ballast_mass_per_length: m_m [kg/m] per metre of sleeper: the ballast mass of the
            three-layer track model, between the ballast spring and the subgrade (T20).
        subgrade_compliance: 1 / k_f [m^2/N], subgrade compliance per metre of sleeper under
            the ballast mass; 0 (default): no ballast-mass layer (rigid ground under the bed).
        subgrade_loss_factor: eta_f [-] of the subgrade.
        sleeper_model: "beam" (free-free Euler beam on the bed), "rigid" (heave
            and roll) or "mass" (heave only). Static.
        sleeper_loading: "one-rail" (point receptance at z0) or "both-rails"
            (both rails in phase: alpha(z0|z0) + alpha(z0|-z0)). Static.
        rail_shear_modulus: G [Pa] of the Timoshenko rail (hysteretic loss ``rail_loss_factor``
            as for E).
        rail_shear_coefficient: kappa [-], vertical-bending shear coefficient of the section
            (shear stiffness ``kappa G A``).
        rail_density: rho [kg/m^3]; the rail's area is ``rail_mass_per_length / rail_density``
            and its rotary inertia per length ``rail_density * rail_second_moment``.
        rail_model: "euler" (Euler-Bernoulli, default: the seed's model; the three fields above
            are unused) or "timoshenko" (shear deformation and rotary inertia; docs/theory.md
            T22). Static.
    """

    rail_youngs_modulus: Any = 2.1e11
    rail_loss_factor: Any = 0.004
    rail_second_moment: Any = 15.45e-6
    rail_mass_per_length: Any = 52.0
    sleeper_spacing: Any = 0.65
    pad_stiffness: Any = 500e6
    pad_loss_factor: Any = 0.15
    pad_damping: Any = 0.0
    sleeper_length: Any = 2.5
    sleeper_mass_per_length: Any = 100.0
    sleeper_bending_stiffness: Any = 4.6e6
    sleeper_loss_factor: Any = 0.01
    rail_seat: Any = -0.75
    ballast_stiffness: Any = 60e6
    ballast_damping: Any = 60e3
    pad_dynamic_ratio: Any = 1.0
    sleeper_bearing_area: Any = 0.75
    usp_compliance: Any = 0.0
    usp_loss_factor: Any = 0.1
    usp_dynamic_ratio: Any = 1.0
    ballast_mass_per_length: Any = 0.0
    subgrade_compliance: Any = 0.0
    subgrade_loss_factor: Any = 0.1
    sleeper_model: str = "beam"
    sleeper_loading: str = "one-rail"
    rail_shear_modulus: Any = 81e9
    rail_shear_coefficient: Any = 0.4
    rail_density: Any = 7850.0
    rail_model: str = "euler"

    def __post_init__(self):
        field_errors("Track", self, prefix="")

    # Derived quantities (plain properties: they work on traced leaves too).
    @property
    def rail_bending_stiffness(self):
        """E I [N m^2]."""
        return self.rail_youngs_modulus * self.rail_second_moment

    @property
    def pad_static_stiffness(self):
        """K_p / r_p [N/m]: the pad's static stiffness."""
        return self.pad_stiffness / self.pad_dynamic_ratio

    @property
    def sleeper_mass(self):
        """m_s L_s [kg]."""
        return self.sleeper_mass_per_length * self.sleeper_length

    def as_dict(self) -> dict[str, Any]:
        """All fields as a plain dict (floats as Python floats where concrete)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in FLOAT_FIELDS and is_concrete(v) and np.ndim(v) == 0:
                v = float(v)
            out[f.name] = v
        return out


#: The float fields of a Track (its pytree leaves, in order).
FLOAT_FIELDS: tuple[str, ...] = tuple(_RULES)
_STATIC_FIELDS = ("sleeper_model", "sleeper_loading", "rail_model")


_STATIC_CHOICES = {"sleeper_model": SLEEPER_MODELS, "sleeper_loading": SLEEPER_LOADINGS, "rail_model": RAIL_MODELS}
_SEAT_RULE = "|rail_seat| <= sleeper_length/2"


def field_errors(function_name: str, track, prefix: str = "track.") -> None:
    """Apply :data:`_RULES` to every concrete field of ``track`` (traced ones are left to
    :func:`traced_track`): a ``ValueError`` naming the field, its value, unit and allowed range."""
    for name, choices in _STATIC_CHOICES.items():
        _checks.one_of(function_name, prefix + name, getattr(track, name), choices)
    values = {}
    for name, (unit, lo, lo_inc, hi, hi_inc) in _RULES.items():
        value = getattr(track, name)
        if not isinstance(value, jax.core.Tracer):
            _checks.in_range(
                function_name, prefix + name, value, unit, lo, hi, lo_inclusive=lo_inc, hi_inclusive=hi_inc
            )
            values[name] = np.asarray(value, dtype=np.float64)
    if "rail_seat" in values and "sleeper_length" in values:
        seat, length = np.broadcast_arrays(values["rail_seat"], values["sleeper_length"])
        bad = np.abs(seat) > 0.5 * length
        if np.any(bad):
            i = int(np.argmax(bad.ravel()))
            raise _checks.InputError(
                function_name,
                prefix + "rail_seat",
                f"{seat.flat[i]:g} m lies outside the sleeper: it must satisfy "
                f"{_SEAT_RULE} = {0.5 * length.flat[i]:g} m",
                separator="=",
            )


def check_track(function_name: str, track, *, unbatched: bool = True) -> None:
    """The eager checks of a public function's ``track``: x64 on, a :class:`Track` of float64
    leaves, every concrete field in range (:func:`field_errors`), not a stacked batch (unless
    allowed)."""
    require_x64(function_name)
    if not isinstance(track, Track):
        raise TypeError(f"{function_name}: track must be a railvib_jax.Track, got {type(track).__name__}")
    reject_low_precision(function_name, track=track)
    field_errors(function_name, track)
    if unbatched:
        shapes = {np.shape(leaf) for leaf in jax.tree_util.tree_leaves(track)}
        if shapes != {()}:
            raise _checks.InputError(
                function_name,
                "track",
                f"has array fields (shape {max(shapes, key=len)}), e.g. from tracks.stack: use jax.vmap over the tracks",
                separator=" ",
            )


def _traced_check(function_name: str, track):
    """``(bad, index, messages)`` of :data:`_RULES` on ``track``'s fields for
    ``equinox.branched_error_if`` (``index`` the first field out of range), or None if every
    field is concrete (:func:`field_errors` checks those).

    All fields are compared at once, each against its own bounds, on
    :func:`railvib_jax._checks._order_key` (exact integer comparisons: a subnormal just outside a
    bound of 0 is refused under every transformation, as eagerly)."""
    leaves = {name: getattr(track, name) for name in _RULES}
    if all(is_concrete(v) for v in leaves.values()):
        return None
    messages = [
        f"{function_name}: track.{name} is not finite or outside its allowed range "
        f"{_checks.interval(lo, lo_inc, hi, hi_inc)} {unit}"
        for name, (unit, lo, lo_inc, hi, hi_inc) in _RULES.items()
    ]
    messages.append(f"{function_name}: track.rail_seat lies outside the sleeper: {_SEAT_RULE}")
    values = [jnp.ravel(jnp.asarray(v, dtype=jnp.float64)) for v in leaves.values()]
    sizes = [v.size for v in values]
    v = jnp.concatenate(values)
    _, lo, lo_inc, hi, hi_inc = (np.repeat(np.array(c), sizes) for c in zip(*_RULES.values()))
    key, lo_key, hi_key = _checks._order_key(v), _checks._order_key(lo), _checks._order_key(hi)
    bad = (
        ~jnp.isfinite(v)
        | jnp.where(lo_inc, key < lo_key, key <= lo_key)
        | jnp.where(hi_inc, key > hi_key, key >= hi_key)
    )
    if any(n != 1 for n in sizes):  # a field with an array value (not one track): any of its values
        bad = (
            jax.ops.segment_max(bad.astype(jnp.int32), np.repeat(np.arange(len(sizes)), sizes), num_segments=len(sizes))
            > 0
        )
    seat = _checks._order_key(jnp.abs(jnp.asarray(track.rail_seat, dtype=jnp.float64)))
    outside = jnp.any(seat > _checks._order_key(0.5 * jnp.asarray(track.sleeper_length, dtype=jnp.float64)))
    bad = jnp.concatenate([bad, outside[None]])
    return jnp.any(bad), jnp.argmax(bad), tuple(messages)


def traced_track(function_name: str, track):
    """``track``, its traced fields checked against :data:`_RULES` at run time (one
    ``equinox.branched_error_if`` naming the first field out of range); a track of concrete
    fields is returned as it is.  Thread the returned track into the computation."""
    check = _traced_check(function_name, track)
    if check is None:
        return track
    arrays = [leaf for leaf in jax.tree_util.tree_leaves(track) if isinstance(leaf, jax.Array)]
    it = iter(eqx.branched_error_if(arrays, *check))
    return jax.tree_util.tree_map(lambda leaf: next(it) if isinstance(leaf, jax.Array) else leaf, track)


def traced_with_track(function_name: str, track, value, ok, message: str):
    """``value`` carrying the run-time check of ``track``'s traced fields (as
    :func:`traced_track`, same messages) and that ``ok`` holds (``message`` if not).

    For a kernel whose every result depends on ``value``: a check on the track's leaves would
    make each leaf depend on every field's flag, so that under ``vmap`` over designs the fields
    shared by all of them become batched like the rest."""
    value = jnp.asarray(value)
    check = _traced_check(function_name, track)
    if check is None:
        return _checks.traced(value, ok, message)
    bad, index, messages = check
    fail = ~jnp.asarray(ok)
    # Under vmap equinox reports the largest index of the batch: 0 where nothing fails, so a
    # failing element's message wins.
    index = jnp.where(bad, index, jnp.where(fail, len(messages), 0))
    return eqx.branched_error_if(value, bad | fail, index, messages + (message,))


register_bypassing_init(Track, FLOAT_FIELDS, _STATIC_FIELDS)


# ---------------------------------------------------------------------------
# Presets (Nordborg, Table 1 and the variants of Figs. 6-13).
# ---------------------------------------------------------------------------


def table1(**overrides) -> Track:
    """The seed's Table 1 track (UIC 50 rail with I reduced 25 % for shear, pads 500 MN/m,
    concrete sleepers 0.65 m apart on ballast 60 MN/m^2, 60 kN s/m^2).  Keyword overrides
    are field values."""
    return Track(**overrides)


def timoshenko_60e1(**overrides) -> Track:
    """Table 1's supports (pads 500 MN/m, concrete sleepers 0.65 m apart on ballast 60 MN/m^2,
    60 kN s/m^2) under a real 60E1 rail as a Timoshenko beam (docs/theory.md section 12):
    m = 60.21 kg/m and I = 30.383e-6 m^4 (EN 13674-1, the section's own I, not reduced),
    E = 210 GPa, G = 81 GPa (E / (2 (1 + 0.3))), kappa = 0.4 (vertical bending; D. J. Thompson,
    Railway Noise and Vibration, 2009), rho = 7850 kg/m^3 (= m / A, A = 76.70 cm^2)."""
    return Track(
        **{
            "rail_model": "timoshenko",
            "rail_mass_per_length": 60.21,
            "rail_second_moment": 30.383e-6,
            "rail_shear_modulus": 81e9,
            "rail_shear_coefficient": 0.4,
            "rail_density": 7850.0,
            **overrides,
        }
    )


#: The effective loss factors of :func:`design` [-], fitted with the pad stiffness to SBB's
#: measured vertical decay rates of a 60E1 track on B91 sleepers at Niederwangen (CC0 data;
#: docs/validation.md): the rail's with its fastenings (the seed's 0.004 leaves the decay above
#: 1.6 kHz 4-12 times too low) and the sleeper's, standing for the variation from sleeper to
#: sleeper and the ballast contact that smear a uniform beam's modes (the seed's 0.01 puts a
#: 250 Hz peak and a 630 Hz dip into the decay rate that no measured spectrum shows).
DESIGN_RAIL_LOSS_FACTOR = 0.048
DESIGN_SLEEPER_LOSS_FACTOR = 0.49


def design(**overrides) -> Track:
    """Table 1 loaded as a wheelset loads it (``sleeper_loading="both-rails"``), with the measured
    effective loss factors :data:`DESIGN_RAIL_LOSS_FACTOR` and :data:`DESIGN_SLEEPER_LOSS_FACTOR`.

    A wheelset puts its two wheels on the two rails in phase, so at the sleeper-passing
    frequency both rail seats of a sleeper are loaded together; the sleeper's receptance at a
    rail seat is then ``alpha(z0|z0) + alpha(z0|-z0)`` instead of the one-rail
    ``alpha(z0|z0)`` of the seed (which loads one rail of a sleeper whose other rail is free).
    The default for design work and of the optimiser; the reproduction of the seed's figures
    keeps Table 1 as the seed states it (:func:`table1`, :func:`figure_variants`).
    """
    return Track(
        **{
            "sleeper_loading": "both-rails",
            "rail_loss_factor": DESIGN_RAIL_LOSS_FACTOR,
            "sleeper_loss_factor": DESIGN_SLEEPER_LOSS_FACTOR,
            **overrides,
        }
    )


def uic60(**overrides) -> Track:
    """Table 1 with a UIC 60 rail: m = 60 kg/m, I = 22.5e-6 m^4 (30e-6 reduced by 25 %; Fig. 12)."""
    return Track(**{"rail_mass_per_length": 60.0, "rail_second_moment": 22.5e-6, **overrides})


def short_spacing(**overrides) -> Track:
    """Table 1 with sleeper spacing l = 0.5 m (Fig. 11)."""
    return Track(**{"sleeper_spacing": 0.5, **overrides})


def light_traffic(**overrides) -> Track:
    """Ballast for light (local) traffic, k_b = 15 MN/m^2, c_b = 15 kN s/m^2 (Fig. 13, P = 25 kN)."""
    return Track(**{"ballast_stiffness": 15e6, "ballast_damping": 15e3, **overrides})


_PADS = {"pad 500 MN/m": 500e6, "pad 60 MN/m": 60e6, "pad 20 MN/m": 20e6}
_BALLAST = {
    "normal": (60e6, 60e3),
    "soft": (30e6, 30e3),
    "stiff": (120e6, 120e3),
}


def figure_variants(figure: int) -> dict[str, Track]:
    """The tracks compared in the seed's Fig. ``figure`` (6-13), keyed by a label.

    Fig. 13 also changes the load (100 kN vs 25 kN): its keys say so, the
    vehicle is chosen by the caller.
    """
    if figure in (6, 7, 8):
        kb, cb = _BALLAST[{6: "normal", 7: "soft", 8: "stiff"}[figure]]
        return {label: Track(pad_stiffness=kp, ballast_stiffness=kb, ballast_damping=cb) for label, kp in _PADS.items()}
    if figure == 9:
        return {
            "ballast 120 MN/m^2, 120 kN s/m^2": Track(ballast_stiffness=120e6, ballast_damping=120e3),
            "ballast 60 MN/m^2, 60 kN s/m^2": Track(),
            "ballast 30 MN/m^2, 30 kN s/m^2": Track(ballast_stiffness=30e6, ballast_damping=30e3),
        }
    if figure == 10:
        return {"ballast damping 60 kN s/m^2": Track(), "ballast damping 120 kN s/m^2": Track(ballast_damping=120e3)}
    if figure == 11:
        return {"l = 0.65 m": Track(), "l = 0.5 m": short_spacing()}
    if figure == 12:
        return {"UIC 50": Track(), "UIC 60": uic60()}
    if figure == 13:
        return {"P = 100 kN, ballast 60/60": Track(), "P = 25 kN, ballast 15/15": light_traffic()}
    raise ValueError(f"figure={figure!r} has no track variants: choose one of 6, 7, 8, 9, 10, 11, 12, 13")


def stack(tracks: list[Track]) -> Track:
    """Stack tracks of one ``sleeper_model``/``sleeper_loading``/``rail_model`` into a batched Track.

    Every float field becomes a 1-d array along a new leading axis, ready for
    ``jax.vmap(f)(stack(tracks))``.
    """
    tracks = list(tracks)
    if not tracks:
        raise _checks.InputError("stack", "tracks", "must be a non-empty sequence of Track", separator=" ")
    structures = {jax.tree_util.tree_structure(t) for t in tracks}
    if len(structures) != 1:
        raise ValueError("stack: all tracks must share sleeper_model, sleeper_loading and rail_model")
    return jax.tree_util.tree_map(lambda *leaves: np.stack([np.asarray(v, dtype=np.float64) for v in leaves]), *tracks)

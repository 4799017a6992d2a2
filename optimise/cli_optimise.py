"""Argument parsing for ``railvib optimise`` and ``railvib sweep`` (all validation happens
before any work; messages name the flags)."""

from __future__ import annotations

import csv
import math
import pathlib

import numpy as np

from .choices import AGGREGATIONS, DEFAULT_VARIABLES, NOISE_MODELS, OBJECTIVES

# No JAX or railvib_jax at import: the parser is built before the library is imported (the
# command line configures JAX first); parse_axis and build_vehicle import it when called.

__all__ = ["add_optimise_parser", "add_sweep_parser", "parse_speeds", "parse_bounds", "parse_axis", "read_traffic", "build_vehicle", "build_wheel", "WHEEL_PRESETS", "VEHICLE_CONFIGURATIONS"]


def parse_speeds(text: str) -> np.ndarray:
    """``START:STOP:STEP`` or a single speed, in km/h -> speeds [m/s]."""
    parts = text.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"--speeds {text!r}: expected START:STOP:STEP in km/h, e.g. 70:250:5") from None
    if len(values) == 1:
        kmh = np.array(values)
    elif len(values) == 3:
        start, stop, step = values
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"--speeds {text!r}: values must be finite")
        if step <= 0:
            raise ValueError(f"--speeds {text!r}: STEP must be > 0 km/h")
        if stop < start:
            raise ValueError(f"--speeds {text!r}: the range is reversed (STOP < START)")
        kmh = np.arange(start, stop + 0.5 * step, step)
    else:
        raise ValueError(f"--speeds {text!r}: expected START:STOP:STEP in km/h, e.g. 70:250:5")
    if kmh.size == 0:
        raise ValueError(f"--speeds {text!r}: the speed range is empty")
    if np.any(kmh <= 0):
        raise ValueError(f"--speeds {text!r}: speeds must be > 0 km/h")
    if kmh.size > 400:
        raise ValueError(f"--speeds {text!r}: {kmh.size} speeds; at most 400")
    return kmh / 3.6


def parse_bounds(items) -> dict:
    out = {}
    for item in items or []:
        for part in item.split(","):
            if not part:
                continue
            try:
                name, rng = part.split("=")
                lo, hi = (float(v) for v in rng.split(":"))
            except ValueError:
                raise ValueError(f"--bounds {part!r}: expected FIELD=LOW:HIGH in SI units, e.g. pad_stiffness=30e6:800e6") from None
            out[name.strip()] = (lo, hi)
    return out


def parse_axis(text: str):
    """``FIELD=START:STOP:COUNT[:log]`` (SI values) -> :class:`optimise.sweep.Axis`."""
    from railvib_jax.tracks import FLOAT_FIELDS

    from .sweep import Axis

    try:
        name, spec = text.split("=")
        parts = spec.split(":")
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        scale = parts[3] if len(parts) == 4 else "lin"
        if len(parts) not in (3, 4) or scale not in ("lin", "log"):
            raise ValueError
    except (ValueError, IndexError):
        raise ValueError(f"--vary {text!r}: expected FIELD=START:STOP:COUNT[:log], e.g. pad_stiffness=20e6:1e9:32:log") from None
    name = name.strip()
    if name not in FLOAT_FIELDS:
        raise ValueError(f"--vary {text!r}: unknown track field {name!r}; fields: {', '.join(FLOAT_FIELDS)}")
    if not (1 <= count <= 4096):
        raise ValueError(f"--vary {text!r}: COUNT must be in [1, 4096]")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ValueError(f"--vary {text!r}: START and STOP must be finite")
    if scale == "log":
        if start <= 0 or stop <= 0:
            raise ValueError(f"--vary {text!r}: a log axis needs START, STOP > 0")
        values = np.geomspace(start, stop, count)
    else:
        values = np.linspace(start, stop, count)
    return Axis(name, values)


def read_traffic(path: str):
    """Traffic mix CSV: ``speed_km_per_h,share[,static_load_N]`` -> (speeds m/s, weights, loads N|None)."""
    p = pathlib.Path(path)
    try:
        with p.open(newline="") as fh:
            reader = csv.DictReader(fh)
            if reader.fieldnames is None or not {"speed_km_per_h", "share"} <= set(reader.fieldnames):
                raise ValueError(f"--traffic {path!r}: the CSV header must contain speed_km_per_h,share[,static_load_N]")
            rows = list(reader)
    except OSError as exc:
        raise ValueError(f"--traffic {path!r}: cannot read the file ({exc.strerror or exc})") from None
    if not rows:
        raise ValueError(f"--traffic {path!r}: no data rows")
    try:
        kmh = np.array([float(r["speed_km_per_h"]) for r in rows])
        share = np.array([float(r["share"]) for r in rows])
        loads = np.array([float(r["static_load_N"]) for r in rows]) if "static_load_N" in rows[0] and rows[0]["static_load_N"] else None
    except (TypeError, ValueError):
        raise ValueError(f"--traffic {path!r}: every value must be a number") from None
    if np.any(kmh <= 0) or np.any(share < 0) or not share.sum() > 0:
        raise ValueError(f"--traffic {path!r}: speeds must be > 0 km/h and shares >= 0, not all zero")
    if loads is not None and np.any(loads <= 0):
        raise ValueError(f"--traffic {path!r}: static_load_N must be > 0")
    return kmh / 3.6, share, loads


#: ``--wheel`` presets: (unsprung mass [kg], static load [N]).
WHEEL_PRESETS = {"seed": (600.0, 100e3), "light-traffic": (600.0, 25e3)}
#: ``--vehicle`` configurations (or a TOML file of wheels, :func:`optimise.tracks_io.load_train`).
VEHICLE_CONFIGURATIONS = ("wheel", "bogie", "coach")


def build_wheel(args):
    from railvib_jax import vehicles

    mass, load = WHEEL_PRESETS[args.wheel]
    mass = args.wheel_mass if args.wheel_mass is not None else mass
    load = args.load if args.load is not None else load
    contact = None
    if args.contact_stiffness is not None:
        if args.contact_stiffness == "hertz":
            contact = float(vehicles.hertz_contact_stiffness(load))
        else:
            try:
                contact = float(args.contact_stiffness)
            except ValueError:
                raise ValueError(f"--contact-stiffness {args.contact_stiffness!r}: a number in N/m or 'hertz'") from None
            if not (math.isfinite(contact) and contact > 0):
                raise ValueError(f"--contact-stiffness {args.contact_stiffness!r} must be > 0 N/m")
    for name, value, unit in (("--wheel-mass", mass, "kg"), ("--load", load, "N")):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} {value:g} {unit} must be > 0")
    return vehicles.rigid_wheel(mass, load, contact)


def build_vehicle(args):
    """The vehicle of ``--vehicle``: one wheel, a bogie, a coach (wheels of ``--wheel``) or a
    TOML file of wheels."""
    from railvib_jax import vehicles

    from .tracks_io import load_train

    spec = args.vehicle
    if spec in ("seed", "light-traffic"):  # 0.1 spelling: one wheel of that preset
        args.wheel, spec = spec, "wheel"
    if spec not in VEHICLE_CONFIGURATIONS:
        if not spec.endswith(".toml"):
            raise ValueError(f"--vehicle {spec!r}: one of {', '.join(VEHICLE_CONFIGURATIONS)} or a FILE.toml of wheels")
        for flag in ("wheel_mass", "load", "contact_stiffness"):
            if getattr(args, flag) is not None:
                raise ValueError(f"--{flag.replace('_', '-')} does not apply to --vehicle {spec!r}: the TOML file sets every wheel")
        return load_train(spec)
    for name, value in (("--axle-spacing", args.axle_spacing), ("--bogie-spacing", args.bogie_spacing)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} {value:g} m must be > 0")
    if not args.axle_spacing < args.bogie_spacing:
        raise ValueError(f"--axle-spacing {args.axle_spacing:g} m must be less than --bogie-spacing {args.bogie_spacing:g} m")
    wheel = build_wheel(args)
    if spec == "wheel":
        return wheel
    if spec == "bogie":
        return vehicles.bogie(wheel, args.axle_spacing)
    return vehicles.coach(wheel, args.axle_spacing, args.bogie_spacing)


def add_common_arguments(p, speeds_default):
    p.add_argument("--speeds", default=speeds_default, help=f"train speeds START:STOP:STEP [km/h] (default {speeds_default})")
    p.add_argument(
        "--track",
        default="design",
        help="baseline track: preset (design = Table 1 loaded on both rails by a wheelset, default; table1 = the seed's one-rail "
        "loading; uic60, short-spacing, light-traffic) or TOML of Track fields [SI]",
    )
    p.add_argument(
        "--vehicle",
        default="bogie",
        help="wheel, bogie (2 wheels --axle-spacing apart, default), coach (two bogies --bogie-spacing apart) or "
        "FILE.toml ([[wheel]] tables: position [m], mass [kg], static_load [N], contact_stiffness [N/m] optional)",
    )
    p.add_argument("--wheel", choices=list(WHEEL_PRESETS), default="seed", help="wheel preset: rigid 600 kg under 100 kN (seed, default) or 25 kN (light-traffic)")
    p.add_argument("--axle-spacing", type=float, default=2.5, help="bogie wheelbase [m] (default 2.5)")
    p.add_argument("--bogie-spacing", type=float, default=17.5, help="distance between bogie centres of a coach [m] (default 17.5)")
    p.add_argument("--wheel-mass", type=float, default=None, help="unsprung wheel mass [kg] (overrides --wheel)")
    p.add_argument("--load", type=float, default=None, help="static wheel load, also the design load of the deflection limit [N]")
    p.add_argument("--contact-stiffness", default=None, help="linearised contact stiffness [N/m] or 'hertz' (default: rigid contact)")
    p.add_argument("--objective", choices=list(OBJECTIVES), default="displacement", help="quantity at f_s: displacement (contact point, dB re 1 um, default), wheel (dB re 1 um), force (contact force, dB re 1 N), ballast_force (total force into the ballast, dB re 1 N)")


def add_sweep_parser(sub, parents=()):
    p = sub.add_parser("sweep", help="evaluate a grid of track fields x speeds into a Zarr store (resumable)", parents=list(parents))
    p.add_argument("--vary", action="append", required=True, help="FIELD=START:STOP:COUNT[:log] in SI units (repeatable: one grid axis each)")
    add_common_arguments(p, "50:250:10")
    p.add_argument("--out", default="sweep.zarr", help="Zarr store (a folder; xarray.open_zarr reads it); resumed if it exists")
    p.add_argument("--shard", default=None, help="INDEX/COUNT: compute every COUNT-th unit starting at INDEX (one process of several)")
    return p


def add_optimise_parser(sub, parents=()):
    p = sub.add_parser("optimise", help="recommend a track construction for a line's speeds (the main job)", parents=list(parents))
    add_common_arguments(p, "50:250:5")
    p.add_argument("--vary", default=",".join(DEFAULT_VARIABLES), help=f"design variables, comma-separated Track fields (default {','.join(DEFAULT_VARIABLES)})")
    p.add_argument("--bounds", action="append", help="FIELD=LOW:HIGH in SI units (repeatable, or comma-separated)")
    p.add_argument("--max-deflection", type=float, default=2.0, help="static rail deflection limit under the design load [mm] (default 2)")
    p.add_argument("--aggregate", choices=list(AGGREGATIONS), default="smoothmax", help="over speeds: smoothmax (default, 1 dB temperature), energy mean, or traffic (needs --traffic)")
    p.add_argument("--traffic", default=None, help="CSV speed_km_per_h,share[,static_load_N]: speeds, weights and loads of the traffic mix")
    p.add_argument("--pareto", type=int, default=0, help="also compute a vibration-vs-rolling-noise Pareto front with this many points (0: off)")
    p.add_argument(
        "--noise",
        choices=list(NOISE_MODELS),
        default="decay",
        help="noise objective of --pareto: decay (1/decay-rate proxy, dB re 1 m/dB; default) or esd (rail energy at mid-span, "
        "excitation 700-1400 Hz, modulated contact force near f_pp at the top speed, dB re 1 nm^2 s; slower)",
    )
    p.add_argument("--starts", type=int, default=4, help="optimiser starts in parallel (default 4)")
    p.add_argument("--steps", type=int, default=150, help="maximum optimiser steps (default 150)")
    p.add_argument("--out", default="railvib-out", help="output folder for report.json, levels.csv and plots (default railvib-out)")
    p.add_argument("--json", action="store_true", help="print report.json on stdout instead of the table")
    return p

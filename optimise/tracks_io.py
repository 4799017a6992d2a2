"""Tracks and vehicles in and out: a preset name or a TOML file of Track fields from the
command line, and plain dicts of both for report.json and sweep stores."""

from __future__ import annotations

import dataclasses
import pathlib
import tomllib

import numpy as np

from railvib_jax import Track, tracks

FLOAT_FIELDS = tracks.FLOAT_FIELDS

__all__ = ["PRESETS", "load_track", "track_to_dict", "vehicle_to_dict"]

PRESETS = {
    "table1": tracks.table1,
    "uic60": tracks.uic60,
    "short-spacing": tracks.short_spacing,
    "light-traffic": tracks.light_traffic,
}


def load_track(spec: str) -> Track:
    """A preset name (``table1``, ``uic60``, ``short-spacing``, ``light-traffic``) or the path of
    a TOML file whose keys are Track field names (SI units); an optional ``preset`` key
    names the preset the file modifies (default ``table1``).  Raises ValueError."""
    if spec in PRESETS:
        return PRESETS[spec]()
    path = pathlib.Path(spec)
    if not path.suffix == ".toml" and not path.exists():
        raise ValueError(f"--track {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a TOML file")
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"--track {spec!r}: cannot read the file ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"--track {spec!r}: not valid TOML ({exc})") from None
    data = dict(data.get("track", data))
    preset = data.pop("preset", "table1")
    if preset not in PRESETS:
        raise ValueError(f"--track {spec!r}: preset={preset!r} is not one of {', '.join(PRESETS)}")
    allowed = set(FLOAT_FIELDS) | {"sleeper_model", "sleeper_loading"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"--track {spec!r}: unknown field {unknown[0]!r}; Track fields are {', '.join(sorted(allowed))}")
    for key, value in data.items():
        if key in FLOAT_FIELDS and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"--track {spec!r}: {key} must be a number in SI units, got {value!r}")
    return dataclasses.replace(PRESETS[preset](), **data)


def track_to_dict(track: Track) -> dict:
    """Field name -> value (SI floats; the two static fields as strings)."""
    return track.as_dict()


def vehicle_to_dict(vehicle) -> dict:
    """``{"model": class name, field: value}`` of any railvib_jax vehicle (arrays as lists)."""
    out = {"model": type(vehicle).__name__}
    for f in dataclasses.fields(vehicle):
        v = getattr(vehicle, f.name)
        out[f.name] = v if isinstance(v, (bool, str)) else np.asarray(v).tolist()
    return out

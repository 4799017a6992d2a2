"""Parameter sweeps: the level at f_s over a grid of track fields x speeds, written chunk by
chunk to a Zarr store that xarray opens, resumable, spread over all JAX devices.

Layout (Zarr format 2 with xarray's ``_ARRAY_DIMENSIONS``; ``xarray.open_zarr(path)``):

* one coordinate array per varied field (SI values) and ``speed_km_per_h``;
* ``level_db`` (fields..., speed): the objective's level [dB re its reference];
* ``static_deflection_m`` (fields...): static rail deflection under the load [m];
* ``unit_done`` (units,): which write units are finished (resume skips them).

A *write unit* is one index of all but the last varied field: ``n_last x n_speeds``
evaluations, stored as one Zarr chunk.  Units are computed in batches sized to a memory
budget; within a batch the designs are sharded over ``jax.devices()`` with
``jax.sharding.NamedSharding`` (identical numbers on one or several devices).  Across hosts,
each process takes every ``count``-th unit (``--shard INDEX/COUNT``, or ``jax.process_index()``
/ ``jax.process_count()`` after ``jax.distributed.initialize``); they write disjoint chunks of
the same store.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import railvib_jax as rv
from railvib_jax.tracks import FLOAT_FIELDS

from railvib_jax._ballast import ballast_force_harmonics

from .problem import OBJECTIVES

__all__ = ["Axis", "parse_axis", "run_sweep", "EVALUATIONS_PER_BATCH"]

#: Memory budget: (design, speed) evaluations per device batch (~50 kB of intermediates each).
EVALUATIONS_PER_BATCH = 8192


class Axis(NamedTuple):
    name: str
    values: np.ndarray


def parse_axis(text: str) -> Axis:
    """``FIELD=START:STOP:COUNT[:log]`` (SI values)."""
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


def _evaluate_fn(base, vehicle, speeds, names, objective, n_harmonics):
    reference = OBJECTIVES[objective][2]
    index = [FLOAT_FIELDS.index(n) for n in names]
    leaves0, treedef = jax.tree_util.tree_flatten(base)

    def one_design(values):
        leaves = list(leaves0)
        for i, v in zip(index, values):
            leaves[i] = v
        track = jax.tree_util.tree_unflatten(treedef, leaves)

        def one_speed(v):
            if objective == "ballast_force":
                return 20.0 * jnp.log10(2.0 * jnp.abs(ballast_force_harmonics(track, vehicle, v, n_harmonics, 1)[1]) / reference)
            rail, wheel, force = rv._parametric.parametric_amplitudes(track, vehicle, v, n_harmonics)
            amp = {"displacement": rail[0], "wheel": wheel[0], "force": 2.0 * jnp.abs(force[0])}[objective]
            return 20.0 * jnp.log10(amp / reference)

        levels = jax.vmap(one_speed)(jnp.asarray(speeds))
        g = rv.point_receptance(track, jnp.stack([0.0 * track.sleeper_spacing, 0.5 * track.sleeper_spacing]), 0.0).real
        return levels, vehicle.static_load * jnp.max(g)

    return jax.jit(jax.vmap(one_design))


def _open_store(path, axes, speeds_kmh, meta, n_units, unit_shape):
    import zarr

    path = pathlib.Path(path)
    shape = tuple(len(a.values) for a in axes)
    dims = [a.name for a in axes]
    if path.exists():
        group = zarr.open_group(str(path), mode="a")
        old = json.loads(group.attrs.get("railvib_sweep", "{}"))
        if old != meta:
            raise ValueError(f"--out {str(path)!r} holds a different sweep; choose another folder or delete it")
        return group
    group = zarr.open_group(str(path), mode="w", zarr_format=2)
    group.attrs["railvib_sweep"] = json.dumps(meta)
    group.attrs["description"] = "railvib-jax parameter sweep: level at the sleeper-passing frequency"
    for a in axes:
        arr = group.create_array(a.name, shape=(len(a.values),), chunks=(len(a.values),), dtype="f8", attributes={"_ARRAY_DIMENSIONS": [a.name], "units": "SI"})
        arr[:] = a.values
    sp = group.create_array("speed_km_per_h", shape=(len(speeds_kmh),), chunks=(len(speeds_kmh),), dtype="f8", attributes={"_ARRAY_DIMENSIONS": ["speed_km_per_h"], "units": "km/h"})
    sp[:] = speeds_kmh
    chunk = (1,) * (len(axes) - 1) + (shape[-1], len(speeds_kmh))
    group.create_array(
        "level_db", shape=shape + (len(speeds_kmh),), chunks=chunk, dtype="f8", fill_value=np.nan,
        attributes={"_ARRAY_DIMENSIONS": dims + ["speed_km_per_h"], "units": meta["unit"], "long_name": meta["objective_description"]},
    )
    group.create_array(
        "static_deflection_m", shape=shape, chunks=chunk[:-1], dtype="f8", fill_value=np.nan,
        attributes={"_ARRAY_DIMENSIONS": dims, "units": "m"},
    )
    # One chunk per unit: processes writing different units never touch the same chunk.
    group.create_array("unit_done", shape=(n_units,), chunks=(1,), dtype="bool", fill_value=False, attributes={"_ARRAY_DIMENSIONS": ["unit"]})
    group.attrs["ready"] = True  # other processes wait for this before opening the store
    return group


def run_sweep(base, vehicle, axes, speeds, out, *, objective="displacement", n_harmonics=3, shard=(0, 1), progress=print, stop_after=None):
    """Evaluate the grid; returns a summary dict.  ``stop_after`` (units) simulates a kill."""
    import zarr

    if len({a.name for a in axes}) != len(axes):
        raise ValueError("--vary: a field is listed twice")
    for a in axes:  # validate every value before any work
        for v in (a.values.min(), a.values.max()):
            try:
                dataclasses.replace(base, **{a.name: float(v)})
            except ValueError as exc:
                raise ValueError(f"--vary {a.name}: {exc}") from None
    rv.parametric_response(base, vehicle, float(np.max(speeds)), n_harmonics)
    index, count = shard
    shape = tuple(len(a.values) for a in axes)
    unit_shape = shape[:-1]
    n_units = int(np.prod(unit_shape)) if unit_shape else 1
    n_last = shape[-1]
    speeds_kmh = np.asarray(speeds) * 3.6
    meta = {
        "fields": [a.name for a in axes],
        "values": [a.values.tolist() for a in axes],
        "speeds_km_per_h": speeds_kmh.tolist(),
        "objective": objective,
        "objective_description": OBJECTIVES[objective][0],
        "unit": OBJECTIVES[objective][1],
        "base_track": base.as_dict(),
        "vehicle": {"mass": float(vehicle.mass), "static_load": float(vehicle.static_load)},
        "n_harmonics": n_harmonics,
    }
    if index > 0:  # process 0 creates the store: wait until it says it is ready
        deadline = time.time() + 120.0
        while time.time() < deadline:
            attrs = pathlib.Path(out) / ".zattrs"
            try:
                if attrs.exists() and json.loads(attrs.read_text() or "{}").get("ready"):
                    break
            except json.JSONDecodeError:  # being written
                pass
            time.sleep(0.2)
        else:
            raise ValueError(f"--shard {index}/{count}: the store {str(out)!r} was not created by process 0 within 120 s")
    group = _open_store(out, axes, speeds_kmh, meta, n_units, unit_shape)
    done = np.asarray(group["unit_done"][:])
    mine = [u for u in range(n_units) if u % count == index and not done[u]]
    if not mine:
        progress(f"sweep complete: {n_units} units in {out} (nothing to compute)")
        return {"units": n_units, "computed": 0, "evaluations_per_s": None}
    devices = jax.local_devices()  # each process shards its own units over its own devices
    per_unit = n_last * len(speeds)
    batch_units = max(1, EVALUATIONS_PER_BATCH // per_unit)
    mesh = jax.sharding.Mesh(np.array(devices), ("designs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("designs"))
    fn = _evaluate_fn(base, vehicle, speeds, [a.name for a in axes], objective, n_harmonics)
    last_values = axes[-1].values
    computed, t0 = 0, time.perf_counter()
    for start in range(0, len(mine), batch_units):
        units = mine[start : start + batch_units]
        multi = [np.unravel_index(u, unit_shape) if unit_shape else () for u in units]
        designs = np.array([[axes[d].values[m[d]] for d in range(len(axes) - 1)] + [v] for m in multi for v in last_values])
        pad = (-designs.shape[0]) % len(devices)
        padded = np.concatenate([designs, np.repeat(designs[-1:], pad, axis=0)]) if pad else designs
        levels, defl = fn(jax.device_put(padded, sharding))
        levels = np.asarray(levels)[: designs.shape[0]].reshape(len(units), n_last, len(speeds))
        defl = np.asarray(defl)[: designs.shape[0]].reshape(len(units), n_last)
        for k, (u, m) in enumerate(zip(units, multi)):
            group["level_db"][tuple(m) + (slice(None), slice(None))] = levels[k]
            group["static_deflection_m"][tuple(m) + (slice(None),)] = defl[k]
            group["unit_done"][u] = True
            computed += 1
            if stop_after is not None and computed >= stop_after:
                zarr.consolidate_metadata(str(out))
                raise KeyboardInterrupt("stopped on request")
        rate = computed * per_unit / (time.perf_counter() - t0)
        progress(f"  {computed}/{len(mine)} units ({100 * computed / len(mine):.0f} %), {rate:.0f} evaluations/s")
    zarr.consolidate_metadata(str(out))
    elapsed = time.perf_counter() - t0
    return {"units": n_units, "computed": computed, "evaluations_per_s": computed * per_unit / elapsed, "devices": len(devices)}


def plot_sweep(out, png):
    """Heat map (two fields) or line (one field) of the maximum level over speeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import zarr

    group = zarr.open_group(str(out), mode="r")
    meta = json.loads(group.attrs["railvib_sweep"])
    level = np.asarray(group["level_db"][:])
    peak = np.nanmax(level, axis=-1)
    fields = meta["fields"]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    if len(fields) == 1:
        ax.plot(meta["values"][0], peak)
        ax.set(xlabel=f"{fields[0]} [SI]", ylabel=f"max over speeds [{meta['unit']}]")
    elif len(fields) == 2:
        x, y = np.asarray(meta["values"][1]), np.asarray(meta["values"][0])
        mesh = ax.pcolormesh(x, y, peak, shading="nearest")
        fig.colorbar(mesh, label=f"max over speeds [{meta['unit']}]")
        ax.set(xlabel=f"{fields[1]} [SI]", ylabel=f"{fields[0]} [SI]")
        for name, setter in ((fields[1], ax.set_xscale), (fields[0], ax.set_yscale)):
            vals = np.asarray(meta["values"][fields.index(name)])
            if vals.min() > 0 and vals.max() / vals.min() > 20:
                setter("log")
    else:
        plt.close(fig)
        return False
    ax.set_title(meta["objective_description"])
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return True

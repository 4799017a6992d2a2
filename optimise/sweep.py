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
import functools
import json
import pathlib
import time
from typing import NamedTuple

import jax
import numpy as np

import railvib_jax as rv

from .problem import N_HARMONICS, OBJECTIVES, ProblemError, check_frequency_range, level_db
from .tracks_io import vehicle_to_dict

FLOAT_FIELDS = rv.tracks.FLOAT_FIELDS

__all__ = ["Axis", "run_sweep", "plot_sweep", "EVALUATIONS_PER_BATCH"]

#: Memory budget: (design, speed) evaluations per device batch (~50 kB of intermediates each).
EVALUATIONS_PER_BATCH = 8192


class Axis(NamedTuple):
    """One grid axis: a float Track field and its values [SI]."""

    name: str
    values: np.ndarray


@functools.partial(jax.jit, static_argnames=("names", "objective", "n_harmonics"))
def _evaluate(base, vehicle, speeds, designs, *, names, objective, n_harmonics):
    """Over the designs (rows of field values, ``names``): levels (designs, speeds) [dB] and the
    static deflection (designs,) [m].  Tracks, vehicle and speeds are arguments: one compiled
    program per batch shape, whatever their values."""

    def one_design(values):
        track = dataclasses.replace(base, **{name: values[i] for i, name in enumerate(names)})
        levels = jax.vmap(lambda v: level_db(track, vehicle, v, objective, n_harmonics=n_harmonics))(speeds)
        return levels, rv.static_deflection(track, vehicle if isinstance(vehicle, rv.vehicles.Train) else vehicle.static_load)

    return jax.vmap(one_design)(designs)


def _open_store(path, axes, speeds_kmh, meta, n_units, unit_shape):
    import zarr

    path = pathlib.Path(path)
    shape = tuple(len(a.values) for a in axes)
    dims = [a.name for a in axes]
    if path.exists():
        group = zarr.open_group(str(path), mode="a")
        old = json.loads(group.attrs.get("railvib_sweep", "{}"))
        if old != meta:
            raise ProblemError("out", f"{str(path)!r} holds a different sweep; choose another folder or delete it", "run_sweep")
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


def run_sweep(base, vehicle, axes, speeds, out, *, objective="displacement", n_harmonics=N_HARMONICS, shard=(0, 1), progress=print,
              evaluations_per_batch=EVALUATIONS_PER_BATCH):
    """Evaluate the grid ``axes`` x ``speeds`` [m/s] into the Zarr store ``out``; returns a summary
    dict.  ``progress(message)`` is called after every batch of at most ``evaluations_per_batch``
    (design, speed) evaluations (the memory budget), once its units are written: interrupting
    there (or anywhere) loses at most the batch in flight; the same call again resumes.
    Raises ProblemError (naming ``axes``, ``speeds``, ``out``...) before any work."""
    import zarr

    if len({a.name for a in axes}) != len(axes):
        raise ProblemError("axes", "a field is listed twice", "run_sweep")
    for a in axes:  # validate every value before any work
        for v in (a.values.min(), a.values.max()):
            try:
                dataclasses.replace(base, **{a.name: float(v)})
            except ValueError as exc:
                raise ProblemError("axes", f"{a.name}: {exc}", "run_sweep") from None
    if not (isinstance(evaluations_per_batch, int) and evaluations_per_batch >= 1):
        raise ProblemError("evaluations_per_batch", f"{evaluations_per_batch!r} must be an integer >= 1", "run_sweep")
    speeds = np.asarray(speeds, dtype=np.float64)
    if speeds.ndim != 1 or speeds.size == 0 or np.any(~np.isfinite(speeds)) or np.any(speeds <= 0):
        raise ProblemError("speeds", "must be a non-empty 1-d array of finite speeds > 0 [m/s]", "run_sweep")
    check_frequency_range(
        base, vehicle, speeds, n_harmonics, [a.name for a in axes], [float(a.values.min()) for a in axes],
        [float(a.values.max()) for a in axes], function="run_sweep",
    )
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
        "vehicle": vehicle_to_dict(vehicle),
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
            raise ProblemError("shard", f"{index}/{count}: the store {str(out)!r} was not created by process 0 within 120 s", "run_sweep")
    group = _open_store(out, axes, speeds_kmh, meta, n_units, unit_shape)
    done = np.asarray(group["unit_done"][:])
    mine = [u for u in range(n_units) if u % count == index and not done[u]]
    if not mine:
        progress(f"sweep complete: {n_units} units in {out} (nothing to compute)")
        return {"units": n_units, "computed": 0, "evaluations_per_s": None}
    devices = jax.local_devices()  # each process shards its own units over its own devices
    per_unit = n_last * len(speeds)
    batch_units = max(1, evaluations_per_batch // per_unit)
    mesh = jax.sharding.Mesh(np.array(devices), ("designs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("designs"))
    names = tuple(a.name for a in axes)
    last_values = axes[-1].values
    computed, t0 = 0, time.perf_counter()
    for start in range(0, len(mine), batch_units):
        units = mine[start : start + batch_units]
        multi = [np.unravel_index(u, unit_shape) if unit_shape else () for u in units]
        designs = np.array([[axes[d].values[m[d]] for d in range(len(axes) - 1)] + [v] for m in multi for v in last_values])
        pad = (-designs.shape[0]) % len(devices)
        padded = np.concatenate([designs, np.repeat(designs[-1:], pad, axis=0)]) if pad else designs
        levels, defl = _evaluate(base, vehicle, speeds, jax.device_put(padded, sharding), names=names, objective=objective, n_harmonics=n_harmonics)
        levels = np.asarray(levels)[: designs.shape[0]].reshape(len(units), n_last, len(speeds))
        defl = np.asarray(defl)[: designs.shape[0]].reshape(len(units), n_last)
        for k, (u, m) in enumerate(zip(units, multi)):
            group["level_db"][tuple(m) + (slice(None), slice(None))] = levels[k]
            group["static_deflection_m"][tuple(m) + (slice(None),)] = defl[k]
            group["unit_done"][u] = True
            computed += 1
        rate = computed * per_unit / (time.perf_counter() - t0)
        progress(f"  {computed}/{len(mine)} units ({100 * computed / len(mine):.0f} %), {rate:.0f} evaluations/s")
    zarr.consolidate_metadata(str(out))
    elapsed = time.perf_counter() - t0
    return {"units": n_units, "computed": computed, "evaluations_per_s": computed * per_unit / elapsed, "devices": len(devices)}


def plot_sweep(out, png):
    """Heat map (two fields) or line (one field) of the maximum level over speeds."""
    import zarr
    from matplotlib.figure import Figure

    group = zarr.open_group(str(out), mode="r")
    meta = json.loads(group.attrs["railvib_sweep"])
    level = np.asarray(group["level_db"][:])
    peak = np.nanmax(level, axis=-1)
    fields = meta["fields"]
    fig = Figure(figsize=(6.5, 4.5))
    ax = fig.subplots()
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
        return False
    ax.set_title(meta["objective_description"])
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    return True

"""Parameter sweeps: the level at f_s over a grid of track fields x speeds, written chunk by
chunk to a Zarr store that xarray opens, resumable, spread over all JAX devices.

Layout (Zarr format 2 with xarray's ``_ARRAY_DIMENSIONS``; ``xarray.open_zarr(path)``):

* one coordinate array per varied field (SI values) and ``speed_km_per_h``;
* ``level_db`` (fields..., speed): the objective's level [dB re its reference];
* ``static_deflection_m`` (fields...): static rail deflection under the load [m];
* ``unit_done`` (units,): which write units are finished (resume skips them).

A *write unit* is one index of all but the last varied field: ``n_last x n_speeds``
evaluations, stored as one Zarr chunk.  The designs (grid points without the speed) are
computed in batches of a fixed size set by the memory budget (a unit may span batches; it is
written, then marked done, once all its designs are computed), so one compiled program serves the whole
sweep; within a batch the designs are sharded over ``jax.devices()`` with
``jax.sharding.NamedSharding`` (identical numbers on one or several devices).  ``unit_done``
is stored in blocks of units (one chunk each); across hosts, each process takes every
``count``-th block (``--shard INDEX/COUNT``, or ``jax.process_index()`` /
``jax.process_count()`` after ``jax.distributed.initialize``), so processes write disjoint
chunks of the same store.  The writes of a batch are one critical section
(:func:`optimise.interrupt.critical`): Ctrl-C at the command line never leaves half a chunk.

Several processes may run the same sweep into one store at once (two ``railvib sweep`` started
together, a resume while the first run still works), and the store ends as one run makes it:

* a store appears whole or not at all: it is built in a hidden sibling
  ``.NAME.creating-HOST-PID-XXXX`` and renamed into place, so another process finds no store, an
  empty folder or a finished layout, never a half-made one; the process whose rename loses
  opens the winner's store as a resume (or refuses it, one line, if it holds another sweep);
* a unit's values are written as whole chunks, once the unit is complete (the part of a unit
  that a batch leaves waits in memory for the rest), so two processes that compute the same
  unit write the same chunk with the same values and nothing is read back (Zarr >= 3.1.3
  writes each chunk through a temporary file and a rename: a reader never sees half a chunk);
* the ``unit_done`` blocks, read, changed and written back, are written under an exclusive
  ``flock`` of the store's folder, so no process loses another's flags.  The lock is released
  when its process dies (a killed run never blocks the next); where the file system has no
  ``flock`` of a folder (NFS), a run checks the flags once it is through its units and computes
  again the units whose flag another process's write took back;
* after each batch a process drops the units that another one has finished meanwhile, and a
  process that joins a store made by another walks its units from the far end, so two runs
  meet in the middle instead of computing the same units.  A run returns once every unit of
  its share is marked done, by it or by another.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import functools
import json
import os
import pathlib
import shutil
import socket
import stat
import time
import uuid

try:
    import fcntl
except ImportError:  # not POSIX: processes write without the lock
    fcntl = None

import jax
import numpy as np

import railvib_jax as rv
from railvib_jax import trains

from . import interrupt
from .inputs import Axis
from .problem import N_HARMONICS, OBJECTIVES, ProblemError, check_frequency_range, level_db, vehicle_of, vehicle_parts
from .tracks_io import vehicle_to_dict

FLOAT_FIELDS = rv.tracks.FLOAT_FIELDS

__all__ = [
    "Axis",
    "run_sweep",
    "check_sweep_inputs",
    "plot_sweep",
    "heat_map_record",
    "record_heat_map",
    "EVALUATIONS_PER_BATCH",
]

#: Memory budget: (design, speed) evaluations per device batch (~50 kB of intermediates each).
EVALUATIONS_PER_BATCH = 8192
#: The store's attribute with the name and SHA-256 of the heat map railvib wrote beside it
#: (``optimise.outputs.check_own_file``: a file of the user's in its place is never replaced).
HEAT_MAP_ATTRIBUTE = "railvib_heat_map"
#: Longest wait for the store's lock [s]: the flags of a batch hold it for milliseconds, so a
#: longer wait means that a stopped or hung process holds it.
LOCK_TIMEOUT_S = 300.0


@functools.partial(jax.jit, static_argnames=("names", "objective", "n_harmonics", "positions"))
def _evaluate(base, vehicle, speeds, designs, *, names, objective, n_harmonics, positions=None):
    """Over the designs (rows of field values, ``names``): levels (designs, speeds) [dB] and the
    static deflection (designs,) [m].  Tracks, vehicle and speeds are arguments: one compiled
    program per batch shape, whatever their values; a train's positions are static
    (:func:`optimise.problem.vehicle_parts`), so that each distinct wheel offset is computed
    once."""
    vehicle = vehicle_of(vehicle, positions)

    def one_design(values):
        track = dataclasses.replace(base, **{name: values[i] for i, name in enumerate(names)})
        levels = jax.vmap(lambda v: level_db(track, vehicle, v, objective, n_harmonics=n_harmonics))(speeds)
        return levels, rv.static_deflection(
            track, vehicle if isinstance(vehicle, trains.Train) else vehicle.static_load
        )

    return jax.vmap(one_design)(designs)


def _group_attrs(path) -> dict:
    """The store's group attributes, read as plain JSON (nothing is opened for writing); ``{}``
    where there is no readable ``.zattrs`` (no store, or one being written)."""
    with contextlib.suppress(OSError, ValueError):
        attrs = json.loads((pathlib.Path(path) / ".zattrs").read_text() or "{}")
        return attrs if isinstance(attrs, dict) else {}
    return {}


def _stored_meta(path):
    """The sweep description of an existing store (plain JSON: nothing is opened for writing),
    ``None`` for a missing or empty folder; ProblemError for anything else.  A store is put in
    place whole (:func:`_open_store`), so a folder being created is never seen half-made."""
    path = pathlib.Path(path)
    if not path.exists() or (path.is_dir() and not any(path.iterdir())):
        return None
    try:
        meta = json.loads(_group_attrs(path).get("railvib_sweep", "null"))
    except (ValueError, TypeError):
        meta = None
    if not isinstance(meta, dict):
        raise ProblemError(
            "out", f"{str(path)!r} exists and is not a railvib sweep store; choose a new or empty folder", "run_sweep"
        )
    return meta


def heat_map_record(path):
    """The store's record of the heat map railvib wrote beside it (``None`` without a store or
    a record): plain JSON, nothing is opened for writing."""
    record = _group_attrs(path).get(HEAT_MAP_ATTRIBUTE)
    return record if isinstance(record, dict) else None


def record_heat_map(path, png) -> None:
    """Keep in the store's attributes that railvib wrote the heat map ``png`` as it is now."""
    import zarr

    from .outputs import own_file_record

    zarr.open_group(str(path), mode="r+").attrs[HEAT_MAP_ATTRIBUTE] = own_file_record(png)


def _block_size(n_units: int, count: int) -> int:
    """Units per ``unit_done`` chunk: large enough that reading the flags is quick, small
    enough that ``count`` processes share the blocks evenly."""
    return max(1, min(1024, -(-n_units // (16 * count))))


def _flock(fd: int, what: str):
    """Hold an exclusive ``flock`` on the folder ``fd`` (waiting at most :data:`LOCK_TIMEOUT_S`);
    returns whether it is held: False where the file system offers no ``flock`` of a folder (NFS
    answers EBADF; then nothing is serialised).  ProblemError naming ``what`` after the timeout."""
    if fcntl is None:
        return False
    deadline = time.monotonic() + LOCK_TIMEOUT_S
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            pass
        except OSError as exc:  # ENOLCK, EOPNOTSUPP...: a file system without flock
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL, errno.EBADF):
                return False
            raise
        if time.monotonic() > deadline:
            raise ProblemError(
                "out",
                f"{what} has been locked by another railvib process for {LOCK_TIMEOUT_S:.0f} s "
                "(a stopped or hung run?): end that run, or choose another --out",
                "run_sweep",
            )
        time.sleep(0.02)


class _StoreLock:
    """The store's lock: an exclusive ``flock`` of the store's folder (no file is added to the
    store, where Zarr and xarray would report it as foreign); ``with lock:`` holds it.  The
    folder is opened once; each ``with`` takes and releases the ``flock``."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.fd = os.open(self.path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        self.held = False

    def __enter__(self):
        self.held = _flock(self.fd, f"the sweep store {str(self.path)!r}")
        return self

    def __exit__(self, *exc):
        if self.held:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            self.held = False
        return False

    def close(self):
        os.close(self.fd)


def _staging_prefix(path: pathlib.Path) -> str:
    return f".{path.name}.creating-{socket.gethostname()}-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _remove_stale_staging(path: pathlib.Path) -> None:
    """Staging folders that a killed run on this host left beside ``path``: the name this module
    gives them, a Zarr group inside, and their process gone."""
    prefix = _staging_prefix(path)
    try:
        siblings = [q for q in path.parent.iterdir() if q.name.startswith(prefix)]
    except OSError:
        return
    for q in siblings:
        pid = q.name[len(prefix) :].split("-", 1)[0]
        if (
            pid.isdigit()
            and int(pid) != os.getpid()
            and not _alive(int(pid))
            and not q.is_symlink()
            and q.is_dir()
            and (q / ".zgroup").is_file()
        ):
            shutil.rmtree(q, ignore_errors=True)


def _build_store(path, axes, speeds_kmh, meta, n_units, count):
    """Write a new, empty store (every array, ``unit_done`` all False) into the new, empty
    staging folder ``path``."""
    import zarr

    shape = tuple(len(a.values) for a in axes)
    dims = [a.name for a in axes]
    group = zarr.open_group(str(path), mode="w", zarr_format=2)
    for a in axes:
        arr = group.create_array(
            a.name,
            shape=(len(a.values),),
            chunks=(len(a.values),),
            dtype="f8",
            attributes={"_ARRAY_DIMENSIONS": [a.name], "units": "SI"},
        )
        arr[:] = a.values
    sp = group.create_array(
        "speed_km_per_h",
        shape=(len(speeds_kmh),),
        chunks=(len(speeds_kmh),),
        dtype="f8",
        attributes={"_ARRAY_DIMENSIONS": ["speed_km_per_h"], "units": "km/h"},
    )
    sp[:] = speeds_kmh
    chunk = (1,) * (len(axes) - 1) + (shape[-1], len(speeds_kmh))
    group.create_array(
        "level_db",
        shape=shape + (len(speeds_kmh),),
        chunks=chunk,
        dtype="f8",
        fill_value=np.nan,
        attributes={
            "_ARRAY_DIMENSIONS": dims + ["speed_km_per_h"],
            "units": meta["unit"],
            "long_name": meta["objective_description"],
        },
    )
    group.create_array(
        "static_deflection_m",
        shape=shape,
        chunks=chunk[:-1],
        dtype="f8",
        fill_value=np.nan,
        attributes={"_ARRAY_DIMENSIONS": dims, "units": "m"},
    )
    # One chunk per block of units; each process writes only its own blocks.
    group.create_array(
        "unit_done",
        shape=(n_units,),
        chunks=(_block_size(n_units, count),),
        dtype="bool",
        fill_value=False,
        attributes={"_ARRAY_DIMENSIONS": ["unit"]},
    )
    # The group's attributes last: with them the folder is a railvib store (_stored_meta).
    group.attrs.update(
        {
            "railvib_sweep": json.dumps(meta),
            "description": "railvib-jax parameter sweep: level at the sleeper-passing frequency",
            "ready": True,
        }
    )  # ready: what --shard processes > 0 wait for


def _move_into_empty(staging: pathlib.Path, path: pathlib.Path) -> bool:
    """Put the store built in ``staging`` into the existing empty folder ``path`` that cannot be
    replaced by a rename (a mount point), entry by entry with the group's ``.zattrs`` last,
    under an ``flock`` of the folder; returns False (nothing moved) if the folder is no longer
    empty once the lock is held (another process's store is there)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        held = _flock(fd, f"the folder {str(path)!r}")
        try:
            if any(path.iterdir()):
                return False
            for entry in sorted(staging.iterdir(), key=lambda e: e.name == ".zattrs"):
                os.rename(entry, path / entry.name)
            staging.rmdir()
            return True
        finally:
            if held:
                fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _open_store(path, axes, speeds_kmh, meta, n_units, count=1):
    """The store at ``path`` opened for writing, and whether this call created it.  A new store
    is built in a hidden sibling and renamed into place (module docstring): if another process
    put a store there first, that one is opened (ProblemError if it holds another sweep)."""
    import zarr

    path = pathlib.Path(path)
    if path.is_symlink() and path.is_dir():
        path = pathlib.Path(os.path.realpath(path))  # a link to a folder: the store goes into the folder
    created = False
    if _stored_meta(path) is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_staging(path)
        staging = (
            path.parent / f"{_staging_prefix(path)}{os.getpid()}-{uuid.uuid4().hex[:12]}"
        )  # one per call, threads too
        staging.mkdir()  # the user's umask, as the store's folder
        try:
            with interrupt.critical():  # Ctrl-C waits: the store is in place whole, or not at all
                _build_store(staging, axes, speeds_kmh, meta, n_units, count)
                if path.is_dir():  # an empty folder of the user's: the store keeps its permissions
                    os.chmod(staging, stat.S_IMODE(path.stat().st_mode))
                try:
                    os.rename(staging, path)  # replaces a missing or empty folder; fails on a store
                    created = True
                except OSError:
                    if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
                        created = _move_into_empty(staging, path)  # an empty folder that cannot be replaced
                    elif not path.is_dir():
                        raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    if not created:  # another process's store (or an earlier run's): it must be this sweep's
        old = _stored_meta(path)
        if old != meta:
            raise ProblemError(
                "out", f"{str(path)!r} holds a different sweep; choose another folder or delete it", "run_sweep"
            )
    return zarr.open_group(str(path), mode="r+"), created


def check_sweep_inputs(
    base,
    vehicle,
    axes,
    speeds,
    out,
    *,
    objective="displacement",
    n_harmonics=N_HARMONICS,
    shard=(0, 1),
    evaluations_per_batch=EVALUATIONS_PER_BATCH,
):
    """Every check of :func:`run_sweep`, without any work and without writing anything; returns
    the speeds [m/s] as an array and the sweep's description.  ProblemError otherwise."""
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
        base,
        vehicle,
        speeds,
        n_harmonics,
        [a.name for a in axes],
        [float(a.values.min()) for a in axes],
        [float(a.values.max()) for a in axes],
        function="run_sweep",
    )
    if objective not in OBJECTIVES:
        raise ProblemError("objective", f"{objective!r} is not one of {', '.join(OBJECTIVES)}", "run_sweep")
    speeds_kmh = speeds * 3.6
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
    if shard[0] == 0:
        old = _stored_meta(out)
        if old is not None and old != meta:
            raise ProblemError(
                "out", f"{str(out)!r} holds a different sweep; choose another folder or delete it", "run_sweep"
            )
    return speeds, meta


def run_sweep(
    base,
    vehicle,
    axes,
    speeds,
    out,
    *,
    objective="displacement",
    n_harmonics=N_HARMONICS,
    shard=(0, 1),
    progress=print,
    evaluations_per_batch=EVALUATIONS_PER_BATCH,
):
    """Evaluate the grid ``axes`` x ``speeds`` [m/s] into the Zarr store ``out``; returns a summary
    dict (``computed``: the units this call finished).  ``progress(message)`` is called after
    every batch of at most ``evaluations_per_batch`` (design, speed) evaluations (the memory
    budget), once its results are written: interrupting there (or anywhere) loses at most the
    batch in flight; the same call again resumes.  Other processes may work in the same store
    at the same time (module docstring): the call returns once every unit of its share is done,
    by it or by them.  Raises ProblemError (naming ``axes``, ``speeds``, ``out``...) before any
    work, and before anything is written: an existing ``out`` must be this sweep's store (or an
    empty folder)."""
    speeds, meta = check_sweep_inputs(
        base,
        vehicle,
        axes,
        speeds,
        out,
        objective=objective,
        n_harmonics=n_harmonics,
        shard=shard,
        evaluations_per_batch=evaluations_per_batch,
    )
    index, count = shard
    shape = tuple(len(a.values) for a in axes)
    unit_shape = shape[:-1]
    n_units = int(np.prod(unit_shape)) if unit_shape else 1
    speeds_kmh = speeds * 3.6
    if index > 0:  # process 0 creates the store: wait until it says it is ready
        deadline = time.time() + 120.0
        while time.time() < deadline:
            if _group_attrs(out).get("ready"):  # {} while absent or being written
                break
            time.sleep(0.2)
        else:
            raise ProblemError(
                "shard",
                f"{index}/{count}: the store {str(out)!r} was not created by process 0 within 120 s",
                "run_sweep",
            )
    group, created = _open_store(out, axes, speeds_kmh, meta, n_units, count)
    done_flags = group["unit_done"]
    block = int(done_flags.chunks[0])
    units = np.arange(n_units)
    share = units[(units // block) % count == index]  # this process's blocks of units
    lock = _StoreLock(out)
    try:
        return _fill(
            group,
            lock,
            share,
            created=created,
            base=base,
            vehicle=vehicle,
            axes=axes,
            speeds=speeds,
            out=out,
            objective=objective,
            n_harmonics=n_harmonics,
            progress=progress,
            evaluations_per_batch=evaluations_per_batch,
        )
    finally:
        lock.close()


def _fill(
    group,
    lock,
    share,
    *,
    created,
    base,
    vehicle,
    axes,
    speeds,
    out,
    objective,
    n_harmonics,
    progress,
    evaluations_per_batch,
):
    """The work of :func:`run_sweep` once the store ``group`` is open: compute the units of
    ``share`` (indices) that are not done, in batches, until every one of them is done, by this
    process or another; ``created``: whether this process made the store (else it walks its
    units from the far end)."""
    import zarr

    done_flags = group["unit_done"]
    vehicle_argument, positions = vehicle_parts(vehicle)
    shape = tuple(len(a.values) for a in axes)
    unit_shape, n_last, n_units = shape[:-1], shape[-1], int(done_flags.shape[0])

    def read_done():  # under the lock: with Zarr < 3.1.3 a chunk being written can be read half-made
        with lock:
            return np.asarray(done_flags[:])

    pending = share[~read_done()[share]]
    if not pending.size:
        progress(f"sweep complete: {n_units} units in {out} (nothing to compute)")
        return {"units": n_units, "computed": 0, "evaluations_per_s": None}
    devices = jax.local_devices()  # each process shards its own designs over its own devices
    # Fixed-size batches of designs (one compiled program), a multiple of the device count.
    n_designs = pending.size * n_last
    per_batch = max(1, evaluations_per_batch // len(speeds))
    per_batch = min(per_batch, n_designs)
    per_batch += (-per_batch) % len(devices)
    mesh = jax.sharding.Mesh(np.array(devices), ("designs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("designs"))
    names = tuple(a.name for a in axes)
    columns = [a.values for a in axes]
    computed, evaluated, batches, t0 = 0, 0, 0, time.perf_counter()
    buffers = {}  # unit -> (levels, deflections, which designs are in) of units not yet complete
    # A pass computes the pending units; a second one is needed only where writes were not
    # serialised (no flock) and another process's write lost a flag of ours.
    for _ in range(4):
        order = pending if created else pending[::-1]  # a process joining another's store starts at the far end
        queue_unit, queue_last = (
            np.repeat(order, n_last),
            np.tile(np.arange(n_last), order.size),
        )  # designs, a unit's in order
        while queue_unit.size:
            unit, last = queue_unit[:per_batch], queue_last[:per_batch]
            queue_unit, queue_last = queue_unit[per_batch:], queue_last[per_batch:]
            multi = np.unravel_index(unit, unit_shape) if unit_shape else ()
            designs = np.stack([columns[d][multi[d]] for d in range(len(axes) - 1)] + [columns[-1][last]], axis=1)
            pad = per_batch - designs.shape[0]
            padded = np.concatenate([designs, np.repeat(designs[-1:], pad, axis=0)]) if pad else designs
            levels, defl = _evaluate(
                base,
                vehicle_argument,
                speeds,
                jax.device_put(padded, sharding),
                names=names,
                objective=objective,
                n_harmonics=n_harmonics,
                positions=positions,
            )
            levels, defl = np.asarray(levels)[: unit.size], np.asarray(defl)[: unit.size]
            bad = ~(np.all(np.isfinite(levels), axis=1) & np.isfinite(defl))
            if np.any(bad):  # no NaN reaches the store: the units written so far stay valid
                point = ", ".join(f"{n}={v:g}" for n, v in zip(names, designs[int(np.argmax(bad))]))
                raise ProblemError(
                    "axes",
                    f"the model gives a non-finite level at {point}: that design is outside what the model can represent",
                    "run_sweep",
                )
            complete = []
            for u in np.unique(unit):  # into the units' buffers; a unit's chunks are written once it is complete
                rows = np.flatnonzero(unit == u)
                buf = buffers.setdefault(
                    int(u), (np.full((n_last, len(speeds)), np.nan), np.full(n_last, np.nan), np.zeros(n_last, bool))
                )
                buf[0][last[rows]], buf[1][last[rows]], buf[2][last[rows]] = levels[rows], defl[rows], True
                if buf[2].all():
                    complete.append(int(u))
            with interrupt.critical():  # a batch's writes are never left half-done
                for u in complete:
                    m = tuple(int(i) for i in np.unravel_index(u, unit_shape)) if unit_shape else ()
                    lv, dv, _ = buffers.pop(u)
                    group["level_db"][m + (slice(None), slice(None))] = lv  # whole chunks: nothing is read back
                    group["static_deflection_m"][m + (slice(None),)] = dv
                # the flags after the values, one write per contiguous run of complete units
                with lock:
                    for run in (
                        np.split(np.asarray(complete), np.flatnonzero(np.diff(complete) != 1) + 1) if complete else ()
                    ):
                        done_flags[int(run[0]) : int(run[-1]) + 1] = True
                computed += len(complete)
            done = read_done()
            keep = ~done[queue_unit]  # units another process finished meanwhile are not computed again
            queue_unit, queue_last = queue_unit[keep], queue_last[keep]
            for u in [u for u in buffers if done[u]]:
                del buffers[u]
            evaluated += unit.size * len(speeds)
            batches += 1
            now = time.perf_counter()
            if batches == 1:  # the first batch includes the compilation: rates count from its end
                t1, first = now, evaluated
                timing = f"first batch (compilation included) in {now - t0:.1f} s"
            else:
                rate = (evaluated - first) / (now - t1)
                timing = f"{rate:.0f} evaluations/s, ~{queue_unit.size * len(speeds) / rate:.0f} s left"
            n_done = int(np.count_nonzero(done[share]))
            progress(f"  {n_done}/{share.size} units done ({100 * n_done / share.size:.0f} %), {timing}")
        pending = share[~read_done()[share]]
        if not pending.size:
            break
    else:
        raise ProblemError(
            "out",
            f"{pending.size} units of {str(out)!r} are still unfinished after 4 passes: another process writes into "
            "the store without its lock (a file system without flock?); run the same command again once it has ended",
            "run_sweep",
        )
    zarr.consolidate_metadata(str(out))
    elapsed = time.perf_counter() - t0
    return {"units": n_units, "computed": computed, "evaluations_per_s": evaluated / elapsed, "devices": len(devices)}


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
    png = pathlib.Path(png)
    tmp = png.parent / f".{png.name}.partial-{os.getpid()}"  # the picture appears whole or not at all
    fig.savefig(tmp, dpi=120, format="png")
    os.replace(tmp, png)
    return True

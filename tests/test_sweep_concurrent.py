"""Several ``railvib sweep`` runs on one store at once: none fails, and the store ends as one run
makes it (``optimise/sweep.py``, module docstring).

* Two command-line runs started together on a new store, the second 0, 0.05, 0.2 and 0.5 s after
  the first (both find no store and both make one; one finds the other's being made or
  filled): both exit 0, no traceback, warning or "unexpected" error on stderr, and the store is
  complete and holds the values of a store made by one run, bit for bit.
* Two runs in one process (threads; each opens the store's lock itself, as a process does) with
  batches much smaller than a write unit and more units than a ``unit_done`` chunk holds, so
  that they write the same chunks and the same flag blocks at the same time: the store is
  complete, equal to one run's, and together they computed each unit about once.
"""

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import xarray as xr

import railvib_jax as rv
from optimise import sweep
from optimise.inputs import parse_axis

#: The small grid of tests/test_sweep.py: 6 x 4 designs x 5 speeds, one batch (~5 s a run).
GRID = [
    "--vary",
    "pad_stiffness=20e6:1e9:6:log",
    "--vary",
    "ballast_damping=15e3:200e3:4",
    "--speeds",
    "60:200:35",
    "--vehicle",
    "wheel",
    "--track",
    "table1",
]
#: Start of the second run after the first [s].
OFFSETS_S = (0.0, 0.05, 0.2, 0.5)


def _railvib(out, env):
    return subprocess.Popen(
        [sys.executable, "-m", "optimise.cli", "sweep", *GRID, "--out", str(out)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _check_complete(out):
    store = xr.open_zarr(out)  # consolidated: a run finished and wrote the metadata
    assert bool(store["unit_done"].all()), f"{out}: unfinished units {np.flatnonzero(~store['unit_done'].values)}"
    assert np.all(np.isfinite(store["level_db"].values)) and np.all(np.isfinite(store["static_deflection_m"].values))
    assert not [p.name for p in out.parent.iterdir() if ".creating-" in p.name], (
        "a staging folder is left beside the store"
    )
    return store


@pytest.mark.slow
def test_two_command_line_runs_on_a_new_store(tmp_path, cli_env):
    one = tmp_path / "one" / "s.zarr"
    one.parent.mkdir()
    ref = _railvib(one, cli_env)  # alone first: it also fills the compilation cache the pairs share
    _, err = ref.communicate(timeout=300)
    assert ref.returncode == 0, err
    expected = _check_complete(one)
    pairs = []
    for offset in OFFSETS_S:  # the pairs run side by side, each second run at its offset
        out = tmp_path / f"after-{offset:g}s" / "s.zarr"
        out.parent.mkdir()
        pairs.append((offset, out, [_railvib(out, cli_env)]))
    t0 = time.monotonic()
    for offset, out, procs in sorted(pairs, key=lambda p: p[0]):
        time.sleep(max(0.0, t0 + offset - time.monotonic()))
        procs.append(_railvib(out, cli_env))
    for offset, out, procs in pairs:
        for which, proc in zip(("first", "second"), procs):
            _, err = proc.communicate(timeout=300)
            where = f"the {which} run of the pair {offset:g} s apart"
            assert proc.returncode == 0, f"{where}: exit code {proc.returncode}: {err}"
            assert "Traceback" not in err and "unexpected" not in err and "Warning" not in err, f"{where}: {err}"
        store = _check_complete(out)
        for name in ("level_db", "static_deflection_m"):
            np.testing.assert_array_equal(
                store[name].values, expected[name].values, err_msg=f"{name}, runs {offset:g} s apart"
            )


@pytest.mark.slow
def test_two_runs_share_the_units(tmp_path):
    """24 units of 2 designs, ``unit_done`` in chunks of 2 units, batches of 3 designs (a unit
    spans two batches): the two runs write the same flag chunks at once; no flag is lost, and
    together they compute each unit about once (the one joining the other's store works from
    the far end)."""
    axes = [parse_axis("pad_stiffness=20e6:1e9:24:log"), parse_axis("ballast_damping=15e3:200e3:2")]
    speeds = np.array([100.0]) / 3.6
    base, wheel = rv.tracks.table1(), rv.vehicles.seed_wheel()
    kwargs = dict(progress=lambda message: None, evaluations_per_batch=3)
    alone = tmp_path / "alone.zarr"
    sweep.run_sweep(base, wheel, axes, speeds, alone, **kwargs)  # compiles the batch's program
    out = tmp_path / "both.zarr"
    results, errors = {}, []

    def run(name):
        try:
            results[name] = sweep.run_sweep(base, wheel, axes, speeds, out, **kwargs)
        except Exception as exc:  # noqa: BLE001 - reported by the test below
            errors.append(f"{name}: {type(exc).__name__}: {exc}")

    threads = [threading.Thread(target=run, args=(name,)) for name in ("first", "second")]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not errors, errors
    store = _check_complete(out)
    assert store["unit_done"].size == 24 and sweep._block_size(24, 1) == 2
    ref = xr.open_zarr(alone)
    for name in ("level_db", "static_deflection_m"):
        np.testing.assert_array_equal(store[name].values, ref[name].values)
    # Each run finished units of its own; together no more than a few units twice (where they met).
    computed = sorted(r["computed"] for r in results.values())
    assert 24 <= sum(computed) <= 28, results


def test_stale_staging_folder_is_removed_and_nothing_else(tmp_path):
    """A store's staging folder left by a killed run (its process gone) is removed by the next
    run; one of a live process, or a folder of the user's of a similar name, is kept."""
    out = tmp_path / "s.zarr"
    dead = int(
        subprocess.run(
            [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True
        ).stdout
    )
    prefix = sweep._staging_prefix(out)
    stale, live = tmp_path / f"{prefix}{dead}-0a1b", tmp_path / f"{prefix}{os.getppid()}-0a1b"
    users, empty = (
        tmp_path / f"{prefix}notapid",
        tmp_path / f"{prefix}{dead}-2c3d",
    )  # not ours: a name we never give, no Zarr group
    for folder in (stale, live, users, empty):
        folder.mkdir()
    for folder in (stale, live, users):
        (folder / ".zgroup").write_text('{"zarr_format": 2}')
    sweep._remove_stale_staging(out)
    assert not stale.exists() and live.exists() and users.exists() and empty.exists()

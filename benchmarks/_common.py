"""Shared by the benchmark scripts: timing, writing results, an earlier version of the package."""

from __future__ import annotations

import importlib
import json
import pathlib
import subprocess
import sys
import tarfile
import tempfile
import time

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def best_of(fn, repeats=5):
    """Minimum wall time of ``repeats`` calls of ``fn`` [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def write_result(name, result):
    """Write ``results/NAME.json`` and print it."""
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


def load_commit(commit, name):
    """The package ``railvib_jax`` at git ``commit`` imported as module ``name`` (its imports are
    relative), extracted with ``git archive`` into a temporary folder; None without the history."""
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f"{name}-"))
    archive = tmp / "prev.tar"
    try:
        with archive.open("wb") as fh:
            subprocess.run(
                ["git", "-C", str(RESULTS.parent.parent), "archive", commit, "railvib_jax"], stdout=fh, check=True
            )
    except (OSError, subprocess.CalledProcessError):
        return None
    with tarfile.open(archive) as tar:
        tar.extractall(tmp, filter="data")
    (tmp / "railvib_jax").rename(tmp / name)
    sys.path.insert(0, str(tmp))
    return importlib.import_module(name)

"""Every bad input refused in a second, every interrupted run clean: ``railvib`` as a user runs it.

Each bad-input case runs ``railvib ...`` in a fresh working directory (``RAILVIB_NO_CACHE=1``):
the quick table as ``python -m optimise.cli`` subprocesses, the full tables in-process
(``tests/cli_runner.py`` calls ``optimise.cli.main`` for one case after another, catching file
descriptors 1 and 2), and must answer with

* exit code 2 and exactly one line on stderr, starting with ``railvib: error:`` (naming the
  option at fault where the case says so);
* no ``Traceback`` on stdout or stderr;
* nothing written: the working directory holds exactly the input files the case created
  (unchanged), and an ``--out`` outside it does not exist afterwards;
* within ``LIMIT_S`` seconds, ``IN_PROCESS_LIMIT_S`` in-process (a case still running then is
  stopped and fails).

A case is ``(argv, files, expected)``: ``files`` maps paths relative to the working directory to
their content (str, bytes, or ``DIR`` for a folder), ``expected`` is a substring of the error
line (mostly the option's name) or None.  A table reports every failing case together.  ``RAILVIB_TEST_OUTCOMES=FILE`` appends one JSON line per case (argv,
exit code, seconds, stderr's first and last line, problems) to FILE.

The interruption tests send SIGINT to a working ``railvib optimise`` / ``railvib sweep``: exit
code 130, one line (no traceback), the ``--out`` folder absent or holding the earlier complete
output unchanged, and a sweep store that the same command resumes to completion.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
#: Wall-clock limit [s] of one refusal (generous: a refusal needs the interpreter, JAX's import
#: and plain arithmetic, ~3 s alone, up to ~2x that with four cases sharing two cores).
LIMIT_S = 20.0
#: The same in-process (tests/cli_runner.py, JAX already imported): the refusal itself, which
#: the issue asks for "in a second"; 5 s leaves room for a machine at half speed.
IN_PROCESS_LIMIT_S = 5.0
WORKERS = 4
DIR = object()  # in a case's files: create a folder


class Link(str):
    """In a case's files: a symbolic link to this target."""


# ------------------------------------------------------------------------------ running railvib
def _env(cache=None) -> dict:
    """The subprocess environment: no compilation cache (every bad-input case starts cold
    alike), or with ``cache`` one in that folder (never the user's), as a user runs railvib."""
    env = dict(os.environ)
    if cache is None:
        env["RAILVIB_NO_CACHE"] = "1"
    else:
        env.pop("RAILVIB_NO_CACHE", None)
        env["XDG_CACHE_HOME"] = str(cache)
    # The checkout this file belongs to, whatever is installed.
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return env


def _command(argv) -> list:
    return [sys.executable, "-m", "optimise.cli", *argv]


def _text(data) -> str:
    if data is None:
        return ""
    return data.decode("utf-8", errors="replace") if isinstance(data, bytes) else data


def railvib(argv, cwd, timeout=LIMIT_S, cache=None):
    """Run ``railvib ARGV`` in ``cwd`` (``cache``: see ``_env``): (exit code or None if killed at
    ``timeout``, stdout, stderr, seconds)."""
    t0 = time.perf_counter()
    try:
        p = subprocess.run(
            _command(argv), cwd=cwd, env=_env(cache), capture_output=True, timeout=timeout, stdin=subprocess.DEVNULL
        )
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:
        rc, out, err = None, exc.stdout, exc.stderr
    return rc, _text(out), _text(err), time.perf_counter() - t0


def _make_files(root: pathlib.Path, files: dict) -> None:
    for name, content in files.items():
        path = root / name
        if content is DIR:
            path.mkdir(parents=True, exist_ok=True)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, Link):
            path.symlink_to(str(content))
            continue
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)


def _snapshot(root: pathlib.Path) -> dict:
    """Every path under ``root`` (hidden ones too) -> 'dir' or the sha256 of the file."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            out[rel] = "link"
        elif p.is_dir():
            out[rel] = "dir"
        else:
            try:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
            except OSError:
                out[rel] = "unreadable"
    return out


def _changes(before: dict, after: dict) -> list:
    new = sorted(set(after) - set(before))
    gone = sorted(set(before) - set(after))
    changed = sorted(k for k in set(before) & set(after) if before[k] != after[k])
    out = []
    for what, names in (("new", new), ("removed", gone), ("changed", changed)):
        if names:
            out.append(f"{what}: {', '.join(names[:6])}{' ...' if len(names) > 6 else ''}")
    return out


def _outs(argv) -> list:
    """The ``--out`` values of ``argv``."""
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--out"]


def _lines(text: str) -> list:
    return text.splitlines()


def _brief(text: str, n: int = 160) -> str:
    text = text.strip()
    return text if len(text) <= n else text[: n - 3] + "..."


# ------------------------------------------------------------------------------ one refusal
def _prepare(argv, files, root: pathlib.Path):
    """Create a case's files in the empty folder ``root``; what to compare afterwards."""
    _make_files(root, files)
    return _snapshot(root), {o: os.path.lexists(o) for o in _outs(argv) if os.path.isabs(o)}


def _judge(argv, files, expected, root, state, rc, out, err, seconds, limit_s=LIMIT_S) -> dict:
    """The outcome of one bad-input case and its problems (the module docstring's rules)."""
    before, outside = state
    problems = []
    if rc is None:
        problems.append(f"still running after {limit_s:g} s (killed)")
    elif rc != 2:
        problems.append(f"exit code {rc}, not 2")
    lines = _lines(err)
    if len(lines) != 1 or not lines[0].startswith("railvib: error:"):
        problems.append(f"stderr has {len(lines)} lines, not one 'railvib: error: ...' line")
    if "Traceback" in out or "Traceback" in err:
        problems.append("a Traceback")
    if expected is not None and expected not in err:
        problems.append(f"{expected!r} not in stderr")
    if rc is not None and seconds >= limit_s:
        problems.append(f"took {seconds:.1f} s (limit {limit_s:g} s)")
    changes = _changes(before, _snapshot(root))
    if changes:
        problems.append("wrote into the working directory: " + "; ".join(changes))
    for o, existed in outside.items():
        if not existed and os.path.lexists(o):
            problems.append(f"created {o}")
    return {
        "argv": list(argv),
        "files": {k: "<folder>" if v is DIR else _brief(repr(v), 60) for k, v in files.items()},
        "exit_code": rc,
        "seconds": round(seconds, 2),
        "stderr_first": _brief(lines[0]) if lines else "",
        "stderr_last": _brief(lines[-1]) if lines else "",
        "problems": problems,
    }


def refusal_problems(argv, files, expected, root: pathlib.Path) -> dict:
    """Run one bad-input case as a subprocess in the empty folder ``root``."""
    state = _prepare(argv, files, root)
    return _judge(argv, files, expected, root, state, *railvib(argv, root))


#: Runner processes of the in-process battery (tests/cli_runner.py), one per core.
RUNNERS = 2


def _run_in_process(cases, roots, limit_s, cache=None) -> list:
    """(exit code, stdout, stderr, seconds) of every case, run by ``RUNNERS`` processes of
    tests/cli_runner.py, each calling ``optimise.cli.main`` for its share of the cases in turn
    (``cache``: see ``_env``)."""
    work = pathlib.Path(roots[0]).parent
    shares = [list(range(k, len(cases), RUNNERS)) for k in range(RUNNERS)]
    procs = []
    for k, share in enumerate(shares):
        spec = work / f"runner{k}.json"
        spec.write_text(json.dumps([{"argv": list(cases[i][0]), "cwd": str(roots[i])} for i in share]))
        results = work / f"runner{k}.jsonl"
        cmd = [sys.executable, str(REPO / "tests" / "cli_runner.py"), str(spec), str(results), str(limit_s)]
        procs.append(
            (
                share,
                results,
                subprocess.Popen(
                    cmd,
                    cwd=work,
                    env=_env(cache),
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                ),
            )
        )
    out = [None] * len(cases)
    for share, results, proc in procs:
        try:
            _, err = proc.communicate(timeout=120 + limit_s * len(share))
        except subprocess.TimeoutExpired:
            for *_, p in procs:  # no runner outlives the test (nor its pipes: a later test's warning)
                p.kill()
                p.communicate()
            raise AssertionError(
                f"runner of cases {share} still running after {120 + limit_s * len(share):g} s"
            ) from None
        rows = [json.loads(line) for line in results.read_text().splitlines()] if results.exists() else []
        assert proc.returncode == 0 and len(rows) == len(share), (
            f"runner failed (exit {proc.returncode}): {_text(err)[-2000:]}"
        )
        for i, row in zip(share, rows):
            out[i] = (row["exit_code"], row["stdout"], row["stderr"], row["seconds"])
    return out


def _report(outcomes) -> None:
    path = os.environ.get("RAILVIB_TEST_OUTCOMES")
    if path:
        with open(path, "a") as fh:
            for o in outcomes:
                fh.write(json.dumps(o) + "\n")


def run_table(cases, tmp_path, in_process=False, limit_s=IN_PROCESS_LIMIT_S) -> list:
    """The outcome of every case (``_judge``).  Each case runs as its own ``python -m
    optimise.cli`` (``WORKERS`` at a time), or with ``in_process`` by tests/cli_runner.py, which
    calls ``optimise.cli.main`` in one process per core, ``limit_s`` seconds per case."""
    roots = []
    for i in range(len(cases)):
        roots.append(tmp_path / f"case{i:03d}")
        roots[-1].mkdir()
    if not in_process:
        with concurrent.futures.ThreadPoolExecutor(WORKERS) as pool:
            return list(pool.map(lambda i: refusal_problems(*cases[i], roots[i]), range(len(cases))))
    states = [_prepare(argv, files, root) for (argv, files, _), root in zip(cases, roots)]
    runs = _run_in_process(cases, roots, limit_s)
    return [_judge(*case, root, state, *run, limit_s) for case, root, state, run in zip(cases, roots, states, runs)]


def check_outcomes(outcomes, record_property=None) -> None:
    """Fail once, listing every case that failed."""
    _report(outcomes)
    times = sorted(o["seconds"] for o in outcomes)
    if record_property is not None:
        record_property("case_seconds", {" ".join(o["argv"]): o["seconds"] for o in outcomes})
    print(f"{len(outcomes)} cases: median {times[len(times) // 2]:.2f} s, slowest {times[-1]:.2f} s")
    failed = [o for o in outcomes if o["problems"]]
    if failed:
        rows = [
            f"- railvib {' '.join(map(repr, o['argv']))}"
            + (f"  [files: {', '.join(f'{k}={v}' for k, v in o['files'].items())}]" if o["files"] else "")
            + f"\n    exit {o['exit_code']}, {o['seconds']:.1f} s; {'; '.join(o['problems'])}"
            + f"\n    stderr first: {o['stderr_first']!r}"
            + (f"\n    stderr last:  {o['stderr_last']!r}" if o["stderr_last"] != o["stderr_first"] else "")
            for o in failed
        ]
        pytest.fail(
            f"{len(failed)} of {len(outcomes)} bad inputs not refused cleanly:\n" + "\n".join(rows), pytrace=False
        )


# ------------------------------------------------------------------------------ the cases
# Base command lines the cases extend.  A bad value that slips through runs for real (and is
# then killed at LIMIT_S): field mode and the sweep are kept small so that it finishes sooner.
OPT = ["optimise"]  # construction mode (the default)
FIELD = ["optimise", "--vary", "pad_stiffness,ballast_stiffness", "--starts", "1", "--steps", "5"]
SWEEP = ["sweep", "--vary", "pad_stiffness=1e8:2e8:2", "--speeds", "100:120:10"]
TARGETS = ["targets"]


def _numbers(base, option, values):
    """``base option VALUE`` for each bad value; the error line must name the option."""
    return [(base + [option, v], {}, option) for v in values]


# Numbers ----------------------------------------------------------------------------------
# Speeds: a step so small that the range would need terabytes, reversed, zero, NaN, too fast
# for the model's valid frequency range, malformed, tiny.
SPEEDS = (
    _numbers(OPT, "--speeds", ("50:250:1e-9", "250:50:5", "0:100:5", "nan:100:5", "1e6:1e6:1", "abc", "1e-300"))
    + _numbers(FIELD, "--speeds", ("1e6:1e6:1",))
    + _numbers(SWEEP[:-2], "--speeds", ("50:250:1e-9", "inf"))
)

# The vehicle's numbers (construction mode, field mode, sweep).
VEHICLE_NUMBERS = (
    _numbers(OPT, "--load", ("nan", "0", "1e300", "1e-300", "abc"))
    + _numbers(OPT, "--wheel-mass", ("nan", "1e300"))
    + _numbers(OPT, "--contact-stiffness", ("1e300", "nan", "abc"))
    + _numbers(OPT, "--axle-spacing", ("nan", "1e-9"))
    + _numbers(OPT + ["--vehicle", "coach"], "--bogie-spacing", ("nan", "1e300"))
    + _numbers(FIELD, "--load", ("1e300",))
    + _numbers(SWEEP, "--load", ("1e-300",))
    + _numbers(SWEEP, "--contact-stiffness", ("1e300",))
)

# Construction mode: the site, the limits, the catalogue choices.
CONSTRUCTION_NUMBERS = (
    _numbers(OPT, "--bed-modulus", ("nan", "1e300", "1e-300"))
    + _numbers(OPT, "--site-scenarios", ("nan", "1e300", "1,1,1,1,1,1,1,1,1"))
    + _numbers(OPT, "--bed-damping-time", ("nan", "1e-300"))
    + _numbers(OPT, "--ballast-mass-layer", ("nan:0.4", "1e300:0.4"))
    + _numbers(OPT, "--spacing", ("0.70:0.55", "nan:0.7"))  # LOW > HIGH, NaN
    + _numbers(OPT, "--top", ("0",))
    + _numbers(OPT, "--wheel-mass-range", ("1200:500", "nan:1000"))
    + _numbers(OPT, "--max-cost", ("nan", "1e300"))
    + _numbers(OPT, "--max-rail-seat-load", ("nan",))
    + _numbers(OPT, "--max-pad-compression", ("-1",))
    + _numbers(OPT, "--max-ballast-pressure", ("1e300",))
    + _numbers(OPT, "--max-rail-stress", ("nan",))
    + _numbers(OPT, "--dynamic-factor", ("nan", "0.5"))
    + _numbers(OPT, "--noise-margin", ("nan", "1e300"))
    + _numbers(OPT, "--custom-pad", ("300:40", "40:1e300"))
    + _numbers(OPT, "--max-deflection", ("1e300",))
    + [
        (OPT + ["--custom-pad", "40:300", "--custom-pad-like", "no-such-pad"], {}, "--custom-pad-like"),  # unknown pad
        (OPT + ["--starts", "2"], {}, "--starts"),  # a field-mode option in construction mode
        (OPT + ["--baseline", "54E1,medium-eva,RFI-240,none,nan"], {}, "--baseline"),  # NaN spacing
    ]
)

# Field mode (--vary): the optimiser's settings, bounds, variables.
FIELD_NUMBERS = (
    _numbers(FIELD, "--starts", ("0", "abc"))
    + _numbers(FIELD, "--steps", ("10000000",))
    + _numbers(FIELD, "--pareto", ("1", "1000000"))
    + _numbers(FIELD, "--max-deflection", ("nan", "1e300", "1e-300"))
    + _numbers(
        FIELD,
        "--bounds",
        (
            "pad_stiffness=800e6:30e6",  # LOW > HIGH
            "pad_stiffness",  # no range
            "pad_stiffness=nan:800e6",  # NaN
            "pad_stiffness=30e6:1e300",  # huge
            "no_such_field=1:2",  # unknown field
            "sleeper_spacing=0.5:0.7",  # a field not in --vary: refused, not ignored
        ),
    )
    + [
        (["optimise", "--vary", "no_such_field"], {}, "--vary"),  # unknown field
        (["optimise", "--vary", "pad_stiffness,pad_stiffness"], {}, "--vary"),  # repeated field
        (["optimise", "--vary", ""], {}, "--vary"),  # no field
        (FIELD + ["--aggregate", "traffic"], {}, "--traffic"),  # traffic aggregation without --traffic
    ]
)

# Sweep axes and shards.
SWEEP_AXES = (
    _numbers(
        ["sweep", "--speeds", "100:120:10"],
        "--vary",
        (
            "pad_stiffness=1e8:2e8:0",  # COUNT 0
            "pad_stiffness=1e8:2e8:5000",  # COUNT too large
            "pad_stiffness=nan:2e8:2",  # NaN
            "pad_stiffness=-1e8:2e8:2:log",  # a log axis through zero
            "pad_stiffness=1e8:1e300:2:log",  # huge
            "no_such_field=1:2:2",  # unknown field
        ),
    )
    + [
        (
            [
                "sweep",
                "--vary",
                "pad_stiffness=1e8:2e8:2",
                "--vary",
                "pad_stiffness=3e8:4e8:2",
                "--speeds",
                "100:120:10",
            ],
            {},
            "--vary",
        ),  # a field twice
        # far outside the model's valid frequency range (a 30 m sleeper spacing at 400 km/h)
        (["sweep", "--vary", "sleeper_spacing=0.5:30:4", "--speeds", "50:400:50"], {}, None),
        # a grid far too large to compute (16.7 million designs x 21 speeds): refused at once
        (["sweep", "--vary", "pad_stiffness=1e8:2e8:4096", "--vary", "ballast_stiffness=2e7:2e8:4096"], {}, None),
    ]
    + _numbers(SWEEP, "--shard", ("2/2", "a/b"))
)

TARGETS_NUMBERS = _numbers(TARGETS, "--load", ("nan", "abc"))

# Files ------------------------------------------------------------------------------------
BINARY = b"\xff\xfe\x00"
TRACK_FILES = [
    (TARGETS + ["--track", "t.toml"], {"t.toml": content}, "--track")
    for content in (
        BINARY,  # binary bytes
        "",  # empty: sets no field at all
        "track = 5\n",  # a number where the [track] table belongs
        "[track]\npad_stiffness = 'soft'\n",  # a string value
        "pad_stiffness = nan\n",  # NaN
        "pad_stiffness = 1e300\n",  # huge
        "pad_stifness = 3e8\n",  # unknown key (a typo)
        "preset = []\n",  # a preset that is no name
        "sleeper_model = 5\n",  # a number where a name belongs
        "pad_stiffness = [1, 2]\n",  # an array
    )
] + [
    (TARGETS + ["--track", "t.toml"], {"t.toml": DIR}, "--track"),  # a folder, not a file
    (TARGETS + ["--track", "missing.toml"], {}, "--track"),  # no such file
    (OPT + ["--track", "t.toml"], {"t.toml": "pad_stiffness = nan\n"}, "--track"),  # NaN, construction mode
    (SWEEP + ["--track", "t.toml"], {"t.toml": "track = 5\n"}, "--track"),
]

_WHEEL = "[[wheel]]\nposition = {p}\nmass = {m}\nstatic_load = {s}\n"


def _train(*wheels) -> str:
    """A --vehicle TOML file of wheels (position, mass, static_load)."""
    return "".join(_WHEEL.format(p=p, m=m, s=s) for p, m, s in wheels)


VEHICLE_FILES = [
    (SWEEP + ["--vehicle", "v.toml"], {"v.toml": content}, "--vehicle")
    for content in (
        BINARY,  # binary bytes
        "",  # empty
        "wheel = 5\n",  # a number where the wheel tables belong
        "wheel = [5]\n",  # a wheel that is no table
        _train((0.0, "nan", 100e3)),  # NaN mass
        _train(("nan", 600.0, 100e3)),  # NaN position
        _train((0.0, 1e300, 100e3)),  # huge mass
        _train((0.0, 600.0, 1e300)),  # huge load
        _train((0.0, 600.0, 100e3), (0.0, 600.0, 100e3)),  # two wheels at one position
        _train((0.0, 600.0, 100e3), (-2.5, 600.0, 100e3)),  # decreasing positions
        _train((0.0, 600.0, 100e3)) + "contact_stiffness = nan\n",
    )
] + [
    (SWEEP + ["--vehicle", "v.toml"], {"v.toml": DIR}, "--vehicle"),  # a folder
    (SWEEP + ["--vehicle", "missing.toml"], {}, "--vehicle"),  # no such file
    (
        OPT + ["--vehicle", "v.toml"],
        {"v.toml": _train((0.0, "nan", 100e3))},
        "--vehicle",
    ),  # NaN mass, construction mode
]

TRAFFIC_HEADER = "speed_km_per_h,share,static_load_N\n"
TRAFFIC = ["--aggregate", "traffic", "--traffic", "traffic.csv"]
TRAFFIC_FILES = [
    (OPT + TRAFFIC, {"traffic.csv": content}, "--traffic")
    for content in (
        BINARY,  # binary bytes
        "",  # empty
        TRAFFIC_HEADER,  # header only
        TRAFFIC_HEADER + "inf,0.5,100e3\n160,0.5,100e3\n",  # infinite speed
        TRAFFIC_HEADER + "100,inf,100e3\n160,0.5,100e3\n",  # infinite share
        TRAFFIC_HEADER + "100,0.5,nan\n160,0.5,100e3\n",  # NaN load
        TRAFFIC_HEADER + "100,0,100e3\n160,0,100e3\n",  # every share zero
        TRAFFIC_HEADER + "100,0.5,100e3\n1e6,0.5,100e3\n",  # too fast for the model
        TRAFFIC_HEADER + "fast,0.5,100e3\n160,0.5,100e3\n",  # text in a number
        "speed_km_per_h,share\n"
        + "".join(f"{50 + i * 0.002:.3f},1\n" for i in range(100_000)),  # 100,000 rows: a cap, at once
    )
] + [
    (OPT + TRAFFIC, {"traffic.csv": DIR}, "--traffic"),  # a folder
    (
        FIELD + TRAFFIC,
        {"traffic.csv": TRAFFIC_HEADER + "nan,0.5,100e3\n160,0.5,100e3\n"},
        "--traffic",
    ),  # NaN speed, field mode
    (
        FIELD + TRAFFIC,
        {"traffic.csv": TRAFFIC_HEADER + "100,0.5,nan\n160,0.5,100e3\n"},
        "--traffic",
    ),  # NaN load, field mode
]

DECAY_HEADER = "band_hz,min_decay_db_per_m\n"
MIN_DECAY_FILES = [
    (OPT + ["--min-decay", "decay.csv"], {"decay.csv": content}, "--min-decay")
    for content in (
        BINARY,  # binary bytes
        DECAY_HEADER + "nan,1.0\n",  # NaN band
        DECAY_HEADER + "500,inf\n",  # infinite minimum
        DECAY_HEADER + "1e300,1.0\n",  # a band far outside the model's range
        DECAY_HEADER + "".join(f"{100 + i * 0.01:.2f},0.5\n" for i in range(100_000)),  # 100,000 rows
    )
]

_PAD = "[soft]\nstatic_stiffness = {k}\ndynamic_ratio = 1.5\nloss_factor = 0.2\ncost = 0.05\n"
CATALOGUE_FILES = [
    (OPT + ["--catalogue", "cat"], files, "--catalogue")
    for files in (
        {},  # no such folder
        {"cat": "rails = 1\n"},  # a file, not a folder
        {"cat": DIR},  # an empty folder
        {"cat/pads.toml": "[soft\nstatic_stiffness = 1e8\n"},  # broken TOML
        {"cat/pads.toml": BINARY},  # binary bytes
        {"cat/pads.toml": _PAD.format(k="nan")},  # a NaN value
    )
]

# Outputs ----------------------------------------------------------------------------------
_OUT_BASES = {"optimise": OPT, "field": FIELD, "sweep": SWEEP, "figures": ["figures", "--no-velocity"]}
OUTPUTS = []
for _kind, _base in _OUT_BASES.items():
    _store = ".zarr" if _kind == "sweep" else ""
    OUTPUTS += [
        (_base + ["--out", ""], {}, "--out"),  # empty: would write into the working directory
        (_base + ["--out", f"/proc/railvib-test-{_kind}{_store}"], {}, "--out"),  # where nothing can be created
    ]
    if _kind != "field":
        OUTPUTS += [
            (_base + ["--out", f"file.txt/sub{_store}"], {"file.txt": "a file\n"}, "--out"),  # below a regular file
            (_base + ["--out", f"file{_store}"], {f"file{_store}": "a file\n"}, "--out"),  # an existing regular file
            # someone else's folder: nothing may be written into it (no zarr.json, no report)
            (
                _base + ["--out", f"mine{_store}"],
                {f"mine{_store}/notes.txt": "keep me\n", f"mine{_store}/data/x.csv": "1,2\n"},
                "--out",
            ),
        ]
# a picture of the user's where the sweep's heat map would go (beside the store), or a folder
OUTPUTS += [
    (SWEEP + ["--out", "s.zarr"], {"s.png": "the user's picture\n"}, "s.png"),
    (SWEEP + ["--out", "s.zarr"], {"s.png/x.txt": "the user's\n"}, "s.png"),
]

# Quick representatives, kept in the inner loop (each ~3 s).
QUICK = [
    (OPT + ["--speeds", "50:250:1e-9"], {}, "--speeds"),  # would allocate terabytes
    (TARGETS + ["--track", "t.toml"], {"t.toml": BINARY}, "--track"),  # binary file
    (OPT + TRAFFIC, {"traffic.csv": TRAFFIC_HEADER + "nan,0.5,100e3\n160,0.5,100e3\n"}, "--traffic"),  # NaN in a CSV
    (FIELD + ["--out", "file.txt/sub"], {"file.txt": "a file\n"}, "--out"),  # output below a regular file
]

# A careless or hurried user: wrong units, negative costs, huge files, options of the other mode.
_SLEEPER = (
    '[s]\nmodel = "beam"\nmass = 280.0\nlength = 2.6\nbending_stiffness = {b}\nbearing_area = 0.78\n'
    "rail_seat_moment = 19e3\ncentre_negative_moment = 19e3\ncentre_positive_moment = 13e3\ncost = 1.0\n"
)
CARELESS = [
    (
        OPT + ["--catalogue", "cat"],
        {"cat/pads.toml": _PAD.format(k="100")},
        "did you give MN/m",
    ),  # a pad stiffness in MN/m
    (
        OPT + ["--catalogue", "cat"],
        {"cat/sleepers.toml": _SLEEPER.format(b="4.6")},
        "did you give MN m^2",
    ),  # bending stiffness in MN m^2
    (
        OPT + ["--catalogue", "cat"],
        {"cat/usps.toml": "[u]\nbedding_modulus = 0.15\nloss_factor = 0.1\n"},
        "did you give N/mm^3",
    ),
    (
        OPT + ["--catalogue", "cat"],
        {"cat/pads.toml": _PAD.format(k="1e8").replace("cost = 0.05", "cost = -1")},
        "cost=-1",
    ),  # a negative cost
    (
        OPT + ["--catalogue", "cat"],
        {"cat/pads.toml": "".join(f"[p{i}]\nstatic_stiffness = 1e8\nloss_factor = 0.2\n" for i in range(40_000))},
        "bytes",
    ),  # a catalogue of megabytes: refused before parsing
    (
        OPT + ["--catalogue", "cat"],
        {"cat/rails.toml": Link("rails.toml")},
        "rails.toml",
    ),  # a symlink loop: not the shipped rails
    (
        OPT + ["--vehicle", "v.toml"],
        {"v.toml": _train(*((2.5 * i, 600.0, 1e5) for i in range(10_000)))},
        "at most 256 wheels",
    ),
    (OPT + TRAFFIC, {"traffic.csv": TRAFFIC_HEADER + "100,1,100e3\n" * 100_000}, "bytes"),  # a table of megabytes
    (OPT + ["--track", "uic60"], {}, "--track applies to field mode"),  # ignored in construction mode before
    (FIELD + ["--max-cost", "3000"], {}, "--max-cost applies to construction mode"),  # ignored in field mode before
    (FIELD + ["--custom-usp", "0.1:0.3"], {}, "--custom-usp applies to construction mode"),
    (OPT + ["--starts", "8"], {}, "--starts applies to field mode"),
    (
        OPT + TRAFFIC + ["--speeds", "50:100:10"],
        {"traffic.csv": TRAFFIC_HEADER + "100,1,100e3\n"},
        "--speeds",
    ),  # overridden before
    (OPT + ["--load", "50"], {}, "did you give kN"),  # a wheel load in kN
    (OPT + ["--custom-usp", "0.3:0.1"], {}, "--custom-usp"),  # reversed range
    (OPT + ["--custom-usp", "0.1:0.3", "--custom-usp-like", "nope"], {}, "--custom-usp-like"),
]


# ------------------------------------------------------------------------------ the tests
def test_cli_module_runs():
    """``python -m optimise.cli`` is the ``railvib`` console script (optimise.cli:main)."""
    p = subprocess.run(_command(["--help"]), env=_env(), capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "optimise" in p.stdout and "sweep" in p.stdout


@pytest.mark.slow
def test_bad_input_quick(tmp_path, record_property):
    """A few cases as a user runs them: each its own ``python -m optimise.cli``."""
    check_outcomes(run_table(QUICK, tmp_path), record_property)


TABLES = (
    "SPEEDS",
    "VEHICLE_NUMBERS",
    "CONSTRUCTION_NUMBERS",
    "FIELD_NUMBERS",
    "SWEEP_AXES",
    "TARGETS_NUMBERS",
    "TRACK_FILES",
    "VEHICLE_FILES",
    "TRAFFIC_FILES",
    "MIN_DECAY_FILES",
    "CATALOGUE_FILES",
    "OUTPUTS",
    "CARELESS",
)


@pytest.fixture(scope="module")
def battery(tmp_path_factory) -> dict:
    """Every table's outcomes, all run together in-process (tests/cli_runner.py), so that the
    runners import JAX once for the whole battery."""
    cases = [case for name in TABLES for case in globals()[name]]
    outcomes = run_table(cases, tmp_path_factory.mktemp("battery"), in_process=True)
    out, start = {}, 0
    for name in TABLES:
        out[name] = outcomes[start : start + len(globals()[name])]
        start += len(globals()[name])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("table", TABLES)
def test_bad_input_refused(table, battery, record_property):
    """Every table, in-process: a refusal must come before any work, so each case costs
    milliseconds once JAX is imported."""
    check_outcomes(battery[table], record_property)


@pytest.mark.slow
def test_in_process_runner_reports_what_a_process_would(tmp_path):
    """The runner is a faithful stand-in: a command that is not refused (exit 0, its help on
    stdout) and one stopped at the limit are reported as such.  The stopped one is ``targets``,
    the first case of its runner process: its first call traces and compiles for seconds
    (measured 5-6 s, cache warm or not), in pieces short enough for the runner's repeated
    alarm to land soon after 0.5 s."""
    cases = [(["targets", "--help"], {}, None), (["targets"], {}, None)]
    ok, stopped = run_table(cases, tmp_path, in_process=True, limit_s=0.5)
    assert ok["exit_code"] == 0 and "exit code 0, not 2" in ok["problems"][0], ok
    assert any("not one 'railvib: error" in p for p in ok["problems"]), ok
    assert stopped["exit_code"] is None and "still running after 0.5 s" in stopped["problems"][0], stopped


# Finite output ----------------------------------------------------------------------------
_NONFINITE = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


def _strict_json(text: str):
    """json.loads that refuses NaN/Infinity and numbers that overflow to inf."""

    def constant(name):
        raise ValueError(f"non-finite JSON constant {name}")

    def number(text):
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"number {text} overflows")
        return value

    return json.loads(text, parse_constant=constant, parse_float=number)


@pytest.mark.slow
@pytest.mark.parametrize("load", ["1e308", "1.7e308", "1e-320"])
def test_targets_extreme_load_json_is_finite(load, tmp_path):
    """Refused (exit 2, one line) or finite JSON, never Infinity/NaN."""
    rc, out, err, _ = railvib(["targets", "--load", load, "--json"], tmp_path)
    assert "Traceback" not in out + err
    if rc == 2:
        lines = _lines(err)
        assert len(lines) == 1 and lines[0].startswith("railvib: error:") and "--load" in lines[0], err
        return
    assert rc == 0, err
    _strict_json(out)


#: A small field-mode run (the edge cases', the stale-file test's and the interrupted test's).
SMALL_FIELD = [
    "optimise",
    "--vary",
    "pad_stiffness",
    "--starts",
    "1",
    "--steps",
    "3",
    "--speeds",
    "100:140:20",
    "--out",
]


EDGE_CASES = [
    (["targets", "--json"], "json"),
    (["targets", "--load", "100", "--json"], "json"),  # a 100 N wheel: the lower end of --load
    (["targets", "--track", "uic60", "--json"], "json"),
    (["sweep", "--vary", "pad_stiffness=1e8:2e8:2", "--speeds", "100:120:10", "--out", "s.zarr"], "text"),  # tiny sweep
    (["sweep", "--vary", "pad_stiffness=1e8:1e8:1", "--speeds", "100", "--out", "one.zarr"], "text"),  # one point
    (SMALL_FIELD + ["o", "--json"], "json"),
]


@pytest.fixture(scope="module")
def warm_cache(cli_env):
    """The session's compilation cache (tests/conftest.py ``cli_env``) for this module's valid
    runs (edge cases, the stale-file and the keep-the-previous-output tests): what they check
    does not depend on a cold start, and runs of the same shapes then load their programs
    instead of compiling them again."""
    return cli_env["XDG_CACHE_HOME"]


@pytest.mark.slow
def test_valid_edge_inputs_succeed_with_finite_numbers(tmp_path, warm_cache):
    """Through the in-process runner (tests/cli_runner.py, checked against processes by
    test_in_process_runner_reports_what_a_process_would): two processes for the six runs, which
    share their compiled programs, instead of six interpreters importing JAX."""
    roots = [tmp_path / f"edge{i}" for i in range(len(EDGE_CASES))]
    for root in roots:
        root.mkdir()
    runs = _run_in_process([(argv,) for argv, _ in EDGE_CASES], roots, 300, cache=warm_cache)

    def one(i, case):
        argv, kind = case
        root = roots[i]
        rc, out, err, seconds = runs[i]
        problems = []
        if rc != 0:
            problems.append(f"exit code {rc}: {_brief(err[-400:], 400)}")
        if "Traceback" in out + err:
            problems.append("a Traceback")
        try:
            if kind == "json" and rc == 0:
                _strict_json(out)
            elif _NONFINITE.search(out):
                problems.append(f"a non-finite number on stdout: {_brief(out, 300)}")
        except ValueError as exc:
            problems.append(f"stdout is not finite JSON ({exc})")
        for o in _outs(argv):
            if o.endswith(".zarr") and rc == 0:
                import numpy as np
                import zarr

                group = zarr.open_group(str(root / o), mode="r")
                if not np.all(np.isfinite(group["level_db"][:])):
                    problems.append(f"{o}: non-finite level_db")
        return argv, problems

    results = [one(i, case) for i, case in enumerate(EDGE_CASES)]
    failed = [f"railvib {' '.join(argv)}: {'; '.join(p)}" for argv, p in results if p]
    assert not failed, "\n".join(failed)


# Stale files ------------------------------------------------------------------------------
@pytest.mark.slow
def test_second_run_keeps_the_users_files(tmp_path, warm_cache):
    """An output folder holds one run's files and whatever the user put there: a run without
    --pareto after one with it leaves no pareto.csv/pareto.png of ours behind, and the user's
    file, folder and links inside the earlier output (and what they point to) are untouched."""
    field = SMALL_FIELD + ["D"]
    rc, out, err, _ = railvib(field[:1] + ["--pareto", "2"] + field[1:], tmp_path, timeout=300, cache=warm_cache)
    assert rc == 0, err
    d = tmp_path / "D"
    assert (d / "pareto.csv").is_file() and (d / "pareto.png").is_file()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "data.txt").write_text("the user's data\n")
    (d / "notes.txt").write_text("keep me\n")
    (d / "mine").mkdir()
    (d / "mine" / "x.csv").write_text("1,2\n")
    (d / "to-file").symlink_to(tmp_path / "elsewhere" / "data.txt")
    (d / "to-folder").symlink_to(tmp_path / "elsewhere")
    users = {
        k: v
        for k, v in _snapshot(tmp_path).items()
        if not k.startswith("D/") or k.split("/")[1] in ("notes.txt", "mine", "to-file", "to-folder")
    }
    rc, out, err, _ = railvib(field, tmp_path, timeout=300, cache=warm_cache)
    assert rc == 0, err
    after = _snapshot(tmp_path)
    assert {k: after.get(k) for k in users} == users, "a file, folder or link of the user's changed or went"
    left = sorted(p.name for p in d.iterdir() if p.name.startswith("pareto"))
    assert not left, f"stale files of the first run: {left}"
    assert "pareto_front" not in json.loads((d / "report.json").read_text())
    (d / "levels.csv").write_text("edited by the user\n")
    rc, out, err, _ = railvib(field, tmp_path, timeout=300, cache=warm_cache)
    assert rc == 2 and "'levels.csv'" in err and len(_lines(err)) == 1, err
    assert (d / "levels.csv").read_text() == "edited by the user\n"


# Interruption -----------------------------------------------------------------------------
class Running:
    """``railvib ARGV`` started in the background, stdout and stderr read line by line."""

    def __init__(self, argv, cwd):
        self.proc = subprocess.Popen(
            _command(argv),
            cwd=cwd,
            env=_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
        )
        self.out, self.err = [], []
        self._readers = [
            threading.Thread(target=self._read, args=(s, dst), daemon=True)
            for s, dst in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))
        ]
        for t in self._readers:
            t.start()

    @staticmethod
    def _read(stream, dst):
        for line in iter(stream.readline, b""):
            dst.append(_text(line).rstrip("\n"))

    def wait_for(self, predicate, timeout=120.0) -> bool:
        """Wait until a stderr line satisfies ``predicate`` (True) or the process ends (False)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(predicate(line) for line in list(self.err)):
                return True
            if self.proc.poll() is not None:
                return False
            time.sleep(0.05)
        return False

    def interrupt(self, timeout=60.0):
        """SIGINT; returns (exit code or None if it did not end in ``timeout``, stderr lines after the signal)."""
        assert self.proc.poll() is None, f"the run ended before the signal: {self.err}"
        seen = len(self.err)
        self.proc.send_signal(signal.SIGINT)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            rc = None
        for t in self._readers:
            t.join(10)
        self.close()
        return rc, self.err[seen:]

    def close(self):
        for stream in (self.proc.stdout, self.proc.stderr):
            stream.close()


def _check_interrupted(rc, after, run: Running):
    everything = "\n".join(run.out + run.err)
    assert "Traceback" not in everything, everything[-3000:]
    assert rc == 130, f"exit code {rc}, not 130; stderr after the signal: {after}"
    final = [line for line in after if not line.startswith(" ")]  # indented lines: progress in flight
    assert len(final) == 1 and run.err[-1] == final[0], f"not one final line after the signal: {after}"
    assert final[0].startswith("railvib:") and "interrupt" in final[0].lower(), final[0]


_CONSTRUCTION_WORKING = lambda line: line.startswith("  [")  # noqa: E731  (a search progress line)


@pytest.mark.slow
def test_interrupted_optimise_writes_nothing(tmp_path):
    before = _snapshot(tmp_path)
    run = Running(["optimise", "--out", "X"], tmp_path)
    assert run.wait_for(_CONSTRUCTION_WORKING), f"no progress line: {run.err}"
    time.sleep(1.0)
    rc, after = run.interrupt()
    _check_interrupted(rc, after, run)
    assert not (tmp_path / "X").exists()
    assert not _changes(before, _snapshot(tmp_path)), _changes(before, _snapshot(tmp_path))


@pytest.mark.slow
def test_interrupted_optimise_keeps_the_previous_output(tmp_path, warm_cache):
    earlier = SMALL_FIELD + ["X"]
    rc, _, err, _ = railvib(earlier, tmp_path, timeout=300, cache=warm_cache)
    assert rc == 0, err
    report = (tmp_path / "X" / "report.json").read_bytes()
    before = _snapshot(tmp_path)
    run = Running(["optimise", "--out", "X"], tmp_path)
    assert run.wait_for(_CONSTRUCTION_WORKING), f"no progress line: {run.err}"
    time.sleep(1.0)
    rc, after = run.interrupt()
    _check_interrupted(rc, after, run)
    assert (tmp_path / "X" / "report.json").read_bytes() == report
    assert not _changes(before, _snapshot(tmp_path)), _changes(before, _snapshot(tmp_path))


@pytest.mark.slow
def test_interrupted_sweep_resumes(tmp_path):
    import numpy as np
    import zarr

    argv = ["sweep", "--vary", "pad_stiffness=50e6:800e6:64:log", "--out", "X.zarr"]
    run = Running(argv, tmp_path)
    assert run.wait_for(lambda line: line.startswith("sweep:")), f"no sweep line: {run.err}"
    time.sleep(2.0)
    rc, after = run.interrupt()
    _check_interrupted(rc, after, run)
    rc, out, err, _ = railvib(argv, tmp_path, timeout=300)
    assert rc == 0 and "Traceback" not in out + err, err
    group = zarr.open_group(str(tmp_path / "X.zarr"), mode="r")
    assert np.all(group["unit_done"][:]) and np.all(np.isfinite(group["level_db"][:]))

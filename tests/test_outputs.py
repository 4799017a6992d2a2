"""Output folders never lose a file of the user's (optimise/outputs.py).

The module is driven directly, as ``railvib optimise`` and ``railvib figures`` drive it: a run
stages its files, then commits them into ``--out``.  Each test builds an earlier output, puts
things of the user's into it (files, folders, links to files and folders outside), and checks
byte for byte what is there afterwards.  The command-line run of the same is
tests/test_cli_bad_input.py::test_second_run_keeps_the_users_files.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib

import pytest

from optimise import outputs

NAMES = ("report.json", "levels.csv", "levels.png", "pareto.csv", "pareto.png")


def _run(out, files: dict, names=NAMES) -> pathlib.Path:
    """One run writing ``files`` (name -> text) into ``out``."""
    staged = outputs.stage("--out", out, names)
    for name, text in files.items():
        (staged.path / name).write_text(text)
    return staged.commit("test")


def _tree(root: pathlib.Path) -> dict:
    """Every entry below ``root`` (links not followed): path -> digest, 'dir' or 'link -> target'."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = pathlib.Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = f"link -> {os.readlink(p)}"
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _marker(out) -> dict:
    return json.loads((pathlib.Path(out) / outputs.MARKER).read_text())


def test_new_folder_is_put_in_place_with_its_files_listed(tmp_path):
    out = _run(tmp_path / "a" / "b" / "out", {"report.json": "{}\n", "levels.csv": "1\n"})
    assert sorted(p.name for p in out.iterdir()) == sorted([outputs.MARKER, "report.json", "levels.csv"])
    files = _marker(out)["files"]
    assert files == {n: [hashlib.sha256((out / n).read_bytes()).hexdigest()] for n in ("levels.csv", "report.json")}
    assert not list(out.parent.glob(".out.partial-*"))


def test_the_users_files_folders_and_links_survive_a_second_run(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "data.txt").write_text("the user's data\n")
    out = _run(
        tmp_path / "out", {"report.json": "first\n", "levels.csv": "1\n", "pareto.csv": "p\n", "pareto.png": "q\n"}
    )
    (out / "notes.txt").write_text("keep me\n")
    (out / "mine").mkdir()
    (out / "mine" / "x.csv").write_text("1,2\n")
    (out / "to-file").symlink_to(elsewhere / "data.txt")
    (out / "to-folder").symlink_to(elsewhere)
    (out / "dangling").symlink_to(tmp_path / "nowhere")
    users = {
        k: v
        for k, v in _tree(out).items()
        if k.split(os.sep)[0] in ("notes.txt", "mine", "to-file", "to-folder", "dangling")
    }
    outside = _tree(elsewhere)

    _run(out, {"report.json": "second\n", "levels.csv": "2\n"})  # no pareto this time

    after = _tree(out)
    assert {k: after.get(k) for k in users} == users, "a file, folder or link of the user's changed"
    assert _tree(elsewhere) == outside, "something outside the output folder changed"
    assert (out / "report.json").read_text() == "second\n" and (out / "levels.csv").read_text() == "2\n"
    assert not (out / "pareto.csv").exists() and not (out / "pareto.png").exists(), (
        "a stale file of the first run survived"
    )
    assert set(_marker(out)["files"]) == {"report.json", "levels.csv"}
    assert not list(tmp_path.glob(".out.*")), "a staging folder was left behind"


def test_a_changed_file_of_ours_stays_when_the_run_does_not_write_it(tmp_path):
    out = _run(tmp_path / "out", {"report.json": "first\n", "pareto.csv": "p\n"})
    (out / "pareto.csv").write_text("the user's edit\n")
    _run(out, {"report.json": "second\n"}, names=("report.json",))  # a run without --pareto
    assert (out / "pareto.csv").read_text() == "the user's edit\n"
    assert set(_marker(out)["files"]) == {"report.json"}


@pytest.mark.parametrize("what", ["changed", "folder", "link", "unlisted"])
def test_a_run_that_would_replace_something_of_the_users_is_refused_before_work(tmp_path, what):
    out = _run(tmp_path / "out", {"report.json": "first\n", "levels.csv": "1\n"})
    target = out / ("levels.png" if what == "unlisted" else "levels.csv")
    if what == "changed":
        target.write_text("edited by the user\n")
    elif what == "folder":
        target.unlink()
        target.mkdir()
        (target / "inside.txt").write_text("x\n")
    elif what == "link":
        target.unlink()
        (tmp_path / "real.csv").write_text("the user's\n")
        target.symlink_to(tmp_path / "real.csv")
    else:
        target.write_text("a picture of the user's\n")
    before = _tree(tmp_path)
    with pytest.raises(ValueError, match=f"--out .*'{target.name}'.*move it away") as err:
        outputs.stage("--out", out, NAMES)
    assert "\n" not in str(err.value)
    assert _tree(tmp_path) == before, "a refused run wrote or removed something"


def test_something_of_the_users_that_appears_during_the_run_is_not_replaced(tmp_path):
    out = _run(tmp_path / "out", {"report.json": "first\n"})
    staged = outputs.stage("--out", out, NAMES)
    (staged.path / "report.json").write_text("second\n")
    (staged.path / "levels.csv").write_text("2\n")
    (out / "levels.csv").write_text("the user's, written while the run worked\n")
    with pytest.raises(ValueError, match="'levels.csv'"):
        staged.commit("test")
    assert (out / "levels.csv").read_text().startswith("the user's")
    assert (out / "report.json").read_text() == "first\n", "half of the run was put in place"
    assert not list(tmp_path.glob(".out.partial-*"))


def test_an_empty_folder_of_the_users_is_filled_in_place(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    inode = out.stat().st_ino
    _run(out, {"report.json": "{}\n"})
    assert out.stat().st_ino == inode and (out / "report.json").is_file()


def test_a_link_to_a_folder_is_written_through_and_kept(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    _run(link, {"report.json": "{}\n"})
    assert link.is_symlink() and (real / "report.json").is_file()


@pytest.mark.parametrize("marker", [None, '{"written_by": "railvib 0.6", "time": "2026-12-01"}\n'])
def test_a_folder_without_a_file_list_is_refused(tmp_path, marker):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text("{}\n")
    (out / "notes.txt").write_text("keep me\n")
    if marker is not None:
        (out / outputs.MARKER).write_text(marker)
    before = _tree(tmp_path)
    with pytest.raises(ValueError, match="earlier railvib version" if marker else "holds no railvib output"):
        outputs.stage("--out", out, NAMES)
    assert _tree(tmp_path) == before


def test_a_file_outside_the_runs_names_is_a_bug_and_replaces_nothing(tmp_path):
    out = _run(tmp_path / "out", {"report.json": "first\n"})
    staged = outputs.stage("--out", out, NAMES)
    (staged.path / "report.json").write_text("second\n")
    (staged.path / "surprise.txt").write_text("?\n")
    with pytest.raises(RuntimeError, match="surprise.txt"):
        staged.commit("test")
    assert (out / "report.json").read_text() == "first\n"


def test_stale_staging_folders_are_removed_only_if_they_are_ours(tmp_path):
    out = _run(tmp_path / "out", {"report.json": "first\n"})
    dead = 2**22 + 12345  # above the kernel's default pid_max: no such process
    ours = tmp_path / f".out.partial-{dead}"
    ours.mkdir()
    (ours / ".railvib-staging").write_text(f"{dead}\n")
    (ours / "report.json").write_text("half\n")
    theirs = tmp_path / f".out.partial-{dead + 1}"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("the user's, by an unlucky name\n")
    _run(out, {"report.json": "second\n"})
    assert not ours.exists()
    assert (theirs / "notes.txt").read_text().startswith("the user's")


def test_a_run_killed_while_moving_files_leaves_a_folder_the_next_run_accepts(tmp_path):
    """The marker accepts the old and the new content of each name while files move: kill
    after the first of two moves, and the next run still knows both files as ours."""
    out = _run(tmp_path / "out", {"report.json": "first\n", "levels.csv": "1\n"})
    staged = outputs.stage("--out", out, NAMES)
    (staged.path / "report.json").write_text("second\n")
    (staged.path / "levels.csv").write_text("2\n")
    real_replace = os.replace
    moves = []

    def killed_after_one(src, dst):
        if pathlib.Path(dst).parent == out and not pathlib.Path(dst).name.startswith(
            "."
        ):  # a file of the run, not the marker
            if moves:
                raise KeyboardInterrupt  # the process dies here
            moves.append(dst)
        return real_replace(src, dst)

    os.replace = killed_after_one
    try:
        with pytest.raises(KeyboardInterrupt):
            staged.commit("test")
    finally:
        os.replace = real_replace
    assert sorted((out / n).read_text() for n in ("report.json", "levels.csv")) == [
        "2\n",
        "first\n",
    ]  # one moved, one not
    staged.path.rename(tmp_path / f".out.partial-{2**22 + 12345}")  # as if its process had died
    _run(out, {"report.json": "third\n", "levels.csv": "3\n"})
    assert (out / "report.json").read_text() == "third\n" and (out / "levels.csv").read_text() == "3\n"
    assert not list(tmp_path.glob(".out.partial-*")), "the killed run's staging folder was left"


def test_the_heat_map_beside_a_store_is_replaced_only_if_railvib_wrote_it(tmp_path):
    """The record lives in the store's attributes (a file of our own inside a Zarr store makes
    zarr warn when xarray opens it); the picture is replaced only if it is the one recorded."""
    import zarr

    from optimise.sweep import heat_map_record, record_heat_map

    png, store = tmp_path / "s.png", tmp_path / "s.zarr"
    assert heat_map_record(store) is None  # no store yet
    zarr.open_group(str(store), mode="w", zarr_format=2).attrs["railvib_sweep"] = "{}"
    outputs.check_own_file("--out", "s.zarr", png, heat_map_record(store))  # free: fine
    png.write_bytes(b"ours")
    record_heat_map(store, png)
    assert (
        heat_map_record(store)["file"] == "s.png"
        and zarr.open_group(str(store), mode="r").attrs["railvib_sweep"] == "{}"
    )
    outputs.check_own_file("--out", "s.zarr", png, heat_map_record(store))  # ours, unchanged: fine
    png.write_bytes(b"the user's picture")
    with pytest.raises(ValueError, match="changed since railvib wrote it"):
        outputs.check_own_file("--out", "s.zarr", png, heat_map_record(store))
    with pytest.raises(ValueError, match="railvib did not write"):
        outputs.check_own_file("--out", "s.zarr", png, None)
    png.unlink()
    png.mkdir()
    with pytest.raises(ValueError, match="a folder of yours"):
        outputs.check_own_file("--out", "s.zarr", png, heat_map_record(store))


def test_a_failed_matplotlib_preload_leaves_nothing_half_imported():
    """The preload thread's import fails (here: matplotlib.figure made unimportable, as the
    CPython 3.11 parser race once broke it in CI); it removes every matplotlib module it left
    behind, so the plotting code's later import in the main thread starts afresh and works."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "sys.modules['matplotlib.figure'] = None\n"  # 'import matplotlib.figure' raises in the thread
        "from optimise.outputs import preload_matplotlib\n"
        "preload_matplotlib().join()\n"
        "assert not [m for m in sys.modules if m.startswith('matplotlib')], sorted(sys.modules)\n"
        "from matplotlib.figure import Figure\n"
        "Figure().subplots().plot([0, 1])\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr

"""Output folders that are checked before any work and never lose a file that is not ours.

:func:`stage` checks an ``--out`` folder before the run starts (a name, not a file, new or an
earlier railvib output, writable: it creates the staging folder beside it) and returns a
:class:`Staged` folder.  The run writes into ``Staged.path``, a hidden sibling
``.NAME.partial-PID``; :meth:`Staged.commit` then puts it in place:

* a new folder is renamed into place whole;
* into an existing folder the run's files are moved **file by file**; the files of the earlier
  run that this run does not write again (e.g. ``pareto.*``) are removed, but only those that
  the marker :data:`MARKER` lists as written by railvib and that still hold what railvib wrote
  (their SHA-256 is in the marker).  Anything else in the folder stays: the user's files,
  folders and links, and any of our files the user has changed since.

A run whose file names (``names``: the patterns a run may write) meet something in the folder
that is not ours, a changed report, a folder or a link, is refused before any work, naming it.
An existing non-empty folder without the marker is refused as "no railvib output".  A failed,
interrupted or killed run leaves the previous output, or nothing; a killed run's staging folder
(recognised by the file :data:`_STAGING` inside it) is removed by the next run into the same place.

What goes in: :func:`check_report_finite` refuses a report holding NaN or infinity before it is
written, :func:`write_csv` writes a table of columns.
"""

from __future__ import annotations

import contextlib
import csv
import fnmatch
import hashlib
import json
import math
import os
import pathlib
import shutil
import stat
import sys
import threading
import time

from . import interrupt

__all__ = [
    "stage",
    "Staged",
    "check_store_path",
    "check_own_file",
    "own_file_record",
    "MARKER",
    "write_text_atomic",
    "sha256",
    "check_report_finite",
    "write_csv",
    "preload_matplotlib",
]

#: Written into every output folder this module puts in place: what wrote it, when, and the
#: SHA-256 of each file it wrote (``{"files": {name: [digest, ...]}}``).
MARKER = ".railvib-output"
#: Inside a staging folder from its creation: only such folders are ever removed as stale.
_STAGING = ".railvib-staging"


def sha256(path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _absolute(option: str, path) -> pathlib.Path:
    text = os.fspath(path) if path is not None else ""
    if not str(text).strip():
        raise ValueError(
            f"{option} {text!r}: give a folder name (an empty path would write into the working directory)"
        )
    p = pathlib.Path(os.path.abspath(os.path.expanduser(text)))
    if p.name in ("", ".", ".."):
        raise ValueError(f"{option} {text!r}: give a folder name, not a file-system root")
    return p


def _missing_parents(option: str, text, p: pathlib.Path) -> list:
    """The ancestors of ``p`` that do not exist yet (outermost first); ValueError if the nearest
    existing one is not a folder."""
    missing, q = [], p.parent
    while not q.exists():
        missing.append(q)
        q = q.parent
    if not q.is_dir():
        raise ValueError(f"{option} {text!r}: {str(q)!r} is a file, not a folder")
    return missing[::-1]


def _remove_empty(folders: list) -> None:
    """Remove the folders this module created (outermost first in ``folders``), if still empty."""
    for q in reversed(folders):
        with contextlib.suppress(OSError):
            q.rmdir()


def _make_folder(option: str, text, parents: list, folder: pathlib.Path) -> list:
    """Create the missing ``parents`` (outermost first) and ``folder``; returns the parents made.
    On failure, removes what it made and raises ValueError naming ``option``."""
    made = []
    try:
        for q in parents:
            q.mkdir()
            made.append(q)
        folder.mkdir()
    except OSError as exc:
        _remove_empty(made)
        raise ValueError(f"{option} {os.fspath(text)!r}: cannot write there ({exc.strerror or exc})") from None
    return made


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_partials(p: pathlib.Path) -> None:
    """Staging folders of killed runs into ``p``: ours (they hold :data:`_STAGING`) and their
    process is gone."""
    with contextlib.suppress(OSError):
        for sibling in p.parent.glob(f".{p.name}.partial-*"):
            pid = sibling.name.rsplit("-", 1)[-1]
            if (
                pid.isdigit()
                and int(pid) != os.getpid()
                and not _alive(int(pid))
                and not sibling.is_symlink()
                and (sibling / _STAGING).is_file()
            ):
                shutil.rmtree(sibling, ignore_errors=True)


def _kind(p: pathlib.Path) -> str:
    """'file', 'link', 'folder' or 'other' (a link is never followed)."""
    mode = os.lstat(p).st_mode
    if stat.S_ISLNK(mode):
        return "link"
    if stat.S_ISREG(mode):
        return "file"
    return "folder" if stat.S_ISDIR(mode) else "other"


def _read_marker(p: pathlib.Path):
    """The marker's ``files`` table (name -> accepted digests), or None where the folder has no
    usable marker (no marker, a marker of a version that listed no files, unreadable)."""
    m = p / MARKER
    if not os.path.lexists(m) or _kind(m) != "file":
        return None
    try:
        files = json.loads(m.read_text(encoding="utf-8")).get("files")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(files, dict):
        return None
    return {str(k): [str(d) for d in v] for k, v in files.items() if isinstance(v, list)}


class _Folder:
    """What an existing output folder holds: ``ours`` (name -> digest of the files railvib
    wrote that still hold it) and ``foreign`` (name -> why it is not ours)."""

    def __init__(self, p: pathlib.Path):
        names = [n for n in os.listdir(p) if n != MARKER]
        self.empty = not names and not os.path.lexists(p / MARKER)
        self.listed = _read_marker(p)
        self.ours, self.foreign = {}, {}
        for name in names:
            q = p / name
            kind = _kind(q)
            if kind != "file":
                self.foreign[name] = f"a {kind} of yours" if kind in ("link", "folder") else "not a regular file"
            elif self.listed is None or name not in self.listed:
                self.foreign[name] = "a file railvib did not write"
            else:
                digest = sha256(q)
                if digest in self.listed[name]:
                    self.ours[name] = digest
                else:
                    self.foreign[name] = "changed since railvib wrote it"


def _matches(name: str, names) -> bool:
    return any(fnmatch.fnmatchcase(name, pattern) for pattern in names)


def _conflicts(option: str, text, folder: _Folder, names) -> None:
    """ValueError naming the first entry of the folder that this run would replace and that is not ours."""
    for name in sorted(folder.foreign):
        if _matches(name, names):
            raise ValueError(
                f"{option} {os.fspath(text)!r}: {name!r} in it is {folder.foreign[name]}, and this run writes a file of that name: "
                "move it away or choose another folder (railvib never replaces what it did not write)"
            )


class Staged:
    """An output folder being written: ``path`` (the staging folder), ``target`` (where it goes),
    ``names`` (the patterns of the files the run may write)."""

    def __init__(self, option: str, text, target: pathlib.Path, path: pathlib.Path, created: list, names: tuple):
        self.option, self.text = option, text
        self.target, self.path, self._created, self.names = target, path, created, names
        self._done = False
        self._unregister = interrupt.on_interrupt(self.discard)

    def _write_marker(self, folder: pathlib.Path, files: dict, description: str) -> None:
        written_by = "railvib " + " ".join(sys.argv[1:]) if description == "" else description
        text = json.dumps(
            {"written_by": written_by, "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "files": files}, indent=1
        )
        write_text_atomic(folder / MARKER, text + "\n")

    def commit(self, description: str = "") -> pathlib.Path:
        """Put the finished files in place (module docstring); ValueError, with nothing replaced,
        if something of the user's took the place of one of them during the run."""
        if self._done:
            return self.target
        new = {}
        for q in sorted(q for q in self.path.iterdir() if q.name != _STAGING):
            if _kind(q) != "file" or not _matches(q.name, self.names):
                self.discard()
                raise RuntimeError(
                    f"railvib wrote {q.name!r}, which its output names {self.names} do not cover (a bug)"
                )
            new[q.name] = sha256(q)
        with interrupt.critical():
            if not os.path.lexists(self.target):
                self._write_marker(self.path, {k: [v] for k, v in new.items()}, description)
                (self.path / _STAGING).unlink()
                os.rename(self.path, self.target)
            else:
                folder = _Folder(self.target)
                try:
                    _conflicts(self.option, self.text, folder, tuple(new))
                except ValueError:
                    self.discard()
                    raise
                stale = {k: v for k, v in folder.ours.items() if k not in new}
                # While files move, the marker accepts the old and the new content of each name,
                # so a run killed half-way leaves a folder whose every file of ours is still known.
                both = {k: sorted({v, folder.ours.get(k, v)}) for k, v in new.items()} | {
                    k: [v] for k, v in stale.items()
                }
                self._write_marker(self.target, both, description)
                for name in new:
                    os.replace(self.path / name, self.target / name)
                for name, digest in stale.items():
                    q = self.target / name
                    with contextlib.suppress(OSError):
                        if _kind(q) == "file" and sha256(q) == digest:
                            q.unlink()
                self._write_marker(self.target, {k: [v] for k, v in new.items()}, description)
                shutil.rmtree(self.path, ignore_errors=True)
            self._done = True
            self._unregister()
        return self.target

    def discard(self) -> None:
        """Remove the staging folder (and the parents this run created); the target is untouched."""
        if self._done:
            return
        self._done = True
        self._unregister()
        shutil.rmtree(self.path, ignore_errors=True)
        _remove_empty(self._created)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is None:
            self.commit()
        else:
            self.discard()
        return False


def stage(option: str, path, names) -> Staged:
    """Check the output folder ``path`` of ``option`` for a run that writes files matching the
    patterns ``names`` (fnmatch, e.g. ``"fig*.png"``), and create its staging folder.  ValueError,
    one line naming the option (and the entry of the folder in the way), if it cannot be used.
    Nothing else is written until :meth:`Staged.commit`."""
    names = tuple(names)
    p = _absolute(option, path)
    if os.path.lexists(p) and p.is_symlink() and p.is_dir():
        p = pathlib.Path(os.path.realpath(p))  # a link to a folder: write into the folder, keep the link
    if os.path.lexists(p) and not p.is_dir():
        raise ValueError(f"{option} {os.fspath(path)!r} exists and is not a folder")
    if p.is_dir():
        try:
            folder = _Folder(p)
        except OSError as exc:
            raise ValueError(f"{option} {os.fspath(path)!r}: cannot read the folder ({exc.strerror or exc})") from None
        if not folder.empty and folder.listed is None:
            what = (
                "an output of an earlier railvib version, whose marker lists no files, so railvib cannot tell its files "
                "from yours"
                if os.path.lexists(p / MARKER)
                else "a folder that holds no railvib output"
            )
            raise ValueError(f"{option} {os.fspath(path)!r} is {what}: choose a new or empty folder")
        _conflicts(option, path, folder, names)
        if not os.access(p, os.W_OK | os.X_OK):
            raise ValueError(f"{option} {os.fspath(path)!r}: the folder is not writable")
    created = _missing_parents(option, path, p)
    _remove_stale_partials(p)
    staging = p.parent / f".{p.name}.partial-{os.getpid()}"
    if os.path.lexists(staging):
        if staging.is_symlink() or not (staging / _STAGING).is_file():
            raise ValueError(
                f"{option} {os.fspath(path)!r}: {str(staging)!r} is in the way (not a railvib staging folder): move it away"
            )
        shutil.rmtree(staging, ignore_errors=True)
    made = _make_folder(option, path, created, staging)
    (staging / _STAGING).write_text(f"{os.getpid()}\n")
    return Staged(option, path, p, staging, made, names)


def check_store_path(option: str, path) -> pathlib.Path:
    """A sweep store path: a new folder (its parent writable: probed with a folder created and
    removed at once), an empty folder or an existing railvib sweep store.  ValueError otherwise."""
    p = _absolute(option, path)
    if p.exists():
        if not p.is_dir():
            raise ValueError(f"{option} {os.fspath(path)!r} exists and is not a folder")
        names = set(os.listdir(p))
        if names and not (p / ".zattrs").is_file():
            raise ValueError(
                f"{option} {os.fspath(path)!r} is a folder that is not a railvib sweep store: choose a new or empty folder"
            )
        if not os.access(p, os.W_OK | os.X_OK):
            raise ValueError(f"{option} {os.fspath(path)!r}: the folder is not writable")
        return p
    created = _missing_parents(option, path, p)
    probe = p.parent / f".{p.name}.probe-{os.getpid()}"
    made = _make_folder(option, path, created, probe)
    probe.rmdir()
    _remove_empty(made)
    return p


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename (never half a file)."""
    path = pathlib.Path(path)
    tmp = path.parent / f".{path.name}.partial-{os.getpid()}"
    tmp.write_text(text)
    os.replace(tmp, path)


def check_own_file(option: str, text, path, known) -> None:
    """A file railvib writes beside its store (a sweep's heat map) may take ``path`` only if the
    place is free or holds the file that railvib wrote there (``known``: its
    :func:`own_file_record`, or None); ValueError naming it otherwise, before any work."""
    path = pathlib.Path(path)
    if not os.path.lexists(path):
        return
    kind = _kind(path)
    why = f"a {kind} of yours" if kind != "file" else "a file railvib did not write"
    if kind == "file" and isinstance(known, dict) and known.get("file") == path.name:
        with contextlib.suppress(OSError):
            if known.get("sha256") == sha256(path):
                return
        why = "changed since railvib wrote it"
    raise ValueError(
        f"{option} {os.fspath(text)!r}: {str(path)!r} is {why}, and this run writes it: move it away or choose another --out"
    )


def own_file_record(path) -> dict:
    """What :func:`check_own_file` needs to know that railvib wrote ``path`` as it is now."""
    path = pathlib.Path(path)
    return {"file": path.name, "sha256": sha256(path)}


def check_report_finite(report) -> None:
    """No NaN or infinity reaches the user: every number of the report is finite (ValueError
    naming the first key that is not)."""

    def walk(value, where):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(
                f"the model returned a non-finite {where} ({value}): an input is outside what the model can "
                "represent (check the contact stiffness, loads and track fields); nothing was written"
            )
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, k)
        elif isinstance(value, (list, tuple)):
            for v in value:
                walk(v, where)

    walk(report, "result")


def write_csv(path, header, columns) -> None:
    """A CSV file of ``columns`` (equal-length sequences of numbers) under ``header``, ten
    significant digits."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([f"{v:.10g}" for v in row])


def _import_matplotlib():
    """Import Matplotlib's object-oriented API and its Agg backend (no pyplot, no GUI)."""
    try:
        import matplotlib.figure  # noqa: F401
        from matplotlib.backends import backend_agg  # noqa: F401
    except Exception:  # noqa: BLE001  (see preload_matplotlib; the plotting code imports it again)
        for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
            del sys.modules[name]


def preload_matplotlib():
    """Start importing Matplotlib in a daemon thread and return the thread: the import (about
    0.8 s) overlaps the run's computation, whose compiled programs release the interpreter lock.
    Join it before plotting.  A failure there leaves no half-imported module behind, so the
    plotting code's own import (in the main thread) starts afresh: CPython 3.11's parser is not
    thread-safe, and Matplotlib's parsing of its rc file (``ast.literal_eval``) can collide with
    the main thread compiling code ("SystemError: AST constructor recursion depth mismatch", seen
    once in CI, which broke every later plot of that process)."""
    thread = threading.Thread(target=_import_matplotlib, name="railvib-matplotlib", daemon=True)
    thread.start()
    return thread

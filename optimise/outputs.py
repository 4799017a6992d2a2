"""Output folders that are checked before any work and put in place whole.

:func:`stage` checks an ``--out`` folder before the run starts (a name, not a file, not a folder
of someone else's, writable: it creates the staging folder there) and returns a
:class:`Staged` folder.  The run writes into ``Staged.path``, a hidden sibling
``.NAME.partial-PID``; :meth:`Staged.commit` then renames it to ``NAME``, replacing the previous
output as a whole (so no stale file of an earlier run survives, e.g. ``pareto.*``).  A run that
fails, is interrupted (:mod:`optimise.interrupt`) or is killed leaves the previous complete
output, or nothing; a killed run's staging folder is removed by the next run into the same
folder.

An existing folder is replaced only if it is empty or holds a railvib output (the marker file
:data:`MARKER`, or the ``report.json``/``summary.json`` of an earlier version); anything else
is refused, never deleted.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import shutil
import sys
import time

from . import interrupt

__all__ = ["stage", "Staged", "check_store_path", "MARKER", "write_text_atomic"]

#: Written into every output folder this module puts in place: what wrote it, and when.
MARKER = ".railvib-output"
#: Files by which an earlier version's output folder is recognised (no marker then).
_LEGACY = ("report.json", "summary.json", "trains_summary.json")


def _absolute(option: str, path) -> pathlib.Path:
    text = os.fspath(path) if path is not None else ""
    if not str(text).strip():
        raise ValueError(f"{option} {text!r}: give a folder name (an empty path would write into the working directory)")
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


def _is_output(p: pathlib.Path) -> bool:
    names = set(os.listdir(p))
    return not names or MARKER in names or any(n in names for n in _LEGACY)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_partials(p: pathlib.Path) -> None:
    """Staging folders of killed runs into ``p`` (their process is gone)."""
    with contextlib.suppress(OSError):
        for sibling in p.parent.glob(f".{p.name}.partial-*"):
            pid = sibling.name.rsplit("-", 1)[-1]
            if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
                shutil.rmtree(sibling, ignore_errors=True)


class Staged:
    """An output folder being written: ``path`` (the staging folder), ``target`` (where it goes)."""

    def __init__(self, target: pathlib.Path, path: pathlib.Path, created: list):
        self.target, self.path, self._created = target, path, created
        self._done = False
        self._unregister = interrupt.on_interrupt(self.discard)

    def commit(self, description: str = "") -> pathlib.Path:
        """Put the finished folder in place of ``target`` (replacing an earlier output whole)."""
        if self._done:
            return self.target
        (self.path / MARKER).write_text(json.dumps({"written_by": "railvib " + " ".join(sys.argv[1:]) if description == "" else description,
                                                     "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}) + "\n")
        previous = self.target.parent / f".{self.target.name}.previous-{os.getpid()}"
        with interrupt.critical():
            if self.target.exists():
                os.rename(self.target, previous)
            os.rename(self.path, self.target)
            self._done = True
            self._unregister()
        shutil.rmtree(previous, ignore_errors=True)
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


def stage(option: str, path) -> Staged:
    """Check the output folder ``path`` of ``option`` and create its staging folder (ValueError,
    one line naming the option, if it cannot be used).  Nothing else is written until commit."""
    p = _absolute(option, path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{option} {os.fspath(path)!r} exists and is not a folder")
    if p.is_dir() and not _is_output(p):
        raise ValueError(
            f"{option} {os.fspath(path)!r} is a folder that holds no railvib output: choose a new or empty folder "
            "(railvib replaces an output folder whole and will not delete other files)"
        )
    created = _missing_parents(option, path, p)
    _remove_stale_partials(p)
    staging = p.parent / f".{p.name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    made = _make_folder(option, path, created, staging)
    return Staged(p, staging, made)


def check_store_path(option: str, path) -> pathlib.Path:
    """A sweep store path: a new folder (its parent writable: probed with a folder created and
    removed at once), an empty folder or an existing railvib sweep store.  ValueError otherwise."""
    p = _absolute(option, path)
    if p.exists():
        if not p.is_dir():
            raise ValueError(f"{option} {os.fspath(path)!r} exists and is not a folder")
        names = set(os.listdir(p))
        if names and not (p / ".zattrs").is_file():
            raise ValueError(f"{option} {os.fspath(path)!r} is a folder that is not a railvib sweep store: choose a new or empty folder")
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

"""Ctrl-C (SIGINT) and SIGTERM at the command line: one line, exit code 130 (143), nothing
half-written.

A Python signal handler runs only between bytecodes of the main thread, so a ``KeyboardInterrupt``
waits while XLA compiles or runs (seconds), and unwinding through JAX's threads at exit has
crashed the interpreter (a segmentation fault) in the past.  Instead, :func:`install` routes
the signal through :func:`signal.set_wakeup_fd` to a watcher thread, which answers at once:

1. it waits for any *critical section* in progress (:func:`critical`: a batch of writes into a
   sweep store, the rename that puts a finished output folder in place), so a store chunk or
   an output folder is never left half-changed;
2. it runs the registered clean-ups (:func:`on_interrupt`: remove a staging folder) newest first;
3. it prints one line (the message set by :func:`set_message`, e.g. how to resume a sweep) and
   leaves with ``os._exit(128 + signal)``, skipping the interpreter's teardown.

Only the command line installs this (``optimise.cli.main`` called as the program); code that
calls the library or ``main([...])`` in-process keeps Python's own ``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

__all__ = ["install", "critical", "on_interrupt", "set_message", "installed"]

_lock = threading.RLock()  # held by the main thread inside critical sections
_cleanups: list = []
_message = ["interrupted"]
_installed = [False]


def installed() -> bool:
    """Whether :func:`install` has routed SIGINT/SIGTERM to the watcher in this process."""
    return _installed[0]


@contextlib.contextmanager
def critical():
    """A section that an interruption waits for (writes that must not stop half-way)."""
    with _lock:
        yield


def on_interrupt(cleanup):
    """Register ``cleanup()`` to run on an interruption; returns a function that unregisters it."""
    _cleanups.append(cleanup)

    def remove():
        with contextlib.suppress(ValueError):
            _cleanups.remove(cleanup)

    return remove


def set_message(text: str) -> None:
    """The line printed on an interruption, after ``railvib: interrupted: ``."""
    _message[0] = text


def _ignore(signum, frame):  # the watcher thread answers; the main thread carries on until then
    pass


def _watch(fd: int) -> None:
    while True:
        data = os.read(fd, 1)
        if data and data[0] in (signal.SIGINT, signal.SIGTERM):
            signum = data[0]
            break
    with _lock:  # a store write or a rename in progress finishes first
        for cleanup in reversed(list(_cleanups)):
            with contextlib.suppress(Exception):
                cleanup()
        name = "Ctrl-C" if signum == signal.SIGINT else "SIGTERM"
        line = f"railvib: interrupted ({name}): {_message[0]}\n"
        with contextlib.suppress(OSError):
            sys.stdout.flush()
        with contextlib.suppress(OSError):
            os.write(2, line.encode())
        os._exit(128 + signum)


def install() -> None:
    """Answer SIGINT and SIGTERM from a watcher thread (call once, from the main thread)."""
    if _installed[0] or threading.current_thread() is not threading.main_thread():
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)  # the C-level handler must never block
    signal.signal(signal.SIGINT, _ignore)
    signal.signal(signal.SIGTERM, _ignore)
    signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(read_fd,), name="railvib-interrupt", daemon=True).start()
    _installed[0] = True

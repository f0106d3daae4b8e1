"""What keeps the command line safe to stop: Ctrl-C and a closed pipe.

* **Ctrl-C (SIGINT) at any moment** — while modules are imported, while numba compiles its
  kernels (numba's compiler would otherwise swallow the ``KeyboardInterrupt``), while a figure
  is written — removes every temporary file still in progress (:data:`geoplan.files.PENDING`),
  prints one line and exits with status 130.  Every output is written to a temporary name and
  renamed into place when complete, so what remains is either complete or absent.
* **A closed pipe** (``geoplan simulate ... | head -1``) ends the command quietly, status 141
  (what a shell reports for a process ended by SIGPIPE).

This module imports only the standard library: the command's start (:func:`geoplan.__main__.console`)
loads it before anything else, and :func:`geoplan.cli.main` runs inside its guards.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager
from types import FrameType
from typing import Any, Callable, Iterator

__all__ = ["interrupt_guard", "quiet_broken_pipe", "install_interrupt_handler", "INTERRUPTED", "BROKEN_PIPE"]

#: exit status after Ctrl-C (128 + SIGINT)
INTERRUPTED = 130
#: exit status after the reader of standard output went away (128 + SIGPIPE)
BROKEN_PIPE = 141


def _on_interrupt(signum: int, frame: FrameType | None) -> None:  # pragma: no cover - runs in a subprocess
    # import nothing here: the interrupt may come while a module is half imported; if
    # geoplan.files is not loaded yet, nothing can be pending
    files = sys.modules.get("geoplan.files")
    remove = getattr(files, "remove_pending", None)
    if remove is not None:
        remove()
    try:
        sys.stdout.flush()
    except Exception:  # noqa: BLE001 - a broken or reentrant stdout must not stop the exit
        pass
    try:
        os.write(2, b"interrupted: nothing half-written was left behind\n")
    except OSError:
        pass
    os._exit(INTERRUPTED)


def install_interrupt_handler() -> Callable[[int, FrameType | None], Any] | int | None:
    """Make Ctrl-C clean up, print one line and exit 130; return the handler it replaces."""
    return signal.signal(signal.SIGINT, _on_interrupt)


@contextmanager
def interrupt_guard() -> Iterator[None]:
    """Within the block, Ctrl-C cleans up, prints one line and exits 130 (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, _on_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def quiet_broken_pipe(run: Callable[[], int]) -> int:
    """Run ``run``; if standard output is a closed pipe, end quietly with status 141.

    Standard output is flushed inside, so that a late ``BrokenPipeError`` cannot escape at
    interpreter exit; after one, it is pointed at ``os.devnull``.
    """
    try:
        status = run()
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # a captured stdout has no file descriptor
            pass
        return BROKEN_PIPE

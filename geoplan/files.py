"""Writing files so that no work is lost: a temporary file, flushed to disk, then renamed.

Every temporary file or folder in progress is recorded in :data:`PENDING`, so that an
interrupted command (see :mod:`geoplan._cli_safety`) can remove it before it exits: what
remains is then either the complete new file or the old one, never half of one.
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterable, Iterator

from .errors import WriteError

__all__ = ["atomic_write", "WriteError", "refuse_overwrite", "staged_folder", "PENDING", "remove_pending"]

#: temporary files and folders being written right now (removed if the command is interrupted)
PENDING: set[Path] = set()


def remove_pending() -> None:
    """Remove every temporary file or folder still in progress (best effort, never raises)."""
    for p in list(PENDING):
        try:
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        except OSError:  # pragma: no cover - nothing more can be done while exiting
            pass
        PENDING.discard(p)


def atomic_write(path: str | Path, write: Callable[[BinaryIO], Any], what: str = "file") -> None:
    """Call ``write`` on a temporary file next to ``path``, then put it in place.

    Raises
    ------
    WriteError
        Naming the file and the reason; the previous version of ``path`` stays as it was.
    """
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    PENDING.add(tmp)
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise WriteError(f"{p}: cannot write the {what} ({exc.strerror}); the previous one, if any, "
                         "is unchanged") from None
    finally:
        PENDING.discard(tmp)


def refuse_overwrite(paths: Iterable[str | Path], force: bool, what: str = "file") -> None:
    """Raise :class:`WriteError` if any of ``paths`` exists and ``force`` is not set.

    Every existing path is named, with the two ways out (``--force`` or another name).
    """
    existing = [str(p) for p in paths if Path(p).exists()]
    if existing and not force:
        said = (f"{existing[0]}: the {what} already exists" if len(existing) == 1 else
                f"{len(existing)} {what}s already exist ({', '.join(existing)})")
        raise WriteError(f"{said}; nothing was written\n    hint: give another name, or --force to replace "
                         f"{'it' if len(existing) == 1 else 'them'}")


@contextmanager
def staged_folder(outdir: str | Path) -> Iterator[Path]:
    """A temporary folder beside ``outdir`` whose files are moved into ``outdir`` on success.

    A new ``outdir`` appears whole (one rename of the folder); into an existing one each file is
    moved by one rename, so every file there is complete.  On any exception the temporary folder
    is removed and ``outdir`` is as it was.
    """
    out = Path(outdir)
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"{parent}: cannot create the output folder ({exc.strerror})") from None
    tmp = parent / f".{out.name}.partial-{os.getpid()}"
    PENDING.add(tmp)
    try:
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
    except OSError as exc:
        PENDING.discard(tmp)
        raise WriteError(f"{parent}: cannot write into the folder ({exc.strerror})") from None
    try:
        yield tmp
        if not out.exists():
            tmp.rename(out)
        else:
            for f in sorted(tmp.iterdir()):
                f.replace(out / f.name)
    except OSError as exc:
        raise WriteError(f"{out}: cannot move the outputs into place ({exc.strerror})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        PENDING.discard(tmp)

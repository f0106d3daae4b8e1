"""numba's on-disk cache, keyed by the content of the compiled modules.

numba's cache (``cache=True``) checks only the source file of the function it compiled: a
function that calls a kernel of another module (inlined or not), or that reads a constant
computed from another module, keeps the old compiled code after that module is edited or
pulled.  This module puts the whole cache in a folder named after a hash of every module
that can change compiled code, so that any edit to one of them gives a fresh folder:

- every ``.py`` file of the packages in :data:`PACKAGES` (found on disk, never imported)
  whose source compiles functions (an ``njit``/``jit``/``vectorize``/``cfunc`` decorator or
  call; found by :func:`compiled_modules`, so a new kernel module is covered with nothing to
  register), and
- the modules of those packages that a compiled module imports (their constants are frozen
  into the compiled code).

Modules with compiled functions take ``njit`` from here (``from knowledge._jit import
njit``): importing this module sets ``numba.config.CACHE_DIR`` before their functions are
decorated, which is when numba picks a function's cache folder (the ``NUMBA_CACHE_DIR``
environment variable is read once, when numba is imported).  The folder is
``<base>/geoplan-jit-<hash>``, with ``<base>`` the ``NUMBA_CACHE_DIR`` the user set, if any,
and otherwise the user's cache folder (``$XDG_CACHE_HOME/geoplan/numba``, by default
``~/.cache/geoplan/numba``; ``%LOCALAPPDATA%`` on Windows, ``~/Library/Caches`` on macOS).
Folders of other hashes in ``<base>`` that this module created (the name prefix and a marker
file) and that no process has used for :data:`STALE_AFTER` seconds are removed; other
folders are never touched.  The setting applies to the whole process: any ``cache=True``
function decorated afterwards caches in the same folder.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import time
from importlib.util import find_spec
from pathlib import Path

import numba
from numba import njit

__all__ = ["njit", "PACKAGES", "PREFIX", "STALE_AFTER", "cache_dir", "compiled_modules", "source_hash",
           "configure"]

#: top-level packages whose modules are searched for compiled functions
PACKAGES = ("knowledge", "geoplan")
#: name prefix of the cache folders this module creates (and the only ones it removes)
PREFIX = "geoplan-jit-"
#: the file that marks a folder as created here
MARKER = ".geoplan-jit"
#: seconds after its last use that a folder of another hash counts as stale (a process of
#: another checkout or version may still be using it until then)
STALE_AFTER = 3600.0

_COMPILES = re.compile(r"(?m)^\s*@\s*(?:numba\.)?(?:njit|jit|vectorize|guvectorize|cfunc)\b"
                       r"|\b(?:numba\.)?(?:njit|jit|vectorize|guvectorize|cfunc)\(")
_HINTS = ("jit", "vectorize", "cfunc")
_NAME = re.compile(re.escape(PREFIX) + r"[0-9a-f]{16}")


def _package_dirs(packages: tuple[str, ...]) -> dict[str, Path]:
    """Folder of each package (located by import machinery, not imported)."""
    dirs = {}
    for name in packages:
        if name == __name__.partition(".")[0]:
            dirs[name] = Path(__file__).resolve().parent
            continue
        spec = find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            dirs[name] = Path(next(iter(spec.submodule_search_locations))).resolve()
    return dirs


def _module_file(module: str, dirs: dict[str, Path]) -> Path | None:
    """The file of ``module`` (dotted name) inside one of ``dirs``, if any."""
    top, _, rest = module.partition(".")
    if top not in dirs:
        return None
    base = dirs[top].joinpath(*rest.split(".")) if rest else dirs[top]
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


_FROM = re.compile(r"(?m)^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)")
_IMPORT = re.compile(r"(?m)^[ \t]*import[ \t]+([^\n]*)")


def _names(clause: str) -> list[str]:
    """The names of an import clause (``a as b, c`` or ``(a,\n b)``), comments dropped."""
    clause = re.sub(r"#[^\n]*", "", clause).strip("() \t\n")
    return [part.split()[0] for part in clause.split(",") if part.strip()]


def _imported_files(path: Path, text: str, dirs: dict[str, Path]) -> set[Path]:
    """Files of ``dirs``' packages that the module at ``path`` imports (import statements
    read from its source, not executed)."""
    top = next(name for name, d in dirs.items() if d in path.parents)
    package = [top, *path.parent.relative_to(dirs[top]).parts]
    modules = [name for clause in _IMPORT.findall(text) for name in _names(clause)]
    for dots, module, clause in _FROM.findall(text):
        if dots:
            module = ".".join(package[:len(package) - len(dots) + 1] + ([module] if module else []))
        modules.append(module)
        modules += [f"{module}.{name}" for name in _names(clause)]
    found = {_module_file(m, dirs) for m in modules}
    return {f for f in found if f is not None}


def _compiles(text: str) -> bool:
    """Whether a module's source compiles functions with numba."""
    return any(h in text for h in _HINTS) and _COMPILES.search(text) is not None


def compiled_modules(packages: tuple[str, ...] = PACKAGES) -> list[Path]:
    """Source files of ``packages`` that compile functions with numba, sorted.

    A file counts when its source has an ``njit``, ``jit``, ``vectorize``, ``guvectorize`` or
    ``cfunc`` decorator or call (this module itself does not).
    """
    me = Path(__file__).resolve()
    return sorted(path for d in _package_dirs(packages).values() for path in d.rglob("*.py")
                  if path != me and _compiles(path.read_text(encoding="utf-8")))


def source_hash(packages: tuple[str, ...] = PACKAGES) -> str:
    """Hash (16 hex digits) of the compiled modules of ``packages`` and of the package modules
    they import, with their paths, and of this module."""
    dirs = _package_dirs(packages)
    files = {Path(__file__).resolve()}
    for path in compiled_modules(packages):
        files.add(path)
        files |= _imported_files(path, path.read_text(encoding="utf-8"), dirs)
    digest = hashlib.sha256()
    for path in sorted(files):
        top = next((name for name, d in dirs.items() if d in path.parents), "")
        rel = path.relative_to(dirs[top]).as_posix() if top else path.name
        digest.update(f"{top}/{rel}\0".encode())
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def _user_cache_base() -> Path:
    """The user's cache folder for geoplan's compiled code."""
    if sys.platform == "win32":
        root = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        root = Path.home() / "Library" / "Caches"
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "geoplan" / "numba"


def cache_dir(digest: str | None = None) -> Path:
    """The cache folder for ``digest`` (default: :func:`source_hash`): under the
    ``NUMBA_CACHE_DIR`` the user set, else under the user's cache folder."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    root = Path(base).expanduser() if base else _user_cache_base()
    return root / f"{PREFIX}{digest or source_hash()}"


def _remove_stale(current: Path, now: float) -> None:
    """Remove the folders of other hashes beside ``current`` that this module created and
    that have not been used for :data:`STALE_AFTER` seconds."""
    try:
        siblings = list(current.parent.iterdir())
    except OSError:
        return
    for folder in siblings:
        if folder == current or not _NAME.fullmatch(folder.name) or not (folder / MARKER).is_file():
            continue
        try:
            if now - folder.stat().st_mtime < STALE_AFTER:
                continue
        except OSError:
            continue
        shutil.rmtree(folder, ignore_errors=True)


_configured: Path | None = None


def configure() -> Path | None:
    """Point numba's cache at :func:`cache_dir` (once per process) and remove stale folders.

    Returns the folder, or None when it cannot be created (numba then keeps its default
    cache location).
    """
    global _configured
    if _configured is not None:
        return _configured
    folder = cache_dir()
    now = time.time()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / MARKER).touch()
        os.utime(folder, (now, now))  # the folder's time is its last use
    except OSError:
        return None
    numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]  # (set at run time by numba)
    _remove_stale(folder, now)
    _configured = folder
    return folder


configure()

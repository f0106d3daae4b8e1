"""numba's on-disk cache is keyed by the content of the compiled modules (knowledge/_jit.py)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from knowledge import _jit

ROOT = Path(__file__).resolve().parent.parent

KERNEL = '''\
from knowledge._jit import njit


@njit(cache=True, inline="always")
def inlined(x):
    return x + 1.0


@njit(cache=True)
def called(x):
    return 10.0 * x
'''

CALLER = '''\
from knowledge._jit import njit
from knowledge.inference.probe_kernel import called, inlined


@njit(cache=True)
def combined(x):
    return inlined(x) + called(x)
'''

RUN = textwrap.dedent('''\
    import numba
    from knowledge import _jit
    from geoplan.probe_caller import combined
    print(combined(1.0))
    print(numba.config.CACHE_DIR)
    print(sum(combined.stats.cache_hits.values()), sum(combined.stats.cache_misses.values()))
    print(*[p.name for p in _jit.compiled_modules()])
''')


def _tree(tmp: Path) -> Path:
    """A copy of the cache module in two throw-away packages, with a kernel module and a
    cached caller in the other package."""
    src = tmp / "src"
    (src / "knowledge" / "inference").mkdir(parents=True)
    (src / "geoplan").mkdir()
    for init in ("knowledge", "knowledge/inference", "geoplan"):
        (src / init / "__init__.py").write_text("")
    shutil.copy(ROOT / "knowledge" / "_jit.py", src / "knowledge" / "_jit.py")
    (src / "knowledge" / "inference" / "probe_kernel.py").write_text(KERNEL)
    (src / "geoplan" / "probe_caller.py").write_text(CALLER)
    return src


def _run(src: Path, cache: Path) -> list[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", RUN], env=env, cwd=src, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split("\n")


def test_editing_a_called_kernel_changes_the_cached_caller(tmp_path: Path) -> None:
    src, cache = _tree(tmp_path), tmp_path / "cache"
    value, folder, stats, modules = _run(src, cache)[:4]
    assert float(value) == 2.0 + 10.0 and stats == "0 1"
    assert Path(folder).parent == cache and re.fullmatch(r"geoplan-jit-[0-9a-f]{16}", Path(folder).name)
    assert modules.split() == ["probe_caller.py", "probe_kernel.py"]  # found with nothing registered
    # a second process loads the caller from the cache
    again = _run(src, cache)
    assert again[:2] == [value, folder] and again[2] == "1 0"
    # edit both called kernels (the inlined one and the called one), nothing else
    kernel = src / "knowledge" / "inference" / "probe_kernel.py"
    kernel.write_text(KERNEL.replace("x + 1.0", "x + 2.0").replace("10.0 * x", "20.0 * x"))
    edited, new_folder, stats = _run(src, cache)[:3]
    assert float(edited) == 3.0 + 20.0 and stats == "0 1"
    assert new_folder != folder
    # the old folder is kept while it may still be in use by another process ...
    assert Path(folder).is_dir()


def test_stale_folders_are_removed_only_when_created_here_and_unused(tmp_path: Path) -> None:
    current = tmp_path / f"{_jit.PREFIX}{'0' * 16}"
    old_mine, recent_mine, unmarked, foreign = (
        tmp_path / f"{_jit.PREFIX}{'1' * 16}", tmp_path / f"{_jit.PREFIX}{'2' * 16}",
        tmp_path / f"{_jit.PREFIX}{'3' * 16}", tmp_path / "geoplan-jit-notahash")
    now = time.time()
    for folder in (current, old_mine, recent_mine, unmarked, foreign):
        folder.mkdir()
        if folder is not unmarked:
            (folder / _jit.MARKER).touch()
        (folder / "index.nbi").write_text("x")
        age = 60.0 if folder is recent_mine else 2 * _jit.STALE_AFTER
        os.utime(folder, (now - age, now - age))
    _jit._remove_stale(current, now)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.name for p in (current, recent_mine, unmarked, foreign))


def test_cache_folder_respects_numba_cache_dir_and_else_the_user_cache(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert _jit.cache_dir("ab" * 8) == tmp_path / "mine" / f"geoplan-jit-{'ab' * 8}"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform not in ("win32", "darwin"):
        assert _jit.cache_dir("ab" * 8) == tmp_path / "xdg" / "geoplan" / "numba" / f"geoplan-jit-{'ab' * 8}"


def test_the_hash_covers_the_compiled_modules_and_what_they_import() -> None:
    modules = {p.relative_to(ROOT).as_posix() for p in _jit.compiled_modules()}
    assert {"knowledge/inference/kernels.py", "geoplan/planners/_rollout.py"} <= modules
    dirs = _jit._package_dirs(_jit.PACKAGES)
    rollout = ROOT / "geoplan" / "planners" / "_rollout.py"
    imported = {p.relative_to(ROOT).as_posix() for p in _jit._imported_files(rollout, rollout.read_text(), dirs)}
    # the rover's steps are frozen into the compiled rollout as a constant
    assert {"knowledge/inference/kernels.py", "geoplan/rover.py"} <= imported


@pytest.mark.parametrize("path", [p.relative_to(ROOT).as_posix() for p in _jit.compiled_modules()])
def test_every_compiled_module_takes_njit_from_the_cache_module(path: str) -> None:
    """A module that decorated with numba's own ``njit`` would cache in numba's default folder,
    keyed by its own file only."""
    text = (ROOT / path).read_text()
    assert re.search(r"(?m)^from (knowledge\._jit|\.+_jit) import njit$", text), path
    assert not re.search(r"(?m)^\s*(from numba import .*\b(n?jit|vectorize|cfunc)\b|@numba\.)", text), path


def test_the_rollout_and_the_update_compile_one_signature_each() -> None:
    """Callers pass the pose, budget and horizon as Python or numpy ints and floats, or leave
    the horizon out: each further signature would be a compilation of its own.  (Other kinds of
    mission, with a bare reading or a density given the target, compile their own signature of
    the rollout; other tests in this process may have done so, so the signatures are compared
    before and after.)"""
    import numpy as np

    from geoplan.mission import load_mission
    from geoplan.planners import _rollout
    from geoplan.sensors import RoverMap
    from knowledge.inference import Belief
    from knowledge.inference import kernels as K

    m = load_mission(ROOT / "domains" / "mars").with_budget(6)
    belief = Belief(m.model, m.rows, m.cols, capacity=256)
    rmap = RoverMap(m.rows, m.cols, m.subgrid)
    arr = _rollout.prepare(m, belief, rmap, spare=2000)
    rng = np.random.default_rng(0)
    rest = (belief._S(), belief.plan.arrays, belief._W, belief.n_copies, rmap.searched, arr.geometry, arr.actions,
            arr.sensors, arr.density, arr.inst, arr.n_inst, arr.cell_unit, arr.scratch)
    before = set(_rollout._play.signatures)
    _rollout.rollout([], 3, 4, 0, m.budget, rng, *rest)
    mars = set(_rollout._play.signatures)
    assert len(mars - before) <= 1
    _rollout.rollout(np.array([0]), np.int64(3), np.int32(4), 0, float(m.budget), rng, *rest, horizon=np.int64(2))
    _rollout.rollout([1, 2], np.int16(3), 4, np.int8(0), np.float32(m.budget), rng, *rest, horizon=3)
    assert set(_rollout._play.signatures) == mars
    before = set(K.update_one.signatures)
    belief.update("U", (0, 0), "low")
    once = set(K.update_one.signatures)
    assert len(once - before) <= 1
    belief.update("U", (0, 1), np.array([0.2, 1.0, 0.5]))
    belief.update("U", (1, 1), 0)
    assert set(K.update_one.signatures) == once

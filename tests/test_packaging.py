"""Packaging: every package folder is listed in pyproject.toml, every ``__all__`` name resolves."""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _package_dirs() -> set[str]:
    found = set()
    for top in ("knowledge", "geoplan"):
        for init in (ROOT / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(ROOT).parts))
    found.add("geoplan.domains")  # the top-level domains/ folder installs under this name
    return found


def test_every_package_is_listed() -> None:
    listed = set(CONFIG["tool"]["setuptools"]["packages"])
    assert _package_dirs() == listed


@pytest.mark.parametrize("module", sorted(_package_dirs() - {"geoplan.domains"}) + [
    "knowledge.inference.kernels", "geoplan.cli", "geoplan.planners.mcts"])
def test_all_names_resolve(module: str) -> None:
    mod = importlib.import_module(module)
    for name in getattr(mod, "__all__", []):
        assert hasattr(mod, name), f"{module}.__all__ names {name!r}, which it does not define"


def test_the_console_script_is_the_cli() -> None:
    # the command starts in geoplan.__main__, which handles Ctrl-C before importing geoplan.cli
    assert CONFIG["project"]["scripts"]["geoplan"] == "geoplan.__main__:console"


def test_beliefs_build_without_a_tiling_or_pgmpy() -> None:
    """The engines take their kernel windows from the kernels themselves: building a belief on
    either engine neither tiles the model (knowledge.compiler) nor imports pgmpy."""
    import subprocess
    import sys

    code = ("import sys, knowledge\n"
            "from knowledge.inference import new_belief\n"
            "new_belief(knowledge.load('mars'), 5, 6, engine='tree')\n"
            "new_belief(knowledge.load('mars'), 5, 6, engine='cluster')\n"
            "print(sorted(m for m in ('pgmpy', 'knowledge.compiler') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"

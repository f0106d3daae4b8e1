"""No module of the project over 400 lines without a written reason in its docstring.

The reason is a sentence of the module docstring that starts with "Why" and names the 400
lines ("over 400 lines", "stays one long ... function (this module is over 400 lines ...)").
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 400


def _modules() -> list[Path]:
    return sorted(p for pkg in ("knowledge", "geoplan", "domains") for p in (ROOT / pkg).rglob("*.py"))


def _reason(path: Path) -> bool:
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    return "Why" in doc and "400 lines" in doc


def test_the_check_sees_a_missing_reason(tmp_path: Path) -> None:
    long = tmp_path / "long.py"
    long.write_text('"""A module."""\n' + "x = 1\n" * (LIMIT + 1), encoding="utf-8")
    assert not _reason(long)
    long.write_text('"""A module.\n\nWhy one module over 400 lines: it is one function."""\n', encoding="utf-8")
    assert _reason(long)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_long_modules_say_why(path: Path) -> None:
    lines = len(path.read_text(encoding="utf-8").splitlines())
    if lines > LIMIT:
        assert _reason(path), f"{path.relative_to(ROOT)} has {lines} lines and no 'Why ... 400 lines' in its docstring"

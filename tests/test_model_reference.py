"""The model reference: every "section N" cited in the code, tests and docs is a numbered
heading of docs/model.md, every link to model.md lands on a heading, and nothing in the
project points at a file outside the repository."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "docs" / "model.md"
SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".json"}
SKIP_DIRS = {".venv", ".git", "build", "dist", "__pycache__", ".mypy_cache", ".pytest_cache", "node_modules"}

# "section 8", "sections 1-6", "sections 8.1 and 11", "section 3, 4"
NUM = r"\d+(?:\.\d+)*"
SECTION_REF = re.compile(rf"\bsections?\s+({NUM}(?:\s*(?:-|–|,|and|&)\s*{NUM})*)", re.IGNORECASE)
HEADING = re.compile(rf"^#{{2,6}}\s+({NUM})\.?\s+(.*?)\s*$")
LINK_TO_MODEL = re.compile(r"model\.md#([A-Za-z0-9_-]+)")
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")


@lru_cache(maxsize=1)
def _files() -> tuple[Path, ...]:
    return tuple(_scan())


def project_files() -> list[Path]:
    return list(_files())


def _scan() -> list[Path]:
    out = []
    for p in ROOT.rglob("*"):
        if any(part in SKIP_DIRS or part.endswith(".egg-info") for part in p.relative_to(ROOT).parts):
            continue
        if p.is_file() and p.suffix in SUFFIXES:
            out.append(p)
    return sorted(out)


def headings(text: str) -> dict[str, str]:
    """Numbered headings of a markdown text: number -> GitHub anchor."""
    found: dict[str, str] = {}
    in_code = False
    for line in text.splitlines():
        if line.startswith("```"):
            in_code = not in_code
        m = None if in_code else HEADING.match(line)
        if m:
            number = m.group(1)
            assert number not in found, f"docs/model.md numbers section {number} twice"
            found[number] = anchor(line.lstrip("#").strip())
    return found


def anchor(title: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces -> '-'."""
    s = re.sub(r"[^\w\- ]", "", title.lower())
    return s.replace(" ", "-")


def numbers(group: str) -> list[str]:
    """The section numbers of one reference; a range a-b of whole sections is expanded."""
    parts = re.split(r"\s*(,|and|&)\s*", group)
    out: list[str] = []
    for part in parts:
        if part in {",", "and", "&"} or not part:
            continue
        rng = re.fullmatch(rf"({NUM})\s*[-–]\s*({NUM})", part)
        if rng and "." not in part:
            out += [str(n) for n in range(int(rng.group(1)), int(rng.group(2)) + 1)]
        elif rng:
            out += [rng.group(1), rng.group(2)]
        else:
            out.append(part)
    return out


def references(text: str) -> list[tuple[int, str]]:
    refs = []
    for m in SECTION_REF.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        refs += [(line, n) for n in numbers(m.group(1))]
    return refs


MODEL_HEADINGS = headings(MODEL.read_text(encoding="utf-8"))


def test_the_model_reference_has_the_numbered_sections_the_project_relies_on() -> None:
    titles = {n: a for n, a in MODEL_HEADINGS.items()}
    # the semantics the issue asks for: roles, plates, kernels, readings, updates, metrics,
    # footprints, planners
    joined = " ".join(titles.values())
    for word in ("roles", "plates", "kernels", "readings", "update", "metrics", "footprints", "planners"):
        assert word in joined, f"docs/model.md has no numbered section on {word}"
    top = sorted(int(n) for n in titles if "." not in n)
    assert top == list(range(1, len(top) + 1)), f"top-level sections are not numbered 1..N: {top}"
    # every subsection sits under an existing section
    for n in titles:
        if "." in n:
            assert n.rsplit(".", 1)[0] in titles, f"section {n} has no parent section"


def test_every_section_reference_resolves_to_a_heading_of_model_md() -> None:
    files = project_files()
    assert len(files) > 50
    total = 0
    bad = []
    for path in files:
        text = path.read_text(encoding="utf-8", errors="replace")
        for line, number in references(text):
            total += 1
            if number not in MODEL_HEADINGS:
                bad.append(f"{path.relative_to(ROOT)}:{line}: section {number}")
    assert total >= 25, f"only {total} section references found; the scan is broken"
    assert not bad, "references to sections docs/model.md does not have:\n" + "\n".join(bad)


def test_every_link_into_model_md_lands_on_a_heading() -> None:
    text = MODEL.read_text(encoding="utf-8")
    anchors = {anchor(line.lstrip("#").strip()) for line in text.splitlines() if line.startswith("#")}
    bad = []
    n = 0
    for path in project_files():
        for m in LINK_TO_MODEL.finditer(path.read_text(encoding="utf-8", errors="replace")):
            n += 1
            if m.group(1) not in anchors:
                bad.append(f"{path.relative_to(ROOT)}: model.md#{m.group(1)}")
    assert n >= 3
    assert not bad, "\n".join(bad)


def test_nothing_points_outside_the_repository() -> None:
    bad = []
    for path in project_files():
        if path == Path(__file__).resolve():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        rel = path.relative_to(ROOT)
        for design_note in ("MODEL.md", "STYLE.md"):
            if design_note in text:
                bad.append(f"{rel}: cites {design_note}, which the repository does not hold")
        for forbidden in ("/work/", "shared/design", "shared/paper"):
            if forbidden in text:
                bad.append(f"{rel}: mentions {forbidden!r}")
        if path.suffix == ".md":
            for m in MD_LINK.finditer(text):
                target = m.group(1).split("#", 1)[0]
                if not target or re.match(r"[a-z]+:", target):
                    continue  # an anchor of the same page, or a URL
                resolved = (path.parent / target).resolve()
                if not resolved.is_relative_to(ROOT):
                    bad.append(f"{rel}: links {target!r}, outside the repository")
                elif not resolved.exists():
                    bad.append(f"{rel}: links {target!r}, which does not exist")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("text, expected", [
    ("see docs/model.md section 8.3.", ["8.3"]),
    ("docs/model.md sections 1-3 and 11", ["1", "2", "3", "11"]),
    ("(model.md sections 8.1 and 11)", ["8.1", "11"]),
    ("the paper's Section V", []),
])
def test_the_reference_scanner_reads_the_forms_the_project_uses(text: str, expected: list[str]) -> None:
    assert [n for _, n in references(text)] == expected


def test_a_reference_to_a_missing_section_is_caught() -> None:
    assert "99" not in MODEL_HEADINGS
    missing = "docs/model.md sec" + "tion 99"  # split so that the scan of this file passes
    assert [n for _, n in references(missing)] == ["99"]

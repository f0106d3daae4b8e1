"""``geoplan query`` against brute-force enumeration of the same tiling, and its error messages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from geoplan.cli import main
from oracle import (Template, Tiling, enumerate_tiling, read_template, template_copy, template_name,
                    template_tiling)

TOL = 1e-9


@pytest.fixture(scope="module")
def mars(mars_text: str) -> Template:
    return read_template(mars_text)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of the command line (argparse errors exit via SystemExit)."""
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return status, out, err


def _query(pack: Path, evidence: dict[str, str], targets: list[str], capsys: pytest.CaptureFixture[str],
           extra: tuple[str, ...] = ()) -> dict[str, dict[str, float]]:
    argv = ["query", str(pack), *extra, "--json"]
    for node, state in evidence.items():
        argv += ["--evidence", f"{node}={state}"]
    for t in targets:
        argv += ["--target", t]
    status, out, err = _run(argv, capsys)
    assert status == 0, err
    return json.loads(out)


def _assert_close(got: dict[str, dict[str, float]], expected: dict[str, dict[str, float]]) -> None:
    assert list(got) == list(expected)
    for node, dist in expected.items():
        assert list(got[node]) == list(dist), node  # states in the order of the file
        for state, p in dist.items():
            assert got[node][state] == pytest.approx(p, abs=TOL), (node, state)


ROCK_00 = {("rock", (0, 0)): 1}
CASES: dict[str, tuple[tuple[int, int], dict[tuple[str, tuple[int, int]], int],
                       dict[tuple[str, tuple[int, int], int | None], int], dict[str, str], list[str]]] = {
    "one reading": (
        (2, 2), ROCK_00, {},
        {"Z_colour[0,0,#0]": "light"},
        ["L[1,1]", "L[0,0]", "R[0,0,#0]"]),
    "a repeated reading": (
        (2, 2), ROCK_00, {("Z_colour", (0, 0), 0): 2},
        {"Z_colour[0,0,#0]": "light", "Z_colour[0,0,#0]@1": "grey"},
        ["L[1,1]", "F_colour[0,0,#0]"]),
    "rock features and UV": (
        (2, 2), ROCK_00, {},
        {"Z_colour[0,0,#0]": "light", "Z_size[0,0,#0]": "large", "U[0,1]": "high"},
        ["L[1,1]", "L[0,1]", "B[1,0]"]),
    "a 1x2 grid, rock on the right": (
        (1, 2), {("rock", (0, 1)): 1}, {("Z_circularity", (0, 1), 0): 2},
        {"Z_circularity[0,1,#0]": "rounded", "Z_circularity[0,1,#0]@1": "rounded", "U[0,0]": "low"},
        ["L[0,0]", "L[0,1]", "R[0,1,#0]", "B[0,0]"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_tiled_query_equals_enumeration(case: str, mars: Template, mars_pack: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    grid, instances, readings, evidence, targets = CASES[case]
    got = _query(mars_pack, evidence, targets, capsys, ("--grid", f"{grid[0]}x{grid[1]}"))
    expected = enumerate_tiling(mars, Tiling(*grid, instances, readings), evidence, targets)
    _assert_close(got, expected.marginals)


def test_repeated_reading_changes_the_posterior(mars_pack: Path, capsys: pytest.CaptureFixture[str]) -> None:
    once = _query(mars_pack, {"Z_colour[0,0,#0]": "light"}, ["L[0,0]"], capsys, ("--grid", "1x2"))
    twice = _query(mars_pack, {"Z_colour[0,0,#0]": "light", "Z_colour[0,0,#0]@1": "light"}, ["L[0,0]"],
                   capsys, ("--grid", "1x2"))
    # a second light reading is more evidence of sedimentary rock, so of a riverbed
    assert twice["L[0,0]"]["riverbed"] > once["L[0,0]"]["riverbed"] + 1e-3


def test_instances_option_adds_unobserved_rocks(mars: Template, mars_pack: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    evidence = {"Z_colour[0,1,#1]": "dark"}
    targets = ["L[0,1]", "R[0,0,#0]", "R[0,1,#0]"]
    got = _query(mars_pack, evidence, targets, capsys, ("--grid", "1x2", "--instances", "2"))
    tiling = Tiling(1, 2, {("rock", (0, 0)): 2, ("rock", (0, 1)): 2})
    _assert_close(got, enumerate_tiling(mars, tiling, evidence, targets).marginals)


@pytest.mark.parametrize("evidence, targets", [
    ({"Z_colour": "light"}, ["L"]),
    ({"Z_colour": "light", "Z_size": "small", "U": "medium"}, ["L", "R", "B"]),
    ({}, ["L", "F_size"]),
])
def test_template_query_equals_enumeration(evidence: dict[str, str], targets: list[str], mars: Template,
                                           mars_pack: Path, capsys: pytest.CaptureFixture[str]) -> None:
    got = _query(mars_pack, evidence, targets, capsys)
    expected = enumerate_tiling(mars, template_tiling(mars),
                                {template_copy(mars, n): s for n, s in evidence.items()},
                                [template_copy(mars, t) for t in targets])
    _assert_close(got, {template_name(n): d for n, d in expected.marginals.items()})


def test_text_output_lists_each_state(mars: Template, mars_pack: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = _run(["query", str(mars_pack), "-e", "U=high", "-t", "L"], capsys)
    assert status == 0, err
    lines = out.splitlines()
    assert lines[0] == "L"
    expected = enumerate_tiling(mars, template_tiling(mars), {"U[0,0]": "high"}, ["L[0,0]"]).marginals["L[0,0]"]
    assert [ln.split()[0] for ln in lines[1:]] == list(expected)
    for ln in lines[1:]:
        state, p = ln.split()
        assert float(p) == pytest.approx(expected[state], abs=1e-6)


@pytest.mark.parametrize("args, message", [
    (["--grid", "2x2", "-e", "Z_color[0,0,#0]=light", "-t", "L[1,1]"],
     ["unknown node 'Z_color'", "did you mean 'Z_colour'"]),
    (["--grid", "2x2", "-e", "Z_colour[0,0,#0]=purple", "-t", "L[1,1]"],
     ["no state 'purple'", "dark, grey, light"]),
    (["--grid", "2x2", "-e", "U[0,0]=hihg", "-t", "L[1,1]"], ["no state 'hihg'", "did you mean 'high'"]),
    (["--grid", "2x2", "-e", "L[1,1]=desert", "-t", "L[1,1]"], ["'L[1,1]' is both a target and evidence"]),
    (["-e", "L=desert", "-t", "L"], ["'L' is both a target and evidence"]),
    (["-t", "Lx"], ["unknown node 'Lx'"]),
    (["--grid", "2x2", "-t", "L[2,0]"], ["outside the 2x2 grid"]),
    (["--grid", "2x2", "-t", "R[0,0]"], ["name the instance", "R[0,0,#0]"]),
    (["--grid", "0x2", "-t", "L[0,0]"], ["0x2", "at least 1x1"]),
    (["--grid", "two", "-t", "L[0,0]"], ["'two' is not a grid size"]),
])
def test_query_errors_are_one_clear_line(args: list[str], message: list[str], mars_pack: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = _run(["query", str(mars_pack), *args], capsys)
    assert status != 0
    assert out == ""
    assert "Traceback" not in err
    error_lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(error_lines) == 1, err
    for part in message:
        assert part in error_lines[0], err

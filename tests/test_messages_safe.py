"""Bounded resources and exact messages: hostile YAML, numbers not in decimal, the cases of
"small lies and leaks", state names kept exactly, huge queries refused before anything is built."""

from __future__ import annotations

import json
import resource
import time
import warnings
from pathlib import Path

import pytest

import knowledge
from geoplan.cli import main
from geoplan.query import QueryError, run_query
from knowledge import _yaml
from knowledge.errors import KnowledgeError
from knowledge.interchange import read_network

HEAD = 'geoplan: 1\ndomain: {name: n, version: "1"}\nvariables:\n'


def _errors(text: str) -> list[str]:
    with pytest.raises(KnowledgeError) as info:
        knowledge.loads(text)
    return [str(d) for d in info.value.diagnostics]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


# -- bounded -----------------------------------------------------------------------------------------
def _alias_bomb(depth: int = 9) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, depth)]
    return "\n".join(lines) + f"\n{HEAD}  L: {{role: target, states: [p, q], parents: *a{depth - 1}}}\n"


def test_alias_bomb_is_refused_quickly_with_little_memory() -> None:
    before, start = _rss_mb(), time.perf_counter()
    errors = _errors(_alias_bomb())
    assert time.perf_counter() - start < 10  # a billion values would take hours
    assert _rss_mb() - before < 200
    assert len(errors) == 1
    assert "expand to more than 1,000,000 values" in errors[0] and "hint:" in errors[0]
    assert errors[0].startswith("<string>:")


def test_aliases_within_the_bound_are_fine() -> None:
    assert _yaml.parse_yaml("a: &x [1, 2]\nb: [*x, *x, *x]\n").plain()["b"] == [[1, 2]] * 3
    assert _yaml.parse_yaml("a: &x [1, *x]\n").plain()["a"][0] == 1  # a self-reference counts once


def test_huge_document_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_yaml, "MAX_TEXT_CHARS", 1000)
    errors = _errors(HEAD + "  L: {role: target, states: [a, b], prior: [0.5, 0.5]}\n" + "# pad\n" * 400)
    assert "more than the 1,000 a knowledge file may hold" in errors[0]


# -- numbers decimal only ----------------------------------------------------------------------------
@pytest.mark.parametrize("written", ["0x1", "0o1", "0b1", "1:00", ".inf", "-.inf", ".nan", "0x0"])
def test_numbers_not_in_decimal_are_errors_naming_the_key(written: str) -> None:
    errors = _errors(HEAD + f"  L: {{role: target, states: [a, b], prior: {{a: {written}, b: 0}}}}\n")
    assert len(errors) == 1
    assert f"P(L=a) of L must be a number, found a number not written in decimal ('{written}')" in errors[0]
    assert errors[0].startswith("<string>:4:")
    assert "decimal only" in errors[0]


def test_decimal_forms_are_numbers_and_odd_names_are_states() -> None:
    model = knowledge.loads(HEAD + "  L: {role: target, states: [0x10, '1:00', 010], prior: [.25, -.0e0, 0.75]}\n"
                                   "  M: {states: [a, b], parents: [L], kernel: {parent: L, type: gaussian, "
                                   "sigma: 1e0, radius: 010},\n"
                                   "      cpt: [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]}\n")
    assert model.variables["L"].states == ("0x10", "1:00", "010")
    assert list(model.variables["L"].table) == [0.25, 0.0, 0.75]
    kernel = model.variables["M"].kernel
    assert kernel is not None and kernel.radius == 10  # '010' is ten, not YAML 1.1's octal eight


# -- small lies and leaks ------------------------------------------------------------------------------
def test_kernel_on_the_variable_itself() -> None:
    errors = _errors(HEAD + "  L: {role: target, states: [a, b], prior: [0.5, 0.5], "
                            "kernel: {parent: L, type: gaussian, sigma: 1, radius: 1}}\n")
    assert len(errors) == 1
    assert "the kernel of 'L' is on 'L' itself" in errors[0]
    assert "add 'L' to the parents of 'L'" not in errors[0]
    assert "put the kernel on a child of 'L'" in errors[0]


def test_a_name_ending_in_count_cannot_shadow_a_density_count() -> None:
    errors = _errors(HEAD + "  L: {role: target, states: [a, b], prior: [0.5, 0.5]}\n"
                            "  rock.count: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}}\n")
    assert errors[0].startswith("<string>:5:3: error: variable name 'rock.count' ends in '.count'")
    assert "rock_count" in errors[0]


def test_every_invalid_state_name_is_reported() -> None:
    errors = _errors(HEAD + '  L: {role: target, states: [" a", ok, "b ", "c\\td"], prior: [0.25, 0.25, 0.25, 0.25]}\n')
    assert [e.split(": error: ")[1].splitlines()[0] for e in errors] == [
        "state ' a' of 'L' is not a valid state name",
        "state 'b ' of 'L' is not a valid state name",
        "state 'c\td' of 'L' is not a valid state name",
    ]


@pytest.mark.parametrize("state", [">=7.5", "[0,5)", "a,b", "x=y", "#1", "a@b", "{odd}"])
def test_any_quotable_state_name_is_accepted_and_queried(state: str, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "k.yaml"
    path.write_text(HEAD + f"  L: {{role: target, states: [low, {json.dumps(state)}], prior: [0.5, 0.5]}}\n"
                           f"  M: {{states: [{json.dumps(state)}, n], parents: [L], cpt: [[0.9, 0.1], [0.2, 0.8]]}}\n",
                    encoding="utf-8")
    assert main(["query", str(path), "-e", f"M={state}", "-t", "L", "--json"]) == 0  # split on the first '='
    result = json.loads(capsys.readouterr().out)
    assert list(result["L"]) == ["low", state]
    assert result["L"]["low"] == pytest.approx(0.45 / 0.55)


def test_tiny_sigma_is_refused_by_the_validator() -> None:
    errors = _errors(HEAD + "  L: {role: target, states: [a, b], prior: [0.5, 0.5]}\n"
                            "  M: {states: [a, b], parents: [L], cpt: {a: [0.9, 0.1], b: [0.2, 0.8]}, "
                            "kernel: {parent: L, type: gaussian, sigma: 1e-200, radius: 1}}\n")
    assert len(errors) == 1 and "kernel sigma of 'M' is 1e-200, below the smallest spread" in errors[0]
    assert "radius: 0" in errors[0]


def test_corrupt_bif_gets_its_line(tmp_path: Path) -> None:
    path = tmp_path / "cut.bif"
    path.write_text("network x {\n}\nvariable A {\n  type discrete [ 2 ] { a, b }\n", encoding="utf-8")
    with pytest.raises(KnowledgeError) as info:
        read_network(path)
    message = str(info.value)
    assert message.startswith(f"{path}:3:12: error: this block is not closed")
    assert "NoneType" not in message and "\n" not in message


def test_bif_table_of_the_wrong_size(tmp_path: Path) -> None:
    path = tmp_path / "t.bif"
    path.write_text("network x {\n}\nvariable A {\n  type discrete [ 2 ] { a, b };\n}\n"
                    "probability ( A ) {\n  table 0.5 ;\n}\n", encoding="utf-8")
    with pytest.raises(KnowledgeError, match=r"t.bif:6:1: error: the table of 'A' holds 1 number\(s\), expected 2"):
        read_network(path)


def test_grid_without_cells_has_no_empty_location() -> None:
    model = knowledge.loads(HEAD + "  L: {role: target, states: [a, b], prior: [0.5, 0.5]}\n")
    with pytest.raises(KnowledgeError) as info:
        model.tile(0, 3)
    assert str(info.value) == "error: a grid needs at least 1 x 1 cells, got 0 x 3"


def test_impossible_evidence_leaks_no_runtime_warning(tmp_path: Path) -> None:
    path = tmp_path / "z.yaml"
    path.write_text(HEAD + "  L: {role: target, states: [a, b], prior: [1, 0]}\n"
                           "  M: {states: [a, b], parents: [L], cpt: {a: [1, 0], b: [0.5, 0.5]}}\n", encoding="utf-8")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(QueryError, match="probability zero"):
            run_query(path, {"M": "b"}, ["L"])
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]


def test_uai_export_says_it_has_no_state_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "mars", "--format", "uai", "-o", str(tmp_path / "m.uai")]) == 0
    assert "UAI holds no state names" in capsys.readouterr().err


# -- huge queries refused before building ---------------------------------------------------------------
@pytest.mark.parametrize("engine", ["exact", "online"])
def test_a_2000_by_2000_query_is_refused_quickly(engine: str) -> None:
    model = knowledge.load(Path(__file__).resolve().parent.parent / "domains" / "mars")
    before, start = _rss_mb(), time.perf_counter()
    with pytest.raises(knowledge.GeoplanError) as info:
        run_query(model, {}, ["L[0,0]"], grid=(2000, 2000), engine=engine)
    assert time.perf_counter() - start < 10
    assert _rss_mb() - before < 200
    message = str(info.value)
    assert "2000 x 2000" in message and ("GB" in message or "TB" in message)
    assert "smaller grid" in message


def test_expansion_size_is_exact() -> None:
    model = knowledge.load(Path(__file__).resolve().parent.parent / "domains" / "mars")
    for rows, cols in [(1, 1), (2, 3), (5, 4)]:
        tiled = model.tile(rows, cols)
        tiled.add_instance("rock", (0, 0))
        tiled.add_instance("rock", (rows - 1, cols - 1))
        net = tiled.to_pgmpy()
        assert tiled.expansion_size() == (len(net.nodes()), sum(c.values.size for c in net.get_cpds()))

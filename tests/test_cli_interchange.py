"""``geoplan import``, ``geoplan export`` and ``geoplan query`` on network files."""

from __future__ import annotations

import gzip
import importlib.resources
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from pgmpy.inference import VariableElimination
from pgmpy.readwrite import BIFReader

import knowledge
from geoplan.cli import main

if TYPE_CHECKING:  # pragma: no cover
    from pgmpy.models import DiscreteBayesianNetwork

EXAMPLES = Path(str(importlib.resources.files("pgmpy") / "utils" / "example_models"))
MARS = Path(__file__).resolve().parents[1] / "domains" / "mars"


def pgmpy_original(name: str) -> "DiscreteBayesianNetwork":
    text = gzip.decompress((EXAMPLES / f"{name}.bif.gz").read_bytes()).decode("utf-8")
    return BIFReader(string=text).get_model()


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


def assert_one_clear_line(err: str, *words: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], lines[0]


def test_import_then_validate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "asia.yaml"
    status, out, err = run(["import", str(EXAMPLES / "asia.bif.gz"), "-o", str(out_file)], capsys)
    assert status == 0, err
    assert "8 variables" in out
    status, out, err = run(["validate", str(out_file)], capsys)
    assert status == 0, err
    assert "valid" in out
    model = knowledge.load(out_file)
    assert model.domain.name == "asia"
    reference = pgmpy_original("asia")
    for name in reference.nodes():
        cpd = reference.get_cpds(name)
        v = model.variables[name]
        assert list(v.parents) == list(cpd.variables[1:])
        np.testing.assert_array_equal(v.table.reshape(v.card, -1), cpd.get_values())


def test_export_mars_as_bif(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "m.bif"
    status, out, err = run(["export", "mars", "--format", "bif", "-o", str(out_file)], capsys)
    assert status == 0, err
    back = BIFReader(string=out_file.read_text()).get_model()
    expected = knowledge.load(MARS).template_network()
    assert sorted(back.nodes()) == sorted(expected.nodes())
    assert sorted(back.edges()) == sorted(expected.edges())
    for n in expected.nodes():
        e, b = expected.get_cpds(n), back.get_cpds(n)
        assert b.variables == e.variables
        assert b.state_names == e.state_names
        np.testing.assert_array_equal(b.values, e.values)


def test_export_tiled_and_import_again(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "m.xmlbif"
    status, _, err = run(["export", "mars", "--format", "xmlbif", "--grid", "2x3", "-o", str(out_file)], capsys)
    assert status == 0, err
    status, out, err = run(["import", str(out_file), "-o", str(tmp_path / "k.yaml")], capsys)
    assert status == 0, err
    model = knowledge.load(tmp_path / "k.yaml")
    tiled = knowledge.load(MARS).tile(2, 3).to_pgmpy()
    assert len(model.variables) == len(tiled.nodes())
    assert "L__r1_c2" in model.variables


BAD_INPUTS = {
    "missing file": (["import", "{tmp}/nothing.bif", "-o", "{tmp}/k.yaml"], "no such file"),
    "garbage bif": (["import", "{tmp}/garbage.bif", "-o", "{tmp}/k.yaml"], "garbage.bif"),
    "unknown suffix": (["import", "{tmp}/model.dot", "-o", "{tmp}/k.yaml"], "unknown network format"),
    "query garbage": (["query", "{tmp}/garbage.bif", "--target", "a"], "garbage.bif"),
    "export to a missing folder": (["export", "mars", "-f", "bif", "-o", "{tmp}/no/such/dir/m.bif"],
                                   "cannot write"),
    "net cannot hold the name": (["export", "{tmp}/dotted.bif", "-f", "net", "-o", "{tmp}/d.net"],
                                 "Hugin NET"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_inputs_exit_1_with_one_line(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "garbage.bif").write_text("variable {{{ ] nonsense\n")
    (tmp_path / "model.dot").write_text("digraph { a -> b }\n")
    (tmp_path / "dotted.bif").write_text(
        "network x {\n}\nvariable a.b {\n  type discrete [ 2 ] { yes, no };\n}\n"
        "probability ( a.b ) {\n  table 0.5, 0.5;\n}\n")
    argv, words = BAD_INPUTS[case]
    status, out, err = run([a.format(tmp=tmp_path) for a in argv], capsys)
    assert status == 1
    assert_one_clear_line(err, words)


def test_unknown_export_format_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # --format has fixed choices: argparse reports the usage and exits with 2
    with pytest.raises(SystemExit) as info:
        main(["export", "mars", "--format", "dot", "-o", str(tmp_path / "m.dot")])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'dot'" in err and "Traceback" not in err
    assert not (tmp_path / "m.dot").exists()


def _console_script() -> list[str]:
    found = shutil.which("geoplan") or (str(Path(sys.executable).parent / "geoplan"))
    return [found] if Path(found).exists() else [sys.executable, "-m", "geoplan.cli"]


def test_installed_console_script(tmp_path: Path) -> None:
    (tmp_path / "garbage.bif").write_text("variable {{{ ] nonsense\n")
    proc = subprocess.run([*_console_script(), "import", str(tmp_path / "garbage.bif"), "-o",
                           str(tmp_path / "k.yaml")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert_one_clear_line(proc.stderr, "garbage.bif")
    assert not (tmp_path / "k.yaml").exists()


def _evidence_sets(net: "DiscreteBayesianNetwork", rng: np.random.Generator,
                   n: int) -> list[tuple[dict[str, str], list[str]]]:
    """``n`` (evidence, targets) pairs with evidence of non-zero probability."""
    nodes = sorted(net.nodes())
    ve = VariableElimination(net)
    out: list[tuple[dict[str, str], list[str]]] = []
    while len(out) < n:
        chosen = rng.choice(len(nodes), size=int(rng.integers(1, 5)) + 2, replace=False)
        names = [nodes[i] for i in chosen]
        evidence: dict[str, str] = {}
        for v in names[:-2]:
            states = net.get_cpds(v).state_names[v]
            evidence[v] = str(states[int(rng.integers(len(states)))])
        targets = names[-2:]
        p = ve.query(list(evidence), show_progress=False, joint=True)
        if p.get_value(**evidence) > 1e-9:
            out.append((evidence, targets))
    return out


def test_query_on_imported_alarm_equals_variable_elimination(capsys: pytest.CaptureFixture[str]) -> None:
    net = pgmpy_original("alarm")
    ve = VariableElimination(net)
    path = str(EXAMPLES / "alarm.bif.gz")
    for evidence, targets in _evidence_sets(net, np.random.default_rng(2017), 5):
        argv = ["query", path, "--json"]
        for var, state in evidence.items():
            argv += ["--evidence", f"{var}={state}"]
        for t in targets:
            argv += ["--target", t]
        status, out, err = run(argv, capsys)
        assert status == 0, err
        got = json.loads(out)
        assert list(got) == targets
        for t in targets:
            want = ve.query([t], evidence=evidence, show_progress=False)
            expected = {str(s): float(p) for s, p in zip(want.state_names[t], want.values)}
            assert got[t].keys() == expected.keys()
            for s, p in expected.items():
                assert got[t][s] == pytest.approx(p, abs=1e-9), (evidence, t, s)

"""Interchange: import bnlearn networks, write them in every format, read them back.

The reference is always pgmpy's own reading of the file shipped in pgmpy's wheel
(``pgmpy/utils/example_models/*.bif.gz``); exported files are read back with pgmpy's readers
(BIF, XMLBIF) or with :func:`read_network` where pgmpy's reader is unusable (UAI) or
quadratic (NET, cross-checked against pgmpy's NETReader on the small networks).
Large networks run under ``-m slow``.
"""

from __future__ import annotations

import gzip
import json
import importlib.resources
import logging
import re
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from pgmpy.factors.discrete import TabularCPD
from pgmpy.models import DiscreteBayesianNetwork
from pgmpy.readwrite import BIFReader, NETReader, UAIReader, XMLBIFReader

import knowledge
from knowledge import KnowledgeError, node_name
from knowledge.interchange import (
    FORMATS, KEYED_MAX_ROWS, NETWORK_SUFFIXES, export_network, from_pgmpy, import_network,
    portable_name, read_network, safe_name, safe_state, tiled_name, to_pgmpy_template, to_yaml,
    uai_variable_order,
)

EXAMPLES = Path(str(importlib.resources.files("pgmpy") / "utils" / "example_models"))
MARS = Path(__file__).resolve().parents[1] / "domains" / "mars"

#: Networks of the default run (each well under 5 s for import, 4 exports and the YAML trip).
FAST = ["asia", "cancer", "earthquake", "survey", "sachs", "child", "insurance", "alarm",
        "win95pts", "hailfinder", "hepar2", "water"]
#: Networks run with ``-m slow``.
SLOW = ["andes", "pigs", "link", "munin1", "pathfinder", "barley", "mildew", "diabetes",
        "munin", "munin2", "munin3", "munin4"]
ALL = [*FAST, *[pytest.param(n, marks=pytest.mark.slow) for n in SLOW]]


def test_every_shipped_network_is_listed() -> None:
    shipped = {p.name[: -len(".bif.gz")] for p in EXAMPLES.glob("*.bif.gz")}
    assert shipped == set(FAST) | set(SLOW)


# -- helpers -----------------------------------------------------------------------------
@lru_cache(maxsize=None)
def original(name: str) -> DiscreteBayesianNetwork:
    """pgmpy's own reading of a shipped network: the reference."""
    text = gzip.decompress((EXAMPLES / f"{name}.bif.gz").read_bytes()).decode("utf-8")
    return BIFReader(string=text).get_model()


@lru_cache(maxsize=None)
def imported(name: str) -> knowledge.KnowledgeModel:
    return import_network(EXAMPLES / f"{name}.bif.gz")


def pgmpy_read(path: Path, fmt: str) -> DiscreteBayesianNetwork:
    """Read an exported file back with pgmpy's readers.

    XMLBIF with pgmpy's XMLBIFReader; BIF and NET with read_network, that is pgmpy's
    BIFReader (grammar built once) and NETReader (states found in one pass), checked against
    the plain pgmpy readers in test_plain_pgmpy_readers_see_the_same_file; UAI with
    read_network (pgmpy's UAIReader misplaces parents), checked against its parse there too.
    """
    if fmt == "xmlbif":
        return XMLBIFReader(string=path.read_text(encoding="utf-8")).get_model()
    return read_network(path)


def assert_same_network(expected: DiscreteBayesianNetwork, actual: DiscreteBayesianNetwork,
                        node_of: Callable[[str], str], state_of: Callable[[str, str, int], str],
                        atol: float = 1e-9) -> None:
    """Same nodes, edges, states (in order) and CPTs, aligned by variable and state names.

    ``node_of(n)`` names node ``n`` of ``expected`` in ``actual``; ``state_of(n, s, i)``
    names its state ``s`` (at position ``i``).
    """
    assert sorted(actual.nodes()) == sorted(node_of(n) for n in expected.nodes())
    assert sorted(actual.edges()) == sorted((node_of(u), node_of(v)) for u, v in expected.edges())
    for n in expected.nodes():
        e, a = expected.get_cpds(n), actual.get_cpds(node_of(n))
        want_own = [state_of(n, str(s), i) for i, s in enumerate(e.state_names[n])]
        assert [str(s) for s in a.state_names[node_of(n)]] == want_own, n
        names = [node_of(v) for v in e.variables]
        assert sorted(a.variables[1:]) == sorted(names[1:]), n
        values = np.transpose(a.values, [list(a.variables).index(v) for v in names])
        for axis, (ev, av) in enumerate(zip(e.variables, names)):
            want = [state_of(ev, str(s), i) for i, s in enumerate(e.state_names[ev])]
            have = [str(s) for s in a.state_names[av]]
            assert sorted(have) == sorted(want), (n, ev)
            values = np.take(values, [have.index(s) for s in want], axis=axis)
        np.testing.assert_allclose(values, e.values, rtol=0, atol=atol, err_msg=n)


def knowledge_state(node: str, state: str, index: int) -> str:
    return safe_state(state)


def uai_state(node: str, state: str, index: int) -> str:
    return f"s{index}"


def uai_names(net: DiscreteBayesianNetwork, rename: Callable[[str], str] = safe_name) -> Callable[[str], str]:
    renamed = {rename(n): n for n in net.nodes()}
    cards = {rename(n): net.get_cpds(n).variable_card for n in net.nodes()}
    order = {renamed[r]: f"var_{i}" for i, r in enumerate(uai_variable_order(_shape_only(cards)))}
    return order.__getitem__


def _shape_only(cards: dict[str, int]) -> DiscreteBayesianNetwork:
    """A network with the given nodes and cardinalities (for the UAI variable order)."""
    net = DiscreteBayesianNetwork()
    net.add_nodes_from(cards)
    net.add_cpds(*[TabularCPD(n, k, np.full((k, 1), 1.0 / k)) for n, k in cards.items()])
    return net


def assert_same_model(a: knowledge.KnowledgeModel, b: knowledge.KnowledgeModel) -> None:
    """Field by field, tables exactly."""
    assert a.domain == b.domain
    assert list(a.variables) == list(b.variables)
    for name, va in a.variables.items():
        vb = b.variables[name]
        for f in ("name", "states", "parents", "role", "plate", "description", "state_descriptions",
                  "kernel", "sensor"):
            assert getattr(va, f) == getattr(vb, f), (name, f)
        assert va.table.shape == vb.table.shape, name
        assert np.array_equal(va.table, vb.table), name
    assert list(a.plates) == list(b.plates)
    for name, pa in a.plates.items():
        pb = b.plates[name]
        assert (pa.name, pa.description, pa.inside) == (pb.name, pb.description, pb.inside)
        assert (pa.density is None) == (pb.density is None)
        if pa.density is not None:
            assert pb.density is not None
            assert pa.density.given == pb.density.given
            assert np.array_equal(pa.density.probability, pb.density.probability)
    assert a.sensors == b.sensors


# -- bnlearn networks --------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
def test_import_matches_pgmpy(name: str) -> None:
    model = imported(name)
    assert model.domain.name == name
    assert all(v.role == "latent" and v.plate == knowledge.CELL for v in model.variables.values())
    assert model.targets == []
    assert_same_network(original(name), model.template_network(), safe_name, knowledge_state)


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("name", ALL)
def test_export_round_trip(name: str, fmt: str, tmp_path: Path) -> None:
    path = tmp_path / f"{name}.{fmt}"
    export_network(imported(name), path, fmt)
    back = pgmpy_read(path, fmt)
    if fmt == "uai":
        assert_same_network(original(name), back, uai_names(original(name)), uai_state)
    else:
        assert_same_network(original(name), back, safe_name, knowledge_state)


@pytest.mark.parametrize("name", ALL)
def test_yaml_round_trip(name: str) -> None:
    model = imported(name)
    back = knowledge.loads(to_yaml(model))
    assert_same_model(model, back)
    assert_same_network(original(name), back.template_network(), safe_name, knowledge_state, atol=1e-12)


@pytest.mark.parametrize("name", ["asia", "child"])
def test_plain_pgmpy_readers_see_the_same_file(name: str, tmp_path: Path) -> None:
    """Cross-check read_network against pgmpy's own BIF, NET and UAI parsers."""
    model = imported(name)
    for fmt, reader in (("bif", BIFReader), ("net", NETReader)):
        export_network(model, tmp_path / f"x.{fmt}", fmt)
        theirs = reader(string=(tmp_path / f"x.{fmt}").read_text()).get_model()
        assert_same_network(theirs, read_network(tmp_path / f"x.{fmt}"), str, lambda n, s, i: s, atol=0.0)

    export_network(model, tmp_path / "x.uai", "uai")
    text = (tmp_path / "x.uai").read_text()
    assert "e" not in text.split("\n", 1)[1]  # no exponent notation: pgmpy's grammar lacks it
    raw = UAIReader(string=text)
    ours = read_network(tmp_path / "x.uai")
    assert {v: int(k) for v, k in raw.domain.items()} == {n: ours.get_cpds(n).variable_card for n in ours}
    assert raw.edges == set(ours.edges())
    for child, values in raw.tables:
        cpd = ours.get_cpds(child)
        # the file lists the child fastest: the transposed (configuration, child) table
        rows = np.moveaxis(cpd.values, 0, -1).ravel()
        assert np.array_equal(np.array(values, dtype=float), rows), child


def test_child_state_with_comparison_is_kept_exactly(tmp_path: Path) -> None:
    v = imported("child").variables["CO2Report"]
    assert ">=7.5" in [str(s) for s in original("child").get_cpds("CO2Report").state_names["CO2Report"]]
    assert v.states == ("<7.5", ">=7.5")
    assert v.state_descriptions == {}
    model = knowledge.loads(to_yaml(imported("child")))
    for fmt in ("bif", "xmlbif"):
        export_network(model, tmp_path / f"child.{fmt}", fmt)
        back = read_network(tmp_path / f"child.{fmt}")
        assert [str(s) for s in back.get_cpds("CO2Report").state_names["CO2Report"]] == ["<7.5", ">=7.5"]


# -- the Mars pack -----------------------------------------------------------------------
def test_mars_yaml_round_trip_is_identical() -> None:
    model = knowledge.load(MARS)
    text = to_yaml(model)
    back = knowledge.loads(text)
    assert_same_model(model, back)
    assert to_yaml(back) == text
    kernels = [v.kernel for v in model.variables.values() if v.kernel is not None]
    assert kernels and text.count("    kernel: {parent: ") == len(kernels)
    assert text.count("        measures: ") == sum(len(s.readings) for s in model.sensors.values())


@pytest.mark.parametrize("fmt", FORMATS)
def test_mars_template_export(fmt: str, tmp_path: Path) -> None:
    model = knowledge.load(MARS)
    export_network(model, tmp_path / f"m.{fmt}", fmt)
    back = pgmpy_read(tmp_path / f"m.{fmt}", fmt)
    expected = to_pgmpy_template(model)
    if fmt == "uai":
        assert_same_network(expected, back, uai_names(expected, str), uai_state, atol=1e-15)
    else:
        assert_same_network(expected, back, str, lambda n, s, i: s, atol=1e-15)


@pytest.mark.parametrize("fmt", FORMATS)
def test_mars_tiled_export_uses_portable_names(fmt: str, tmp_path: Path) -> None:
    model = knowledge.load(MARS)
    export_network(model, tmp_path / f"m.{fmt}", fmt, grid=(2, 2))
    back = pgmpy_read(tmp_path / f"m.{fmt}", fmt)
    expected = model.tile(2, 2).to_pgmpy()
    if fmt == "uai":
        assert_same_network(expected, back, uai_names(expected, portable_name), uai_state, atol=1e-15)
    else:
        assert_same_network(expected, back, portable_name, lambda n, s, i: s, atol=1e-15)
        assert {tiled_name(n) for n in back.nodes()} == set(expected.nodes())


RICH = """
geoplan: 1
domain: {name: rich, version: "2.0", description: "a: test", authors: [me]}
plates:
  plant:
    inside: cell
    density: {given: Soil, probability: {wet: 0.02, dry: 0.005}}
variables:
  Soil:
    role: target
    states: {wet: soaked, dry: }
    prior: [0.3, 0.7]
  Leaf:
    plate: plant
    role: observable
    description: seen directly
    states: ["yes", "no"]
    parents: [Soil]
    kernel: {parent: Soil, sigma: 0.5, radius: 2}
    cpt: [[0.9, 0.1], [0.2, 0.8]]
sensors:
  eye:
    readings:
      Z:
        measures: Leaf
        description: what the eye says
        states: {green: looks green, brown: }
        cpt: {"yes": {green: 0.7, brown: 0.3}, "no": {green: 0.1, brown: 0.9}}
"""


def test_rich_model_round_trip() -> None:
    model = knowledge.loads(RICH)
    text = to_yaml(model)
    back = knowledge.loads(text)
    assert_same_model(model, back)
    assert back.plates["plant"].density is not None and back.plates["plant"].density.given == "Soil"
    assert back.variables["Z"].state_descriptions == {"green": "looks green"}
    assert back.variables["Leaf"].kernel == knowledge.Kernel("Soil", 0.5, 2)


def test_template_is_the_template_network() -> None:
    model = knowledge.load(MARS)
    assert_same_network(model.template_network(), to_pgmpy_template(model), str, lambda n, s, i: s, atol=0.0)


# -- names -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", [
    node_name("L", (2, 3)), node_name("R", (0, 11), instance=4), node_name("Z_colour", (1, 0), 0, 2),
    node_name("U", (3, 3), reading=1), "rock.count[2,3]", node_name("x__r1_c2", (3, 4)),
    node_name("a_i1_k2", (0, 0), instance=1, reading=3),
])
def test_portable_names_are_reversible(name: str) -> None:
    portable = portable_name(name)
    assert not set(portable) & set("[],#@")
    assert tiled_name(portable) == name


def test_portable_names_are_distinct_on_a_tiling() -> None:
    tiled = knowledge.load(MARS).tile(3, 3)
    for cell in tiled.cells:
        tiled.add_instance("rock", cell)
    tiled.add_reading("Z_colour", (0, 0), 0)
    names = [c[0] for c in tiled.copies()]
    assert len({portable_name(n) for n in names}) == len(names)


def test_tiled_name_rejects_other_names() -> None:
    with pytest.raises(ValueError, match="portable"):
        tiled_name("L")


@pytest.mark.parametrize(("text", "expected"), [
    ("asia", "asia"), ("Heart rate", "Heart_rate"), ("2nd", "_2nd"), ("a(b)", "a_b_"), ("é", "_"),
    (".x", "_.x"),
])
def test_safe_name(text: str, expected: str) -> None:
    assert safe_name(text) == expected
    assert knowledge.loads(f"geoplan: 1\ndomain: {{name: d, version: '1'}}\nvariables:\n"
                           f"  {expected}: {{states: [a, b], prior: [0.5, 0.5]}}\n").variables


@pytest.mark.parametrize(("text", "expected"), [
    ("low", "low"), ("0-5", "0-5"), (">=7.5", ">=7.5"), ("<=3", "<=3"), ("a=b", "a=b"),
    ("[0,5)", "[0,5)"), ("#1", "#1"), (" x y ", "x y"), ("a@b", "a@b"), (">100", ">100"),
    ("a\nb", "a b"), ("\ta\x00", "a"),
])
def test_safe_state(text: str, expected: str) -> None:
    assert safe_state(text) == expected
    states = knowledge.loads(f"geoplan: 1\ndomain: {{name: d, version: '1'}}\nvariables:\n"
                             f"  A: {{states: [{json.dumps(expected)}, other], prior: [0.5, 0.5]}}\n"
                             ).variables["A"].states
    assert states == (expected, "other")


def _net(cpds: list[TabularCPD]) -> DiscreteBayesianNetwork:
    net = DiscreteBayesianNetwork()
    net.add_nodes_from(c.variable for c in cpds)
    net.add_edges_from((p, c.variable) for c in cpds for p in c.variables[1:])
    net.add_cpds(*cpds)
    return net


def test_from_pgmpy_renames_and_remembers_the_original() -> None:
    a = TabularCPD("heart rate", 3, [[0.2], [0.3], [0.5]], state_names={"heart rate": ["<60", "[60,100)", ">=100"]})
    b = TabularCPD("alarm!", 2, [[0.9, 0.5, 0.1], [0.1, 0.5, 0.9]], evidence=["heart rate"], evidence_card=[3],
                   state_names={"alarm!": ["off", "on"], "heart rate": ["<60", "[60,100)", ">=100"]})
    model = from_pgmpy(_net([a, b]), name="ward 3")
    assert model.domain.name == "ward_3"
    hr = model.variables["heart_rate"]
    assert hr.states == ("<60", "[60,100)", ">=100")  # state names are kept exactly
    assert hr.description == "'heart rate' in the imported network"
    assert hr.state_descriptions == {}
    assert model.variables["alarm_"].parents == ("heart_rate",)
    back = knowledge.loads(to_yaml(model))
    assert_same_model(model, back)


def test_from_pgmpy_refuses_names_that_collide() -> None:
    a = TabularCPD("a b", 2, [[0.5], [0.5]])
    b = TabularCPD("a_b", 2, [[0.5], [0.5]])
    with pytest.raises(KnowledgeError, match="'a b' and 'a_b' both become 'a_b'"):
        from_pgmpy(_net([a, b]))


def test_from_pgmpy_refuses_a_single_state() -> None:
    with pytest.raises(KnowledgeError, match="1 state"):
        from_pgmpy(_net([TabularCPD("a", 1, [[1.0]])]))


def test_from_pgmpy_states_default_to_text() -> None:
    model = from_pgmpy(_net([TabularCPD("a", 2, [[0.25], [0.75]])]))
    assert model.variables["a"].states == ("0", "1")
    assert model.variables["a"].table.tolist() == [0.25, 0.75]


def test_from_pgmpy_renormalises_small_slips_only(caplog: pytest.LogCaptureFixture) -> None:
    third = TabularCPD("a", 3, [[0.333], [0.333], [0.333]])
    with caplog.at_level(logging.WARNING, logger="knowledge.interchange"):
        model = from_pgmpy(_net([third]))
    assert "renormalised the table of 'a'" in caplog.text
    np.testing.assert_allclose(model.variables["a"].table, [1 / 3] * 3, rtol=0, atol=1e-15)
    exact = TabularCPD("a", 2, [[0.1 + 2e-7], [0.9]])  # within 1e-6: kept as it is
    assert from_pgmpy(_net([exact])).variables["a"].table[0] == 0.1 + 2e-7
    bad = TabularCPD("b", 2, [[0.5], [0.6]])
    net = DiscreteBayesianNetwork()
    net.add_node("b")
    net.add_cpds(bad)
    with pytest.raises(KnowledgeError, match=r"P\(b\) sums to 1.1"):
        from_pgmpy(net)


# -- reading -----------------------------------------------------------------------------
def test_network_suffixes() -> None:
    assert NETWORK_SUFFIXES == frozenset({".bif", ".xmlbif", ".xml", ".net", ".uai"})
    assert FORMATS == ("bif", "xmlbif", "uai", "net")


UAI_EXAMPLE = """BAYES
3
2 2 3
3
1 0
2 0 1
3 1 0 2

2
0.25 0.75
4
0.1 0.9 0.6 0.4
12
0.2 0.3 0.5  0.1 0.1 0.8  0.7 0.2 0.1  0.3 0.3 0.4
"""


def test_uai_follows_the_specification(tmp_path: Path) -> None:
    """Entries run with the last scope variable (the child) fastest; parents in scope order."""
    path = tmp_path / "spec.uai"
    path.write_text(UAI_EXAMPLE)
    net = read_network(path)
    one = net.get_cpds("var_1")
    assert one.variables == ["var_1", "var_0"]
    np.testing.assert_array_equal(one.get_values(), [[0.1, 0.6], [0.9, 0.4]])
    two = net.get_cpds("var_2")
    assert two.variables == ["var_2", "var_1", "var_0"]
    assert two.state_names["var_2"] == ["s0", "s1", "s2"]
    # scope (var_1, var_0, var_2): var_1=1, var_0=0 is the third row
    np.testing.assert_array_equal(two.values[:, 1, 0], [0.7, 0.2, 0.1])
    np.testing.assert_array_equal(two.values[:, 0, 1], [0.1, 0.1, 0.8])
    model = import_network(path)
    assert model.domain.name == "spec"
    assert model.variables["var_0"].states == ("s0", "s1")


HUGIN_EXAMPLE = """% written by hand in the style of Hugin
net
{
    node_size = (80 40);
}

discrete node Anode
{
    label = "first; 50% sure";
    position = (10 20);
    states = ("very low" "high");
}

node B
{
    states = ("x" "y" "z");
}

node C
{
    states = ("off" "on");
}

potential (Anode) { data = ( 0.25 0.75 ); }
potential (B) { data = ( 0.2 0.3 0.5 ); }
potential (C | Anode B)
{
    data = ((( 0.1 0.9 )    % Anode = very low, B = x
             ( 0.2 0.8 )
             ( 0.3 0.7 ))
            (( 0.4 0.6 )
             ( 0.5 0.5 )
             ( 0.6 0.4 )));
}
"""


def test_hugin_file_with_comments_and_quoted_states(tmp_path: Path) -> None:
    path = tmp_path / "hugin.net"
    path.write_text(HUGIN_EXAMPLE)
    net = read_network(path)
    assert sorted(net.nodes()) == ["Anode", "B", "C"]
    assert net.get_cpds("Anode").state_names["Anode"] == ["very low", "high"]
    c = net.get_cpds("C")
    assert c.variables == ["C", "Anode", "B"]
    np.testing.assert_array_equal(c.values[1], [[0.9, 0.8, 0.7], [0.6, 0.5, 0.4]])
    assert import_network(path).variables["Anode"].states == ("very low", "high")


@pytest.mark.parametrize("fmt", FORMATS)
def test_gzipped_files_round_trip(fmt: str, tmp_path: Path) -> None:
    model = imported("asia")
    path = tmp_path / f"asia.{fmt}.gz"
    export_network(model, path, fmt)
    assert path.read_bytes()[:2] == b"\x1f\x8b"
    again = import_network(path)
    assert again.domain.name == "asia"
    assert len(again.variables) == len(model.variables)
    expected = model.template_network()
    if fmt == "uai":
        assert_same_network(expected, again.template_network(), uai_names(expected, str), uai_state)
    else:
        assert_same_network(expected, again.template_network(), str, lambda n, s, i: s)


BAD_FILES = {
    "garbage.bif": "this is not a network {",
    "broken.bif": "network x {\n}\nvariable a {\n  type discrete [ 2 ] { yes, no };\n}\n"
                  "probability ( a ) {\n  table 0.5;\n}\n",
    "sums.bif": "network x {\n}\nvariable a {\n  type discrete [ 2 ] { yes, no };\n}\n"
                "probability ( a ) {\n  table 0.5, 0.9;\n}\n",
    "garbage.xmlbif": "<BIF><NETWORK>",
    "garbage.xml": "<html><body>hello</body></html>",
    "garbage.net": "net { }\nnode a {\n states = (\"x\" \"y\");\n}\npotential ( a | b ) { data = ( 1 ); }\n",
    "garbage.uai": "BAYES\n2\n2 2\n1\n1 0\n2\n0.5",
    "markov.uai": "MARKOV\n1\n2\n1\n1 0\n2\n0.5 0.5\n",
    "empty.bif": "  \n",
    "bad.bif.gz": "not gzip at all",
    "model.foo": "whatever",
}


@pytest.mark.parametrize("filename", sorted(BAD_FILES))
def test_bad_files_give_one_clear_line(filename: str, tmp_path: Path) -> None:
    path = tmp_path / filename
    path.write_text(BAD_FILES[filename])
    with pytest.raises(KnowledgeError) as info:
        read_network(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    assert "Traceback" not in message


def test_missing_file_and_folder(tmp_path: Path) -> None:
    with pytest.raises(KnowledgeError, match="no such file"):
        read_network(tmp_path / "nothing.bif")
    (tmp_path / "dir.bif").mkdir()
    with pytest.raises(KnowledgeError, match="folder"):
        read_network(tmp_path / "dir.bif")


def test_truncated_gzip(tmp_path: Path) -> None:
    path = tmp_path / "cut.bif.gz"
    path.write_bytes((EXAMPLES / "alarm.bif.gz").read_bytes()[:500])
    with pytest.raises(KnowledgeError, match="gzip"):
        read_network(path)


# -- the YAML writer ---------------------------------------------------------------------
def _one(states: list[str], prior: list[float], **extra: str) -> knowledge.KnowledgeModel:
    return from_pgmpy(_net([TabularCPD("a", len(states), [[p] for p in prior], state_names={"a": states})]), **extra)


@pytest.mark.parametrize("states", [
    ["yes", "no"], ["true", "false"], ["null", "~"], ["1.10", "01"], ["a: b", "c d"], ["'q'", '"q"'],
    ["on", "off"], ["1e5", ".5"], ["é", "ß"], ["-x", "?y"],
])
def test_awkward_state_names_read_back(states: list[str]) -> None:
    model = _one(states, [0.5, 0.5])
    assert knowledge.loads(to_yaml(model)).variables["a"].states == tuple(states)


@pytest.mark.parametrize("p", [1e-05, 1e-300, 5e-324, 0.1 + 0.2, 1 / 3, 1e-16, 0.0])
def test_numbers_are_exact(p: float) -> None:
    model = _one(["x", "y"], [p, 1.0 - p])
    table = knowledge.loads(to_yaml(model)).variables["a"].table
    assert table[0] == p and table[1] == 1.0 - p


def test_descriptions_read_back_exactly() -> None:
    model = knowledge.load(MARS)
    from dataclasses import replace

    domain = replace(model.domain, description="two\nlines: with # and 'quotes'", version="1.10",
                     authors=("A: B", "#x"))
    model = knowledge.KnowledgeModel(domain, model.variables, model.plates, model.sensors)
    assert knowledge.loads(to_yaml(model)).domain == domain


def test_small_tables_keyed_large_tables_in_rows() -> None:
    model = imported("alarm")
    text = to_yaml(model)
    blocks = {b.split(":", 1)[0]: b for b in re.split(r"\n  (?=\S)", text)[1:]}
    large = [v for v in model.variables.values() if v.table[0].size > KEYED_MAX_ROWS]
    small = [v for v in model.variables.values() if v.parents and v.table[0].size <= KEYED_MAX_ROWS]
    assert large and small
    for v in large:
        pstates = [model.variables[p].states for p in v.parents]
        rows = [ln for ln in blocks[v.name].splitlines() if ln.startswith("      - [")]
        assert len(rows) == v.table[0].size
        first = ", ".join(f"{p}={s[0]}" for p, s in zip(v.parents, pstates))
        last = ", ".join(f"{p}={s[-1]}" for p, s in zip(v.parents, pstates))
        assert rows[0].endswith(f"  # {first}") and rows[-1].endswith(f"  # {last}")
    for v in small:
        assert "- [" not in blocks[v.name]
        first = model.variables[v.parents[0]].states[0]
        assert re.search(rf"\n      '?{re.escape(first)}'?:[ \n]", blocks[v.name]), v.name


def test_large_priors_are_lists() -> None:
    model = _one([f"s{i}" for i in range(10)], [0.1] * 10)
    assert "    prior: [0.1, 0.1," in to_yaml(model)
    assert "    prior: {" in to_yaml(_one(["x", "y"], [0.5, 0.5]))


# -- export checks -----------------------------------------------------------------------
def test_export_refuses_unknown_format(tmp_path: Path) -> None:
    with pytest.raises(KnowledgeError, match="unknown format 'dot'"):
        export_network(imported("asia"), tmp_path / "x.dot", "dot")


def test_net_refuses_dotted_names(tmp_path: Path) -> None:
    model = from_pgmpy(_net([TabularCPD("a.b", 2, [[0.5], [0.5]])]))
    with pytest.raises(KnowledgeError, match="'a.b' cannot be written in Hugin NET"):
        export_network(model, tmp_path / "x.net", "net")
    export_network(model, tmp_path / "x.bif", "bif")
    assert "a.b" in read_network(tmp_path / "x.bif")


@pytest.mark.parametrize(("fmt", "state"), [("bif", "(x)"), ("bif", "a;b"), ("net", "a b"), ("net", "(x)")])
def test_states_a_format_cannot_hold(fmt: str, state: str, tmp_path: Path) -> None:
    model = _one([state, "y"], [0.5, 0.5])
    with pytest.raises(KnowledgeError, match="cannot be written"):
        export_network(model, tmp_path / f"x.{fmt}", fmt)
    export_network(model, tmp_path / "x.xmlbif", "xmlbif")
    assert read_network(tmp_path / "x.xmlbif").get_cpds("a").state_names["a"] == [state, "y"]


def test_bif_refuses_names_differing_in_case(tmp_path: Path) -> None:
    model = from_pgmpy(_net([TabularCPD("A", 2, [[0.5], [0.5]]), TabularCPD("a", 2, [[0.5], [0.5]])]))
    with pytest.raises(KnowledgeError, match="differing only in case"):
        export_network(model, tmp_path / "x.bif", "bif")


def test_xmlbif_keeps_states_verbatim(tmp_path: Path) -> None:
    model = _one(["0-5", "<5 and >1"], [0.5, 0.5])
    export_network(model, tmp_path / "x.xmlbif", "xmlbif")
    back = XMLBIFReader(string=(tmp_path / "x.xmlbif").read_text()).get_model()
    assert back.get_cpds("a").state_names["a"] == ["0-5", "<5 and >1"]


def test_net_and_uai_keep_full_precision(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    a = rng.dirichlet(np.ones(3))
    b = rng.dirichlet(np.ones(4), size=3).T
    net = _net([TabularCPD("a", 3, a.reshape(3, 1)),
                TabularCPD("b", 4, b, evidence=["a"], evidence_card=[3]),
                TabularCPD("c", 2, [[1e-05], [1 - 1e-05]]), TabularCPD("d", 2, [[5e-324], [1.0]])])
    model = from_pgmpy(net)
    for fmt in ("net", "uai", "bif", "xmlbif"):
        export_network(model, tmp_path / f"x.{fmt}", fmt)
        back = read_network(tmp_path / f"x.{fmt}")
        names = uai_names(net, str) if fmt == "uai" else str
        states = uai_state if fmt == "uai" else (lambda n, s, i: s)
        assert_same_network(net, back, names, states, atol=0.0)

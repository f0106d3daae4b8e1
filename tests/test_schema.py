"""The JSON Schema of knowledge files: valid itself, in step with the loader and the docs."""

from __future__ import annotations

import copy
import json
import textwrap
import tomllib
from pathlib import Path
from typing import Any, Callable, Iterator

import jsonschema
import pytest
import yaml
from hypothesis import HealthCheck, given, settings

import knowledge
from geoplan.cli import main
from knowledge.errors import KnowledgeError
from knowledge.schema import SCHEMA_ID, load_schema, schema_path
from strategies import knowledge_models

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
TOP_KEYS = {"geoplan", "domain", "plates", "variables", "sensors"}
VARIABLE_KEYS = {"description", "role", "plate", "states", "parents", "prior", "cpt", "kernel"}


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(load_schema())


@pytest.fixture(scope="module")
def mars_data(mars_text: str) -> dict[str, Any]:
    return yaml.safe_load(mars_text)


def fenced_blocks(path: Path) -> list[tuple[str, str]]:
    """The fenced code blocks of a markdown file: (info string, text), in order."""
    blocks: list[tuple[str, str]] = []
    lines: list[str]
    info, lines = None, []
    for line in path.read_text(encoding="utf-8").splitlines():
        fence = line.strip()
        if info is None and fence.startswith("```"):
            info, lines = fence[3:].strip(), []
        elif info is not None and fence == "```":
            blocks.append((info, "".join(f"{ln}\n" for ln in lines)))
            info = None
        elif info is not None:
            lines.append(line)
    assert info is None, f"an unclosed code block in {path}"
    return blocks


def yaml_blocks(path: Path) -> list[str]:
    """The fenced ```yaml blocks of a markdown file."""
    return [text for info, text in fenced_blocks(path) if info == "yaml"]


def errors(validator: jsonschema.Draft202012Validator, data: Any) -> list[str]:
    return [f"{e.json_path}: {e.message}" for e in validator.iter_errors(data)]


# -- the schema itself ---------------------------------------------------------------------
def test_schema_is_a_valid_draft_2020_12_schema():
    schema = load_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"] == SCHEMA_ID
    jsonschema.Draft202012Validator.check_schema(schema)


def subschemas(node: Any, where: str = "#") -> Iterator[tuple[str, dict[str, Any]]]:
    if isinstance(node, dict):
        yield where, node
        for key, value in node.items():
            yield from subschemas(value, f"{where}/{key}")
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from subschemas(value, f"{where}/{i}")


def test_every_property_has_a_description():
    schema = load_schema()
    missing = [f"{where}/properties/{name}"
               for where, node in subschemas(schema) if isinstance(node.get("properties"), dict)
               and where.rsplit("/", 1)[-1] not in ("if", "then", "else")
               for name, sub in node["properties"].items() if "description" not in sub]
    assert missing == []
    assert [name for name, sub in schema["$defs"].items() if "description" not in sub] == []


def test_objects_with_properties_close_their_keys():
    schema = load_schema()
    open_objects = [where for where, node in subschemas(schema)
                    if isinstance(node.get("properties"), dict) and "additionalProperties" not in node
                    and where.rsplit("/", 1)[-1] not in ("if", "then", "else")]
    assert open_objects == []


def test_enums_follow_the_language():
    defs = load_schema()["$defs"]
    assert tuple(defs["variable"]["properties"]["role"]["enum"]) == knowledge.language.ROLES
    assert defs["kernel"]["properties"]["type"]["enum"] == ["gaussian"]
    assert defs["kernel"]["properties"]["radius"]["maximum"] == knowledge.loader.MAX_RADIUS


def test_schema_ships_with_the_package():
    path = schema_path()
    assert path.is_file() and path.parent == Path(knowledge.schema.__file__).parent
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = pyproject["tool"]["setuptools"]["package-data"]["knowledge.schema"]
    assert any(path.match(p) for p in patterns)
    assert "knowledge.schema" in pyproject["tool"]["setuptools"]["packages"]


# -- what it accepts -----------------------------------------------------------------------
def test_mars_pack_validates(validator, mars_data, mars_pack, mars_text):
    assert errors(validator, mars_data) == []
    # its first line points editors at the schema
    modeline = mars_text.splitlines()[0]
    assert modeline.startswith("# yaml-language-server: $schema=")
    assert (mars_pack / modeline.split("=", 1)[1]).resolve() == schema_path().resolve()


def minimal() -> dict[str, Any]:
    return {"geoplan": 1, "domain": {"name": "demo", "version": "1"},
            "variables": {"L": {"states": ["a", "b"], "prior": [0.5, 0.5]}}}


def test_format_reference_examples_validate(validator):
    """Each example of docs/format.md, put in a minimal file, passes the schema."""
    checked = 0
    for block in yaml_blocks(DOCS / "format.md"):
        data = yaml.safe_load(textwrap.dedent(block))
        if data is None:
            continue  # a comment only (the editor modeline)
        doc = minimal()
        if set(data) <= TOP_KEYS:
            doc.update(data)
        elif set(data) == {"density"}:
            doc["plates"] = {"rock": {"inside": "cell", **data}}
        elif set(data) <= VARIABLE_KEYS:  # a part of one variable, e.g. its cpt
            doc["variables"]["X"] = {"states": ["a", "b"], "parents": ["L"], **data}
        else:
            pytest.fail(f"an example of docs/format.md this test does not know how to place: {block}")
        assert errors(validator, doc) == [], block
        checked += 1
    assert checked >= 5


def is_subtree(part: Any, whole: Any) -> bool:
    if isinstance(part, dict):
        return isinstance(whole, dict) and all(k in whole and is_subtree(v, whole[k]) for k, v in part.items())
    return part == whole


def test_tutorial_examples_validate_and_agree(validator):
    """The tutorial's complete files pass the schema and load, its mistakes are caught, and
    every step is a part of the final file."""
    blocks = yaml_blocks(DOCS / "tutorial.md")
    mistakes = [b for b in blocks if b.lstrip().startswith("# mistake")]
    parsed = [(b, yaml.safe_load(textwrap.dedent(b))) for b in blocks if b not in mistakes]
    complete = [(b, d) for b, d in parsed if {"geoplan", "domain", "variables"} <= set(d)]
    assert complete, "the tutorial shows no complete knowledge file"
    for block, data in complete:
        assert errors(validator, data) == [], block
        knowledge.loads(block, "tutorial.md")
    final_text, final = complete[-1]
    model = knowledge.loads(final_text, "tutorial.md")
    assert model.targets and model.instance_plates and model.has_kernels and len(model.sensors) == 2
    for block, data in parsed:
        assert is_subtree(data, final), block
    assert mistakes, "the tutorial shows no mistake"
    for block in mistakes:
        # the mistakes are of the kind only the loader sees: the schema accepts the shape
        assert errors(validator, yaml.safe_load(block)) == [], block
        with pytest.raises(KnowledgeError):
            knowledge.loads(block, "tutorial.md")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(knowledge_models())
def test_files_the_loader_accepts_pass_the_schema(validator, generated):
    knowledge.loads(generated.text)  # the strategy generates valid files only
    assert errors(validator, generated.data) == []


# -- what it rejects -----------------------------------------------------------------------
def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def apply(data: dict[str, Any]) -> None:
        *parents, last = path.split("/")
        node = data
        for key in parents:
            node = node[key]
        node[last] = value
    return apply


def _drop(path: str) -> Callable[[dict[str, Any]], None]:
    def apply(data: dict[str, Any]) -> None:
        *parents, last = path.split("/")
        node = data
        for key in parents:
            node = node[key]
        del node[last]
    return apply


def _rename(path: str, new: str) -> Callable[[dict[str, Any]], None]:
    def apply(data: dict[str, Any]) -> None:
        *parents, last = path.split("/")
        node = data
        for key in parents:
            node = node[key]
        node[new] = node.pop(last)
    return apply


WRONG: dict[str, Callable[[dict[str, Any]], None]] = {
    "misspelt top-level key": _rename("variables", "variabels"),
    "format version 2": _set("geoplan", 2),
    "format version as text": _set("geoplan", "1"),
    "domain without version": _drop("domain/version"),
    "unknown domain key": _set("domain/autor", "someone"),
    "domain name with a space": _set("domain/name", "mars rover"),
    "unknown variable key": _rename("variables/B/parents", "parent"),
    "unknown role": _set("variables/L/role", "hidden"),
    "unknown kernel type": _set("variables/B/kernel/type", "exponential"),
    "kernel sigma 0": _set("variables/B/kernel/sigma", 0),
    "kernel sigma as text": _set("variables/B/kernel/sigma", "wide"),
    "kernel radius 11": _set("variables/B/kernel/radius", 11),
    "fractional kernel radius": _set("variables/B/kernel/radius", 1.5),
    "unknown kernel key": _set("variables/B/kernel/width", 2),
    "kernel without sigma": _drop("variables/R/kernel/sigma"),
    "one state": _set("variables/B/states", ["low"]),
    "states as one text": _set("variables/B/states", "low, medium, high"),
    "state repeated": _set("variables/B/states", ["low", "low", "high"]),
    "state with a tab": _set("variables/B/states", ["low", "a\tb", "high"]),
    "prior as text": _set("variables/L/prior", "uniform"),
    "probability as text": _set("variables/B/cpt/desert/low", "0.6"),
    "probability above 1": _set("variables/B/cpt/desert/low", 1.5),
    "negative probability": _set("variables/L/prior/desert", -0.1),
    "cpt as a number": _set("variables/B/cpt", 0.5),
    "root variable with a cpt": _rename("variables/L/prior", "cpt"),
    "root variable with a prior and a cpt": _set("variables/L/cpt", [[0.34, 0.33, 0.33]]),
    "root variable with a kernel": _set("variables/L/kernel", {"parent": "L", "sigma": 1, "radius": 1}),
    "child variable with a prior": _rename("variables/B/cpt", "prior"),
    "invalid variable name": _rename("variables/B", "2B"),
    "plate inside a plate": _set("plates/rock/inside", "pebble"),
    "instance plate without inside": _drop("plates/rock/inside"),
    "density above 1": _set("plates/rock/density/probability", 2.0),
    "density given a variable, one number": _set("plates/rock/density/given", "L"),
    "unknown density key": _set("plates/rock/density/per", "sub-cell"),
    "cell plate with a density": _set("plates/cell/density", {"probability": 0.1}),
    "reading without measures": _drop("sensors/uv/readings/U/measures"),
    "misspelt reading key": _rename("sensors/uv/readings/U/measures", "measure"),
    "sensor without readings": _drop("sensors/uv/readings"),
    "unknown sensor key": _set("sensors/uv/cost", 8),
}


@pytest.mark.parametrize("mutation", list(WRONG), ids=list(WRONG))
def test_structurally_wrong_files_are_rejected(validator, mars_data, mutation):
    data = copy.deepcopy(mars_data)
    WRONG[mutation](data)
    assert errors(validator, data), f"the schema accepts: {mutation}"
    # the loader agrees
    with pytest.raises(KnowledgeError):
        knowledge.loads(yaml.safe_dump(data, sort_keys=False))


# -- the command line ----------------------------------------------------------------------
def test_geoplan_schema_path_prints_the_file(capsys):
    assert main(["schema", "--path"]) == 0
    printed = Path(capsys.readouterr().out.strip())
    assert printed.is_file() and printed.resolve() == schema_path().resolve()


def test_geoplan_schema_prints_the_schema(capsys):
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == load_schema()


def sessions(path: Path, commands: tuple[str, ...] = ("query", "show")) -> list[tuple[str, str]]:
    """The ``$ geoplan COMMAND ...`` sessions of a document: each command and what it shows."""
    out = []
    for _, block in fenced_blocks(path):
        lines = block.splitlines()
        starts = [i for i, line in enumerate(lines) if line.startswith("$ ")] + [len(lines)]
        for a, b in zip(starts, starts[1:]):
            if lines[a].startswith(tuple(f"$ geoplan {c}" for c in commands)):
                out.append((lines[a][2:], "\n".join(lines[a + 1:b])))
    return out


def check_sessions(path: Path, capsys: pytest.CaptureFixture[str],
                   found: list[tuple[str, str]] | None = None) -> int:
    """Run each command of ``path`` in the current folder; compare with what the text shows."""
    import shlex

    found = sessions(path) if found is None else found
    for command, shown in found:
        main(shlex.split(command)[1:])
        captured = capsys.readouterr()
        printed = (captured.out + captured.err).strip()
        if "--json" in command:
            # the last digits depend on the order of elimination, which pgmpy may vary
            got, want = json.loads(printed), json.loads(shown)
            assert got.keys() == want.keys(), command
            for node in want:
                assert got[node] == pytest.approx(want[node], rel=1e-9), command
        else:
            assert printed == shown.strip(), f"{path.name}: {command}"
    return len(found)


def test_tutorial_outputs_are_what_geoplan_prints(tmp_path, monkeypatch, capsys):
    """Run the tutorial's queries and drawings on its final file and compare with the text."""
    final = [b for b in yaml_blocks(DOCS / "tutorial.md") if b.startswith("geoplan:")
             and "variables" in yaml.safe_load(b)][-1]
    (tmp_path / "paddock.yaml").write_text(final, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert check_sessions(DOCS / "tutorial.md", capsys) >= 8


def test_mars_readme_outputs_are_what_geoplan_prints(tmp_path, monkeypatch, capsys):
    """The posteriors quoted by the Mars pack's README are those of the pack as it is."""
    monkeypatch.chdir(tmp_path)
    assert check_sessions(REPO / "domains" / "mars" / "README.md", capsys) >= 8


def test_tutorial_validate_outputs_are_what_geoplan_prints(tmp_path, monkeypatch, capsys):
    """The first step, the mistake and the whole file give the messages the tutorial shows."""
    path = DOCS / "tutorial.md"
    blocks = yaml_blocks(path)
    runs = sessions(path, ("validate",))
    mistake = next(b for b in blocks if b.startswith("# mistake"))
    final = [b for b in blocks if b.startswith("geoplan:") and "variables" in yaml.safe_load(b)][-1]
    errors_shown = [run for run in runs if "error(s)" in run[1]]
    assert len(errors_shown) == 2 and runs[0] == errors_shown[0]
    monkeypatch.chdir(tmp_path)
    for text, run in ((blocks[0], runs[0]), (mistake, errors_shown[1]), (final, runs[-1])):
        (tmp_path / "paddock.yaml").write_text(text, encoding="utf-8")
        check_sessions(path, capsys, [run])


@pytest.mark.parametrize("name", ["asia", "child", "alarm"])
def test_knowledge_files_written_from_imported_networks_pass(validator, example_models, name):
    """Large files in the array form, with renamed states, written by ``to_yaml``."""
    from knowledge.interchange import import_network, to_yaml

    text = to_yaml(import_network(example_models / f"{name}.bif.gz"))
    assert errors(validator, yaml.safe_load(text)) == []

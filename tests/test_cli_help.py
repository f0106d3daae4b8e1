"""Say what is happening and declare what is possible: a light start, the planners' options
as data checked in one place, "did you mean" for commands and options, the compile notice."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path
from typing import Callable, cast

import numpy as np
import pytest

from geoplan.cli import build_parser, main
from geoplan.planners import Planner, PlannerError, make_planner, planner_options, register_planner
from geoplan.planners.options import BUILTIN_OPTIONS, MCTS, Option, OptionError, check_options, planner_names
from geoplan.mission import Mission, load_mission

from missions import small_text

REPO = Path(__file__).resolve().parent.parent


def _imported_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys, json\nprint(json.dumps(sorted(sys.modules)))"],
                         cwd=REPO, capture_output=True, text=True, check=True).stdout
    return {m.split(".")[0] for m in json.loads(out.splitlines()[-1])}


@pytest.mark.parametrize("argv", [["--help"], ["validate", "mars"], ["simulate", "--help"], ["planners", "--help"]])
def test_help_and_validate_import_nothing_heavy(argv: list[str]) -> None:
    code = ("import contextlib, io\nfrom geoplan.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    try:\n        main({argv!r})\n    except SystemExit:\n        pass")
    heavy = _imported_after(code) & {"pgmpy", "numba", "matplotlib", "networkx", "pandas", "scipy", "torch"}
    assert heavy == set()


def test_planner_names_come_from_the_metadata_alone() -> None:
    assert _imported_after("from geoplan.planners.options import planner_names\nplanner_names()") \
        & {"numba", "numpy", "pgmpy"} == set()
    assert {"random", "fixed", "greedy", "mcts"} <= set(planner_names())


# -- declared options ------------------------------------------------------------------------------------
@pytest.fixture
def small(mars_pack: Path, tmp_path: Path) -> Mission:
    path = tmp_path / "m.yaml"
    path.write_text(small_text(mars_pack, start="{x: 5, y: 5, heading: 0}"), encoding="utf-8")
    return load_mission(path)


def test_every_builtin_planner_declares_its_constructor_options() -> None:
    import inspect

    from geoplan.planners.registry import _registry

    reg = _registry()
    for name, declared in BUILTIN_OPTIONS.items():
        params = [p for p in inspect.signature(reg[name]).parameters.values() if p.name not in ("mission", "rng")]
        assert [p.name for p in params] == [o.name for o in declared], name
        assert [p.default for p in params] == [o.default for o in declared], name
        assert planner_options(name) == declared


@pytest.mark.parametrize("options,message", [
    ({"samplez": 5}, "planner 'greedy' does not take the option 'samplez'; did you mean 'samples'? "
                     "(options of greedy: samples)"),
    ({"samples": 0}, "option samples=0 of planner 'greedy' is out of range; expected integer >= 1 (default 20)"),
    ({"samples": 2.5}, "is not a whole number"),
    ({"samples": "many"}, "is not a number"),
    ({"samples": True}, "is not a number"),
])
def test_greedy_options_are_checked(small: Mission, options: dict, message: str) -> None:
    with pytest.raises(PlannerError) as info:
        make_planner("greedy", small, np.random.default_rng(0), **options)
    assert message in str(info.value)


def test_mcts_options_are_converted_and_checked() -> None:
    assert check_options("mcts", MCTS, {"iterations": 5.0, "cp": 1, "horizon": None, "rollout": "informed"}) == \
        {"iterations": 5, "cp": 1.0, "horizon": None, "rollout": "informed"}
    with pytest.raises(OptionError, match=r"rollout='informd'.*did you mean 'informed'"):
        check_options("mcts", MCTS, {"rollout": "informd"})
    with pytest.raises(OptionError, match="cp=-1 of planner 'mcts' is out of range"):
        check_options("mcts", MCTS, {"cp": -1})
    with pytest.raises(OptionError, match="reuse_tree=1 .* is not true or false"):
        check_options("mcts", MCTS, {"reuse_tree": 1})


class _Buggy:
    name = "buggy"
    OPTIONS = (Option("depth", int, 1, "how deep"),)

    def __init__(self, mission: Mission, rng: np.random.Generator, depth: int = 1) -> None:
        len(depth)  # type: ignore[arg-type]  # a bug: a TypeError that is not about the options


def test_an_error_inside_a_constructor_is_not_disguised(small: Mission, monkeypatch: pytest.MonkeyPatch) -> None:
    from geoplan.planners import registry

    monkeypatch.setattr(registry, "_REGISTERED", dict(registry._REGISTERED))
    register_planner("buggy", cast("Callable[..., Planner]", _Buggy))  # not a whole Planner: it fails first
    with pytest.raises(TypeError, match="has no len"):
        make_planner("buggy", small, np.random.default_rng(0), depth=2)
    with pytest.raises(PlannerError, match="does not take the option 'width'"):
        make_planner("buggy", small, np.random.default_rng(0), width=2)


class _BuggyPlugin:
    """A plug-in without OPTIONS whose constructor has a bug that reads like a wrong option."""

    name = "buggy_plugin"

    def __init__(self, mission: Mission, rng: np.random.Generator, depth: int = 1) -> None:
        def helper(size: int) -> int:
            return size

        helper(width=depth)  # type: ignore[call-arg]  # TypeError: an unexpected keyword argument 'width'


def test_a_keyword_typeerror_inside_an_undeclared_constructor_is_not_disguised(
        small: Mission, monkeypatch: pytest.MonkeyPatch) -> None:
    """Only a mismatch with the factory's signature is an options error; the same TypeError
    raised inside the constructor stays the planner's own."""
    from geoplan.planners import registry

    monkeypatch.setattr(registry, "_REGISTERED", dict(registry._REGISTERED))
    register_planner("buggy_plugin", _BuggyPlugin)  # type: ignore[arg-type]  # never built, so never plans
    assert planner_options("buggy_plugin") is None
    with pytest.raises(TypeError, match="unexpected keyword argument 'width'") as info:
        make_planner("buggy_plugin", small, np.random.default_rng(0), depth=2)
    assert not isinstance(info.value, PlannerError)
    with pytest.raises(PlannerError, match="does not take these options: .*'width'.*it declares no OPTIONS"):
        make_planner("buggy_plugin", small, np.random.default_rng(0), width=2)


def test_planners_command_lists_every_option(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["planners"]) == 0
    out = capsys.readouterr().out
    for name, declared in BUILTIN_OPTIONS.items():
        assert f"\n{name}: " in f"\n{out}"
        for o in declared:
            assert o.name in out and o.kind() in out
    assert "samples      integer >= 1" in out


def test_simulate_help_lists_the_options(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "greedy: samples=20" in out and "iterations=100" in out and "geoplan planners" in out


def test_bad_option_refused_before_the_mission_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "mars", "-o", str(tmp_path / "o"), "--option", "samplez=5"]) == 1
    err = capsys.readouterr().err
    assert "did you mean 'samples'?" in err and "GreedyPlanner.__init__" not in err
    assert not (tmp_path / "o").exists()


# -- did you mean ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv,suggestion", [
    (["simulte", "mars"], "did you mean 'simulate'?"),
    (["valdate", "x"], "did you mean 'validate'?"),
    (["simulate", "mars", "-o", "o", "--planer", "greedy"], "'--planer': did you mean '--planner'?"),
    (["query", "mars", "-t", "L", "--enigne", "online"], "'--enigne': did you mean '--engine'?"),
])
def test_did_you_mean(argv: list[str], suggestion: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(argv)
    assert info.value.code == 2
    assert suggestion in capsys.readouterr().err


def test_unknown_planner_gets_did_you_mean(small: Mission) -> None:
    with pytest.raises(PlannerError, match=r"unknown planner 'gredy'; did you mean 'greedy'\?"):
        make_planner("gredy", small, np.random.default_rng(0))


# -- the compile notice ------------------------------------------------------------------------------------------
def test_compile_notice_speaks_only_when_numba_compiles() -> None:
    from numba import njit

    from geoplan._progress import NOTICE, compile_notice

    @njit(cache=False)
    def twice(x: float) -> float:
        return 2 * x

    stream = io.StringIO()
    with compile_notice(stream):
        assert twice(2.0) == 4.0  # compiles: the notice and the count
    text = stream.getvalue()
    assert text.startswith(NOTICE) and "compiled 1 kernel function(s)" in text
    quiet = io.StringIO()
    with compile_notice(quiet):
        assert twice(3.0) == 6.0  # already compiled: nothing said
    assert quiet.getvalue() == ""

"""docs/tutorial-byod.md runs as written: its files are written into an empty folder in the
order the page gives them, each command marked ``<!-- run -->`` is run there in turn, and
every line the page shows under a command is printed by it.  The mistakes the page shows
(the start on the trough, the camera that sees clutter as often as plants) are made in a
copy of the pack and give the diagnostics shown.  A command marked ``<!-- not-run: ... -->``
is run only where this geoplan has it (``geoplan check``)."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

from geoplan.cli import main

PAGE = Path(__file__).resolve().parents[1] / "docs" / "tutorial-byod.md"
MARK = re.compile(r"^<!--\s*(file|run|not-run)\s*:?\s*(.*?)\s*-->\s*$")


def blocks(text: str) -> list[tuple[str, str, str]]:
    """(kind, argument, body) of every marked fenced block, in page order."""
    out = []
    lines = text.splitlines()
    k = 0
    while k < len(lines):
        m = MARK.match(lines[k])
        if m and k + 1 < len(lines) and lines[k + 1].startswith("```"):
            end = next(j for j in range(k + 2, len(lines)) if lines[j].startswith("```"))
            out.append((m.group(1), m.group(2), "\n".join(lines[k + 2:end]) + "\n"))
            k = end
        k += 1
    return out


def commands(body: str) -> list[tuple[str, list[str]]]:
    """(command, lines shown after it) of a console block."""
    out: list[tuple[str, list[str]]] = []
    for line in body.splitlines():
        if line.startswith("$ "):
            out.append((line[2:], []))
        elif out and line.strip():
            out[-1][1].append(line)
    return out


def run(cmd: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    argv = shlex.split(cmd)
    assert argv[0] == "geoplan", f"the tutorial runs geoplan commands only, not {cmd!r}"
    code = main(argv[1:])
    out = capsys.readouterr()
    return code, (out.out + out.err).splitlines()


def _has_check() -> bool:
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            main(["check", "--help"])
        except SystemExit as exc:
            return exc.code == 0
    return False


def test_the_page_runs_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    found = blocks(PAGE.read_text(encoding="utf-8"))
    kinds = [k for k, _, _ in found]
    assert kinds.count("file") == 2 and kinds.count("run") >= 3, kinds
    ran = 0
    for kind, arg, body in found:
        if kind == "file":
            path = tmp_path / arg
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(body, encoding="utf-8")
            continue
        for cmd, shown in commands(body):
            if kind == "not-run":
                assert cmd.startswith("geoplan check"), f"only geoplan check may be left unrun, not {cmd!r}"
                capsys.readouterr()
                if not _has_check():
                    continue
            code, printed = run(cmd, capsys)
            assert code == 0, (cmd, printed)
            missing = [line for line in shown if line not in printed]
            assert not missing, (cmd, missing, printed)
            ran += 1
    assert ran >= 4
    for planner in ("greedy", "random", "fixed"):
        for name in ("mission.json", "truth.png", "belief.png", "metrics.png"):
            assert (tmp_path / "out" / planner / name).stat().st_size > 0
    # the readings the prose counts are those of the logs
    import json

    def used(planner: str, sensor: str) -> int:
        steps = json.loads((tmp_path / "out" / planner / "mission.json").read_text())["steps"]
        return sum(s["action"].endswith("+" + sensor) for s in steps)

    text = " ".join(PAGE.read_text(encoding="utf-8").split())
    greedy = re.search(r"Greedy spent its whole budget on the camera \((\d+) camera readings\)", text)
    rand = re.search(r"random spent it on whatever came up \((\d+) probes, (\d+) camera readings\)", text)
    assert greedy and rand
    assert used("greedy", "camera") == int(greedy.group(1)) and used("greedy", "probe") == 0
    assert (used("random", "probe"), used("random", "camera")) == (int(rand.group(1)), int(rand.group(2)))


def test_the_mistakes_shown_are_what_validate_says(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    text = PAGE.read_text(encoding="utf-8")
    for kind, arg, body in blocks(text):
        if kind == "file":
            (tmp_path / arg).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / arg).write_text(body, encoding="utf-8")
    mission = (tmp_path / "paddock" / "mission.yaml").read_text(encoding="utf-8")
    shown = [b for b in re.findall(r"```\n(paddock/mission\.yaml:\d+:\d+: error:.*?)```", text, re.S)]
    assert len(shown) == 2
    mistakes = [("start: {x: 0, y: 0, heading: 0}", "start: {x: 6, y: 5, heading: 0}"),
                ("false_detection: 0.02 ", "false_detection: 0.95 ")]
    for (old, new), block in zip(mistakes, shown):
        assert old in mission
        (tmp_path / "paddock" / "mission.yaml").write_text(mission.replace(old, new), encoding="utf-8")
        code, printed = run("geoplan validate paddock", capsys)
        assert code == 1
        assert [line for line in block.splitlines() if line not in printed] == []
    # without the density of Step 1 the camera's false detections are refused
    (tmp_path / "paddock" / "mission.yaml").write_text(mission, encoding="utf-8")
    know = (tmp_path / "paddock" / "knowledge.yaml").read_text(encoding="utf-8")
    (tmp_path / "paddock" / "knowledge.yaml").write_text(know.replace("    density:\n      probability: 0.2\n", ""),
                                                         encoding="utf-8")
    code, printed = run("geoplan validate paddock", capsys)
    assert code == 1 and any("has no density" in line and "false_detection" in line for line in printed)
    shutil.rmtree(tmp_path / "paddock")

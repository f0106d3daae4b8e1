"""Nothing lost: existing outputs are not replaced without --force, Ctrl-C at any moment leaves
complete files or none (one line, status 130), a closed pipe ends quietly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from geoplan.cli import main
from geoplan.files import PENDING, atomic_write, refuse_overwrite, staged_folder, WriteError

from missions import mars_text

REPO = Path(__file__).resolve().parent.parent


def _small_mission(mars_pack: Path, tmp: Path, budget: float = 30) -> Path:
    path = tmp / "small.yaml"
    path.write_text(mars_text(mars_pack, rows=12, cols=12, subgrid=4, regions=3, budget=budget), encoding="utf-8")
    return path


def _complete(path: Path) -> bool:
    """A JSON file that parses, or an image whose last chunk is written."""
    data = path.read_bytes()
    if path.suffix == ".json":
        json.loads(data)
        return True
    if path.suffix == ".png":
        return data.startswith(b"\x89PNG") and data[-8:-4] == b"IEND"
    if path.suffix == ".gif":
        return data.startswith(b"GIF8") and data.endswith(b";")
    return True


# -- overwrite refused ---------------------------------------------------------------------------
def test_simulate_refuses_to_replace_outputs(mars_pack: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "keepme"
    out.mkdir()
    (out / "mission.json").write_text('{"mine": 1}', encoding="utf-8")
    start = time.perf_counter()
    status = main(["simulate", str(_small_mission(mars_pack, tmp_path)), "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert status == 1
    assert time.perf_counter() - start < 5  # refused before the mission runs
    assert f"{out / 'mission.json'}: the output already exists; nothing was written" in err
    assert "--force" in err
    assert (out / "mission.json").read_text(encoding="utf-8") == '{"mine": 1}'
    assert sorted(p.name for p in out.iterdir()) == ["mission.json"]


def test_simulate_with_force_replaces_and_figures_none_draws_nothing(
        mars_pack: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "mission.json").write_text("{}", encoding="utf-8")
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    status = main(["simulate", str(_small_mission(mars_pack, tmp_path, budget=3)), "-o", str(out), "-q",
                   "--force", "--figures", "none"])
    assert status == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["mission.json", "notes.txt", "timings.json"]
    assert json.loads((out / "mission.json").read_text(encoding="utf-8"))["final"]["steps"] > 0
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine"
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]


def test_unknown_figure_gets_did_you_mean(mars_pack: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["simulate", "mars", "-o", str(tmp_path / "o"), "--figures", "truth,beleif"])
    err = capsys.readouterr().err
    assert status == 1
    assert "unknown figure 'beleif'; did you mean 'belief'?" in err
    assert not (tmp_path / "o").exists()


def test_init_refuses_to_wipe_a_state_file(mars_pack: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    state = tmp_path / "rover.npz"
    state.write_bytes(b"logged steps")
    assert main(["init", str(_small_mission(mars_pack, tmp_path)), "--state", str(state)]) == 1
    err = capsys.readouterr().err
    assert f"{state}: the state file already exists" in err and "--force" in err
    assert state.read_bytes() == b"logged steps"
    assert main(["init", str(_small_mission(mars_pack, tmp_path)), "--state", str(state), "--force"]) == 0
    assert state.read_bytes() != b"logged steps"


@pytest.mark.parametrize("command", [
    ["export", "mars", "--format", "bif"],
    ["import", "NET"],
    ["show", "mars"],
])
def test_single_file_outputs_are_not_replaced(command: list[str], tmp_path: Path, example_models: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / ("out.yaml" if command[0] == "import" else "out.png" if command[0] == "show" else "out.bif")
    target.write_text("precious", encoding="utf-8")
    args = [str(example_models / "asia.bif.gz") if a == "NET" else a for a in command]
    assert main([*args, "-o", str(target)]) == 1
    assert "already exists" in capsys.readouterr().err
    assert target.read_text(encoding="utf-8") == "precious"
    assert main([*args, "-o", str(target), "--force"]) == 0
    assert target.read_bytes() != b"precious"


def test_refuse_overwrite_names_every_existing_file(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.touch()
    b.touch()
    refuse_overwrite([tmp_path / "c"], False)
    refuse_overwrite([a], True)
    with pytest.raises(WriteError, match=r"2 outputs already exist \(.*a, .*b\)"):
        refuse_overwrite([a, b, tmp_path / "c"], False, "output")


def test_staged_folder_leaves_nothing_on_failure(tmp_path: Path) -> None:
    out = tmp_path / "new"
    with pytest.raises(RuntimeError):
        with staged_folder(out) as tmp:
            (tmp / "half.json").write_text("{", encoding="utf-8")
            assert tmp in PENDING
            raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == [] and not PENDING
    with staged_folder(out) as tmp:
        (tmp / "whole.json").write_text("{}", encoding="utf-8")
        assert not out.exists()  # nothing appears before the end
    assert [p.name for p in out.iterdir()] == ["whole.json"]
    assert [p.name for p in tmp_path.iterdir()] == ["new"]


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path: Path) -> None:
    p = tmp_path / "f.json"
    p.write_text("old", encoding="utf-8")

    def fail(fh: object) -> None:
        raise OSError(28, "No space left on device")

    with pytest.raises(WriteError, match="No space left"):
        atomic_write(p, fail)
    assert p.read_text(encoding="utf-8") == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.json"] and not PENDING


# -- Ctrl-C at several moments, in a subprocess ----------------------------------------------------------
def _geoplan(*args: str, env: dict[str, str] | None = None, python: tuple[str, ...] = (),
             **kw: Any) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, *python, "-m", "geoplan", *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _interrupt_when(proc: subprocess.Popen, marker: str | None, delay: float = 0.0) -> tuple[str, str]:
    """Send SIGINT once stderr shows ``marker`` (or at once); return stdout and all of stderr."""
    seen = []
    if marker is not None:
        assert proc.stderr is not None
        for line in proc.stderr:
            seen.append(line)
            if marker in line:
                break
        else:  # the command ended before the moment came
            pytest.fail(f"'{marker}' never appeared: {''.join(seen)}")
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    return out, "".join(seen) + err


def _check_interrupted(status: int, err: str, out_dir: Path) -> None:
    assert status == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = err.strip().splitlines()
    assert [ln for ln in lines if ln.startswith("interrupted")] == [lines[-1]], err
    parent = out_dir.parent
    assert not [p for p in parent.rglob("*") if "partial" in p.name or p.name.endswith(".tmp")]
    if out_dir.exists():
        for f in out_dir.iterdir():
            assert _complete(f), f


@pytest.mark.parametrize("moment,marker,delay", [
    # python -X importtime announces each module imported: interrupt amid geoplan's own imports
    ("while importing", "knowledge.errors", 0.0),
    ("while the kernels compile", "compiling the numba kernels", 0.5),
    ("during the mission", "step   2", 0.0),
    ("while the figures are drawn", "drawing", 0.2),
])
def test_ctrl_c_leaves_complete_files_or_none(moment: str, marker: str | None, delay: float, mars_pack: Path,
                                              tmp_path: Path) -> None:
    env = dict(os.environ)
    if moment == "while the kernels compile":
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")  # cold: the kernels compile
    out_dir = tmp_path / "run" / "out"
    proc = _geoplan("simulate", str(_small_mission(mars_pack, tmp_path, budget=12)), "-o", str(out_dir), env=env,
                    python=("-X", "importtime") if moment == "while importing" else ())
    out, err = _interrupt_when(proc, marker, delay)
    _check_interrupted(proc.returncode, err, out_dir)
    assert not out_dir.exists()  # every moment here is before the outputs are moved into place


def test_ctrl_c_keeps_what_was_there(mars_pack: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "notes.txt").write_text("mine", encoding="utf-8")
    proc = _geoplan("simulate", str(_small_mission(mars_pack, tmp_path, budget=12)), "-o", str(out_dir))
    _, err = _interrupt_when(proc, "drawing", 0.5)
    _check_interrupted(proc.returncode, err, out_dir)
    assert sorted(p.name for p in out_dir.iterdir()) == ["notes.txt"]


def test_closed_pipe_ends_quietly(mars_pack: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    cmd = (f"{sys.executable} -m geoplan simulate {_small_mission(mars_pack, tmp_path, budget=3)} "
           f"-q -o {out_dir} --figures none | head -1")
    done = subprocess.run(["bash", "-c", cmd], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.stdout.startswith("greedy: information gain"), done.stderr
    assert len(done.stdout.splitlines()) == 1
    # nothing but the mission file's own warnings (this small mission's camera reaches off the map)
    assert all(": warning: " in line or line.startswith("    hint:") for line in done.stderr.splitlines()), done.stderr
    assert sorted(p.name for p in out_dir.iterdir()) == ["mission.json", "timings.json"]
    assert all(_complete(p) for p in out_dir.iterdir())

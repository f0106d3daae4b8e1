"""Experiments: spec validation, the runner on every executor, resume after SIGKILL, failures, reports."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
import yaml

from geoplan.cli import main
from geoplan.experiments import (FIELDS, TIMING_FIELDS, load_experiment, load_summary, read_results, run_experiment,
                                 schema_path, without_timings, write_report)
from geoplan.experiments.report import ranking
from geoplan.planners import PlannerError, registry
from geoplan.planners.builtin import RandomPlanner
from knowledge.errors import GeoplanError, KnowledgeError
from missions import small_text

REPO = Path(__file__).resolve().parent.parent
PAPER_SPEC = REPO / "domains" / "mars" / "experiments" / "paper_tables.yaml"

SPEC = """\
geoplan-experiment: 1
name: tiny
pack: mission.yaml
policies:
  Random: random
  Greedy: {planner: greedy, options: {samples: 2}}
  MCTS-3: {planner: mcts, options: {iterations: 3, cp: 0.1}}
budgets: [4, 9]
trials: 2
seed: 5
"""


def _folder(tmp: Path, mars_pack: Path, spec: str = SPEC, **mission: Any) -> Path:
    (tmp / "mission.yaml").write_text(small_text(mars_pack, **mission), encoding="utf-8")
    (tmp / "spec.yaml").write_text(spec, encoding="utf-8")
    return tmp / "spec.yaml"


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory: pytest.TempPathFactory, mars_pack: Path) -> Path:
    return _folder(tmp_path_factory.mktemp("exp"), mars_pack)


def _sorted(rows: list[dict]) -> list[dict]:
    return sorted((without_timings(r) for r in rows), key=lambda r: (r["policy"], r["budget"], r["trial"]))


# -- experiment files ------------------------------------------------------------------
def test_the_paper_spec_loads_and_pairs_its_trials() -> None:
    spec = load_experiment(PAPER_SPEC)
    assert [p.name for p in spec.policies] == ["Random", "Fixed", "Greedy", "MCTS-50", "MCTS-100"]
    assert spec.budgets == [50.0, 70.0, 100.0] and spec.trials == 50
    assert spec.policy("MCTS-50").options == {"iterations": 50, "cp": 0.1}
    tasks = spec.tasks()
    assert len(tasks) == 750 and len({t.key for t in tasks}) == 750
    # trial i: one seed for every policy and budget
    by_trial: dict[int, set[int]] = {}
    for t in tasks:
        by_trial.setdefault(t.trial, set()).add(t.seed)
    assert all(seeds == {spec.seed + i} for i, seeds in by_trial.items())
    assert spec.reference is not None and spec.reference.get("accuracy", "Greedy", 100) == (451.95, 30.15)
    assert load_experiment("mars:paper_tables").fingerprint == spec.fingerprint


def test_paired_trials_meet_the_same_world_and_start(spec_path: Path) -> None:
    spec = load_experiment(spec_path).with_overrides(trials=2)
    from geoplan.experiments import run_task

    rows = [run_task(spec.mission, t) for t in spec.tasks()]
    starts: dict[int, set[tuple[int, ...]]] = {}
    for r in rows:
        assert r["error"] is None
        starts.setdefault(r["trial"], set()).add(tuple(r["start"]))
    assert all(len(s) == 1 for s in starts.values())
    assert starts[0] != starts[1]


def test_the_shipped_spec_and_schema_agree(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema", "--experiment", "--path"]) == 0
    assert capsys.readouterr().out.strip() == str(schema_path())
    schema = json.loads(schema_path().read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    data = yaml.safe_load(PAPER_SPEC.read_text(encoding="utf-8"))
    assert not list(validator.iter_errors(data))
    bad = dict(data, policies={"MCTS-2": {"planner": "mcts", "options": {"workers": 2}}})
    assert list(validator.iter_errors(bad))
    assert list(validator.iter_errors(dict(data, trials=0)))


def test_the_documented_spec_is_the_shipped_one() -> None:
    text = (REPO / "docs" / "experiments.md").read_text(encoding="utf-8")
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    documented, shipped = yaml.safe_load(block), yaml.safe_load(PAPER_SPEC.read_text(encoding="utf-8"))
    validator = jsonschema.Draft202012Validator(json.loads(schema_path().read_text(encoding="utf-8")))
    assert not list(validator.iter_errors(documented))
    norm = {name: p if isinstance(p, dict) else {"planner": p} for name, p in documented["policies"].items()}
    assert norm == shipped["policies"]
    assert {k: v for k, v in documented.items() if k not in ("policies", "description")} == \
        {k: v for k, v in shipped.items() if k not in ("policies", "description")}


@pytest.mark.parametrize("change, line, message, hint", [
    (("Random: random", "Random: randon"), 5, "policy 'Random' names the unknown planner 'randon'",
     "did you mean 'random'?"),
    (("{samples: 2}", "{sample: 2}"), 6, "planner 'greedy' (policy 'Greedy') has no option 'sample'",
     "did you mean 'samples'? options of 'greedy': samples"),
    (("{iterations: 3, cp: 0.1}", "{iterations: many}"), 7, "option 'iterations' of 'MCTS-3' is 'many', "
     "expected int", "of type int"),
    (("{iterations: 3, cp: 0.1}", "{iterations: 3, workers: 2}"), 7, "policy 'MCTS-3' sets 'workers'",
     "--workers"),
    (("{iterations: 3, cp: 0.1}", "{iterations: 0}"), 7, "option iterations=0 of planner 'mcts' is out of range", ""),
    (("budgets: [4, 9]", "budgets: [4, -9]"), 8, "a budget is -9, expected 0..inf", ""),
    (("budgets: [4, 9]", "budgets: [4, 4]"), 8, "the budget 4 is listed twice", ""),
    (("trials: 2", "trials: 0"), 9, "trials is 0, expected 1..1000000", ""),
    (("seed: 5", "sead: 5"), 10, "unknown key 'sead' in the experiment file", "did you mean 'seed'?"),
    (("pack: mission.yaml", "pack: nowhere"), 3, "the pack 'nowhere' is neither a folder", "mars"),
    (("  Random: random", "  Random one: random"), 5, "the policy name 'Random one' is not a plain name", ""),
    (("geoplan-experiment: 1", "geoplan-experiment: 2"), 1, "unsupported experiment format 2", ""),
])
def test_bad_specs_name_line_and_fix(tmp_path: Path, mars_pack: Path, change: tuple[str, str], line: int,
                                     message: str, hint: str) -> None:
    path = _folder(tmp_path, mars_pack, SPEC.replace(*change))
    with pytest.raises(KnowledgeError) as info:
        load_experiment(path)
    [d] = [d for d in info.value.diagnostics if message in d.message]
    assert d.path == str(path) and d.line == line and d.column >= 1
    assert hint in d.hint
    assert str(d).startswith(f"{path}:{line}:{d.column}: error: ")


def test_every_problem_is_reported_at_once(tmp_path: Path, mars_pack: Path) -> None:
    text = SPEC.replace("random\n", "randon\n").replace("trials: 2", "trials: -1").replace("budgets: [4, 9]\n", "")
    with pytest.raises(KnowledgeError) as info:
        load_experiment(_folder(tmp_path, mars_pack, text))
    messages = " | ".join(d.message for d in info.value.diagnostics)
    assert "unknown planner 'randon'" in messages and "trials is -1" in messages
    assert "lacks the required key 'budgets'" in messages


def test_a_bad_mission_is_reported_in_its_own_file(tmp_path: Path, mars_pack: Path) -> None:
    path = _folder(tmp_path, mars_pack)
    (tmp_path / "mission.yaml").write_text(small_text(mars_pack).replace("cost: 8", "cost: -8"), encoding="utf-8")
    with pytest.raises(KnowledgeError) as info:
        load_experiment(path)
    assert any(d.path.endswith("mission.yaml") and "cost of 'uv'" in d.message for d in info.value.diagnostics)


def test_overrides(spec_path: Path) -> None:
    spec = load_experiment(spec_path)
    quick = spec.with_overrides(trials=1, budgets=[3], policies=["MCTS-3", "Random"])
    assert [p.name for p in quick.policies] == ["MCTS-3", "Random"]
    assert [t.key for t in quick.tasks()] == [("MCTS-3", 3.0, 0), ("Random", 3.0, 0)]
    with pytest.raises(KnowledgeError, match="no policy 'Gredy'; did you mean 'Greedy'"):
        spec.with_overrides(policies=["Gredy"])
    with pytest.raises(KnowledgeError, match="at least 1 trial"):
        spec.with_overrides(trials=0)


def test_the_cli_reports_a_bad_spec_without_traceback(tmp_path: Path, mars_pack: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    path = _folder(tmp_path, mars_pack, SPEC.replace("{samples: 2}", "{samples: 2, depth: 3}"))
    assert main(["experiment", str(path), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert f"{path}:6:" in err and "has no option 'depth'" in err and "Traceback" not in err
    assert main(["report", str(tmp_path / "nothing")]) == 1
    assert "no results.jsonl" in capsys.readouterr().err


# -- the runner ------------------------------------------------------------------------
def test_pool_dask_and_serial_give_the_same_rows(spec_path: Path, tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    spec = load_experiment(spec_path)
    serial = run_experiment(spec, tmp_path / "serial", workers=1, progress=False, report=False)
    pool = run_experiment(spec, tmp_path / "pool", workers=2, progress=False, report=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      dashboard_address=None) as cluster:
        # by address, as --scheduler tcp://HOST:PORT does
        dask = run_experiment(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False,
                              report=False)
        with Client(cluster) as client:  # and with a client of one's own
            again = run_experiment(spec.with_overrides(trials=1), tmp_path / "dask-client", scheduler=client,
                                   progress=False, report=False)
    assert again.ran == 6 and _sorted(read_results(tmp_path / "dask-client" / "results.jsonl")[0]) == \
        [r for r in _sorted(read_results(tmp_path / "dask" / "results.jsonl")[0]) if r["trial"] == 0]
    assert (serial.executor, pool.executor, dask.executor) == ("serial", "local", "dask")
    assert serial.ran == pool.ran == dask.ran == 12
    rows = {name: read_results(tmp_path / name / "results.jsonl")[0] for name in ("serial", "pool", "dask")}
    assert all(set(FIELDS) <= set(r) for r in rows["pool"])
    assert all(r["error"] is None for r in rows["pool"])
    assert _sorted(rows["serial"]) == _sorted(rows["pool"]) == _sorted(rows["dask"])
    # the missions differ from each other: the comparison is not trivially true
    assert len({r["information_gain"] for r in rows["pool"]}) > 6
    assert not set(TIMING_FIELDS) & set(_sorted(rows["pool"])[0])


def test_a_worker_that_dies_is_recorded_and_the_others_complete(spec_path: Path) -> None:
    from experiment_helpers import die_at_trial_one
    from geoplan.experiments.executors import DIED, _local, _serial

    spec = load_experiment(spec_path).with_overrides(policies=["Random"], trials=3)
    outcomes = list(_local(spec.mission, spec.tasks(), 2, run=die_at_trial_one))
    rows = {task.key: row for task, row, _ in outcomes if row is not None}
    assert len(outcomes) == len(rows) == 6
    assert all(rows[k]["error"] == DIED for k in rows if k[2] == 1)
    good = {k: r for k, r in rows.items() if k[2] != 1}
    assert len(good) == 4 and all(r["error"] is None for r in good.values())
    alone = {t.key: r for t, r, _ in _serial(spec.mission, [t for t in spec.tasks() if t.trial != 1]) if r is not None}
    assert _sorted(list(good.values())) == _sorted(list(alone.values()))


def test_results_do_not_depend_on_planner_parallelism(spec_path: Path) -> None:
    from geoplan.experiments import Policy, Task, run_task

    spec = load_experiment(spec_path)
    # the runner switches 'workers' off: the row says the options given, the mission runs on one core
    task = Task(Policy("MCTS-3", "mcts", {"iterations": 3, "workers": 2}), 4.0, 0, 5)
    plain = Task(Policy("MCTS-3", "mcts", {"iterations": 3}), 4.0, 0, 5)
    a, b = run_task(spec.mission, task), run_task(spec.mission, plain)
    assert a["error"] is None
    assert {k: v for k, v in without_timings(a).items() if k != "options"} == \
        {k: v for k, v in without_timings(b).items() if k != "options"}


def test_an_outdir_with_results_needs_resume(spec_path: Path, tmp_path: Path) -> None:
    spec = load_experiment(spec_path).with_overrides(trials=1, policies=["Random"])
    first = run_experiment(spec, tmp_path, workers=1, progress=False, report=False)
    assert first.ran == 2
    with pytest.raises(GeoplanError, match="already holds results; add --resume"):
        run_experiment(spec, tmp_path, workers=1, progress=False, report=False)
    again = run_experiment(spec, tmp_path, workers=1, resume=True, progress=False, report=False)
    assert (again.ran, again.already_done) == (0, 2)
    more = run_experiment(spec.with_overrides(trials=2), tmp_path, workers=1, resume=True, progress=False,
                          report=False)
    assert (more.ran, more.already_done) == (2, 2)
    from dataclasses import replace

    with pytest.raises(GeoplanError, match="base seed 5, the experiment says 6"):
        run_experiment(replace(spec, seed=6), tmp_path, workers=1, resume=True, progress=False, report=False)
    with pytest.raises(GeoplanError, match="policy 'Random' was random"):
        changed = replace(spec, policies=[replace(spec.policies[0], planner="greedy")])
        run_experiment(changed, tmp_path, workers=1, resume=True, progress=False, report=False)
    # the rows themselves are checked too, should experiment.json be lost
    (tmp_path / "experiment.json").unlink()
    with pytest.raises(GeoplanError, match="trial 0 was played with seed 5, this experiment gives it 6"):
        run_experiment(replace(spec, seed=6), tmp_path, workers=1, resume=True, progress=False, report=False)


def test_a_run_killed_by_sigkill_resumes_with_every_mission_once(tmp_path: Path, mars_pack: Path) -> None:
    spec_text = SPEC.replace("trials: 2", "trials: 6").replace("budgets: [4, 9]", "budgets: [9]") \
        .replace("iterations: 3,", "iterations: 20,")
    path = _folder(tmp_path, mars_pack, spec_text)
    out = tmp_path / "out"
    results = out / "results.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "geoplan.cli", "experiment", str(path), "-o", str(out),
                             "--workers", "1", "--quiet", "--no-report"], cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:  # pragma: no cover
            os.killpg(proc.pid, signal.SIGKILL)
    before, _ = read_results(results)
    assert 3 <= len(before) < 18
    # a last line cut short by the kill is removed, and nothing else
    with open(results, "ab") as fh:
        fh.write(b'{"policy": "Random", "bud')
    summary = run_experiment(load_experiment(path), out, workers=1, resume=True, progress=False, report=False)
    assert summary.already_done == len(before) and summary.ran == 18 - len(before)
    assert any("cut short" in n for n in summary.notes)
    lines = [json.loads(line) for line in results.read_text().splitlines()]
    keys = [(r["policy"], r["budget"], r["trial"]) for r in lines]
    assert len(keys) == len(set(keys)) == 18
    # the resumed rows are those an uninterrupted run gives
    whole = run_experiment(load_experiment(path), tmp_path / "whole", workers=1, progress=False, report=False)
    assert whole.ran == 18
    assert _sorted(lines) == _sorted(read_results(tmp_path / "whole" / "results.jsonl")[0])


class _Flaky(RandomPlanner):
    """The random planner, failing at its first step in about half of the seeds."""

    name = "flaky"

    def __init__(self, mission: Any, rng: np.random.Generator, fail: bool = True) -> None:
        super().__init__(mission, rng)
        self.fail = fail
        self.doomed = fail and rng.random() < 0.5

    def plan(self, state: Any) -> Any:
        if self.doomed:
            raise RuntimeError("flaky failure")
        return super().plan(state)


def test_a_failing_mission_is_recorded_and_the_others_complete(tmp_path: Path, mars_pack: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry._REGISTERED, "flaky", _Flaky)
    text = SPEC.replace("Random: random", "Flaky: flaky").replace("trials: 2", "trials: 6") \
        .replace("budgets: [4, 9]", "budgets: [4]")
    spec = load_experiment(_folder(tmp_path, mars_pack, text))
    summary = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    rows, _ = read_results(tmp_path / "out" / "results.jsonl")
    assert summary.ran == len(rows) == 18
    failed = [r for r in rows if r["error"]]
    assert 0 < len(failed) < 6 and summary.failures == len(failed)
    assert all(r["policy"] == "Flaky" and r["error"] == "RuntimeError: flaky failure" and r["information_gain"] is None
               and "flaky failure" in r["traceback"] for r in failed)
    assert all(r["information_gain"] is not None for r in rows if not r["error"])
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Failed missions" in report and "RuntimeError: flaky failure" in report
    # the failed missions run again with --retry-failed (here the planner no longer fails)
    monkeypatch.setitem(registry._REGISTERED, "flaky", lambda mission, rng, fail=True: _Flaky(mission, rng, fail=False))
    again = run_experiment(spec, tmp_path / "out", workers=1, resume=True, retry_failed=True, progress=False,
                           report=False)
    assert again.ran == len(failed) and again.failures == 0
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 18 and not any(r["error"] for r in rows)


# -- reports -------------------------------------------------------------------------
REFERENCE = """\
geoplan-reference: 1
source: a made-up table
trials: 4
metrics:
  information_gain:
    Random: {4: [0.5, 0.2], 9: [1.0, 0.3]}
    Greedy: {4: [2.0, 0.5], 9: [3.0, 0.5]}
  accuracy:
    Greedy: {9: [52.0, 1.0]}
"""


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory, mars_pack: Path) -> Path:
    tmp = tmp_path_factory.mktemp("report")
    (tmp / "reference.yaml").write_text(REFERENCE, encoding="utf-8")
    text = SPEC.replace("trials: 2", "trials: 4").replace("seed: 5", "seed: 0\nreference: reference.yaml")
    spec = load_experiment(_folder(tmp, mars_pack, text))
    run_experiment(spec, tmp / "out", workers=1, progress=False)
    return tmp / "out"


def test_the_report_computes_what_it_says(small_run: Path) -> None:
    from scipy.stats import wilcoxon

    rows, _ = read_results(small_run / "results.jsonl")
    summary = load_summary(small_run)
    assert summary.policies == ["Random", "Greedy", "MCTS-3"] and summary.budgets == [4.0, 9.0]
    assert summary.uniform_accuracy == pytest.approx(12 * 12 / 3)

    def values(policy: str, budget: float, metric: str) -> np.ndarray:
        got = sorted((r["trial"], r[metric]) for r in rows if r["policy"] == policy and r["budget"] == budget)
        return np.array([v for _, v in got])

    x = values("Greedy", 9.0, "information_gain")
    cell = summary.cell("information_gain", "Greedy", 9.0)
    assert cell.n == 4 and cell.mean == pytest.approx(x.mean()) and cell.sd == pytest.approx(x.std(ddof=1))
    assert cell.paper == (3.0, 0.5)
    assert cell.z == pytest.approx((x.mean() - 3.0) / np.sqrt(x.var(ddof=1) / 4 + 0.25 / 4))
    assert summary.cell("accuracy", "Random", 9.0).paper is None
    d = values("MCTS-3", 9.0, "accuracy") - values("Random", 9.0, "accuracy")
    pr = summary.pair("accuracy", 9.0, "Random", "MCTS-3")
    assert pr.n == 4 and pr.mean == pytest.approx(d.mean()) and pr.se == pytest.approx(d.std(ddof=1) / 2)
    assert (pr.wins, pr.ties, pr.losses) == (int((d > 0).sum()), int((d == 0).sum()), int((d < 0).sum()))
    assert pr.p == pytest.approx(wilcoxon(d[d != 0]).pvalue)
    cells = {p: summary.cell("information_gain", p, 4.0) for p in summary.policies}
    means = {p: c.mean for p, c in cells.items() if c.mean is not None}
    assert len(means) == len(cells)
    assert ranking(summary, "information_gain", 4.0) == sorted(means, key=lambda p: -means[p])
    assert ranking(summary, "information_gain", 4.0, paper=True) == ["Greedy", "Random"]


def test_the_report_files(small_run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("report.md", "tables.csv", "paired.csv"):
        (small_run / name).unlink()
    assert main(["report", str(small_run)]) == 0
    printed = capsys.readouterr().out
    md = (small_run / "report.md").read_text()
    summary = load_summary(small_run)
    c = summary.cell("information_gain", "Greedy", 9.0)
    assert f"| {c.mean:.2f} ({c.sd:.2f}) | 3.00 (0.50) | {c.z:.1f} |" in md
    assert "## Rankings" in md and "Greedy > Random" in md  # the paper's ranking at budget 4
    pr = summary.pair("information_gain", 9.0, "Random", "Greedy")
    assert pr.mean is not None and pr.se is not None
    assert f"| 9 | Random | Greedy | 4 | {pr.mean:.2f} ({pr.se:.2f}) | {pr.mean / pr.se:.1f} | " in md
    assert "## Paired comparisons" in md and "## Time" in md and "## Budget spent per sensor" in md
    with open(small_run / "tables.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 2 * 3 * 2
    row = next(r for r in table if (r["metric"], r["policy"], r["budget"]) == ("information_gain", "Greedy", "9"))
    assert float(row["mean"]) == pytest.approx(c.mean) and float(row["paper_mean"]) == 3.0
    with open(small_run / "paired.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 2 * 2 * 3
    for fig in ("budget.png", "distributions.png", "paired.png"):
        data = (small_run / "figures" / fig).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
        assert f"figures/{fig}" in md and fig in printed
    assert write_report(small_run, figures=False)[0].name == "report.md"


def test_a_bad_reference_file_is_reported(tmp_path: Path, mars_pack: Path) -> None:
    (tmp_path / "reference.yaml").write_text(REFERENCE.replace("[0.5, 0.2]", "[0.5]"), encoding="utf-8")
    path = _folder(tmp_path, mars_pack, SPEC + "reference: reference.yaml\n")
    with pytest.raises(KnowledgeError) as info:
        load_experiment(path)
    [d] = info.value.diagnostics
    assert d.path.endswith("reference.yaml") and d.line == 6
    assert "must be [mean, standard deviation]" in d.message

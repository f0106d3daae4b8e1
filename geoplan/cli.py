"""The ``geoplan`` command line.

Every sub-command has ``--help``.  Bad input ends in a clear message and a non-zero exit
status, never a traceback: 1 for invalid input, 2 for wrong usage.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

from knowledge.errors import GeoplanError, KnowledgeError

if TYPE_CHECKING:  # pragma: no cover
    from geoplan.rover import Pose

__all__ = ["main", "build_parser"]

log = logging.getLogger(__name__)


def _grid(text: str) -> tuple[int, int]:
    try:
        r, c = text.lower().split("x")
        rows, cols = int(r), int(c)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a grid size; write ROWSxCOLS, e.g. 3x3") from None
    if rows < 1 or cols < 1:
        raise argparse.ArgumentTypeError(f"'{text}': a grid needs at least 1x1 cells")
    return rows, cols


def _budget(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a budget; give a number, e.g. 100") from None
    if not (value >= 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"a budget must be a finite number >= 0, not {text}")
    return value


def _evidence(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"'{text}' is not evidence; write VARIABLE=STATE, e.g. 'U[0,0]=high'")
    var, state = text.split("=", 1)
    return var.strip(), state.strip()


# -- commands ----------------------------------------------------------------------------
def cmd_validate(args: argparse.Namespace) -> int:
    from geoplan.mission import is_mission_file, resolve_mission_path, validate_mission
    from geoplan.sources import resolve_source
    from knowledge.loader import resolve_path, validate

    status = 0
    for source in args.paths:
        try:
            where = resolve_source(source)
            # a folder is a pack: its knowledge file, and its mission.yaml when it has one
            checks: list[tuple[Path, Callable[[Path], list]]] = []
            if where.is_dir():
                checks.append((resolve_path(where), validate))
                if (where / "mission.yaml").is_file():
                    checks.append((resolve_mission_path(where), validate_mission))
            elif is_mission_file(where):
                checks.append((where, validate_mission))
            else:
                checks.append((resolve_path(where), validate))
        except KnowledgeError as exc:
            print(exc, file=sys.stderr)
            status = 1
            continue
        shown: set[str] = set()
        for path, check in checks:
            diags = [d for d in check(path) if str(d) not in shown]  # a pack's knowledge errors once
            shown.update(str(d) for d in diags)
            errors = [d for d in diags if d.severity == "error"]
            for d in diags:
                print(d, file=sys.stderr)
            if errors:
                print(f"{path}: {len(errors)} error(s)", file=sys.stderr)
                status = 1
            elif not args.quiet:
                print(f"{path}: valid")
    return status


def cmd_show(args: argparse.Namespace) -> int:
    from geoplan.sources import load_source

    from geoplan.files import refuse_overwrite

    if args.output:
        refuse_overwrite([args.output], args.force)
    model = load_source(args.path)
    print(model.summary())
    if args.output:
        from geoplan.plots.network import draw_network

        draw_network(model, args.output, grid=args.grid)
        print(f"wrote {args.output}")
    return 0


def cmd_query(args: argparse.Namespace) -> int:
    from geoplan.query import run_query

    evidence: dict[str, str] = {}
    for node, state in args.evidence:
        if node in evidence:
            raise GeoplanError(f"'{node}' is given twice as evidence; a node has one state (a repeated "
                               f"reading is its own node, e.g. '{node}@1')")
        evidence[node] = state
    result = run_query(args.path, evidence, args.target, grid=args.grid,
                       instances=args.instances, engine=args.engine)
    if args.json:
        print(json.dumps(result, indent=None))
    else:
        for var, dist in result.items():
            print(var)
            for state, p in dist.items():
                print(f"  {state:<20} {p:.6f}")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from knowledge.interchange import import_network, to_yaml

    from geoplan.files import atomic_write, refuse_overwrite

    refuse_overwrite([args.output], args.force)
    model = import_network(args.network)
    text = to_yaml(model).encode("utf-8")
    atomic_write(args.output, lambda fh: fh.write(text), "knowledge file")
    print(f"wrote {args.output} ({len(model.variables)} variables)")
    if Path(args.network).name.lower().removesuffix(".gz").endswith(".uai"):
        print("note: UAI holds no state names: the states are named s0, s1, ... in the file's order",
              file=sys.stderr)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from geoplan.sources import load_source
    from knowledge.interchange import export_network

    from geoplan.files import refuse_overwrite

    refuse_overwrite([args.output], args.force)
    model = load_source(args.path)
    export_network(model, args.output, args.format, grid=args.grid)
    print(f"wrote {args.output}")
    if args.format == "uai":
        print("note: UAI holds no state names: the states are numbered 0, 1, ... in the order of each "
              "variable's 'states'", file=sys.stderr)
    return 0


def _pose(text: str) -> "Pose":
    from geoplan.rover import Pose

    try:
        x, y, h = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a pose; write X,Y,HEADING, e.g. 3,5,0") from None
    if not 0 <= h <= 7:
        raise argparse.ArgumentTypeError(f"heading {h} is not in 0..7 (0 east, counter-clockwise)")
    return Pose(x, y, h)


def _options(pairs: list[str]) -> dict:
    out: dict = {}
    for pair in pairs:
        if "=" not in pair:
            raise GeoplanError(f"planner option '{pair}' must be NAME=VALUE, e.g. samples=20")
        k, v = pair.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def _planner_options(args: argparse.Namespace) -> dict:
    """The ``--option`` pairs, checked against the planner's declared options before any work."""
    from geoplan.planners import PlannerError, planner_options
    from geoplan.planners.options import OptionError, check_options

    options = _options(args.option)
    try:
        return check_options(args.planner, planner_options(args.planner), options)
    except OptionError as exc:
        raise PlannerError(str(exc)) from None


def _mission(path: str):
    from geoplan.mission import load_mission
    from geoplan.sources import resolve_source

    mission = load_mission(resolve_source(path))
    for w in mission.warnings:  # never silent: a mission with warnings still runs, and says so
        print(w, file=sys.stderr)
    return mission


def cmd_simulate(args: argparse.Namespace) -> int:
    from geoplan.files import refuse_overwrite, staged_folder
    from geoplan.report import output_names, write_mission_outputs

    out = Path(args.output)
    figures = _figures(args)
    if out.exists() and not out.is_dir():
        raise GeoplanError(f"{out}: not a folder; give a folder for the mission's outputs")
    refuse_overwrite([out / name for name in output_names(figures)], args.force, "output")  # before any work
    with _compile_notice(args):
        return _simulate(args, out, figures)


def _compile_notice(args: argparse.Namespace):
    """Within the block, numba's compilations are announced (:mod:`geoplan._progress`)."""
    from geoplan._progress import compile_notice

    return compile_notice(quiet=bool(getattr(args, "quiet", False)))


def _simulate(args: argparse.Namespace, out: Path, figures: list[str]) -> int:
    from geoplan.files import staged_folder
    from geoplan.report import write_mission_outputs
    from geoplan.simulate import run_mission

    options = _planner_options(args)
    mission = _mission(args.path)
    if args.budget is not None:
        mission = mission.with_budget(args.budget)
    tty = sys.stderr.isatty() and not args.quiet

    def progress(e: dict) -> None:
        line = (f"step {e['step']:3d}  {e['action']:<16} budget left {e['budget_left']:6.1f}  "
                f"IG {e['information_gain']:8.3f} bits  accuracy {e['accuracy']:8.2f}")
        if tty:
            print("\r" + line, end="", file=sys.stderr, flush=True)
        elif not args.quiet:
            print(line, file=sys.stderr)

    explain = (lambda step, diag: print(f"step {step}:\n{_explain(diag)}", file=sys.stderr)) \
        if args.explain else None
    observe = None
    if args.camera == "render":
        from geoplan.perception import Perception, load_perception, render_observer

        from geoplan.mission import resolve_mission_path
        from geoplan.sources import resolve_source

        pack = Path(mission.source or resolve_mission_path(resolve_source(args.path))).parent
        observe = render_observer(Perception(load_perception(args.perception or pack, mission.model)))
    result = run_mission(mission, args.planner, args.seed, options, progress, explain, observe, engine=args.engine)
    if tty:
        print(file=sys.stderr)
    f = result.log["final"]

    def summary() -> None:  # printed before the (slower) figures are drawn
        print(f"{args.planner}: information gain {f['information_gain']:.3f} bits, accuracy {f['accuracy']:.2f} "
              f"(uniform {f['uniform_accuracy']:.2f}) after {f['steps']} steps", flush=True)
        if figures and not args.quiet:
            print(f"drawing {', '.join(figures)} ...", file=sys.stderr, flush=True)

    with staged_folder(out) as tmp:
        files = write_mission_outputs(result, mission, tmp, figures=figures, before_figures=summary)
    for path in files:
        print(f"wrote {out / path.name}")
    return 0


def _perception_module():
    try:
        import geoplan.perception as perception
    except ImportError as exc:  # scikit-image is an optional extra
        raise GeoplanError(f"perception needs scikit-image ({exc}); install it with pip install 'geoplan[perception]'") \
            from None
    return perception


def cmd_perceive(args: argparse.Namespace) -> int:
    from geoplan.sources import load_source

    perception = _perception_module()
    model = load_source(args.domain)
    where = Path(args.domain)
    config = perception.load_perception(where.parent if where.is_file() else args.domain, model)
    ground = perception.read_image(args.ground) if args.ground else None
    pipeline = perception.Perception(config, ground)
    image = perception.read_image(args.image)
    result, rocks = pipeline.perceive(image)
    print(f"{args.image}: {len(rocks)} rock(s)")
    for k, rock in enumerate(rocks, start=1):
        cats = ", ".join(f"{f.variable}={f.states[rock.categories[f.variable]]}" for f in config.features.values())
        print(f"  rock {k}: centroid ({rock.centroid[1]:.1f}, {rock.centroid[0]:.1f}) px, {rock.pixels} px; "
              f"circularity {rock.circularity:.3f}, size {rock.size:.2f} sub-cells^2, colour {rock.colour:.3f}; {cats}")
    if args.output:
        from geoplan.perception.overlay import write_overlay

        write_overlay(image, result, rocks, args.output)
        print(f"wrote {args.output}")
    return 0


def _figures(args: argparse.Namespace) -> list[str]:
    """The figures ``simulate`` draws: ``--figures`` (comma-separated, ``none``), plus ``--animate``."""
    from geoplan.report import FIGURES

    if args.figures is None:
        chosen = ["truth", "belief", "metrics"]
    else:
        chosen = [f.strip() for f in args.figures.split(",") if f.strip() and f.strip() != "none"]
        for f in chosen:
            if f not in FIGURES:
                raise GeoplanError(f"--figures: unknown figure '{f}'{_did_you_mean(f, FIGURES)} "
                                   f"(figures: {', '.join(FIGURES)}, or none)")
    if args.animate and "animation" not in chosen:
        chosen.append("animation")
    return [f for f in FIGURES if f in chosen]


def _did_you_mean(word: str, choices: Sequence[str]) -> str:
    import difflib

    close = difflib.get_close_matches(word, list(choices), n=1)
    return f"; did you mean '{close[0]}'?" if close else ""


def cmd_init(args: argparse.Namespace) -> int:
    from geoplan.files import refuse_overwrite

    refuse_overwrite([args.state], args.force, "state file")  # before importing the engine
    from geoplan.onboard import init_state

    options = _planner_options(args)
    mission = _mission(args.path)
    with _compile_notice(args):
        state = init_state(mission, args.state, seed=args.seed, budget=args.budget, planner=args.planner,
                           options=options)
    print(f"wrote {args.state}: mission {mission.name}, planner {_settings_line(state.planner)}, seed {state.seed}, "
          f"budget {state.budget:g}, entropy {state.initial_entropy:.3f} bits")
    return 0


def _settings_line(settings: dict) -> str:
    opts = ", ".join(f"{k}={v}" for k, v in settings.get("options", {}).items())
    return settings["name"] + (f" ({opts})" if opts else "")


def cmd_status(args: argparse.Namespace) -> int:
    from geoplan.state import load_state

    mission = _mission(args.path)
    state = load_state(args.state, mission)
    belief = state.belief
    h = belief.entropy()
    known: dict[str, int] = {}
    for plate, _, _ in state.rmap.known:
        known[plate] = known.get(plate, 0) + 1
    info = {
        "mission": state.mission, "engine": belief.engine, "steps": len(state.log),
        "budget_left": round(state.budget, 12), "targets": belief.targets,
        "initial_entropy": round(state.initial_entropy, 9), "entropy": round(h, 9),
        "information_gain": round(state.initial_entropy - h, 9),
        "instances": known, "subcells_searched": int(state.rmap.searched.sum()),
        "last_action": state.log[-1]["action"] if state.log else None,
        "planner": state.planner, "seed": state.seed, "fingerprint": state.fingerprint,
    }
    if args.figure:
        _status_figure(mission, state, args.figure, args.force, args.pose)
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"{args.state}: mission {info['mission']} ({info['engine']} engine), {info['steps']} step(s), "
          f"budget left {state.budget:g}")
    print(f"  planner {_settings_line(state.planner)}, seed {state.seed}")
    print(f"  targets {', '.join(belief.targets)}: entropy {h:.3f} bits of {state.initial_entropy:.3f} "
          f"(information gain {info['information_gain']:.3f} bits)")
    print(f"  instances known: {', '.join(f'{k} {v}' for k, v in sorted(known.items())) or 'none'}; "
          f"{info['subcells_searched']} sub-cells searched")
    if info["last_action"]:
        print(f"  last action: {info['last_action']}")
    if args.figure:
        print(f"wrote {args.figure}")
    return 0


def _status_figure(mission, state, path: str, force: bool, pose: "Pose | None" = None) -> None:
    """Draw the state's belief with the simulator's belief figure (geoplan.plots.mission.plot_belief)."""
    from geoplan.files import PENDING, refuse_overwrite
    from geoplan.onboard import state_result
    from geoplan.plots.mission import plot_belief

    out = Path(path)
    refuse_overwrite([out], force, "figure")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise GeoplanError(f"{out}: give the figure a .png, .pdf or .svg name")
    if not out.parent.is_dir():
        raise GeoplanError(f"{out.parent}: no such folder for the figure")
    result = state_result(mission, state, pose)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")  # complete or absent, also on Ctrl-C
    PENDING.add(tmp)
    try:
        plot_belief(result, mission, tmp)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
        PENDING.discard(tmp)


def cmd_plan(args: argparse.Namespace) -> int:
    from geoplan.onboard import plan_step
    from geoplan.rover import apply_motion

    # the planner and options default to the state's; given, plan_step checks them against it
    options = _planner_options(args) if args.planner is not None else (_options(args.option) or None)
    mission = _mission(args.path)
    diagnostics: list[dict] = []
    action = plan_step(mission, args.state, args.pose, args.planner, args.budget, options,
                       diagnostics if args.explain else None)
    for diag in diagnostics:
        print(_explain(diag), file=sys.stderr)
    after = apply_motion(args.pose, action.motion)
    if args.json:
        print(json.dumps({"action": action.name, "motion": action.motion.name, "sensor": action.sensor,
                          "pose_after": [after.x, after.y, after.heading], "cost": mission.cost(action)}))
    else:
        print(action.name)
    return 0


def _explain(diag: dict) -> str:
    """The root children of a decision: visits, mean reward, UCB."""
    lines = [f"  {'action':<18} {'visits':>7} {'mean reward':>12} {'UCB':>10}   ({diag['iterations']} iterations)"]
    for r in diag["root"]:
        lines.append(f"  {r['action']:<18} {r['visits']:>7d} {r['mean']:>12.6f} {r['ucb']:>10.6f}")
    return "\n".join(lines)


def cmd_observe(args: argparse.Namespace) -> int:
    from geoplan.onboard import find_action, observe_step
    from geoplan.sensors import observation_from_json

    mission = _mission(args.path)
    action = find_action(mission, args.action)
    obs = None
    if args.reading:
        try:
            data = json.loads(Path(args.reading).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise GeoplanError(f"{args.reading}: cannot read the reading ({exc})") from None
        obs = observation_from_json(data)
    entry = observe_step(mission, args.state, args.pose, action, obs)
    print(json.dumps(entry))
    return 0


def cmd_planners(args: argparse.Namespace) -> int:
    from geoplan._cli_help import planners_listing

    print(planners_listing())
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from knowledge.schema import schema_path

    path = schema_path()
    if args.mission:
        from geoplan.schema import mission_schema_path

        path = mission_schema_path()
    elif args.experiment:
        from geoplan.experiments import schema_path as experiment_schema

        path = experiment_schema()
    print(path if args.path else path.read_text(encoding="utf-8"))
    return 0


def cmd_experiment(args: argparse.Namespace) -> int:
    from geoplan.experiments import load_experiment, run_experiment

    if args.workers is not None and args.workers < 1:
        raise GeoplanError(f"--workers {args.workers}: give at least 1 worker process")
    if args.retry_failed and not args.resume:
        raise GeoplanError("--retry-failed completes an earlier run: add --resume")
    spec = load_experiment(args.spec).with_overrides(args.trials, args.budgets, args.policies)
    try:
        summary = run_experiment(spec, args.output, workers=args.workers, scheduler=args.scheduler,
                                 resume=args.resume, retry_failed=args.retry_failed, progress=not args.quiet,
                                 report=not args.no_report)
    except KeyboardInterrupt:
        print(f"interrupted: the finished missions are in {Path(args.output) / 'results.jsonl'}; run the same "
              "command with --resume to complete them", file=sys.stderr)
        return 130
    for note in summary.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"{spec.name}: {summary.ran} mission(s) run ({summary.failures} failed), {summary.already_done} already "
          f"done, {summary.missing} missing, of {summary.planned}; {summary.wall_seconds:.1f} s wall "
          f"({summary.executor}" + (f", {summary.workers} worker(s))" if summary.workers else ")"))
    print(f"wrote {Path(args.output) / 'results.jsonl'}")
    if not args.no_report:
        print(f"wrote {Path(args.output) / 'report.md'}")
    if summary.missing:
        print(f"{summary.missing} mission(s) did not run: complete them with --resume", file=sys.stderr)
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from geoplan.experiments import write_report

    for path in write_report(args.outdir, figures=not args.no_figures):
        print(f"wrote {path}")
    return 0


#: the commands that run numba kernels (a first run compiles them)
_JIT_COMMANDS = frozenset({"plan", "observe", "query"})  # simulate and init: after their refusals


# -- the parser --------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    from geoplan import __version__

    from geoplan._cli_help import SuggestingParser, planners_epilog
    from geoplan.planners.options import planner_names

    p = SuggestingParser(
        prog="geoplan",
        description="Autonomous science: validate, draw and query domain knowledge; plan sensing missions.",
    )
    p.add_argument("--version", action="version", version=f"geoplan {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log what happens")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    def add(name: str, func: Callable[[argparse.Namespace], int], help: str, epilog: str | None = None
            ) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help, description=help, epilog=epilog)
        sp.set_defaults(func=func)
        return sp

    sp = add("validate", cmd_validate, "check knowledge and mission files; print every problem with its line")
    sp.add_argument("paths", nargs="+", metavar="PATH",
                    help="knowledge file, mission file, domain-pack folder (both files) or built-in pack name")
    sp.add_argument("-q", "--quiet", action="store_true", help="print nothing for valid files")

    sp = add("show", cmd_show, "summarise a knowledge model and draw its network")
    sp.add_argument("path", metavar="PATH", help="knowledge file, domain pack, pack name or network file")
    sp.add_argument("--grid", type=_grid, metavar="RxC", help="draw a small tiled grid with its spatial links")
    sp.add_argument("-o", "--output", metavar="FILE", help="figure to write (.png or .svg)")
    sp.add_argument("--force", action="store_true", help="replace FILE if it exists")

    sp = add("query", cmd_query, "posterior of target nodes given evidence")
    sp.add_argument("path", metavar="PATH", help="knowledge file, domain pack, pack name or network file")
    sp.add_argument("--evidence", "-e", type=_evidence, action="append", default=[], metavar="VAR=STATE",
                    help="observed state of a node (repeatable); tiled nodes are named like 'U[0,1]'")
    sp.add_argument("--target", "-t", action="append", required=True, metavar="VAR",
                    help="node whose posterior is wanted (repeatable)")
    sp.add_argument("--grid", type=_grid, metavar="RxC", help="tile the domain over this grid")
    sp.add_argument("--instances", type=int, default=None, metavar="N",
                    help="instances per cell of each instance plate when tiled (default: those the "
                         "evidence names)")
    sp.add_argument("--json", action="store_true", help='print {"VAR": {"state": probability}}')
    sp.add_argument("--engine", choices=["exact", "loopy", "online"], default="exact",
                    help="exact: pgmpy variable elimination (default); loopy: loopy belief propagation; "
                         "online: the planners' online engine, evidence folded in the order given")

    sp = add("import", cmd_import, "convert a BIF, XMLBIF, NET or UAI network into a knowledge file")
    sp.add_argument("network", metavar="NET", help="a .bif, .xmlbif, .net or .uai file (optionally .gz)")
    sp.add_argument("-o", "--output", required=True, metavar="FILE", help="knowledge file to write")
    sp.add_argument("--force", action="store_true", help="replace FILE if it exists")

    sp = add("export", cmd_export, "write a knowledge model in an interchange format")
    sp.add_argument("path", metavar="PATH", help="knowledge file, domain pack, pack name or network file")
    sp.add_argument("--format", "-f", required=True, choices=["bif", "xmlbif", "uai", "net"])
    sp.add_argument("--grid", type=_grid, metavar="RxC", help="export the tiled network over this grid")
    sp.add_argument("-o", "--output", required=True, metavar="FILE", help="file to write")
    sp.add_argument("--force", action="store_true", help="replace FILE if it exists")

    planners = planner_names()  # read from the metadata: nothing imported
    planner_help = f"planner: {', '.join(planners)} (default greedy)"
    sp = add("simulate", cmd_simulate, "run a simulated mission; write its log and figures", planners_epilog())
    sp.add_argument("path", metavar="PATH", help="domain pack (with mission.yaml), mission file or pack name")
    sp.add_argument("--planner", "-p", default="greedy", metavar="NAME", help=planner_help)
    sp.add_argument("--budget", "-b", type=_budget, help="sensing budget (default: the mission file's)")
    sp.add_argument("--seed", "-s", type=int, default=0, help="seed of the world, sensors and planner")
    sp.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="planner option, e.g. samples=20 (repeatable)")
    sp.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for mission.json and figures")
    sp.add_argument("--animate", action="store_true", help="also write a GIF of the belief evolving")
    sp.add_argument("--figures", metavar="LIST",
                    help="figures to draw, comma-separated: truth,belief,metrics,animation or none "
                         "(default truth,belief,metrics)")
    sp.add_argument("--force", action="store_true", help="replace outputs already in OUTDIR")
    sp.add_argument("--explain", action="store_true",
                    help="print each decision's root children (visits, mean reward, UCB) on stderr (mcts)")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    sp.add_argument("--engine", choices=["auto", "tree", "cluster"], default="auto",
                    help="belief engine: the tree engine where the knowledge fits it (auto), or the general one")
    sp.add_argument("--camera", choices=["ideal", "render"], default="ideal",
                    help="ideal: readings drawn from the sensor models (default); render: the camera renders "
                         "images and perception reads them (needs geoplan[perception])")
    sp.add_argument("--perception", metavar="PATH", help="perception file for --camera render (default: the "
                    "pack's perception.yaml)")

    sp = add("perceive", cmd_perceive, "find the rocks in a camera image and their feature categories")
    sp.add_argument("image", metavar="IMAGE", help="camera image (PNG, JPEG, ...) of the camera's size")
    sp.add_argument("--domain", required=True, metavar="PATH", help="domain pack (with perception.yaml) or pack name")
    sp.add_argument("--ground", metavar="IMAGE", help="bare-ground training image (default: one rendered from the "
                    "pack's scene ranges)")
    sp.add_argument("-o", "--output", metavar="FILE", help="overlay to write: superpixel borders, rock/shadow labels")

    sp = add("init", cmd_init, "start an on-board mission: write an empty state file")
    sp.add_argument("path", metavar="PATH", help="domain pack or mission file")
    sp.add_argument("--state", "--belief", dest="state", required=True, metavar="FILE", help="state file to write")
    sp.add_argument("--force", action="store_true",
                    help="replace the state file if it exists (its logged steps are lost)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the planner's randomness (decision k draws "
                    "from a generator derived from the seed and k)")
    sp.add_argument("--budget", type=_budget, help="sensing budget (default: the mission file's)")
    sp.add_argument("--planner", "-p", default="greedy", metavar="NAME",
                    help=planner_help + "; kept in the state, every 'plan' uses it")
    sp.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="planner option (repeatable); kept in the state")

    sp = add("status", cmd_status, "summarise a saved on-board state (steps, budget, entropy, instances)")
    sp.add_argument("path", metavar="PATH", help="domain pack or mission file")
    sp.add_argument("--state", "--belief", dest="state", required=True, metavar="FILE", help="state file")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")
    sp.add_argument("--figure", metavar="FILE", help="also draw the state's belief (as simulate's belief.png) "
                    "into FILE (.png, .pdf or .svg)")
    sp.add_argument("--force", action="store_true", help="replace the figure file if it exists")
    sp.add_argument("--pose", type=_pose, metavar="X,Y,HEADING", help="the rover's pose, to draw a state with no "
                    "step yet (after a step the logged poses are drawn)")

    sp = add("plan", cmd_plan, "print the next action from a saved state (the state file is only read: the "
             "same state gives the same action; 'observe' advances it)", planners_epilog())
    sp.add_argument("path", metavar="PATH", help="domain pack or mission file")
    sp.add_argument("--state", "--belief", dest="state", required=True, metavar="FILE", help="state file (read only)")
    sp.add_argument("--pose", type=_pose, required=True, metavar="X,Y,HEADING", help="where the rover is")
    sp.add_argument("--budget", type=_budget, help="remaining budget for this decision (default: the state's)")
    sp.add_argument("--planner", "-p", default=None, metavar="NAME",
                    help="planner (default: the state's, chosen at 'init'); given, it must be the state's")
    sp.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="planner option; given, the options must be the state's")
    sp.add_argument("--json", action="store_true", help="print the action as JSON")
    sp.add_argument("--explain", action="store_true",
                    help="print the decision's root children (visits, mean reward, UCB) on stderr (mcts)")

    sp = add("observe", cmd_observe, "fold the reading an action produced into a saved state")
    sp.add_argument("path", metavar="PATH", help="domain pack or mission file")
    sp.add_argument("--state", "--belief", dest="state", required=True, metavar="FILE", help="state file")
    sp.add_argument("--pose", type=_pose, required=True, metavar="X,Y,HEADING", help="the pose before the action")
    sp.add_argument("--action", required=True, metavar="NAME", help="the action taken, as 'plan' printed it")
    sp.add_argument("--reading", metavar="FILE", help="the observation as JSON (none for a move without reading)")

    sp = add("experiment", cmd_experiment, "run an experiment file's seeded missions (resumable) and report them")
    sp.add_argument("spec", metavar="SPEC", help="experiment file, or PACK:NAME for a built-in pack's "
                    "(e.g. mars:paper_tables)")
    sp.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                    help="folder for results.jsonl, experiment.json and the report")
    sp.add_argument("--workers", "-j", type=int, metavar="N", help="local worker processes (default: the cores "
                    "available; 1 runs in this process)")
    sp.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://host:8786 "
                    "(needs geoplan[dask])")
    sp.add_argument("--resume", action="store_true", help="run only the missions OUTDIR has no result for")
    sp.add_argument("--retry-failed", action="store_true", help="with --resume: run failed missions again")
    sp.add_argument("--trials", type=int, metavar="N", help="override the number of trials")
    sp.add_argument("--budgets", type=_budget, nargs="+", metavar="B", help="override the budgets")
    sp.add_argument("--policies", nargs="+", metavar="NAME", help="run only these policies of the file")
    sp.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    sp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")

    sp = add("report", cmd_report, "write the report of an experiment's results (tables, tests, figures)")
    sp.add_argument("outdir", metavar="OUTDIR", help="the output folder of 'geoplan experiment'")
    sp.add_argument("--no-figures", action="store_true", help="tables only")

    sp = add("planners", cmd_planners, "list the planners and the options each takes (types, ranges, defaults)")

    sp = add("schema", cmd_schema, "print the JSON Schema of knowledge files (for editors)")
    sp.add_argument("--path", action="store_true", help="print where the schema file is instead")
    sp.add_argument("--mission", action="store_true", help="the schema of mission files instead")
    sp.add_argument("--experiment", action="store_true", help="the schema of experiment files instead")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status.

    Ctrl-C at any moment leaves complete files or none and exits 130; a closed standard output
    (``| head -1``) ends quietly with 141 (see :mod:`geoplan._cli_safety`).
    """
    from geoplan._cli_safety import interrupt_guard, quiet_broken_pipe

    with interrupt_guard():
        return quiet_broken_pipe(lambda: _main(argv))


def _main(argv: Sequence[str] | None) -> int:
    import warnings

    # pgmpy announces deprecations of modules geoplan does not use; keep them off the terminal
    warnings.filterwarnings("ignore", category=FutureWarning, module=r"pgmpy(\.|$)")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command in _JIT_COMMANDS:  # numba compiles on a first run: say so
            from geoplan._progress import compile_notice

            with compile_notice(quiet=bool(getattr(args, "quiet", False))):
                return int(args.func(args))
        return int(args.func(args))
    except GeoplanError as exc:
        print(f"error: {exc}" if not isinstance(exc, KnowledgeError) else str(exc), file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # pragma: no cover - only when the guard could not be installed
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        raise
    except Exception as exc:  # pragma: no cover - a bug, not bad input: say so, briefly
        if args.verbose:
            raise
        from knowledge.interchange import scalar_text

        shown = scalar_text(str(exc))  # 0.5, not np.float64(0.5)
        print(f"internal error: {type(exc).__name__}: {shown}\n    (run with --verbose for the traceback, and "
              "please report it)", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

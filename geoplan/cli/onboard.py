"""The on-board commands: ``init``, ``status``, ``plan``, ``observe`` (a state file between them)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from geoplan.errors import GeoplanError

from ._args import (Add, _budget, _compile_notice, _explain, _mission, _options, _planner_options, _pose,
                    _settings_line, planner_help)

if TYPE_CHECKING:  # pragma: no cover
    from geoplan.mission import Mission
    from geoplan.rover import Pose
    from geoplan.state import RoverState

__all__ = ["add_commands"]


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


def _status_figure(mission: "Mission", state: "RoverState", path: str, force: bool, pose: "Pose | None" = None) -> None:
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
    diagnostics: list[dict[str, Any]] = []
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


def add_commands(add: Add) -> None:
    """The sub-commands of this module, in the order ``geoplan --help`` lists them."""
    from ._help import planners_epilog

    sp = add("init", cmd_init, "start an on-board mission: write an empty state file")
    sp.add_argument("path", metavar="PATH", help="domain pack or mission file")
    sp.add_argument("--state", "--belief", dest="state", required=True, metavar="FILE", help="state file to write")
    sp.add_argument("--force", action="store_true",
                    help="replace the state file if it exists (its logged steps are lost)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the planner's randomness (decision k draws "
                    "from a generator derived from the seed and k)")
    sp.add_argument("--budget", type=_budget, help="sensing budget (default: the mission file's)")
    sp.add_argument("--planner", "-p", default="greedy", metavar="NAME",
                    help=planner_help() + "; kept in the state, every 'plan' uses it")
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

"""The mission loop (paper Alg. 1, ``Main``): plan, act, observe, update, pay.

``run_mission`` plays one seeded mission in a generated world and returns its log.  The log
holds no wall-clock figure, so that a seeded mission's log is reproducible byte for byte;
planning times are returned separately (``timings``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from knowledge.inference import AnyBelief, accuracy_score, new_belief

from .mission import Mission
from .planners import MissionState, PlannerError, closing_planner, make_planner, planner_finished
from .rover import Pose, action_mask, apply_motion
from .sensors import Observation, RoverMap, SensorSpec, assimilate, mission_engine, observe_world
from .world import World, generate_world

__all__ = ["MissionResult", "run_mission", "mission_rngs", "decision_rng", "reseed_for_decision", "PLANNER_STREAM",
           "start_pose", "log_entry", "accuracy", "true_targets"]


@dataclass
class MissionResult:
    """Everything a finished mission produced."""

    log: dict[str, Any]
    timings: dict[str, Any]
    world: World
    belief: AnyBelief
    rmap: RoverMap
    path: list[Pose] = field(default_factory=list)
    observations: list[Observation | None] = field(default_factory=list)
    #: the target marginals after each step, shape (rows * cols, K) each; the first is the prior
    history: list[np.ndarray] = field(default_factory=list)

    def _final(self) -> dict[str, Any]:
        return dict(self.log.get("final", {}))

    def __repr__(self) -> str:
        f = self._final()
        nan = float("nan")
        return (f"<MissionResult {self.log.get('planner', '?')!r}: {f.get('steps', len(self.path))} steps, "
                f"information gain {f.get('information_gain', nan):.3f} bits, accuracy {f.get('accuracy', nan):.2f} "
                f"(uniform {f.get('uniform_accuracy', nan):.2f}), budget spent {f.get('budget_spent', nan):g}>")

    def _repr_html_(self) -> str:
        """The final metrics as a table, for notebooks."""
        from html import escape

        def shown(v: Any) -> str:
            return escape(f"{v:.6g}" if isinstance(v, float) else str(v))

        rows = "".join(f"<tr><td>{escape(str(k))}</td><td>{shown(v)}</td></tr>" for k, v in self._final().items())
        return f"<p>{escape(repr(self))}</p><table><tr><th>metric</th><th>value</th></tr>{rows}</table>"


_STREAMS = ("world", "start", "sensors", "planner")
#: index of the planner's stream among the children of ``SeedSequence(seed)`` (docs/model.md section 14)
PLANNER_STREAM = _STREAMS.index("planner")


def mission_rngs(seed: int) -> dict[str, np.random.Generator]:
    """Independent generators for the world, the start pose, the sensors and the planner.

    ``SeedSequence(seed)`` is spawned into four children in this order.  The missions draw the
    planner's randomness not from ``["planner"]`` but from :func:`decision_rng` (a child of that
    stream per decision); the generator is kept for callers that want the stream as a whole.
    """
    return {n: np.random.default_rng(s) for n, s in zip(_STREAMS, np.random.SeedSequence(seed).spawn(len(_STREAMS)))}


def _decision_seed(seed: int, step: int) -> np.random.SeedSequence:
    # the step-th child of the planner's stream: SeedSequence(seed).spawn(4)[3].spawn(step + 1)[step]
    return np.random.SeedSequence(seed, spawn_key=(PLANNER_STREAM, int(step)))


def decision_rng(seed: int, step: int) -> np.random.Generator:
    """The planner's generator for decision ``step`` (0 for the first) of the mission seeded ``seed``.

    It depends on (seed, step) only, so a decision can be replayed from a saved state alone:
    ``geoplan plan`` asked twice on the same state draws the same numbers, and the on-board
    loop draws what :func:`run_mission` draws (docs/model.md section 14).
    """
    return np.random.Generator(np.random.PCG64(_decision_seed(seed, step)))


def reseed_for_decision(rng: np.random.Generator, seed: int, step: int) -> None:
    """Set ``rng`` (a PCG64 generator, the one a planner was built with) to :func:`decision_rng`'s
    state for (seed, step), in place: the planner keeps its generator object and draws the
    decision's numbers from it."""
    if not isinstance(rng.bit_generator, np.random.PCG64):
        raise TypeError("reseed_for_decision needs a PCG64 generator")
    rng.bit_generator.state = np.random.PCG64(_decision_seed(seed, step)).state


def start_pose(mission: Mission, rng: np.random.Generator) -> Pose:
    """The mission's start pose, or a random free one."""
    if mission.start is not None:
        return mission.start
    if mission.obstacles is not None and mission.obstacles.all():
        raise PlannerError("every cell is an obstacle: there is no start pose")
    while True:
        x, y, h = int(rng.integers(mission.cols)), int(rng.integers(mission.rows)), int(rng.integers(8))
        if mission.obstacles is None or not mission.obstacles[y, x]:
            return Pose(x, y, h)


def _round(x: float) -> float:
    return float(f"{x:.12g}")


def accuracy(belief: AnyBelief, truth: dict[str, np.ndarray]) -> float:
    """The accuracy score summed over every target: sum_n b_n(true state of T_n) (docs/model.md section 4)."""
    return sum(accuracy_score(belief.marginals_flat(t), truth[t].reshape(-1)) for t in belief.targets)


def true_targets(world: World, belief: AnyBelief) -> dict[str, np.ndarray]:
    """The true state of every target, shape (rows, cols) each."""
    return {t: world.truth(t) for t in belief.targets}


def log_entry(step: int, pose: Pose, action_name: str, cost: float, budget_left: float, obs: Observation | None,
              belief: AnyBelief, h0: float, truth: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """One step of the mission log (accuracy only where the truth is known)."""
    entry: dict[str, Any] = {
        "step": step, "pose": [pose.x, pose.y, pose.heading], "action": action_name, "cost": cost,
        "budget_left": _round(budget_left),
        "observation": obs.summary() if obs is not None else {"sensor": None},
        "information_gain": _round(h0 - belief.entropy()),
    }
    if truth is not None:
        entry["accuracy"] = _round(accuracy(belief, truth))
    return entry


def run_mission(mission: Mission, planner: str, seed: int = 0, options: dict[str, Any] | None = None,
                progress: Callable[[dict[str, Any]], None] | None = None,
                explain: Callable[[int, dict[str, Any]], None] | None = None,
                observe: Callable[[World, SensorSpec, Pose, RoverMap, np.random.Generator], Observation] | None = None,
                engine: str = "auto") -> MissionResult:
    """Play one mission with the planner ``planner``; the same seed gives the same log.

    ``engine`` chooses the belief engine (:func:`knowledge.inference.new_belief`): by default
    the general engine's exact solver on grids small enough for it (docs/model.md section
    8.7), loopy belief propagation elsewhere; ``loopy`` never solves exactly.

    ``observe`` replaces :func:`~geoplan.sensors.observe_world` as the source of readings
    (e.g. :func:`geoplan.perception.render_observer`: rendered images read by perception).
    """
    read = observe_world if observe is None else observe
    rngs = mission_rngs(seed)
    world = generate_world(mission.model, mission.rows, mission.cols, mission.subgrid, rngs["world"], mission.regions)
    pose = start_pose(mission, rngs["start"])
    engine = mission_engine(mission.model, mission.sensors, engine)
    belief = new_belief(mission.model, mission.rows, mission.cols, engine=engine, capacity=1024)
    rmap = RoverMap(mission.rows, mission.cols, mission.subgrid)
    # the planner's generator is set to decision_rng(seed, step) before each decision (reseed_for_decision)
    planner_rng = decision_rng(seed, 0)
    agent = make_planner(planner, mission, planner_rng, **(options or {}))
    targets = belief.targets
    truth = true_targets(world, belief)
    h0 = belief.entropy()
    budget = mission.budget
    steps: list[dict[str, Any]] = []
    times: list[float] = []
    path = [pose]
    observations = []
    history = [belief.marginals_flat()]
    with closing_planner(agent):  # MCTS with workers > 1 holds a process pool
        state = MissionState(mission, pose, budget, belief, rmap, 0)
        while state.mask().any() and not planner_finished(agent, state):
            reseed_for_decision(planner_rng, seed, len(steps))
            t = time.perf_counter()
            action = agent.plan(state)
            times.append(time.perf_counter() - t)
            if not action_mask(pose, [action], mission.rows, mission.cols, budget, mission.costs,
                               mission.obstacles)[0]:
                why = ("overspent the budget" if mission.cost(action) > budget + 1e-12
                       else "left the grid or met an obstacle")
                raise PlannerError(f"planner '{planner}' chose the unavailable action {action.name} at step "
                                   f"{len(steps) + 1} from {pose}: it {why}")
            pose = apply_motion(pose, action.motion)
            cost = mission.cost(action)
            obs = None
            if action.sensor is not None:
                obs = read(world, mission.sensors[action.sensor], pose, rmap, rngs["sensors"])
                assimilate(belief, rmap, obs, mission.sensors[action.sensor])
                belief.converge()  # the mission holds the converged belief (docs/model.md section 8.2)
            observations.append(obs)
            budget -= cost
            agent.update(action, obs if obs is not None else Observation("none", pose.cell))
            path.append(pose)
            history.append(belief.marginals_flat())
            entry = log_entry(len(steps) + 1, pose, action.name, cost, budget, obs, belief, h0, truth)
            if hasattr(agent, "diagnostics"):
                diag = agent.diagnostics()
                entry["planner"] = {"iterations": diag["iterations"]}
                if explain is not None:
                    explain(len(steps) + 1, diag)
            steps.append(entry)
            if progress is not None:
                progress(entry)
            state = MissionState(mission, pose, budget, belief, rmap, len(steps))
    log = {
        "mission": mission.name, "planner": planner, "options": options or {}, "seed": seed,
        "budget": mission.budget, "grid": [mission.rows, mission.cols],
        "target": targets[0] if len(targets) == 1 else targets,
        "start": [path[0].x, path[0].y, path[0].heading], "initial_entropy": _round(h0), "steps": steps,
        "final": {
            "steps": len(steps), "budget_spent": _round(mission.budget - budget),
            "information_gain": _round(h0 - belief.entropy()),
            "accuracy": _round(accuracy(belief, truth)),
            "uniform_accuracy": _round(sum(truth[t].size / mission.model.variables[t].card for t in targets)),
            "instances_seen": len(rmap.known),
        },
    }
    timings = {"planner": planner, "seed": seed, "plan_seconds": times, "total_plan_seconds": sum(times)}
    return MissionResult(log, timings, world, belief, rmap, path, observations, history)

"""Monte Carlo tree search over sensing actions (paper Alg. 1; docs/model.md section 13).

A tree node is a pose, the sensor of the action that reached it and the remaining budget,
with a visit count and the mean reward of the rollouts through it.  Each iteration selects
by UCB,

    UCB_i = mean_i + Cp sqrt(2 ln N / n_i),

from the root down to a node with untried actions, expands one of them at random, and plays
the tree path's actions followed by a random rollout until the budget is spent, drawing
every reading from the belief as updated by the readings before it.  The reward is the
information gain of that whole sequence divided by the joint entropy of the targets now;
it is backed up as a mean.  The root child with the highest mean is played.

Options beyond the paper, each off by default: ``rollout="informed"`` (actions drawn with
probability proportional to exp(one-step expected gain per cost / temperature)),
``reuse_tree`` (keep the subtree of the action played), ``workers=N`` (root-parallel search:
N independent trees in N processes, each with its share of the iterations, their root
statistics summed before the best child is chosen), ``horizon=H`` (random rollouts stop
after H actions beyond the tree instead of spending the whole budget).  Random rollouts run compiled
(:mod:`geoplan.planners._rollout`); ``compiled=False`` runs the same rollout in Python.

With ``workers > 1`` the planner holds a process pool from its first decision on:
``close()`` (or leaving ``with MCTSPlanner(...) as planner:``) shuts it down;
:func:`geoplan.simulate.run_mission` and the on-board commands close the planners they build.
"""

from __future__ import annotations

import logging

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:  # pragma: no cover
    from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..mission import Mission
from ..rover import Action, Pose, action_mask, apply_motion
from ..sensors import Observation, coverage, observe_belief
from ..errors import PlannerError
from .base import MissionState

log = logging.getLogger(__name__)

__all__ = ["Node", "MCTSPlanner", "ucb", "rollout_reward"]


def ucb(mean: float, n: int, parent_n: int, cp: float) -> float:
    """UCB_i = mean_i + Cp sqrt(2 ln N / n_i); infinite for an unvisited child."""
    if n == 0:
        return math.inf
    return mean + cp * math.sqrt(2.0 * math.log(parent_n) / n)


@dataclass
class Node:
    """A node of the search tree: the pose and budget after ``action`` (None at the root)."""

    pose: Pose
    budget: float
    action: int | None = None
    parent: "Node | None" = None
    children: dict[int, "Node"] = field(default_factory=dict)
    untried: list[int] = field(default_factory=list)
    visits: int = 0
    total: float = 0.0

    @property
    def mean(self) -> float:
        return self.total / self.visits if self.visits else 0.0


def _available(mission: Mission, pose: Pose, budget: float) -> list[int]:
    mask = action_mask(pose, mission.actions, mission.rows, mission.cols, budget, mission.costs, mission.obstacles)
    return [int(i) for i in np.nonzero(mask)[0]]


def rollout_reward(state: MissionState, sequence: list[int], rng: np.random.Generator, policy: str = "random",
                   temperature: float = 0.1, horizon: int | None = None) -> tuple[float, int]:
    """Play ``sequence`` (action indices) and then a rollout until the budget is spent, every
    reading drawn from the evolving belief; undo everything afterwards.

    Returns
    -------
    reward : float
        The information gain of the whole sequence (bits) divided by the targets' entropy now.
    steps : int
        How many actions were played.
    """
    m = state.mission
    acts = m.actions
    belief, rmap = state.belief, state.rmap
    h_now = belief.entropy()
    pose, budget = state.pose, state.budget
    gain = 0.0
    steps = 0
    # on the general engine rollouts use its cheap local updates, as the compiled rollout does
    local = getattr(belief, "engine", "") == "cluster"
    with belief.trial(local=local), rmap.trial():
        k = 0
        while True:
            if k < len(sequence):
                a = sequence[k]
            elif horizon is not None and k - len(sequence) >= horizon:
                break
            else:
                avail = _available(m, pose, budget)
                if not avail:
                    break
                a = avail[int(rng.integers(len(avail)))] if policy == "random" else \
                    _informed(state, pose, budget, avail, rng, temperature)
            k += 1
            action = acts[a]
            pose = apply_motion(pose, action.motion)
            budget -= m.cost(action)
            if action.sensor is not None:
                _, dh = observe_belief(belief, rmap, m.sensors[action.sensor], pose, rng)
                gain -= dh
            steps += 1
    return (gain / h_now if h_now > 0 else 0.0), steps


def _informed(state: MissionState, pose: Pose, budget: float, avail: list[int], rng: np.random.Generator,
              temperature: float) -> int:
    """An action drawn with probability ∝ exp(one-sample gain per cost / temperature)."""
    m = state.mission
    scores = []
    for a in avail:
        action = m.actions[a]
        after = apply_motion(pose, action.motion)
        spec = m.sensors[action.sensor] if action.sensor else None
        if spec is None:
            scores.append(0.0)
            continue
        with state.belief.trial():
            _, dh = observe_belief(state.belief, state.rmap, spec, after, rng, update_map=False,
                                   cov=coverage(spec, after, state.rmap) if spec.kind == "footprint" else None)
        scores.append(-dh / max(m.cost(action), 1e-12))
    z = np.array(scores) / max(temperature, 1e-12)
    p = np.exp(z - z.max())
    return avail[int(rng.choice(len(avail), p=p / p.sum()))]


class MCTSPlanner:
    """UCT as in the paper (see the module docstring)."""

    name = "mcts"

    def __init__(self, mission: Mission, rng: np.random.Generator, iterations: int = 100,
                 time_limit: float | None = None, cp: float = 0.1, rollout: str = "random",
                 temperature: float = 0.1, reuse_tree: bool = False, workers: int = 1,
                 horizon: int | None = None, compiled: bool = True) -> None:
        if iterations < 1:
            raise PlannerError("mcts needs at least 1 iteration")
        if rollout not in ("random", "informed"):
            raise PlannerError(f"unknown rollout policy '{rollout}' (random or informed)")
        self.mission = mission
        self.rng = rng
        self.iterations = int(iterations)
        self.time_limit = time_limit
        self.cp = float(cp)
        self.rollout = rollout
        self.temperature = float(temperature)
        self.reuse_tree = bool(reuse_tree)
        self.horizon = None if horizon is None else int(horizon)
        if workers < 1:
            raise PlannerError("mcts needs at least 1 worker")
        self.workers = int(workers)
        #: the processes of the root-parallel search (workers > 1), started at the first decision
        self._pool: ProcessPoolExecutor | None = None
        # the random rollout runs compiled (geoplan.planners._rollout); the informed one in Python
        self.compiled = bool(compiled) and rollout == "random"
        self._warned = False
        self.rollout_mode = "compiled" if self.compiled else "python"
        self.root: Node | None = None
        self.last_iterations = 0
        self.last_report: list[dict[str, Any]] = []

    def _new_root(self, state: MissionState) -> Node:
        if self.reuse_tree and self.root is not None:
            self.root.parent = None
            if self.root.pose == state.pose and abs(self.root.budget - state.budget) < 1e-9:
                return self.root
        return Node(state.pose, state.budget, untried=_available(state.mission, state.pose, state.budget))

    def plan(self, state: MissionState) -> Action:
        m = state.mission
        if self.workers > 1:
            stats = self._parallel(state)
            root = Node(state.pose, state.budget)
            for a, (visits, total) in stats.items():
                root.children[a] = Node(state.pose, state.budget, a, root, visits=visits, total=total)
                root.visits += visits
            self.last_iterations = root.visits
        else:
            root = self._new_root(state)
            if not root.untried and not root.children:
                raise PlannerError("no action is available")
            self.last_iterations = self._search(state, root, self.rng, self.iterations)
        if not root.children:
            raise PlannerError("no action is available")
        best = max(root.children.values(), key=lambda ch: (ch.mean, -ch.action if ch.action is not None else 0))
        self.last_report = [
            {"action": m.actions[a].name, "visits": ch.visits, "mean": ch.mean,
             "ucb": ucb(ch.mean, ch.visits, root.visits, self.cp)}
            for a, ch in sorted(root.children.items())]
        self.root = best if self.reuse_tree and self.workers == 1 else None
        assert best.action is not None
        return m.actions[best.action]

    def _search(self, state: MissionState, root: Node, rng: np.random.Generator, iterations: int) -> int:
        """Run UCT iterations from ``root``; return how many ran (iterations or the time limit)."""
        from . import _rollout

        m = state.mission
        start = time.perf_counter()
        why = _rollout.unsupported_reason(m, state.belief) if self.compiled else None
        compiled = self.compiled and why is None
        if self.compiled and not compiled and not self._warned:
            self._warned = True
            log.warning("MCTS: this mission runs Python rollouts (much slower): %s", why)
        self.rollout_mode = "compiled" if compiled else "python"
        run = self._compiled_rollout(state, rng) if compiled else None
        avail: dict[tuple[int, int, int, float], list[int]] = {}  # available actions by node state
        cp = self.cp
        it = 0
        while it < iterations:
            if self.time_limit is not None and time.perf_counter() - start >= self.time_limit:
                break
            node, path = root, []
            # selection
            while not node.untried and node.children:
                # UCB_i = mean_i + Cp sqrt(2 ln N / n_i); every child has been visited here
                c2 = cp * cp * 2.0 * math.log(node.visits)
                node = max(node.children.values(), key=lambda ch: ch.total / ch.visits + math.sqrt(c2 / ch.visits))
                path.append(node.action)
            # expansion
            if node.untried:
                a = node.untried.pop(int(rng.integers(len(node.untried))))
                action = m.actions[a]
                pose = apply_motion(node.pose, action.motion)
                budget = node.budget - m.cost(action)
                key = (pose.x, pose.y, pose.heading, budget)
                if key not in avail:
                    avail[key] = _available(m, pose, budget)
                child = Node(pose, budget, a, node, untried=list(avail[key]))
                node.children[a] = child
                node = child
                path.append(a)
            # simulation
            seq = [int(p) for p in path if p is not None]
            if run is not None:
                reward = run(seq)
            else:
                reward, _ = rollout_reward(state, seq, rng, self.rollout, self.temperature, self.horizon)
            # back-propagation of the mean
            up: Node | None = node
            while up is not None:
                up.visits += 1
                up.total += reward
                up = up.parent
            it += 1
        return it

    def _parallel(self, state: MissionState) -> dict[int, tuple[int, float]]:
        """Root-parallel search: independent trees in ``workers`` processes, root statistics summed."""
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # 'spawn': workers start clean (no copied locks or compiled-code state from this process)
            self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"))
        seeds = [int(s) for s in self.rng.integers(0, 2**63 - 1, size=self.workers)]
        per = -(-self.iterations // self.workers)
        options = dict(iterations=per, time_limit=self.time_limit, cp=self.cp, rollout=self.rollout,
                       temperature=self.temperature, horizon=self.horizon, compiled=self.compiled)
        jobs = [self._pool.submit(_root_statistics, state, seed, options) for seed in seeds]
        merged: dict[int, tuple[int, float]] = {}
        for job in jobs:  # in submission order: the merge does not depend on which finishes first
            for a, (v, t) in job.result().items():
                pv, pt = merged.get(a, (0, 0.0))
                merged[a] = (pv + v, pt + t)
        return merged

    def _compiled_rollout(self, state: MissionState, rng: np.random.Generator) -> Callable[[list[int]], float]:
        """A function ``seq -> reward`` running :func:`geoplan.planners._rollout.rollout`."""
        from . import _rollout, _rollout_cluster

        from knowledge.inference import Belief

        belief, rmap = state.belief, state.rmap
        h_now = belief.entropy()
        pose, budget = state.pose, float(state.budget)
        horizon = -1 if self.horizon is None else self.horizon
        if not isinstance(belief, Belief):  # the general engine (_rollout.supported)
            carr = _rollout_cluster.prepare(state.mission, belief, rmap)

            def run_cluster(seq: list[int]) -> float:
                gain, _, _ = _rollout_cluster.rollout(np.array(seq, dtype=np.int64), pose.x, pose.y, pose.heading,
                                                      budget, rng, carr, horizon)
                return gain / h_now if h_now > 0 else 0.0

            return run_cluster
        arr = _rollout.prepare(state.mission, belief, rmap)
        S, P, W = belief.kernel_arrays()

        def run(seq: list[int]) -> float:
            gain, _, _ = _rollout.rollout(np.array(seq, dtype=np.int64), pose.x, pose.y, pose.heading, budget, rng,
                                          S, P, W, belief.n_copies, rmap.searched, arr.geometry, arr.actions,
                                          arr.sensors, arr.density, arr.inst, arr.n_inst, arr.cell_unit, arr.scratch,
                                          horizon)
            return gain / h_now if h_now > 0 else 0.0

        return run

    def update(self, action: Action, observation: Observation) -> None:
        pass

    def close(self) -> None:
        """Shut down the processes of the root-parallel search, if any were started; a later
        decision starts new ones.  Calling it again does nothing."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> "MCTSPlanner":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def diagnostics(self) -> dict[str, Any]:
        """Iterations of the last decision and its root children (visits, mean reward, UCB)."""
        return {"iterations": self.last_iterations, "root": self.last_report, "rollout": self.rollout_mode}



def _root_statistics(state: MissionState, seed: int, options: dict[str, Any]) -> dict[int, tuple[int, float]]:
    """One worker of the root-parallel search: a tree of its own; its root children's statistics."""
    planner = MCTSPlanner(state.mission, np.random.default_rng(seed), **options)
    root = Node(state.pose, state.budget, untried=_available(state.mission, state.pose, state.budget))
    planner._search(state, root, planner.rng, planner.iterations)
    return {a: (ch.visits, ch.total) for a, ch in root.children.items()}

"""Gymnasium environments: one simulated mission per domain pack (``pip install "geoplan[gym]"``).

Importing this module registers ``geoplan/NAME-v0`` for every installed domain pack that
ships a ``mission.yaml`` (the packs come from the entry-point group ``knowledge.packs``, so a
pack another package installs gets its environment too); ``NAME`` is the pack's name in
CamelCase (``mars`` -> ``geoplan/Mars-v0``, ``mars_lab`` -> ``geoplan/MarsLab-v0``)::

    import gymnasium
    import geoplan.envs  # noqa: F401  (registers the environments)

    env = gymnasium.make("geoplan/Mars-v0")
    obs, info = env.reset(seed=1)
    mask = env.unwrapped.action_masks()

An episode is one mission (docs/mission.md): a world drawn from the mission's truth
generator, the rover at its start pose with the whole budget, the belief at its prior.

**Actions**: ``Discrete(n)`` over the mission's action set (``info["actions"]`` names them in
order: every motion with every sensor, docs/model.md section 9).  ``action_masks()`` says
which are available now (on the grid, free of obstacles, affordable).  An unavailable action
changes nothing, costs nothing and earns 0 (``info["valid"]`` is False).

**Observation** (a ``Dict``):

- ``belief``: ``Box(0, 1, (S, rows, cols), float32)``, the marginal of every target in every
  cell, one layer per state (the states of the first target, then of the next, ...), the
  converged belief the mission holds (docs/model.md section 8.2);
- ``searched``: ``Box(0, 1, (rows, cols), float32)``, the fraction of each cell's sub-cells
  a footprint sensor has searched;
- ``pose``: ``MultiDiscrete([cols, rows, 8])``, the rover's ``x``, ``y`` and heading;
- ``budget``: ``Box(0, budget, (1,), float32)``, the budget left.

**Reward**: the information gain of the step in bits, the targets' entropy before the step
minus after it (docs/model.md section 11); the rewards of an episode sum to its information
gain.  **Terminated** when no available action is affordable; never truncated (a time limit
is the user's wrapper).  ``reset(seed=s)`` draws the same world, start pose and readings for
the same ``s`` and actions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the optional extra is missing
    raise ImportError('geoplan.envs needs gymnasium: pip install "geoplan[gym]"') from exc

from knowledge.packs import available_packs

from .errors import MissionError
from .mission import Mission, load_mission
from .planners.base import MissionState
from .rover import apply_motion
from .sensors import RoverMap, assimilate, mission_engine, observe_world
from .world import generate_world

__all__ = ["GeoplanEnv", "env_id", "register_packs", "registered"]

#: the environments registered on import, by pack name
registered: dict[str, str] = {}


def env_id(pack: str) -> str:
    """The environment id of a pack: ``geoplan/`` + its name in CamelCase + ``-v0``."""
    camel = "".join(part[:1].upper() + part[1:] for part in pack.replace("-", "_").split("_") if part)
    return f"geoplan/{camel}-v0"


class GeoplanEnv(gym.Env):
    """A simulated mission of a domain pack as a Gymnasium environment (see the module doc).

    Parameters
    ----------
    pack : str
        A pack name (``mars``) or the path of a mission file.
    budget : float, optional
        Replaces the mission's budget.
    engine : str
        The belief engine (``auto``, ``tree``, ``cluster`` or ``loopy``: :func:`knowledge.inference.new_belief`).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, pack: str = "mars", budget: float | None = None, engine: str = "auto",
                 render_mode: str | None = None) -> None:
        super().__init__()
        mission: Mission = load_mission(pack)
        if budget is not None:
            mission = mission.with_budget(float(budget))
        self.mission = mission
        self.engine = mission_engine(mission.model, mission.sensors, engine)
        self.render_mode = render_mode
        self._targets = list(mission.model.targets)
        layers = sum(mission.model.variables[t].card for t in self._targets)
        rows, cols = mission.rows, mission.cols
        self.action_space = spaces.Discrete(len(mission.actions))
        self.observation_space = spaces.Dict({
            "belief": spaces.Box(0.0, 1.0, (layers, rows, cols), np.float32),
            "searched": spaces.Box(0.0, 1.0, (rows, cols), np.float32),
            "pose": spaces.MultiDiscrete(np.array([cols, rows, 8], dtype=np.int64)),
            "budget": spaces.Box(0.0, np.float32(max(mission.budget, 0.0)), (1,), np.float32),
        })
        self._state: MissionState | None = None

    # -- the episode -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        from knowledge.inference import new_belief

        from .simulate import mission_rngs, start_pose

        super().reset(seed=seed)
        m = self.mission
        self._rngs = mission_rngs(int(self.np_random.integers(0, 2**63 - 1)))
        self._world = generate_world(m.model, m.rows, m.cols, m.subgrid, self._rngs["world"], m.regions)
        pose = start_pose(m, self._rngs["start"])
        belief = new_belief(m.model, m.rows, m.cols, engine=self.engine, capacity=1024)
        self._state = MissionState(m, pose, m.budget, belief, RoverMap(m.rows, m.cols, m.subgrid), 0)
        self._h0 = belief.entropy()
        return self._observation(), self._info(valid=True)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        s = self._state
        if s is None:
            raise RuntimeError("call reset() before step()")
        a = int(action)
        if not 0 <= a < len(self.mission.actions):
            raise MissionError(f"action {a} is outside 0..{len(self.mission.actions) - 1}")
        if not self.action_masks()[a]:
            return self._observation(), 0.0, not bool(s.mask().any()), False, self._info(valid=False)
        act = self.mission.actions[a]
        h = s.belief.entropy()
        s.pose = apply_motion(s.pose, act.motion)
        if act.sensor is not None:
            spec = self.mission.sensors[act.sensor]
            obs = observe_world(self._world, spec, s.pose, s.rmap, self._rngs["sensors"])
            assimilate(s.belief, s.rmap, obs, spec)
            s.belief.converge()
        s.budget -= self.mission.cost(act)
        s.step += 1
        reward = float(h - s.belief.entropy())
        return self._observation(), reward, not bool(s.mask().any()), False, self._info(valid=True)

    def action_masks(self) -> np.ndarray:
        """Which actions are available now (bool, one per action of the ``Discrete`` space)."""
        if self._state is None:
            return np.zeros(len(self.mission.actions), dtype=bool)
        return np.asarray(self._state.mask(), dtype=bool)

    # -- what the agent sees -------------------------------------------------------------------
    def _observation(self) -> dict[str, np.ndarray]:
        s = self._state
        assert s is not None
        m = self.mission
        layers = [np.asarray(s.belief.marginals_flat(t), dtype=float).T.reshape(-1, m.rows, m.cols)
                  for t in self._targets]
        belief = np.clip(np.concatenate(layers, axis=0), 0.0, 1.0).astype(np.float32)
        g = m.subgrid
        searched = s.rmap.searched.reshape(m.rows, g, m.cols, g).mean(axis=(1, 3)).astype(np.float32)
        return {
            "belief": belief,
            "searched": searched,
            "pose": np.array([s.pose.x, s.pose.y, s.pose.heading], dtype=np.int64),
            "budget": np.array([min(max(s.budget, 0.0), m.budget)], dtype=np.float32),
        }

    def _info(self, valid: bool) -> dict[str, Any]:
        s = self._state
        assert s is not None
        return {"valid": valid, "step": s.step, "information_gain": float(self._h0 - s.belief.entropy()),
                "actions": [a.name for a in self.mission.actions], "action_mask": self.action_masks()}


def register_packs() -> dict[str, str]:
    """Register ``geoplan/NAME-v0`` for every installed pack with a mission; returns them by pack."""
    for name, folder in available_packs().items():
        if not (Path(folder) / "mission.yaml").is_file():
            continue
        eid = env_id(name)
        if eid not in gym.envs.registry:
            gym.register(id=eid, entry_point="geoplan.envs:GeoplanEnv", kwargs={"pack": name})
        registered[name] = eid
    return dict(registered)


register_packs()

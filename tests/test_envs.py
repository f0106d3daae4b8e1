"""The Gymnasium environments (geoplan.envs): one per installed pack with a mission, each
passing Gymnasium's environment checker, a masked random agent playing to termination, and
the same seed giving the same episode."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import geoplan.envs as envs
from knowledge.packs import available_packs

IDS = sorted(envs.registered.values())
#: short episodes keep the suite quick (the environment takes any budget)
BUDGET = 12


def test_every_pack_with_a_mission_has_an_environment() -> None:
    want = {name for name, folder in available_packs().items() if (folder / "mission.yaml").is_file()}
    assert set(envs.registered) == want and want
    assert envs.registered["mars"] == "geoplan/Mars-v0"
    assert envs.env_id("mars_lab") == "geoplan/MarsLab-v0"
    for eid in IDS:
        assert eid in gymnasium.envs.registry


@pytest.mark.parametrize("eid", IDS)
def test_check_env_passes(eid: str) -> None:
    env = gymnasium.make(eid, budget=BUDGET)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    gym_warnings = [w for w in caught if "gymnasium" in str(w.filename) or "gym" in str(w.message).lower()]
    assert not gym_warnings, [str(w.message) for w in gym_warnings]


def _geoplan(env: gymnasium.Env) -> envs.GeoplanEnv:
    """The environment under the wrappers of ``gymnasium.make``."""
    u = env.unwrapped
    assert isinstance(u, envs.GeoplanEnv)
    return u


def _episode(eid: str, seed: int) -> tuple[list[int], list[float], dict, dict]:
    env = gymnasium.make(eid, budget=BUDGET)
    obs, info = env.reset(seed=seed)
    first = {k: v.copy() for k, v in obs.items()}
    agent = np.random.default_rng(seed)
    actions, rewards = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        mask = _geoplan(env).action_masks()
        assert mask.any()
        a = int(agent.choice(np.flatnonzero(mask)))
        obs, reward, terminated, truncated, info = env.step(a)
        assert env.observation_space.contains(obs)
        assert info["valid"]
        actions.append(a)
        rewards.append(float(reward))
        assert len(actions) < 1000
    assert not _geoplan(env).action_masks().any()
    return actions, rewards, first, info


@pytest.mark.parametrize("eid", IDS)
def test_a_masked_random_agent_plays_to_termination_and_the_seed_repeats_it(eid: str) -> None:
    actions, rewards, first, info = _episode(eid, seed=5)
    assert actions and all(np.isfinite(rewards))
    # the rewards of an episode add up to its information gain (bits), and something is learnt
    assert abs(sum(rewards) - info["information_gain"]) < 1e-9
    assert info["information_gain"] > 0
    again = _episode(eid, seed=5)
    assert again[0] == actions and again[1] == rewards
    assert all(np.array_equal(first[k], again[2][k]) for k in first)


def test_an_unavailable_action_changes_nothing() -> None:
    env = gymnasium.make("geoplan/Mars-v0", budget=BUDGET)
    env.reset(seed=2)
    u = _geoplan(env)
    # spend the budget down with cameras until a UV reading (cost 8) is no longer affordable
    names = u.mission.actions
    while u.action_masks()[[k for k, a in enumerate(names) if a.sensor == "uv"]].any():
        env.step(next(k for k, a in enumerate(names) if a.sensor == "camera" and u.action_masks()[k]))
    uv = next(k for k, a in enumerate(names) if a.sensor == "uv")
    before = u._observation()
    obs, reward, terminated, truncated, info = env.step(uv)
    assert reward == 0.0 and not info["valid"]
    assert all(np.array_equal(before[k], obs[k]) for k in obs)


def test_observation_layers_are_the_belief() -> None:
    env = gymnasium.make("geoplan/Mars-v0", budget=BUDGET)
    obs, _ = env.reset(seed=1)
    u = _geoplan(env)
    k = u.mission.model.variables[u.mission.model.targets[0]].card
    assert obs["belief"].shape == (k, u.mission.rows, u.mission.cols)
    assert np.allclose(obs["belief"].sum(axis=0), 1.0, atol=1e-5)
    obs, *_ = env.step(int(np.flatnonzero(u.action_masks())[0]))
    assert u._state is not None
    m = u._state.belief.marginals_flat()
    assert np.allclose(obs["belief"][:, 0, 1], m[1], atol=1e-6)

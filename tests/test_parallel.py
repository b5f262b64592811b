"""The PettingZoo parallel env: PettingZoo's own API and seed tests, and the same numbers as the
batched env for the same seed and actions."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from effcov import EffectiveCoverageEnv, parallel_env
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY, OBS_KEY, REWARD_KEY

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

TASK = {"observation": "team_local", "max_steps": 12}


def test_pettingzoos_parallel_api_test_passes():
    parallel_api_test(parallel_env(**TASK), num_cycles=30)


def test_pettingzoos_seed_test_passes():
    parallel_seed_test(lambda: parallel_env(**TASK))


@pytest.mark.parametrize("seed", [7, 8, 9])
def test_the_same_seed_and_actions_give_the_batched_envs_numbers(seed):
    gen = np.random.default_rng(seed)
    env = parallel_env(**TASK)
    obs, _ = env.reset(seed=seed)
    batched = EffectiveCoverageEnv(n_envs=1, seed=seed, **TASK)
    td = batched.reset()
    np.testing.assert_array_equal(np.stack([obs[a] for a in env.possible_agents]), td[OBS_KEY][0])
    for _ in range(TASK["max_steps"]):
        actions = gen.uniform(-1, 1, (len(env.possible_agents), 2)).astype(np.float32)
        obs, rewards, terminations, truncations, infos = env.step(
            dict(zip(env.possible_agents, actions, strict=True))
        )
        td[ACTION_KEY] = torch.as_tensor(actions).unsqueeze(0)
        td = batched.step(td)["next"]
        assert [rewards[a] for a in env.possible_agents] == td[REWARD_KEY][0, :, 0].tolist()
        assert infos["agent_0"]["coverage_rate"] == td["coverage_rate"].item()
        np.testing.assert_array_equal(
            np.stack([obs[a] for a in env.possible_agents]), td[OBS_KEY][0]
        )
        if any(terminations.values()) or any(truncations.values()):
            break
    assert env.agents == [] and all(truncations.values()) != all(terminations.values())
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})


@pytest.mark.parametrize("action_mode", ["polar", "cartesian"])
def test_an_agent_given_no_action_hovers_and_a_bad_action_is_named(action_mode):
    env = parallel_env(**TASK, action_mode=action_mode)
    env.reset(seed=3)
    before = env._td[AGENT_POSITION_KEY][0].clone()
    env.step({"agent_1": np.array([0.5, 0.5], dtype=np.float32)})
    after = env._td[AGENT_POSITION_KEY][0]
    moved = (after - before).norm(dim=-1)
    assert moved[1] > 0 and (moved[[0, 2, 3]] == 0).all()  # only agent 1 was told to move
    with pytest.raises(ValueError, match=r"unknown agents \['agent0'\]"):
        env.step({"agent0": np.zeros(2)})
    with pytest.raises(ValueError, match=r"action of agent_2 has shape \(3,\)"):
        env.step({"agent_2": np.zeros(3)})

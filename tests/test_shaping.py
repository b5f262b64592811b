"""Potential-based shaping: the MST excess against networkx, telescoping, the trainer option."""

from __future__ import annotations

import math

import pytest
import torch

from effcov import EffectiveCoverageEnv
from effcov.params import TaskParams
from tests.tiny_runs import MADDPG_TINY, compose_cfg
from trainers.reward import ShapingWeights, potential, shaping_term


def test_hand_cases_of_each_potential_term():
    params = TaskParams(n_agents=2, n_pois=2, desired_coverage=4.0)
    agents = torch.tensor([[0.0, 0.0], [5.0, 0.0]])
    pois = torch.tensor([[0.0, 1.0], [9.0, 0.0]])
    coverage = torch.tensor([4.0, 1.0])  # first covered, second deficit 0.75
    cov = potential(agents, pois, coverage, params, ShapingWeights(coverage=1.0))
    dist = potential(agents, pois, coverage, params, ShapingWeights(distance=1.0))
    assert cov.item() == pytest.approx(-0.75)
    assert dist.item() == pytest.approx(-(9.0 + 4.0) / 2 / 10.0)  # only PoI 2 is open
    both = potential(agents, pois, coverage, params, ShapingWeights(coverage=2.0, distance=5.0))
    assert both.item() == pytest.approx(2.0 * -0.75 + 5.0 * -(9.0 + 4.0) / 2 / 10.0)
    # both open: each agent's nearest, 1 and 4
    open_ = potential(agents, pois, torch.zeros(2), params, ShapingWeights(distance=1.0))
    assert open_.item() == pytest.approx(-(1.0 + 4.0) / 2 / 10.0)
    # every PoI covered: nothing to approach
    done = potential(agents, pois, torch.full((2,), 4.0), params, ShapingWeights(distance=1.0))
    assert done.item() == 0.0


def test_discounted_shaping_telescopes_so_the_optimum_is_unchanged():
    gamma = 0.95
    env = EffectiveCoverageEnv(n_envs=8, seed=0, max_steps=20, observation="local")
    rollout = env.rollout(20, break_when_any_done=False)
    weights = ShapingWeights(coverage=0.5, distance=2.0)
    bonus = shaping_term(rollout, env.params, weights, gamma).squeeze(-1)  # [B, T]
    discounts = gamma ** torch.arange(20, dtype=torch.float32)
    shaped_sum = (bonus * discounts).sum(-1)

    def phi(td):
        keys = [("agents", "position"), ("pois", "position"), ("pois", "coverage")]
        return potential(*(td.get(k) for k in keys), env.params, weights)

    # sum_t gamma^t F_t = gamma^T Phi(s_T) - Phi(s_0): a function of the ends only
    expected = gamma**20 * phi(rollout[:, -1]["next"]) - phi(rollout[:, 0])
    torch.testing.assert_close(shaped_sum, expected, rtol=1e-4, atol=1e-4)


def test_an_exit_keeps_its_potential():
    from tensordict import TensorDict

    params = TaskParams(n_agents=1, n_pois=1)
    # one agent 3 from its untouched PoI steps to 4 from it and leaves (terminated)
    state = {
        ("agents", "position"): torch.tensor([[[3.0, 0.0]]]),
        ("pois", "position"): torch.tensor([[[0.0, 0.0]]]),
        ("pois", "coverage"): torch.zeros(1, 1),
    }
    batch = TensorDict(state, [1])
    batch["next"] = TensorDict(state, [1]).set(("agents", "position"), torch.tensor([[[4.0, 0.0]]]))
    batch["next", "terminated"] = torch.ones(1, 1, dtype=torch.bool)
    gamma, w = 0.9, 2.0
    phi_s, phi_next = -w * 3.0 / 10.0, -w * 4.0 / 10.0  # -w * distance / W
    kept = shaping_term(batch, params, ShapingWeights(distance=w), gamma)
    assert kept.item() == pytest.approx(gamma * phi_next - phi_s)  # -0.12: moving away costs


def test_shaping_is_zero_when_no_weight_is_set():
    assert not ShapingWeights().any()
    env = EffectiveCoverageEnv(n_envs=2, seed=0, max_steps=5)
    rollout = env.rollout(5)
    assert torch.all(shaping_term(rollout, env.params, ShapingWeights(), 0.9) == 0)


def test_trainer_stores_the_shaped_reward_and_logs_the_paper_one(tmp_path, monkeypatch):
    from torchrl.data import TensorDictReplayBuffer

    from trainers.maddpg import train

    stored = []
    original = TensorDictReplayBuffer.extend

    def spy(self, data, *args, **kwargs):
        stored.append(data["next", "agents", "reward"].clone())
        return original(self, data, *args, **kwargs)

    monkeypatch.setattr(TensorDictReplayBuffer, "extend", spy)
    overrides = [*MADDPG_TINY, "algo.drop_boundary_episodes=false", "env.connectivity_penalty=0"]
    cfg = compose_cfg("maddpg", "+experiment=nca", *overrides, "algo.shaping.distance=5.0")
    train(cfg, tmp_path)
    rewards = torch.cat(stored).flatten()
    # eq. (6) with p* = 0 gives multiples of c* = 0.1; the shaped reward does not
    off_grid = (rewards * 10 - (rewards * 10).round()).abs() > 1e-3
    assert off_grid.float().mean() > 0.5
    assert not math.isnan(rewards.sum().item())

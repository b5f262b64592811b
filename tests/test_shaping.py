"""Potential-based shaping: the MST excess against networkx, telescoping, the trainer option."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import torch

from effcov import EffectiveCoverageEnv
from effcov.params import TaskParams
from effcov.shaping import ShapingWeights, mst_excess, potential, shaping_term
from tests.tiny_runs import MADDPG_TINY, compose_cfg


def _networkx_excess(points: np.ndarray, comm_range: float) -> float:
    g = nx.Graph()
    for i in range(len(points)):
        for k in range(i + 1, len(points)):
            g.add_edge(i, k, weight=float(np.linalg.norm(points[i] - points[k])))
    tree = nx.minimum_spanning_tree(g)
    return sum(max(0.0, d["weight"] - comm_range) for *_, d in tree.edges(data=True))


@pytest.mark.parametrize("n_agents", [2, 3, 4, 7])
def test_mst_excess_matches_networkx_and_vanishes_iff_connected(n_agents):
    gen = np.random.default_rng(n_agents)
    points = gen.uniform(0, 6, size=(50, n_agents, 2))
    got = mst_excess(torch.tensor(points, dtype=torch.float64), comm_range=2.0)
    for b in range(50):
        assert got[b].item() == pytest.approx(_networkx_excess(points[b], 2.0), abs=1e-9)
        dist = np.linalg.norm(points[b][:, None] - points[b][None], axis=-1)
        graph = nx.from_numpy_array((dist <= 2.0) & ~np.eye(n_agents, dtype=bool))
        assert (got[b].item() == 0.0) == nx.is_connected(graph)


def test_hand_cases_of_each_potential_term():
    params = TaskParams(n_agents=2, n_pois=2, desired_coverage=4.0)
    agents = torch.tensor([[0.0, 0.0], [5.0, 0.0]])  # 5 apart: MST excess 3 = 1.5 R
    pois = torch.tensor([[0.0, 1.0], [9.0, 0.0]])
    coverage = torch.tensor([4.0, 1.0])  # first covered, second deficit 0.75
    conn = potential(agents, pois, coverage, params, ShapingWeights(connectivity=1.0))
    cov = potential(agents, pois, coverage, params, ShapingWeights(coverage=1.0))
    dist = potential(agents, pois, coverage, params, ShapingWeights(distance=1.0))
    assert conn.item() == pytest.approx(-1.5)
    assert cov.item() == pytest.approx(-0.75)
    assert dist.item() == pytest.approx(-(9.0 + 4.0) / 2 / 10.0)  # only PoI 2 is open
    team = potential(agents, pois, coverage, params, ShapingWeights(team_distance=1.0))
    assert team.item() == pytest.approx(-(9.0 + 4.0) / 2 / 10.0)  # the goal is PoI 2
    # both open: the centroid (2.5, 0) is nearer PoI 1 (distance 2.69) than PoI 2 (6.5)
    both = potential(agents, pois, torch.zeros(2), params, ShapingWeights(team_distance=1.0))
    expected = (1.0 + (25.0 + 1.0) ** 0.5) / 2 / 10.0  # agents to (0, 1): 1 and sqrt(26)
    assert both.item() == pytest.approx(-expected)
    # every PoI covered: nothing to approach
    done = potential(agents, pois, torch.full((2,), 4.0), params, ShapingWeights(team_distance=1.0))
    assert done.item() == 0.0


def test_outlying_potential_by_hand():
    params = TaskParams(n_agents=2, n_pois=3, desired_coverage=4.0)
    agents = torch.zeros(2, 2)
    pois = torch.tensor([[0.0, 0.0], [2.0, 0.0], [10.0, 0.0]])
    weights = ShapingWeights(outlying=1.0)
    # untouched: u = (4, 0), distances 4, 2, 6, deficits 1
    fresh = potential(agents, pois, torch.zeros(3), params, weights)
    assert fresh.item() == pytest.approx(-(4.0 + 2.0 + 6.0) / 10.0)
    # PoI 0 covered, PoI 2 half: u = (6, 0) of PoIs 1 and 2, deficits 1 and 0.5
    part = potential(agents, pois, torch.tensor([4.0, 0.0, 2.0]), params, weights)
    assert part.item() == pytest.approx(-(1.0 * 4.0 + 0.5 * 4.0) / 10.0)
    # sensing the outlying PoI 2 lowers the cost more than sensing PoI 1 near u as much
    outer = potential(agents, pois, torch.tensor([0.0, 0.0, 2.0]), params, weights)
    inner = potential(agents, pois, torch.tensor([0.0, 2.0, 0.0]), params, weights)
    assert outer.item() > inner.item()


def test_discounted_shaping_telescopes_so_the_optimum_is_unchanged():
    gamma = 0.95
    env = EffectiveCoverageEnv(n_envs=8, seed=0, max_steps=20, observation="local")
    rollout = env.rollout(20, break_when_any_done=False)
    weights = ShapingWeights(connectivity=1.0, coverage=0.5, distance=2.0)
    bonus = shaping_term(rollout, env.params, weights, gamma).squeeze(-1)  # [B, T]
    discounts = gamma ** torch.arange(20, dtype=torch.float32)
    shaped_sum = (bonus * discounts).sum(-1)

    def phi(td):
        keys = [("agents", "position"), ("pois", "position"), ("pois", "coverage")]
        return potential(*(td.get(k) for k in keys), env.params, weights)

    # sum_t gamma^t F_t = gamma^T Phi(s_T) - Phi(s_0): a function of the ends only
    expected = gamma**20 * phi(rollout[:, -1]["next"]) - phi(rollout[:, 0])
    torch.testing.assert_close(shaped_sum, expected, rtol=1e-4, atol=1e-4)


def test_an_exit_keeps_its_potential_unless_terminal_potential_is_zero():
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
    zero = ShapingWeights(distance=w, terminal_potential="zero")
    assert shaping_term(batch, params, zero, gamma).item() == pytest.approx(-phi_s)  # +0.6
    with pytest.raises(ValueError, match="shaping.terminal_potential"):
        ShapingWeights(terminal_potential="none")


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

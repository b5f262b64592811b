"""The batched env against docs/design.md: dynamics, reward, episode ends, resets, specs, features.

Expected values come from hand derivations, numpy and networkx, never from the env itself.
Layouts are set with ``env.reset(layout_td)``, ``layout_td`` holding only positions.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

from effcov import EffectiveCoverageEnv

HOVER = (0.0, -1.0)  # polar: d = d_max (a1 + 1) / 2 = 0
STATE_KEYS = [
    ("agents", "position"),
    ("agents", "observation"),
    ("pois", "position"),
    ("pois", "coverage"),
    "state",
    "step_count",
    "lambda2",
    "connected",
    "coverage_rate",
    "boundary_hit",
    "done",
    "terminated",
    "truncated",
]


# ---------------------------------------------------------------- helpers
def make_env(n_envs: int = 1, seed: int = 0, **params) -> EffectiveCoverageEnv:
    """The env, with ``information="global"`` unless given: the features as defined over the
    whole team (tests/test_information.py holds what each agent learns over its links)."""
    params.setdefault("information", "global")
    return EffectiveCoverageEnv(n_envs=n_envs, seed=seed, **params)


def layout(agents, pois) -> TensorDict:
    """A reset tensordict holding agent positions [B, N, 2] and PoI positions [B, M, 2]."""
    a = torch.as_tensor(agents, dtype=torch.float32)
    p = torch.as_tensor(pois, dtype=torch.float32)
    a = a.unsqueeze(0) if a.ndim == 2 else a
    p = p.unsqueeze(0) if p.ndim == 2 else p
    return TensorDict(
        {
            "agents": TensorDict({"position": a}, batch_size=a.shape[:2]),
            "pois": TensorDict({"position": p}, batch_size=p.shape[:2]),
        },
        batch_size=a.shape[:1],
    )


def start(env: EffectiveCoverageEnv, agents, pois) -> TensorDict:
    return env.reset(layout(agents, pois))


def act(env: EffectiveCoverageEnv, td: TensorDict, action) -> TensorDict:
    """Step with ``action`` (broadcast to [B, N, 2]); returns the step's output tensordict."""
    a = torch.as_tensor(action, dtype=torch.float32).expand(env.n_envs, env.n_agents, 2)
    td["agents", "action"] = a.clone()
    return env.step(td)


def hover_steps(env: EffectiveCoverageEnv, td: TensorDict, steps: int) -> list[TensorDict]:
    """``steps`` hovering steps; the list of each step's ``next`` tensordict."""
    out = []
    for _ in range(steps):
        td = act(env, td, HOVER)["next"]
        out.append(td.clone())
    return out


def constant_policy(action: torch.Tensor):
    def policy(td):
        td.set(("agents", "action"), action.clone())
        return td

    return policy


def p_eq1(dist: float, r: float = 0.8, peak: float = 1.0) -> float:
    """Eq. (1) by hand, in float64."""
    l = dist * dist
    return peak / r**4 * (l - r * r) ** 2 if l <= r * r else 0.0


def np_lambda2(positions: np.ndarray, comm_range: float) -> tuple[float, bool]:
    """lambda2 (numpy eigvalsh of L = D - A) and networkx connectivity of one layout."""
    n = len(positions)
    g = nx.Graph()
    g.add_nodes_from(range(n))
    for i in range(n):
        for k in range(i + 1, n):
            if np.linalg.norm(positions[i] - positions[k]) <= comm_range:
                g.add_edge(i, k)
    if n == 1:
        return 0.0, nx.is_connected(g)
    a = nx.to_numpy_array(g, nodelist=range(n))
    lam = np.sort(np.linalg.eigvalsh(np.diag(a.sum(1)) - a))[1]
    return float(lam), nx.is_connected(g)


# ---------------------------------------------------------------- coverage, eq. (1)-(4)
@pytest.mark.parametrize("heading", [0.0, 0.37, -1.0])
def test_hovering_agent_covers_poi_in_four_steps(heading):
    env = make_env(n_agents=1, n_pois=3)
    td = start(env, [[3.0, 3.0]], [[3.0, 3.0], [8.0, 8.0], [1.0, 9.0]])
    for t in range(1, 7):
        nxt = act(env, td, (heading, -1.0))["next"]
        assert torch.equal(nxt["agents", "position"], torch.tensor([[[3.0, 3.0]]]))
        assert nxt["pois", "coverage"].tolist() == [[float(t), 0.0, 0.0]]  # P = 1, dt = 1
        covered = 1 if t >= 4 else 0  # E* = 4 reached at step 4, not 3
        assert nxt["coverage_rate"].item() == pytest.approx(covered / 3)
        assert nxt["agents", "reward"].item() == pytest.approx(0.1 * covered)
        td = nxt


def test_hovering_with_half_second_steps_covers_poi_in_eight_steps():
    env = make_env(n_agents=1, n_pois=1, dt=0.5)
    td = start(env, [[3.0, 3.0]], [[3.0, 3.0]])
    steps = hover_steps(env, td, 9)
    assert [s["pois", "coverage"].item() for s in steps] == [0.5 * t for t in range(1, 10)]
    assert [s["coverage_rate"].item() for s in steps] == [0.0] * 7 + [1.0, 1.0]


@pytest.mark.parametrize("dist", [0.4, 0.6, 0.75])
def test_off_centre_agent_covers_poi_after_ceil_e_star_over_p_steps(dist):
    p = p_eq1(dist)  # 0.4: (0.16 - 0.64)^2 / 0.64^2 = 0.5625 -> 8 steps
    n_steps = math.ceil(4.0 / p)
    env = make_env(n_agents=1, n_pois=1, max_steps=200)
    td = start(env, [[3.0, 3.0]], [[3.0 + dist, 3.0]])
    steps = hover_steps(env, td, n_steps + 1)
    coverage = np.array([s["pois", "coverage"].item() for s in steps])
    np.testing.assert_allclose(coverage, p * np.arange(1, n_steps + 2), rtol=1e-5)
    rates = [s["coverage_rate"].item() for s in steps]
    assert rates == [0.0] * (n_steps - 1) + [1.0, 1.0]
    assert steps[n_steps - 1]["agents", "reward"].item() == pytest.approx(0.1)


def test_off_centre_sensing_value_at_distance_0_4_is_0_5625():
    env = make_env(n_agents=1, n_pois=1)
    td = start(env, [[3.0, 3.0]], [[3.4, 3.0]])
    (nxt,) = hover_steps(env, td, 1)
    assert nxt["pois", "coverage"].item() == pytest.approx(0.5625, rel=1e-5)


def test_coverage_of_a_poi_sums_every_agents_sensing():
    # eq. (3): two agents on the PoI give 2 per step; a third at 0.4 adds 0.5625
    env = make_env(n_agents=3, n_pois=1)
    td = start(env, [[3.0, 3.0], [3.0, 3.0], [3.0, 3.4]], [[3.0, 3.0]])
    steps = hover_steps(env, td, 2)
    assert steps[0]["pois", "coverage"].item() == pytest.approx(2.5625, rel=1e-6)
    assert steps[1]["coverage_rate"].item() == 1.0  # 5.125 >= 4 at step 2
    assert steps[0]["coverage_rate"].item() == 0.0


def test_coverage_is_sensed_at_the_position_after_the_move():
    # env 0 starts on the PoI and leaves it (1 > r); env 1 starts 1 away and lands on it
    env = make_env(n_envs=2, n_agents=1, n_pois=1)
    td = start(env, [[[3.0, 3.0]], [[2.0, 3.0]]], [[[3.0, 3.0]], [[3.0, 3.0]]])
    nxt = act(env, td, (0.0, 1.0))["next"]  # heading 0, distance d_max = 1
    torch.testing.assert_close(
        nxt["agents", "position"], torch.tensor([[[4.0, 3.0]], [[3.0, 3.0]]])
    )
    torch.testing.assert_close(nxt["pois", "coverage"], torch.tensor([[0.0], [1.0]]))


def test_coverage_starts_at_zero_each_episode():
    env = make_env(n_envs=3)
    td = env.reset()
    assert torch.equal(td["pois", "coverage"], torch.zeros(3, 20))
    assert torch.equal(td["step_count"], torch.zeros(3, 1, dtype=torch.int64))
    assert torch.equal(td["coverage_rate"], torch.zeros(3, 1))


@pytest.mark.parametrize(
    "substeps, dt, expected",
    [
        # r = 1, M_p = 1: P = (1 - l)^2. The agent moves (4.25, 5) -> (5.25, 5) across the
        # PoI (5, 5); substep k = 1..K senses at x = 4.25 + k / K.
        (1, 1.0, 225 / 256),  # x = 5.25: l = 1/16
        (2, 1.0, (225 + 225) / 256 / 2),  # x = 4.75, 5.25
        (4, 1.0, (144 + 225 + 256 + 225) / 256 / 4),  # x = 4.5, 4.75, 5, 5.25
        (4, 0.5, (144 + 225 + 256 + 225) / 256 / 8),  # each substep weighs dt / K
    ],
)
def test_coverage_substeps_integrate_along_the_move(substeps, dt, expected):
    env = make_env(
        n_agents=1,
        n_pois=1,
        sensing_radius=1.0,
        action_mode="cartesian",
        coverage_substeps=substeps,
        dt=dt,
    )
    td = start(env, [[4.25, 5.0]], [[5.0, 5.0]])
    nxt = act(env, td, (1.0, 0.0))["next"]
    assert nxt["agents", "position"].tolist() == [[[5.25, 5.0]]]
    assert nxt["pois", "coverage"].item() == pytest.approx(expected, rel=1e-6)


def test_coverage_substeps_of_a_hovering_agent_give_the_same_coverage():
    env = make_env(n_agents=1, n_pois=1, coverage_substeps=5)
    td = start(env, [[3.0, 3.0]], [[3.4, 3.0]])
    steps = hover_steps(env, td, 2)
    assert steps[1]["pois", "coverage"].item() == pytest.approx(2 * 0.5625, rel=1e-5)


def test_per_poi_desired_coverage_sets_each_pois_threshold():
    env = make_env(n_agents=2, n_pois=2, desired_coverage=[1.0, 3.0])
    td = start(env, [[3.0, 3.0], [4.0, 3.0]], [[3.0, 3.0], [4.0, 3.0]])
    rates = [s["coverage_rate"].item() for s in hover_steps(env, td, 3)]
    assert rates == [0.5, 0.5, 1.0]


# ---------------------------------------------------------------- reward, eq. (4)-(6)
# env 0: a chain (1,1)-(2.5,1)-(4,1), connected (path graph: lambda2 = 1);
# env 1: agents 4 apart, disconnected (lambda2 = 0). In both, agents 0 and 1 sit on a PoI
# and E* = 1, so two PoIs are covered from step 1 on; the other three PoIs are far away.
REWARD_AGENTS = [[[1.0, 1.0], [2.5, 1.0], [4.0, 1.0]], [[1.0, 1.0], [5.0, 1.0], [9.0, 5.0]]]
REWARD_POIS = [
    [[1.0, 1.0], [2.5, 1.0], [8.0, 8.0], [9.0, 9.0], [7.0, 3.0]],
    [[1.0, 1.0], [5.0, 1.0], [2.0, 8.0], [9.0, 9.0], [5.0, 5.0]],
]


@pytest.mark.parametrize(
    "c_star, p_star, expected",
    [
        (0.1, -1.0, [0.2, 0.2 - 1.0]),  # CCA, the paper's values
        (0.1, 0.0, [0.2, 0.2]),  # NCA
        (0.25, -0.5, [0.5, 0.5 - 0.5]),
        (0.25, 0.0, [0.5, 0.5]),
    ],
    ids=["cca", "nca", "cca-custom", "nca-custom"],
)
def test_reward_is_coverage_reward_per_covered_poi_plus_penalty_when_disconnected(
    c_star, p_star, expected
):
    env = make_env(
        n_envs=2,
        n_agents=3,
        n_pois=5,
        desired_coverage=1.0,
        coverage_reward=c_star,
        connectivity_penalty=p_star,
    )
    td = start(env, REWARD_AGENTS, REWARD_POIS)
    for _ in range(2):  # covered PoIs keep paying c* at every later step
        nxt = act(env, td, HOVER)["next"]
        reward = nxt["agents", "reward"]
        assert reward.shape == (2, 3, 1)
        assert reward.dtype == torch.float32
        expected_t = torch.tensor(expected, dtype=torch.float32).view(2, 1, 1).expand(2, 3, 1)
        torch.testing.assert_close(reward, expected_t)
        assert torch.equal(nxt["connected"], torch.tensor([[True], [False]]))
        torch.testing.assert_close(nxt["lambda2"], torch.tensor([[1.0], [0.0]]))
        torch.testing.assert_close(nxt["coverage_rate"], torch.tensor([[0.4], [0.4]]))
        td = nxt


def test_reward_of_an_uncovered_connected_team_is_zero_and_disconnected_is_the_penalty():
    env = make_env(n_envs=2, n_agents=3, n_pois=5)  # E* = 4: nothing covered at step 1
    nxt = act(env, start(env, REWARD_AGENTS, REWARD_POIS), HOVER)["next"]
    torch.testing.assert_close(
        nxt["agents", "reward"], torch.tensor([0.0, -1.0]).view(2, 1, 1).expand(2, 3, 1)
    )


def test_every_agent_gets_the_same_reward_on_random_rollouts():
    env = make_env(n_envs=4, seed=5, n_agents=5)
    td = env.rollout(10)
    reward = td["next", "agents", "reward"]
    assert reward.shape == (4, 10, 5, 1)
    assert torch.equal(reward, reward[:, :, :1].expand_as(reward))


# ---------------------------------------------------------------- connectivity vs networkx
def random_layouts(rng: np.random.Generator, n_envs: int, n_agents: int) -> np.ndarray:
    """Agent layouts [n_envs, n_agents, 2] (float32) in squares of random sides from 1 to
    2.5 sqrt(N): from packed (connected) to sparse (disconnected) at R = 2."""
    scale = rng.uniform(1.0, 2.5 * math.sqrt(n_agents), (n_envs, 1, 1))
    return (rng.uniform(0, 1, (n_envs, n_agents, 2)) * scale).astype(np.float32)


@pytest.mark.parametrize("n_agents", [2, 4, 7])
def test_team_connected_feature_matches_networkx_on_random_layouts(n_agents):
    n_envs = 48
    rng = np.random.default_rng(10 + n_agents)
    agents = random_layouts(rng, n_envs, n_agents)
    env = make_env(n_envs=n_envs, n_agents=n_agents, n_pois=2, observation=["team_connected"])
    flag = start(env, agents, np.full((n_envs, 2, 2), 5.0))["agents", "observation"]
    pos64, seen = agents.astype(np.float64), set()
    for b in range(n_envs):
        d = np.linalg.norm(pos64[b, :, None] - pos64[b, None], axis=-1)
        if np.any(np.abs(d - 2.0) < 1e-4):
            continue  # a pair at the range to float32 precision: skip the ambiguous layout
        connected = np_lambda2(pos64[b], 2.0)[1]
        assert flag[b].tolist() == [[float(connected)]] * n_agents  # every agent sees the same
        seen.add(connected)
    assert seen == {True, False}


@pytest.mark.parametrize("n_agents", [2, 4, 7])
def test_links_toward_the_goal_within_r_iff_a_tree_networkx_calls_connected(n_agents):
    # every link within R: the links form a spanning tree, so networkx finds the range graph
    # connected; a disconnected range graph always has a link longer than R
    n_envs = 64
    rng = np.random.default_rng(20 + n_agents)
    agents = random_layouts(rng, n_envs, n_agents)
    env = make_env(n_envs=n_envs, n_agents=n_agents, n_pois=3, observation=["agent_toward_goal"])
    obs = start(env, agents, rng.uniform(0, 10, (n_envs, 3, 2)))["agents", "observation"]
    outcomes = set()
    for b in range(n_envs):
        links, root = obs[b, :, 2].numpy(), obs[b, :, 3].numpy()
        assert root.sum() == 1  # one agent nearest the goal
        d = np.linalg.norm(agents[b, :, None] - agents[b, None], axis=-1)
        if np.any(np.abs(d - 2.0) < 1e-4) or np.any(np.abs(links - 1.0) < 1e-4):
            continue  # a pair at the range to float32 precision: ambiguous
        graph = nx.Graph()
        graph.add_nodes_from(range(n_agents))
        graph.add_edges_from((i, k) for i in range(n_agents) for k in range(i) if d[i, k] <= 2.0)
        connected, within = nx.is_connected(graph), bool((links <= 1.0).all())
        assert connected or not within
        outcomes.add((connected, within))
    assert {(True, True), (False, False)} <= outcomes


@pytest.mark.parametrize("n_agents", range(1, 9))
def test_env_lambda2_and_connected_match_networkx_on_random_layouts(n_agents):
    n_envs = 48
    rng = np.random.default_rng(n_agents)
    agents = random_layouts(rng, n_envs, n_agents)
    env = make_env(n_envs=n_envs, n_agents=n_agents, n_pois=2, report_lambda2=True)
    td = start(env, agents, np.full((n_envs, 2, 2), 5.0))
    nxt = act(env, td, HOVER)["next"]
    assert torch.equal(nxt["agents", "position"], torch.from_numpy(agents))
    fast = make_env(n_envs=n_envs, n_agents=n_agents, n_pois=2)  # graph search above N = 6
    fast_td = start(fast, agents, np.full((n_envs, 2, 2), 5.0))
    assert torch.equal(fast_td["connected"], td["connected"])
    assert torch.equal(act(fast, fast_td, HOVER)["next", "connected"], nxt["connected"])
    pos64 = agents.astype(np.float64)
    seen = set()
    for b in range(n_envs):
        d = np.linalg.norm(pos64[b, :, None] - pos64[b, None], axis=-1)
        if np.any(np.abs(d - 2.0) < 1e-4):
            continue  # a pair at the range to float32 precision: skip the ambiguous layout
        lam, connected = np_lambda2(pos64[b], 2.0)
        for out in (td, nxt):  # at reset and after the step
            assert out["lambda2"][b].item() == pytest.approx(lam, abs=1e-5)
            assert out["connected"][b].item() == connected
        seen.add(connected)
    if n_agents == 1:
        assert seen == {True}
        assert torch.equal(nxt["lambda2"], torch.zeros(n_envs, 1))
    else:
        assert seen == {True, False}  # the layouts exercise both cases


def test_agents_at_exactly_comm_range_are_linked():
    env = make_env(n_envs=2, n_agents=2, n_pois=1)
    td = start(env, [[[1.0, 1.0], [3.0, 1.0]], [[1.0, 1.0], [3.25, 1.0]]], [[[5.0, 5.0]]] * 2)
    assert td["connected"].tolist() == [[True], [False]]
    assert td["lambda2"].tolist() == [[2.0], [0.0]]  # one edge: L = [[1, -1], [-1, 1]]


# ---------------------------------------------------------------- kinematics
@pytest.mark.parametrize(
    "action, expected",
    [
        ((0.0, -1.0), (0.0, 0.0)),
        ((0.0, 1.0), (2.0, 0.0)),
        ((0.5, 0.0), (0.0, 1.0)),
        ((-0.5, 1.0), (0.0, -2.0)),
        ((1.0, 1.0), (-2.0, 0.0)),
        ((-1.0, 0.0), (-1.0, 0.0)),
        ((0.25, -0.5), (0.5 / math.sqrt(2), 0.5 / math.sqrt(2))),
        ((-0.75, 0.6), (1.6 * math.cos(-0.75 * math.pi), 1.6 * math.sin(-0.75 * math.pi))),
        # outside [-1, 1]: clipped first
        ((0.0, 7.0), (2.0, 0.0)),
        ((2.5, 1.0), (-2.0, 0.0)),
        ((0.5, -3.0), (0.0, 0.0)),
    ],
)
def test_polar_action_moves_d_max_times_half_a1_plus_one_along_pi_a0(action, expected):
    env = make_env(n_agents=1, n_pois=1, max_distance=2.0)
    td = start(env, [[5.0, 5.0]], [[0.0, 0.0]])
    nxt = act(env, td, action)["next"]
    moved = (nxt["agents", "position"][0, 0] - torch.tensor([5.0, 5.0])).tolist()
    assert moved == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize(
    "action, expected",
    [
        ((0.0, 0.0), (0.0, 0.0)),
        ((0.3, -0.4), (0.6, -0.8)),
        ((0.6, 0.8), (1.2, 1.6)),  # norm 1: not scaled
        ((-1.0, 0.0), (-2.0, 0.0)),
        ((1.0, 1.0), (math.sqrt(2), math.sqrt(2))),  # norm sqrt 2: scaled to d_max
        ((-0.9, 0.9), (-math.sqrt(2), math.sqrt(2))),
        # outside [-1, 1]: clipped to (1, -1) first, then scaled to d_max
        ((3.0, -4.0), (math.sqrt(2), -math.sqrt(2))),
        ((5.0, 0.0), (2.0, 0.0)),
    ],
)
def test_cartesian_action_moves_d_max_a_scaled_down_to_norm_d_max(action, expected):
    env = make_env(n_agents=1, n_pois=1, max_distance=2.0, action_mode="cartesian")
    td = start(env, [[5.0, 5.0]], [[0.0, 0.0]])
    nxt = act(env, td, action)["next"]
    moved = (nxt["agents", "position"][0, 0] - torch.tensor([5.0, 5.0])).tolist()
    assert moved == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize(
    "action, expected",
    [
        ((0.0, 0.0), (0.0, 0.0)),  # the target is x itself: hover
        ((0.2, 0.0), (0.6, 0.0)),  # target 0.6 away: reached
        ((-0.1, 0.2), (-0.3, 0.6)),  # |(-0.3, 0.6)| = 0.67 < d_max: reached
        ((1.0, 0.0), (1.0, 0.0)),  # target 3 away: d_max towards it
        ((0.6, 0.8), (0.6, 0.8)),  # target (1.8, 2.4), 3 away
        ((0.3, 0.3), (1 / math.sqrt(2), 1 / math.sqrt(2))),
        # outside [-1, 1]: clipped first
        ((5.0, 0.0), (1.0, 0.0)),
        ((0.1, -9.0), (0.3 / math.sqrt(9.09), -3 / math.sqrt(9.09))),
    ],
)
def test_waypoint_action_approaches_x_plus_range_a_by_at_most_d_max(action, expected):
    env = make_env(n_agents=1, n_pois=1, action_mode="waypoint", waypoint_range=3.0)
    td = start(env, [[5.0, 5.0]], [[0.0, 0.0]])
    nxt = act(env, td, action)["next"]
    moved = (nxt["agents", "position"][0, 0] - torch.tensor([5.0, 5.0])).tolist()
    assert moved == pytest.approx(expected, abs=1e-6)


def test_each_agent_of_each_env_moves_by_its_own_action():
    env = make_env(n_envs=2, n_agents=2, n_pois=1, action_mode="cartesian")
    td = start(env, [[[1.0, 1.0], [2.0, 2.0]], [[3.0, 3.0], [4.0, 4.0]]], [[[0.0, 0.0]]] * 2)
    action = torch.tensor([[[0.5, 0.0], [0.0, 0.5]], [[-0.5, 0.0], [0.0, -0.25]]])
    td["agents", "action"] = action
    nxt = env.step(td)["next"]
    expected = torch.tensor([[[1.5, 1.0], [2.0, 2.5]], [[2.5, 3.0], [4.0, 3.75]]])
    torch.testing.assert_close(nxt["agents", "position"], expected)


@pytest.mark.parametrize("action_mode", ["polar", "cartesian", "waypoint"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_action_raises_naming_env_and_agent(action_mode, bad):
    env = make_env(n_envs=3, n_agents=4, action_mode=action_mode)
    td = env.reset()
    action = torch.zeros(3, 4, 2)
    action[2, 1, 1] = bad
    td["agents", "action"] = action
    with pytest.raises(ValueError, match=r"env 2, agent 1"):
        env.step(td)


# ---------------------------------------------------------------- episode ends
@pytest.mark.parametrize(
    "workspace, boundary, lo, hi",
    [(10.0, 30.0, -10.0, 20.0), (4.0, 6.0, -1.0, 5.0), (10.0, 10.0, 0.0, 10.0)],
)
def test_leaving_the_centred_boundary_square_terminates_with_boundary_hit(
    workspace, boundary, lo, hi
):
    # agent 0 of env b starts 0.5 (envs 0, 1) or 1.0 (env 2) inside an edge and moves 1 out
    mid = workspace / 2
    starts = [[hi - 0.5, mid], [mid, lo + 0.5], [hi - 1.0, mid], [lo + 0.5, mid]]
    actions = [(0.0, 1.0), (-0.5, 1.0), (0.0, 1.0), (1.0, 1.0)]  # +x, -y, +x to hi, -x
    env = make_env(
        n_envs=4,
        n_agents=2,
        n_pois=1,
        workspace_size=workspace,
        boundary_size=boundary,
        desired_coverage=1.0,
    )
    agents = [[s, [mid, mid]] for s in starts]
    td = start(env, agents, [[[mid, mid]]] * 4)
    td["agents", "action"] = torch.tensor([[a, HOVER] for a in actions])
    nxt = env.step(td)["next"]
    hit = [[True], [True], [False], [True]]  # env 2 lands exactly on the edge: still inside
    assert nxt["terminated"].tolist() == hit
    assert nxt["boundary_hit"].tolist() == hit
    assert nxt["done"].tolist() == hit
    assert not nxt["truncated"].any()
    # the step's reward is still computed: agent 1 covers its PoI (E* = 1); the team is split
    torch.testing.assert_close(nxt["coverage_rate"], torch.ones(4, 1))
    torch.testing.assert_close(nxt["agents", "reward"], torch.full((4, 2, 1), 0.1 - 1.0))


def test_boundary_is_not_hit_at_reset_or_inside():
    env = make_env(n_envs=2, n_agents=1, n_pois=1)
    td = start(env, [[[-10.0, 20.0]], [[5.0, 5.0]]], [[[5.0, 5.0]]] * 2)
    assert not td["boundary_hit"].any()
    nxt = act(env, td, HOVER)["next"]
    assert not nxt["terminated"].any()
    assert not nxt["boundary_hit"].any()


@pytest.mark.parametrize("max_steps", [1, 4])
def test_episode_is_truncated_at_exactly_max_steps(max_steps):
    env = make_env(n_envs=2, max_steps=max_steps)
    action = torch.tensor(HOVER).expand(2, 4, 2)
    td = env.rollout(max_steps + 5, constant_policy(action))
    assert td.shape == (2, max_steps)  # the rollout stops at T
    expected = [[False]] * (max_steps - 1) + [[True]]
    for b in range(2):
        assert td["next", "truncated"][b].tolist() == expected
        assert td["next", "done"][b].tolist() == expected
        assert not td["next", "terminated"][b].any()
        assert td["next", "step_count"][b].view(-1).tolist() == list(range(1, max_steps + 1))


@pytest.mark.parametrize("terminate", [True, False])
def test_terminate_on_full_coverage_ends_the_episode_at_the_covering_step(terminate):
    # PoI 0 under the agent (4 steps), PoI 1 at 0.4 (P = 0.5625: 8 steps)
    env = make_env(n_agents=1, n_pois=2, terminate_on_full_coverage=terminate)
    td = start(env, [[3.0, 3.0]], [[3.0, 3.0], [3.4, 3.0]])
    steps = hover_steps(env, td, 9)
    terminated = [s["terminated"].item() for s in steps]
    assert terminated == ([False] * 7 + [True, True] if terminate else [False] * 9)
    assert [s["done"].item() for s in steps] == terminated
    assert not any(s["boundary_hit"].item() for s in steps)
    assert steps[7]["agents", "reward"].item() == pytest.approx(0.2)


# ---------------------------------------------------------------- resets
def _run(env: EffectiveCoverageEnv, td: TensorDict, steps: int, seed: int) -> TensorDict:
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        td["agents", "action"] = torch.rand(env.n_envs, env.n_agents, 2, generator=gen) * 2 - 1
        td = step_mdp(env.step(td))
    return td


def _assert_env_unchanged(after: TensorDict, before: TensorDict, b: int) -> None:
    for key in STATE_KEYS:
        assert torch.equal(after[key][b], before[key][b]), key


def _assert_fresh_episode(after: TensorDict, before: TensorDict, b: int, w: float) -> None:
    pos = after["agents", "position"][b]
    assert not torch.equal(pos, before["agents", "position"][b])
    assert not torch.equal(after["pois", "position"][b], before["pois", "position"][b])
    assert ((pos >= 0) & (pos <= w)).all()
    assert torch.equal(
        after["pois", "coverage"][b], torch.zeros(after["pois", "coverage"].shape[1])
    )
    assert after["step_count"][b].item() == 0
    assert not after["done"][b].item()
    assert not after["terminated"][b].item()
    assert not after["truncated"][b].item()
    assert after["coverage_rate"][b].item() == 0.0


def test_reset_with_a_layout_starts_from_it():
    env = make_env(n_envs=2, n_agents=2, n_pois=3)
    agents = torch.tensor([[[1.0, 2.0], [3.0, 4.0]], [[5.0, 6.0], [7.0, 8.0]]])
    pois = torch.tensor([[[0.5, 0.5], [1.5, 1.5], [9.0, 9.0]], [[2.0, 2.0], [3.0, 3.0], [4, 4]]])
    td = start(env, agents, pois)
    assert torch.equal(td["agents", "position"], agents)
    assert torch.equal(td["pois", "position"], pois)
    assert torch.equal(td["pois", "coverage"], torch.zeros(2, 3))
    assert torch.equal(td["agents", "observation"], agents)  # the paper's o_i = x_i


def test_reset_with_only_agent_positions_draws_the_pois():
    env = make_env(n_envs=3, n_agents=2, n_pois=4)
    agents = torch.full((3, 2, 2), 7.0)
    td = env.reset(TensorDict({"agents": TensorDict({"position": agents}, [3, 2])}, [3]))
    assert torch.equal(td["agents", "position"], agents)
    pois = td["pois", "position"]
    assert ((pois >= 0) & (pois <= 10)).all()
    assert not torch.equal(pois[0], pois[1])


def test_reset_of_a_running_episode_draws_a_fresh_layout_unless_set_state():
    # TorchRL's contract: the state in the input tensordict is ignored unless set_state=True
    env = make_env(n_envs=2, n_agents=2, n_pois=3)
    td = _run(env, start(env, torch.full((2, 2, 2), 7.0), torch.full((2, 3, 2), 3.0)), 1, 0)
    before = td.clone()
    fresh = env.reset(td.clone())
    for b in range(2):
        _assert_fresh_episode(fresh, before, b, 10.0)
    kept = env.reset(td.clone(), set_state=True)
    assert torch.equal(kept["agents", "position"], before["agents", "position"])
    assert torch.equal(kept["pois", "position"], before["pois", "position"])
    assert torch.equal(kept["pois", "coverage"], torch.zeros(2, 3))
    assert torch.equal(kept["step_count"], torch.zeros(2, 1, dtype=torch.int64))


def test_partial_reset_keeps_other_envs_bit_for_bit_and_restarts_the_masked_ones():
    env = make_env(n_envs=4, seed=3)
    td = _run(env, env.reset(), 3, seed=0)
    before = td.clone()
    mask = [True, False, True, False]
    td["_reset"] = torch.tensor(mask).unsqueeze(-1)
    after = env.reset(td)
    for b, reset in enumerate(mask):
        if reset:
            _assert_fresh_episode(after, before, b, 10.0)
        else:
            _assert_env_unchanged(after, before, b)
            assert after["step_count"][b].item() == 3


@pytest.mark.parametrize(
    "observation, information",
    [
        ("team_local", "global"),
        ("team_local", "component"),
        ("team_local", "memory"),
        (["own_position", "team_centroid", "team_rendezvous"], "memory"),
    ],
)
def test_partial_reset_restarts_the_masked_envs_as_a_full_reset_of_a_twin_does(
    observation, information
):
    # only the restarted rows are observed; they match a same-seeded twin's full reset
    kw = dict(n_envs=5, observation=observation, information=information, n_agents=3)
    env, twin = make_env(seed=7, **kw), make_env(seed=7, **kw)
    td = _run(env, env.reset(), 4, seed=2)
    _run(twin, twin.reset(), 4, seed=2)
    before = td.clone()
    mask = torch.tensor([False, True, False, False, True])
    td["_reset"] = mask.unsqueeze(-1)
    after, full = env.reset(td), twin.reset()
    for key in full.keys(True, True):
        assert torch.equal(after.get(key)[mask], full.get(key)[mask]), key
        assert torch.equal(after.get(key)[~mask], before.get(key)[~mask]), key


def test_partial_reset_with_a_layout_starts_only_the_masked_envs_from_it():
    env = make_env(n_envs=3, seed=4, n_agents=2, n_pois=2)
    td = _run(env, env.reset(), 2, seed=1)
    before = td.clone()
    new_agents = torch.tensor([[1.0, 1.0], [2.0, 2.0]])
    td["agents", "position"][1] = new_agents
    td["_reset"] = torch.tensor([[False], [True], [False]])
    after = env.reset(td, set_state=True)
    assert torch.equal(after["agents", "position"][1], new_agents)
    assert torch.equal(after["pois", "position"][1], before["pois", "position"][1])
    assert torch.equal(after["pois", "coverage"][1], torch.zeros(2))
    assert after["step_count"][1].item() == 0
    for b in (0, 2):
        _assert_env_unchanged(after, before, b)


def _boundary_start(env: EffectiveCoverageEnv) -> tuple[TensorDict, torch.Tensor]:
    """Env 0's agent 0 leaves the boundary at step 1 (moving +x); everything else hovers."""
    n = env.n_agents
    agents = torch.full((env.n_envs, n, 2), 5.0)
    agents[0, 0] = torch.tensor([19.5, 5.0])
    td = start(env, agents, torch.full((env.n_envs, env.n_pois, 2), 5.0))
    action = torch.tensor(HOVER).repeat(env.n_envs, n, 1)
    action[0, 0] = torch.tensor([0.0, 1.0])
    return td, action


def test_step_and_maybe_reset_restarts_only_the_done_env():
    env = make_env(n_envs=3, seed=6, n_agents=2, n_pois=3)
    td, action = _boundary_start(env)
    td["agents", "action"] = action
    data, td_next = env.step_and_maybe_reset(td)
    assert data["next", "done"].view(-1).tolist() == [True, False, False]
    _assert_fresh_episode(td_next, data["next"], 0, 10.0)
    for b in (1, 2):
        _assert_env_unchanged(td_next, data["next"], b)
        assert td_next["step_count"][b].item() == 1


def test_rollout_without_break_resets_the_done_env_and_continues_the_others():
    env = make_env(n_envs=2, seed=7, n_agents=2, n_pois=3)
    td0, action = _boundary_start(env)
    data = env.rollout(
        5, constant_policy(action), auto_reset=False, tensordict=td0, break_when_any_done=False
    )
    assert data.shape == (2, 5)
    assert data["next", "boundary_hit"][0].view(-1).tolist() == [True] + [False] * 4
    assert data["step_count"][0].view(-1).tolist() == [0, 0, 1, 2, 3]
    assert data["step_count"][1].view(-1).tolist() == [0, 1, 2, 3, 4]
    _assert_fresh_episode(data[:, 1], data[:, 0]["next"], 0, 10.0)
    for t in range(4):  # env 1 never resets: each step starts where the last one ended
        _assert_env_unchanged(data[:, t + 1], data[:, t]["next"], 1)


def test_rollout_without_break_restarts_every_env_after_truncation():
    env = make_env(n_envs=2, seed=8, max_steps=3)
    data = env.rollout(7, break_when_any_done=False)
    for b in range(2):
        assert data["step_count"][b].view(-1).tolist() == [0, 1, 2, 0, 1, 2, 0]
        assert data["next", "truncated"][b].view(-1).tolist() == [0, 0, 1, 0, 0, 1, 0]
        assert torch.equal(data["pois", "coverage"][b, 3], torch.zeros(20))


# ---------------------------------------------------------------- determinism and starts
def _fixed_rollout(env: EffectiveCoverageEnv, steps: int = 6) -> TensorDict:
    gen = torch.Generator().manual_seed(11)
    action = torch.rand(env.n_envs, env.n_agents, 2, generator=gen) * 2 - 1
    return env.rollout(steps, constant_policy(action), break_when_any_done=False)


@pytest.mark.parametrize("agent_init", ["uniform", "connected"])
def test_same_seed_gives_identical_rollouts(agent_init):
    a = _fixed_rollout(make_env(n_envs=3, seed=42, agent_init=agent_init, max_steps=4))
    b = _fixed_rollout(make_env(n_envs=3, seed=42, agent_init=agent_init, max_steps=4))
    assert (a == b).all()


def test_compiled_step_matches_eager_above_the_lookup_table():
    # N = 8: the connected flag comes from the graph search, compiled with fixed rounds
    kwargs = dict(n_envs=64, seed=3, n_agents=8, agent_init="connected")
    eager, compiled = make_env(**kwargs), make_env(compile_dynamics=True, **kwargs)
    actions = torch.rand(6, 64, 8, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    td_e, td_c = eager.reset(), compiled.reset()
    connected = []
    for action in actions:
        td_e = eager.step(td_e.set(("agents", "action"), action))
        td_c = compiled.step(td_c.set(("agents", "action"), action))
        assert torch.equal(td_c["next", "connected"], td_e["next", "connected"])
        for key in (("agents", "reward"), ("pois", "coverage"), ("state",)):
            torch.testing.assert_close(td_c["next", *key], td_e["next", *key])
        connected.append(td_e["next", "connected"].float().mean())
        td_e, td_c = step_mdp(td_e), step_mdp(td_c)
    assert connected[0] > 0.5 > connected[-1]  # both outcomes are compared


def test_same_seed_and_same_global_seed_give_identical_random_rollouts():
    tds = []
    for _ in range(2):
        env = make_env(n_envs=3, seed=1)
        torch.manual_seed(123)  # the random policy draws from the global RNG
        tds.append(env.rollout(5))
    assert (tds[0] == tds[1]).all()


def test_different_seeds_give_different_episodes():
    a = make_env(n_envs=2, seed=1).reset()
    b = make_env(n_envs=2, seed=2).reset()
    assert not torch.equal(a["agents", "position"], b["agents", "position"])
    assert not torch.equal(a["pois", "position"], b["pois", "position"])


def test_set_seed_replays_the_same_resets():
    env = make_env(n_envs=2, seed=9)
    first = [env.reset()["agents", "position"] for _ in range(3)]
    env.set_seed(9)
    again = [env.reset()["agents", "position"] for _ in range(3)]
    for x, y in zip(first, again, strict=True):
        assert torch.equal(x, y)
    assert not torch.equal(first[0], first[1])  # each episode is resampled


def test_uniform_start_draws_agents_and_pois_in_the_workspace():
    env = make_env(n_envs=64, seed=0, workspace_size=3.0, boundary_size=5.0)
    td = env.reset()
    for key in [("agents", "position"), ("pois", "position")]:
        x = td[key]
        assert ((x >= 0) & (x <= 3.0)).all()
        assert x.min() < 0.3 and x.max() > 2.7  # spread over the whole square


@pytest.mark.parametrize("n_agents, comm_range", [(2, 2.0), (4, 2.0), (8, 2.0), (6, 0.5)])
def test_connected_start_is_a_connected_range_graph(n_agents, comm_range):
    env = make_env(
        n_envs=64, seed=3, n_agents=n_agents, agent_init="connected", comm_range=comm_range
    )
    for _ in range(2):
        td = env.reset()
        pos = td["agents", "position"].double().numpy()
        assert ((pos >= 0) & (pos <= 10.0)).all()
        for b in range(64):
            assert np_lambda2(pos[b], comm_range)[1], b
        assert td["connected"].all()


def test_uniform_start_is_not_always_connected():
    td = make_env(n_envs=64, seed=3, n_agents=6).reset()
    assert not td["connected"].all()


def test_fixed_poi_layout_is_the_same_across_envs_and_resets():
    env = make_env(n_envs=4, seed=0, poi_layout="fixed", poi_seed=5)
    first = env.reset()["pois", "position"]
    second = env.reset()["pois", "position"]
    assert torch.equal(first, second)
    assert torch.equal(first, first[:1].expand_as(first))
    assert ((first >= 0) & (first <= 10.0)).all()
    assert len(torch.unique(first[0], dim=0)) == 20
    other_env_seed = make_env(n_envs=2, seed=99, poi_layout="fixed", poi_seed=5).reset()
    assert torch.equal(other_env_seed["pois", "position"], first[:2])
    other_poi_seed = make_env(n_envs=1, poi_layout="fixed", poi_seed=6).reset()
    assert not torch.equal(other_poi_seed["pois", "position"][0], first[0])


def test_fixed_poi_layout_still_resamples_the_agents():
    env = make_env(n_envs=2, seed=0, poi_layout="fixed")
    a, b = (env.reset()["agents", "position"] for _ in range(2))
    assert not torch.equal(a, b)


# ---------------------------------------------------------------- specs and shapes
SPEC_CONFIGS = [
    {},
    {"action_mode": "cartesian"},
    {"action_mode": "waypoint"},
    {"observation": "position"},
    {"observation": "local"},
    {"observation": "full"},
    {"observation": "team", "action_mode": "waypoint"},
    {"observation": ["pois_in_radius"]},
    {"observation": ["agents_all", "pois_nearest"], "n_nearest_pois": 3},
    {"observation": ["own_position", "agents_in_range", "pois_in_radius", "pois_all"]},
    {"state": "positions_coverage"},
    {"state": "positions_coverage_pois"},
    {"n_agents": 1},
    {"n_agents": 1, "observation": "full"},
    {"n_agents": 8, "observation": "local"},
    {"n_agents": 7, "n_pois": 3, "observation": "local", "n_nearest_pois": 3},
    {"coverage_substeps": 4},
    {"poi_layout": "fixed"},
    {"agent_init": "connected"},
    {"connectivity_penalty": 0.0},
    {"desired_coverage": [1.0, 2.0, 3.0], "n_pois": 3},
    {"terminate_on_full_coverage": True, "max_steps": 2},
]


@pytest.mark.parametrize("config", SPEC_CONFIGS, ids=[str(c) for c in SPEC_CONFIGS])
def test_check_env_specs_passes(config):
    check_env_specs(make_env(n_envs=2, **config), seed=0)


@pytest.mark.parametrize(
    "observation, size",
    [
        # N = 3, M = 6, K = 2
        ("position", 2),
        ("local", 2 + 3 * 2 + 3 * 2),
        ("full", 2 + 2 * 2 + 3 * 6),
        ("team", 2 + 3 * 2 + 2 + 3 * 2),
        ("team_plan", 2 + 3 * 2 + 2 + 3 * 2 + 2),
        (["team_centroid"], 2),
        (["team_pois_nearest"], 3 * 2),
        (["agent_id"], 3),
        (["team_target"], 2),
        (["own_position"], 2),
        (["agents_all"], 2 * 2),
        (["agents_in_range"], 3 * 2),
        (["pois_all"], 3 * 6),
        (["pois_nearest"], 3 * 2),
        (["pois_in_radius"], 4 * 6),
        (["pois_in_radius", "own_position", "agents_all"], 24 + 2 + 4),
    ],
)
def test_observation_width_is_the_sum_of_the_documented_feature_sizes(observation, size):
    env = make_env(n_envs=2, n_agents=3, n_pois=6, n_nearest_pois=2, observation=observation)
    assert env.observation_spec["agents", "observation"].shape == (2, 3, size)
    assert env.reset()["agents", "observation"].shape == (2, 3, size)


@pytest.mark.parametrize(
    "state, size",
    [("positions_coverage", 2 * 3 + 4), ("positions_coverage_pois", 2 * 3 + 4 + 2 * 4)],
)
def test_state_width_is_positions_coverage_and_optionally_pois(state, size):
    env = make_env(n_envs=2, n_agents=3, n_pois=4, state=state)
    assert env.observation_spec["state"].shape == (2, size)
    assert env.reset()["state"].shape == (2, size)


def test_tensordict_keys_have_the_documented_shapes_and_dtypes():
    b, n, m = 3, 4, 5
    env = make_env(n_envs=b, n_agents=n, n_pois=m, observation="full")
    obs = 2 + 2 * (n - 1) + 3 * m
    td = env.rollout(2)
    f32, flag = torch.float32, torch.bool
    expected = {
        ("agents", "observation"): ((b, 2, n, obs), f32),
        ("agents", "action"): ((b, 2, n, 2), f32),
        ("agents", "position"): ((b, 2, n, 2), f32),
        ("pois", "position"): ((b, 2, m, 2), f32),
        ("pois", "coverage"): ((b, 2, m), f32),
        "state": ((b, 2, 2 * n + m), f32),
        "done": ((b, 2, 1), flag),
        "terminated": ((b, 2, 1), flag),
        "truncated": ((b, 2, 1), flag),
        ("next", "agents", "reward"): ((b, 2, n, 1), f32),
        ("next", "agents", "observation"): ((b, 2, n, obs), f32),
        ("next", "state"): ((b, 2, 2 * n + m), f32),
        ("next", "lambda2"): ((b, 2, 1), f32),
        ("next", "connected"): ((b, 2, 1), flag),
        ("next", "boundary_hit"): ((b, 2, 1), flag),
        ("next", "coverage_rate"): ((b, 2, 1), f32),
        ("next", "done"): ((b, 2, 1), flag),
        ("next", "terminated"): ((b, 2, 1), flag),
        ("next", "truncated"): ((b, 2, 1), flag),
        ("next", "step_count"): ((b, 2, 1), torch.int64),
    }
    for key, (shape, dtype) in expected.items():
        assert td[key].shape == shape, key
        assert td[key].dtype == dtype, key
    assert td["agents"].batch_size == (b, 2, n)
    assert td["pois"].batch_size == (b, 2, m)
    assert env.action_spec["agents", "action"].shape == (b, n, 2)
    assert env.full_reward_spec["agents", "reward"].shape == (b, n, 1)
    assert env.full_done_spec["done"].shape == (b, 1)


def test_action_spec_is_the_unit_square():
    spec = make_env(n_envs=2).action_spec["agents", "action"]
    assert torch.equal(spec.space.low, -torch.ones(2, 4, 2))
    assert torch.equal(spec.space.high, torch.ones(2, 4, 2))


# ---------------------------------------------------------------- observations and state
# Hand layout: N = 3, M = 4. After one hovering step (E* = [1, 4, 4, 4]):
#   PoI 0 under agent 0: E = 1 (covered, deficit 0); PoI 1 at 0.4 from agent 0: E = 0.5625;
#   PoIs 2 and 3 are farther than r from every agent: E = 0.
OBS_AGENTS = np.array([[1.0, 1.0], [2.5, 1.0], [6.0, 6.0]])
OBS_POIS = np.array([[1.0, 1.0], [1.4, 1.0], [3.0, 3.0], [8.0, 6.0]])
OBS_E_STAR = np.array([1.0, 4.0, 4.0, 4.0])
OBS_COVERAGE = np.array([1.0, 0.5625, 0.0, 0.0])
OBS_DEFICIT = np.array([0.0, (4.0 - 0.5625) / 4.0, 1.0, 1.0])
COMM_RANGE, PERCEPTION_RADIUS = 2.0, 1.5


def _np_feature(name: str, i: int, k_nearest: int) -> np.ndarray:
    """Feature ``name`` of agent ``i`` in the hand layout, from docs/design.md and numpy."""
    x = OBS_AGENTS[i]
    others = [k for k in range(len(OBS_AGENTS)) if k != i]
    rel_pois = OBS_POIS - x
    if name == "own_position":
        return x
    if name == "agent_id":
        return np.eye(len(OBS_AGENTS))[i]
    if name == "agent_toward_goal":
        # goal: the under-covered PoI nearest the centroid (PoI 2 at (3, 3)); agent 1 is nearest
        # it (the root), agent 0's link is agent 1 at (1.5, 0), agent 2's is agent 1 (nearer
        # than agent 0) at (-3.5, -5)
        centroid = OBS_AGENTS.mean(0)
        open_ = [j for j in range(4) if OBS_DEFICIT[j] > 0]
        goal = OBS_POIS[min(open_, key=lambda j: np.linalg.norm(OBS_POIS[j] - centroid))]
        to_goal = np.linalg.norm(OBS_AGENTS - goal, axis=1)
        nearer = [k for k in others if to_goal[k] < to_goal[i]]
        if not nearer:
            return np.array([0.0, 0.0, 0.0, 1.0])
        k = min(nearer, key=lambda k: np.linalg.norm(OBS_AGENTS[k] - x))
        d = OBS_AGENTS[k] - x
        return np.r_[d, np.linalg.norm(d) / COMM_RANGE, 0.0]
    if name == "team_connected":  # agent 2 is beyond R of both others: 0
        return np.array([float(np_lambda2(OBS_AGENTS, COMM_RANGE)[1])])
    if name == "agents_all":
        return np.concatenate([OBS_AGENTS[k] - x for k in others])
    if name == "agents_in_range":
        parts = []
        for k in others:
            d = OBS_AGENTS[k] - x
            parts.append(np.r_[d, 1.0] if np.linalg.norm(d) <= COMM_RANGE else np.zeros(3))
        return np.concatenate(parts)
    if name == "pois_all":
        return np.concatenate([np.r_[rel_pois[j], OBS_DEFICIT[j]] for j in range(4)])
    if name == "pois_in_radius":
        parts = []
        for j in range(4):
            seen = np.linalg.norm(rel_pois[j]) <= PERCEPTION_RADIUS
            parts.append(np.r_[rel_pois[j], OBS_DEFICIT[j], 1.0] if seen else np.zeros(4))
        return np.concatenate(parts)
    centroid = OBS_AGENTS.mean(0)
    if name == "team_centroid":
        return centroid - x
    team_features = ("team_pois_nearest", "team_pois_nearer", "team_pois_own_order")
    if name in (*team_features, "team_pois_open", "team_pois_outer"):
        dist = np.sum((OBS_POIS - centroid) ** 2, -1)
        order = sorted(range(4), key=lambda j: (OBS_DEFICIT[j] <= 0, dist[j]))[:k_nearest]
        if name in ("team_pois_own_order", "team_pois_open", "team_pois_outer"):
            own = np.sum(rel_pois**2, -1)
            order = sorted(order, key=lambda j: (OBS_DEFICIT[j] <= 0, own[j]))
        if name == "team_pois_nearer":
            to = [[np.linalg.norm(OBS_POIS[j] - a) for a in OBS_AGENTS] for j in order]
            share = [sum(d[k] < d[i] for k in others) / len(others) for d in to]
            return np.array(share) * (OBS_DEFICIT[order] > 0)
        if name == "team_pois_open":  # fewer teammates nearer than the agents it still needs
            needed = np.ceil(np.maximum(OBS_E_STAR - OBS_COVERAGE, 0.0))  # M_p dt = 1
            to = [[np.linalg.norm(OBS_POIS[j] - a) for a in OBS_AGENTS] for j in order]
            nearer = [sum(d[k] < d[i] for k in others) for d in to]
            pairs = zip(order, nearer, strict=True)
            return np.array([OBS_DEFICIT[j] > 0 and c < needed[j] for j, c in pairs])
        if name == "team_pois_outer":  # distance from the under-covered PoIs' centroid
            u = OBS_POIS[OBS_DEFICIT > 0].mean(0)
            return np.array([np.linalg.norm(OBS_POIS[j] - u) * (OBS_DEFICIT[j] > 0) for j in order])
        return np.concatenate(
            [np.r_[rel_pois[j] * (OBS_DEFICIT[j] > 0), OBS_DEFICIT[j]] for j in order]
        )
    assert name == "pois_nearest"
    order = sorted(range(4), key=lambda j: (OBS_DEFICIT[j] <= 0, np.sum(rel_pois[j] ** 2)))
    return np.concatenate([np.r_[rel_pois[j], OBS_DEFICIT[j]] for j in order[:k_nearest]])


def _hand_layout_env(observation, k_nearest: int = 4, state: str = "positions_coverage", **params):
    env = make_env(
        **params,
        n_agents=3,
        n_pois=4,
        observation=observation,
        n_nearest_pois=k_nearest,
        perception_radius=PERCEPTION_RADIUS,
        comm_range=COMM_RANGE,
        desired_coverage=OBS_E_STAR.tolist(),
        state=state,
    )
    td = start(env, OBS_AGENTS, OBS_POIS)
    (nxt,) = hover_steps(env, td, 1)
    return nxt


def test_hand_layout_coverage_after_one_step_matches_eq_1():
    nxt = _hand_layout_env("position")
    np.testing.assert_allclose(nxt["pois", "coverage"][0].numpy(), OBS_COVERAGE, rtol=1e-5)


@pytest.mark.parametrize(
    "feature",
    [
        "own_position",
        "agents_all",
        "agents_in_range",
        "pois_all",
        "pois_in_radius",
        "pois_nearest",
        "team_centroid",
        "team_pois_nearest",
        "team_pois_nearer",
        "team_pois_own_order",
        "team_pois_open",
        "team_pois_outer",
        "team_connected",
        "agent_toward_goal",
        "agent_id",
    ],
)
def test_single_observation_feature_matches_numpy(feature):
    obs = _hand_layout_env([feature])["agents", "observation"][0].numpy()
    expected = np.stack([_np_feature(feature, i, 4) for i in range(3)])
    np.testing.assert_allclose(obs, expected, rtol=1e-5, atol=1e-6)


def test_team_pois_nearest_shows_every_agent_the_same_pois():
    obs = _hand_layout_env(["team_pois_nearest"], k_nearest=3)["agents", "observation"][0]
    seen = obs.view(3, 3, 3)[..., :2] + torch.as_tensor(OBS_AGENTS, dtype=obs.dtype)[:, None]
    torch.testing.assert_close(seen, seen[:1].expand(3, 3, 2))
    # nearest the centroid (3.17, 2.67) first: PoI 2 at (3, 3), then PoI 1 and PoI 3
    torch.testing.assert_close(seen[0], torch.tensor([[3.0, 3.0], [1.4, 1.0], [8.0, 6.0]]))
    obs = _hand_layout_env(["team_pois_nearest"], k_nearest=4)["agents", "observation"][0]
    # the covered PoI 0 comes last, as zeros
    torch.testing.assert_close(obs.view(3, 4, 3)[:, 3], torch.zeros(3, 3))


@pytest.mark.parametrize(
    "feature", ["team_pois_own_order", "team_pois_nearer", "team_pois_open", "team_pois_outer"]
)
def test_team_features_of_three_of_four_pois_match_numpy(feature):
    """K = 3 of M = 4: the team's three PoIs nearest its centroid, not each agent's own."""
    obs = _hand_layout_env([feature], k_nearest=3)["agents", "observation"][0].numpy()
    expected = np.stack([_np_feature(feature, i, 3) for i in range(3)])
    np.testing.assert_allclose(obs, expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("radius, hidden", [(3.0, [3]), (2.0, [1, 3]), (0.0, [])])
def test_team_pois_radius_shows_pois_far_from_the_goal_as_covered(radius, hidden):
    """The goal is PoI 2 at (3, 3); PoI 1 lies 2.56 from it, PoI 3 5.83 (PoI 0 is covered)."""
    features = ["team_pois_nearest", "team_pois_own_order"]
    obs = _hand_layout_env(features, team_pois_radius=radius)["agents", "observation"][0]
    deficit = OBS_DEFICIT.copy()
    deficit[hidden] = 0.0
    centroid = OBS_AGENTS.mean(0)
    dist = np.sum((OBS_POIS - centroid) ** 2, -1)
    # nearest the centroid, under-covered first (2, 1, 3, 0), then the hidden ones after the rest
    team_order = sorted(range(4), key=lambda j: (OBS_DEFICIT[j] <= 0, dist[j]))
    team_order = sorted(team_order, key=lambda j: deficit[j] <= 0)
    for i, x in enumerate(OBS_AGENTS):
        own = np.sum((OBS_POIS - x) ** 2, -1)
        own_order = sorted(team_order, key=lambda j: (deficit[j] <= 0, own[j]))
        expected = np.concatenate(
            [
                np.r_[(OBS_POIS[j] - x) * (deficit[j] > 0), deficit[j]]
                for j in team_order + own_order
            ]
        )
        np.testing.assert_allclose(obs[i].numpy(), expected, rtol=1e-5, atol=1e-6)


def test_team_pois_outer_measures_from_every_under_covered_poi_and_zeroes_hidden_ones():
    """Radius 2 hides PoIs 1 and 3 (2.56 and 5.83 from the goal, PoI 2): only PoI 2's slot shows
    its distance, from the centroid of all three under-covered PoIs (hidden ones included)."""
    features = ["team_pois_own_order", "team_pois_outer"]
    obs = _hand_layout_env(features, team_pois_radius=2.0)["agents", "observation"][0].numpy()
    u = OBS_POIS[OBS_DEFICIT > 0].mean(0)
    for i in range(3):
        slots, outer = obs[i, :12].reshape(4, 3), obs[i, 12:]
        assert slots[0, 2] > 0 and (slots[1:, 2] == 0).all()  # PoI 2 alone in view
        np.testing.assert_allclose(outer, [np.linalg.norm(OBS_POIS[2] - u), 0, 0, 0], rtol=1e-5)


def test_team_pois_radius_moves_a_hidden_poi_after_the_visible_ones():
    env = make_env(
        n_agents=3,
        n_pois=3,
        observation=["team_pois_nearest"],
        n_nearest_pois=3,
        team_pois_radius=1.5,
    )
    # centroid (5, 5): PoI 0 (0.5 away, the goal), PoI 1 (1.5), PoI 2 (1.6); PoI 1 lies 2.0 from
    # the goal (hidden), PoI 2 1.1 (shown): the slots read PoI 0, PoI 2, then PoI 1 as covered
    agents = np.array([[5.0, 5.0], [5.0, 5.5], [5.0, 4.5]])
    pois = np.array([[5.5, 5.0], [3.5, 5.0], [6.6, 5.0]])
    obs = start(env, agents, pois)["agents", "observation"][0].view(3, 3, 3)
    expected = np.stack([np.r_[pois[0] - x, 1.0, pois[2] - x, 1.0, 0.0, 0.0, 0.0] for x in agents])
    np.testing.assert_allclose(obs.reshape(3, 9).numpy(), expected, rtol=1e-5, atol=1e-6)


def test_team_pois_nearer_ranks_stacked_agents_by_index():
    env = make_env(n_agents=3, n_pois=2, observation=["team_pois_nearer"], n_nearest_pois=2)
    # agents 0 and 1 stacked at (1, 1), agent 2 at (4, 1); PoIs at (1, 2) and (5, 1)
    td = start(
        env, np.array([[1.0, 1.0], [1.0, 1.0], [4.0, 1.0]]), np.array([[1.0, 2.0], [5.0, 1.0]])
    )
    obs = td["agents", "observation"][0]
    # centroid (2, 1): PoI 0 (distance^2 2) before PoI 1 (9). Nearer to PoI 0: none of agent 0's
    # teammates (agent 1 ties and has the higher index), agent 0 for agent 1, both for agent 2;
    # nearer to PoI 1 (agents 0 and 1 tied 4 away, agent 2 1 away): agent 2 for agent 0, agents
    # 2 and 0 for agent 1, none for agent 2.
    torch.testing.assert_close(obs, torch.tensor([[0.0, 0.5], [0.5, 1.0], [1.0, 0.0]]))


def test_team_pois_open_closes_a_poi_to_agents_beyond_the_ones_it_still_needs():
    env = make_env(
        n_agents=3,
        n_pois=2,
        observation=["team_pois_open"],
        n_nearest_pois=2,
        desired_coverage=[1.5, 4.0],
    )
    # PoI 0 at (0.5, 1) still needs ceil(1.5 / (M_p dt)) = 2 agents: agents 0 and 1 (0.5 and 1.0
    # away), not agent 2 (10.3 away, two teammates nearer); PoI 1 at (9, 9) needs 4, open to all.
    # PoI 0 is nearest the centroid (3.5, 3.33); agent 2's own order puts PoI 1 first.
    td = start(
        env, np.array([[1.0, 1.0], [1.5, 1.0], [8.0, 8.0]]), np.array([[0.5, 1.0], [9.0, 9.0]])
    )
    obs = td["agents", "observation"][0]
    torch.testing.assert_close(obs, torch.tensor([[1.0, 1.0], [1.0, 1.0], [1.0, 0.0]]))


def test_team_target_is_the_team_plan_stacking_and_spreading_by_hand():
    obs = _hand_layout_env(["team_target"])["agents", "observation"][0]
    # centroid (3.17, 2.67): the anchor is PoI 2 at (3, 3); the work list within 1.5 R = 3 of it
    # is PoIs 1 and 2 (PoI 3 is 5.8 away, PoI 0 is covered), each taking ceil(deficit) = 4
    # agents. Greedy on squared distance: agent 0 -> PoI 1 (0.16), agent 1 -> PoI 1 (1.21),
    # agent 2 -> PoI 2 (18).
    expected = torch.tensor([[1.4, 1.0], [1.4, 1.0], [3.0, 3.0]]) - torch.as_tensor(
        OBS_AGENTS, dtype=obs.dtype
    )
    torch.testing.assert_close(obs, expected)


def test_team_target_is_zero_once_every_poi_is_covered():
    env = make_env(n_agents=2, n_pois=1, desired_coverage=1.0, observation=["team_target"])
    td = start(env, np.array([[1.0, 1.0], [2.0, 1.0]]), np.array([[1.0, 1.0]]))
    assert td["agents", "observation"][0].tolist() == [[0.0, 0.0], [-1.0, 0.0]]
    (nxt,) = hover_steps(env, td, 1)
    assert nxt["pois", "coverage"][0, 0].item() >= 1.0
    assert nxt["agents", "observation"][0].abs().sum().item() == 0.0


def test_features_are_concatenated_in_the_listed_order():
    features = [
        "pois_nearest",
        "own_position",
        "agents_in_range",
        "pois_in_radius",
        "team_centroid",
    ]
    obs = _hand_layout_env(features, k_nearest=2)["agents", "observation"][0].numpy()
    expected = np.stack(
        [np.concatenate([_np_feature(f, i, 2) for f in features]) for i in range(3)]
    )
    np.testing.assert_allclose(obs, expected, rtol=1e-5, atol=1e-6)


def test_agents_in_range_masks_agents_beyond_comm_range():
    obs = _hand_layout_env(["agents_in_range"])["agents", "observation"][0]
    # agent 0 sees agent 1 (1.5 away) and not agent 2; agent 2 sees nobody
    assert obs[0].tolist() == pytest.approx([1.5, 0.0, 1.0, 0.0, 0.0, 0.0])
    assert obs[2].tolist() == [0.0] * 6


def test_pois_in_radius_masks_pois_beyond_the_perception_radius():
    obs = _hand_layout_env(["pois_in_radius"])["agents", "observation"][0].view(3, 4, 4)
    flags = obs[..., 3].tolist()
    # agent 1 at (2.5, 1) sees PoI 0 at exactly 1.5; PoI 2 is 2.06 away
    assert flags == [[1, 1, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0]]
    assert obs[2].abs().sum().item() == 0.0


def test_pois_nearest_lists_under_covered_pois_first_then_nearest():
    obs = _hand_layout_env(["pois_nearest"], k_nearest=4)["agents", "observation"][0]
    rel = obs.view(3, 4, 3)[..., :2].numpy() + OBS_AGENTS[:, None]
    # agent 0: PoI 1 (0.4), PoI 2, PoI 3, then the covered PoI 0 (distance 0) last
    np.testing.assert_allclose(rel[0], OBS_POIS[[1, 2, 3, 0]], atol=1e-6)
    np.testing.assert_allclose(rel[2], OBS_POIS[[3, 2, 1, 0]], atol=1e-6)


def test_pois_nearest_orders_covered_pois_by_distance_too():
    # one agent at (5, 5); PoIs 0, 1, 3 within r are covered at step 1 (E* = 0.01)
    pois = [[5.5, 5.0], [5.0, 5.1], [8.0, 5.0], [5.0, 4.7], [5.0, 7.0]]
    env = make_env(
        n_agents=1,
        n_pois=5,
        observation=["pois_nearest"],
        n_nearest_pois=5,
        desired_coverage=[0.01, 0.01, 4.0, 0.01, 4.0],
    )
    (nxt,) = hover_steps(env, start(env, [[5.0, 5.0]], pois), 1)
    obs = nxt["agents", "observation"][0, 0].view(5, 3)
    np.testing.assert_allclose(obs[:, :2].numpy() + 5.0, np.array(pois)[[4, 2, 1, 3, 0]], atol=1e-6)
    assert obs[:, 2].tolist() == pytest.approx([1.0, 1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("way", [None, "argmin", "float64", "topk"])
@pytest.mark.parametrize("k", [1, 5, 8, 9, 20])
def test_nearest_pois_are_what_a_stable_sort_puts_first(k, way):
    # every way of picking, and the one chosen by size, against numpy's stable lexsort:
    # under-covered first, then by distance, ties in index order; in either memory layout
    from effcov.observations import _under_covered_nearest

    rng = np.random.default_rng(0)
    dist = rng.integers(0, 6, (3, 16, 20)).astype(np.float32) / 4  # many ties, some at 0
    dist[0, 0, :4] = [np.inf, 3e38, 1e-45, 0.0]  # the float32 extremes
    covered = rng.random(dist.shape) < 0.3
    expected = np.lexsort((dist, covered), axis=-1)[..., :k]
    batch_last = torch.from_numpy(dist).permute(2, 1, 0).contiguous().permute(2, 1, 0)
    for tensor in (torch.from_numpy(dist), batch_last):
        picked = _under_covered_nearest(tensor, torch.from_numpy(covered), k, way)
        np.testing.assert_array_equal(picked.numpy(), expected)


def test_nearest_pois_way_must_be_known():
    from effcov.observations import _under_covered_nearest

    with pytest.raises(ValueError, match="way='sort'"):
        _under_covered_nearest(torch.rand(2, 5), torch.zeros(2, 5, dtype=bool), 3, "sort")


def test_nearest_pois_way_follows_the_size(monkeypatch):
    # rounds of argmin below FLOAT64_ROWS_MIN rows, float64 from it, topk above ROUNDS_MAX
    from effcov import observations

    used = []
    real = observations._least_keys_float64
    monkeypatch.setattr(observations, "_least_keys_float64", lambda *a: used.append(1) or real(*a))
    rows = observations.FLOAT64_ROWS_MIN
    for shape, k, calls in [((rows - 1, 20), 5, 0), ((rows, 20), 5, 1), ((rows, 20), 9, 1)]:
        observations._under_covered_nearest(torch.rand(shape), torch.zeros(shape, dtype=bool), k)
        assert len(used) == calls


def test_deficit_is_the_remaining_fraction_of_desired_coverage():
    obs = _hand_layout_env(["pois_all"])["agents", "observation"][0].view(3, 4, 3)
    for i in range(3):
        np.testing.assert_allclose(obs[i, :, 2].numpy(), OBS_DEFICIT, rtol=1e-6)
    # and never negative once a PoI is over-covered
    env = make_env(n_agents=1, n_pois=1, observation=["pois_all"], desired_coverage=1.5)
    steps = hover_steps(env, start(env, [[3.0, 3.0]], [[3.0, 3.0]]), 3)
    assert [s["agents", "observation"][0, 0, 2].item() for s in steps] == [
        pytest.approx(1 / 3),
        0.0,
        0.0,
    ]


def test_state_holds_agent_positions_then_coverage_then_optionally_pois():
    nxt = _hand_layout_env("position", state="positions_coverage_pois")
    state = nxt["state"][0].numpy()
    np.testing.assert_allclose(state[:6], OBS_AGENTS.reshape(-1), rtol=1e-6)
    np.testing.assert_allclose(state[6:10], OBS_COVERAGE, rtol=1e-5)
    np.testing.assert_allclose(state[10:], OBS_POIS.reshape(-1), rtol=1e-6)
    nxt = _hand_layout_env("position")
    assert nxt["state"].shape == (1, 10)


@pytest.mark.parametrize("n_agents", [8, 16])
def test_large_teams_report_connected_by_graph_search_and_lambda2_on_request(n_agents):
    kw = dict(n_envs=64, seed=3, n_agents=n_agents, agent_init="connected", max_steps=15)
    fast, full = EffectiveCoverageEnv(**kw), EffectiveCoverageEnv(**kw, report_lambda2=True)
    assert "lambda2" not in fast.observation_spec.keys()
    policy = lambda td: td.set(("agents", "action"), torch.rand(64, n_agents, 2) * 2 - 1)  # noqa: E731
    torch.manual_seed(0)
    a = fast.rollout(15, policy, break_when_any_done=False)
    torch.manual_seed(0)
    b = full.rollout(15, policy, break_when_any_done=False)
    assert torch.equal(a["next", "connected"], b["next", "connected"])
    assert torch.equal(b["next", "connected"], b["next", "lambda2"] > 1e-6)
    assert 0 < a["next", "connected"].float().mean() < 1  # both outcomes occur
    torch.testing.assert_close(a["next", "agents", "reward"], b["next", "agents", "reward"])


def test_report_lambda2_must_be_a_bool():
    with pytest.raises(ValueError, match="report_lambda2"):
        EffectiveCoverageEnv(n_envs=1, report_lambda2="yes")


def test_moving_pois_stay_in_w_move_at_poi_speed_and_reflect_off_its_edges():
    speed = 0.3
    env = EffectiveCoverageEnv(n_envs=32, seed=5, poi_speed=speed, agent_init="connected")
    hover = torch.tensor([0.0, -1.0]).expand(32, 4, 2)  # polar: distance 0
    td = env.rollout(120, lambda td: td.set(("agents", "action"), hover), break_when_any_done=False)
    pos = torch.cat([td["pois", "position"][:, :1], td["next", "pois", "position"]], 1)
    vel = torch.cat([td["pois", "velocity"][:, :1], td["next", "pois", "velocity"]], 1)
    assert pos.min() >= 0 and pos.max() <= env.params.workspace_size
    torch.testing.assert_close(vel.norm(dim=-1), torch.full(vel.shape[:-1], speed))
    step = pos[:, 1:] - pos[:, :-1]
    straight = (vel[:, 1:] == vel[:, :-1]).all(-1)  # no reflection in this step
    torch.testing.assert_close(step[straight], vel[:, :-1][straight] * env.params.dt)
    # a reflection reverses the component that crossed an edge and keeps the other
    flipped = (vel[:, 1:] == -vel[:, :-1]) & (vel[:, :-1] != 0)
    assert flipped.any() and ((vel[:, 1:] == vel[:, :-1]) | flipped).all()


def test_reflection_off_an_edge_by_hand():
    from effcov.env import _reflect

    # x = 9.9 moving +0.3 reaches 10.2: folded back to 10 - 0.2 = 9.8, heading -x
    out, v = _reflect(torch.tensor([10.2, 5.0]), torch.tensor([0.3, 0.1]), 10.0)
    torch.testing.assert_close(out, torch.tensor([9.8, 5.0]))
    torch.testing.assert_close(v, torch.tensor([-0.3, 0.1]))
    out, v = _reflect(torch.tensor([-0.1, 5.0]), torch.tensor([-0.3, 0.1]), 10.0)
    torch.testing.assert_close(out, torch.tensor([0.1, 5.0]))
    torch.testing.assert_close(v, torch.tensor([0.3, 0.1]))


def test_coverage_accumulates_on_a_moving_poi_under_an_agent_that_follows_it():
    env = EffectiveCoverageEnv(
        n_envs=1, seed=0, n_agents=1, n_pois=1, poi_speed=0.5, action_mode="cartesian"
    )
    layout = {
        "agents": {"position": torch.tensor([[[2.0, 5.0]]])},
        "pois": {"position": torch.tensor([[[2.0, 5.0]]])},
    }
    td = env.reset(TensorDict(layout, [1]))
    for _ in range(4):
        # the PoI moves by v dt, the agent too, and senses it at distance 0 (M_p dt = 1)
        td["agents", "action"] = td["pois", "velocity"].clone() / env.params.max_distance
        td = step_mdp(env.step(td))
        torch.testing.assert_close(td["agents", "position"], td["pois", "position"])
    assert td["pois", "coverage"].item() == pytest.approx(4.0)


def test_static_pois_keep_the_spec_without_velocity():
    assert ("pois", "velocity") not in EffectiveCoverageEnv(n_envs=1).observation_spec.keys(True)


@pytest.mark.parametrize("speed", [-0.1, float("nan"), float("inf"), 10.0])
def test_bad_poi_speed_raises_naming_it(speed):
    with pytest.raises(ValueError, match="poi_speed"):
        EffectiveCoverageEnv(n_envs=1, poi_speed=speed)


def test_evaluation_rollouts_leave_out_the_knowledge_and_keep_everything_else():
    from effcov.controllers.random_policy import RandomController
    from effcov.evaluation import evaluate_policy

    params = dict(n_agents=5, n_pois=6, observation="team_local", information="memory")
    metrics, rollout = evaluate_policy(None, params, episodes=3, seed=4)
    env = EffectiveCoverageEnv(n_envs=3, seed=4, **params)
    full = env.rollout(120, RandomController(env.params, seed=4), break_when_any_done=False)
    assert ("agents", "knowledge") in full.keys(True) and ("agents", "heard") in full.keys(True)
    kept = set(full.keys(True, True)) - {
        k for k in full.keys(True, True) if k[-1] in ("knowledge", "heard")
    }
    assert set(rollout.keys(True, True)) == kept
    for key in kept:
        assert torch.equal(rollout.get(key), full.get(key)), key

"""Model-based controllers and the connectivity layer (effcov.controllers)."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from effcov import EffectiveCoverageEnv
from effcov.actions import clamp_norm
from effcov.controllers import (
    CONTROLLERS,
    ConnectivityFilter,
    ConnectivityRepair,
    EffectiveCoverageController,
    GreedyController,
    RandomController,
    TeamController,
    action_to_displacement,
    displacement_to_action,
    greedy_matching,
    leash_displacement,
    make_controller,
    max_step,
    with_connectivity,
)
from effcov.controllers.connectivity import project_onto_two_disks, spanning_tree
from effcov.controllers.effective_coverage import coverage_gradient
from effcov.geometry import sensing_quality
from effcov.params import ACTION_MODES, TaskParams

DETERMINISTIC = ("greedy", "effective_coverage", "team")


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Small tensors: thread start-up costs more than it saves on a shared machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def layout(agents, pois) -> TensorDict:
    """A reset tensordict for one env from lists of agent and PoI positions."""
    return TensorDict(
        {
            ("agents", "position"): torch.tensor([agents], dtype=torch.float32),
            ("pois", "position"): torch.tensor([pois], dtype=torch.float32),
        },
        batch_size=[1],
    )


def steps_to_cover(env, policy, td, max_steps: int = 40) -> int:
    """Steps until every PoI is covered (``max_steps + 1`` if never)."""
    for t in range(1, max_steps + 1):
        td = env.step(policy(td))
        if td["next", "coverage_rate"].item() >= 1.0:
            return t
        td = env.step_mdp(td)
    return max_steps + 1


def apart_action(td, params: TaskParams) -> torch.Tensor:
    """Every agent flies away from the team's centroid at full speed."""
    x = td["agents", "position"]
    away = x - x.mean(-2, keepdim=True)
    away = away / away.norm(dim=-1, keepdim=True).clamp_min(1e-6) * max_step(params)
    return displacement_to_action(away, params)


# ---------------------------------------------------------------- action conversion


@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_env_applies_the_displacement_action_to_displacement_predicts(action_mode):
    env = EffectiveCoverageEnv(64, seed=1, action_mode=action_mode)
    td = env.reset()
    td["agents", "action"] = (
        torch.rand(64, 4, 2, generator=torch.Generator().manual_seed(0)) * 2.4 - 1.2
    )
    out = env.step(td)
    moved = out["next", "agents", "position"] - td["agents", "position"]
    expected = action_to_displacement(td["agents", "action"], env.params)
    torch.testing.assert_close(moved, expected, atol=2e-6, rtol=0)


@pytest.mark.parametrize("action_mode", ACTION_MODES)
@pytest.mark.parametrize("waypoint_range", [3.0, 0.6])
def test_displacement_round_trips_through_the_env(action_mode, waypoint_range):
    env = EffectiveCoverageEnv(64, seed=2, action_mode=action_mode, waypoint_range=waypoint_range)
    gen = torch.Generator().manual_seed(1)
    angle = torch.rand(64, 4, generator=gen) * 2 * math.pi
    length = torch.rand(64, 4, generator=gen) * max_step(env.params)
    length[:, 0] = 0.0  # exact hover
    length[:, 1] = max_step(env.params)  # the longest move
    disp = torch.stack([length * angle.cos(), length * angle.sin()], -1)
    td = env.reset()
    td["agents", "action"] = displacement_to_action(disp, env.params)
    assert td["agents", "action"].abs().max() <= 1.0
    out = env.step(td)
    moved = out["next", "agents", "position"] - td["agents", "position"]
    torch.testing.assert_close(moved, disp, atol=2e-6, rtol=0)
    assert (moved[:, 0] == 0).all()


@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_too_long_displacement_becomes_the_longest_move_in_its_direction(action_mode):
    params = TaskParams(action_mode=action_mode)
    disp = torch.tensor([[3.0, 4.0], [-10.0, 0.0]])
    back = action_to_displacement(displacement_to_action(disp, params), params)
    torch.testing.assert_close(back, disp / disp.norm(dim=-1, keepdim=True), atol=1e-6, rtol=0)


# ---------------------------------------------------------------- single-agent behaviour


@pytest.mark.parametrize("name", DETERMINISTIC)
@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_lone_agent_flies_to_the_poi_and_covers_it_in_six_steps(name, action_mode):
    # 3 units away: three full steps land on the PoI (P = 1), three more reach E* = 4
    env = EffectiveCoverageEnv(1, seed=0, n_agents=1, n_pois=1, action_mode=action_mode)
    td = env.reset(layout([[2.0, 2.0]], [[5.0, 2.0]]))
    policy = make_controller(name, env.params)
    assert steps_to_cover(env, policy, td) == 6


@pytest.mark.parametrize("name", DETERMINISTIC)
def test_agent_hovers_once_every_poi_is_covered(name):
    env = EffectiveCoverageEnv(1, seed=0, n_agents=2, n_pois=1, comm_range=5.0)
    td = env.reset(layout([[2.0, 2.0], [3.0, 3.0]], [[2.0, 2.0]]))
    td["pois", "coverage"] = torch.full((1, 1), 4.0)
    td = make_controller(name, env.params)(td)
    moved = action_to_displacement(td["agents", "action"], env.params)
    assert moved.abs().max() == 0


def test_greedy_hovers_on_its_poi_until_covered():
    env = EffectiveCoverageEnv(1, seed=0, n_agents=1, n_pois=2)
    td = env.reset(layout([[2.0, 2.0]], [[2.0, 2.0], [2.5, 2.0]]))
    policy = GreedyController(env.params)
    for _ in range(3):  # E goes 1, 2, 3 on the PoI under the agent (plus a bit on the other)
        td = env.step_mdp(env.step(policy(td)))
        assert td["agents", "position"].tolist() == [[[2.0, 2.0]]]
    td = env.step_mdp(env.step(policy(td)))  # the fourth step covers it
    assert td["pois", "coverage"][0, 0] >= 4.0
    td = env.step_mdp(env.step(policy(td)))  # then it leaves for the other one
    assert td["agents", "position"].tolist() == [[[2.5, 2.0]]]


def test_greedy_matching_sends_agents_to_distinct_pois():
    params = TaskParams(n_agents=2, n_pois=2)
    td = layout([[0.0, 0.0], [0.2, 0.0]], [[0.0, 0.0], [1.0, 0.0]])
    td["pois", "coverage"] = torch.zeros(1, 2)
    nearest = GreedyController(params)(td.clone())["agents", "action"]
    matched = GreedyController(params, assignment="matching")(td.clone())["agents", "action"]
    nearest, matched = (action_to_displacement(a, params)[0] for a in (nearest, matched))
    torch.testing.assert_close(nearest[1], torch.tensor([-0.2, 0.0]), atol=1e-6, rtol=0)
    torch.testing.assert_close(matched[1], torch.tensor([0.8, 0.0]), atol=1e-6, rtol=0)


def test_greedy_matching_is_cheapest_pair_first_with_capacities():
    cost = torch.tensor([[[0.0, 1.0, 9.0], [0.1, 2.0, 9.0], [5.0, 5.0, 0.3]]])
    allowed = torch.ones(1, 3, 3, dtype=torch.bool)
    target, ok = greedy_matching(cost, allowed)
    assert target.tolist() == [[0, 1, 2]] and ok.all()
    target, ok = greedy_matching(cost, allowed, torch.tensor([[2, 0, 1]]))
    assert target.tolist() == [[0, 0, 2]] and ok.all()
    target, ok = greedy_matching(cost[..., :1], allowed[..., :1])  # one target, three agents
    assert target.tolist() == [[0, 0, 0]] and ok.tolist() == [[True, False, False]]


def test_coverage_gradient_is_the_gradient_of_the_weighted_sensing_sum():
    gen = torch.Generator().manual_seed(0)
    agents = torch.rand(5, 3, 2, generator=gen, dtype=torch.float64)
    pois = torch.rand(5, 7, 2, generator=gen, dtype=torch.float64)
    deficit = torch.rand(5, 7, generator=gen, dtype=torch.float64) * 4 - 1
    x = agents.clone().requires_grad_(True)
    h_prime = 3 * deficit.clamp_min(0) ** 2
    sq = ((x.unsqueeze(-2) - pois.unsqueeze(-3)) ** 2).sum(-1)
    objective = (h_prime.unsqueeze(-2) * sensing_quality(sq, 0.8, 1.5)).sum()
    (grad,) = torch.autograd.grad(objective, x)
    torch.testing.assert_close(coverage_gradient(agents, pois, deficit, 0.8, 1.5), grad)


def test_effective_coverage_follows_the_gradient_law_inside_the_sensing_disk():
    params = TaskParams(n_agents=1, n_pois=1)
    td = layout([[2.0, 2.0]], [[2.4, 2.0]])
    td["pois", "coverage"] = torch.zeros(1, 1)
    controller = EffectiveCoverageController(params)
    moved = action_to_displacement(controller(td)["agents", "action"], params)
    # k 3 E*^2 4 M_p / r^4 (r^2 - l) (p - x) with k = r^2 / (12 M_p E*^2): (1 - l / r^2) 0.4
    torch.testing.assert_close(moved, torch.tensor([[[0.75 * 0.4, 0.0]]]), atol=1e-6, rtol=0)


def test_effective_coverage_escapes_when_no_poi_is_in_sensing_range():
    params = TaskParams(n_agents=1, n_pois=2)
    td = layout([[2.0, 2.0]], [[2.3, 2.0], [2.0, 4.0]])
    td["pois", "coverage"] = torch.tensor([[4.0, 0.0]])  # the near PoI is already covered
    pure = EffectiveCoverageController(params, escape_threshold=0.0)
    moved = action_to_displacement(pure(td.clone())["agents", "action"], params)
    assert moved.abs().max() == 0  # the bare gradient law is stuck
    moved = action_to_displacement(
        EffectiveCoverageController(params)(td)["agents", "action"], params
    )
    torch.testing.assert_close(moved, torch.tensor([[[0.0, 1.0]]]), atol=1e-6, rtol=0)


def test_random_controller_is_uniform_in_the_box_and_reproducible():
    env = EffectiveCoverageEnv(256, seed=0)
    td = env.reset()
    a = RandomController(env.params, seed=5)(td.clone())["agents", "action"]
    b = RandomController(env.params, seed=5)(td.clone())["agents", "action"]
    c = RandomController(env.params, seed=6)(td.clone())["agents", "action"]
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.abs().max() <= 1.0 and abs(a.mean().item()) < 0.05 and a.min() < -0.95


# ---------------------------------------------------------------- batching


@pytest.mark.parametrize("name", DETERMINISTIC)
@pytest.mark.parametrize("connectivity", [False, True])
def test_controller_acts_on_each_env_as_if_alone(name, connectivity):
    env = EffectiveCoverageEnv(256, seed=3, agent_init="connected")
    policy = make_controller(name, env.params, connectivity=connectivity)
    td = env.reset()
    for _ in range(8):  # some coverage and motion first
        td = env.step_mdp(env.step(policy(td)))
    batched = policy(td.clone())["agents", "action"]
    for k in (0, 77, 255):
        alone = policy(td[k : k + 1].clone())["agents", "action"]
        torch.testing.assert_close(alone, batched[k : k + 1], atol=1e-5, rtol=0)


def test_controllers_broadcast_over_extra_batch_dimensions():
    env = EffectiveCoverageEnv(12, seed=0, agent_init="connected")
    td = env.reset()
    for name in DETERMINISTIC:
        policy = make_controller(name, env.params)
        flat = policy(td.clone())["agents", "action"]
        nested = policy(td.clone().reshape(3, 4))["agents", "action"]
        torch.testing.assert_close(nested.reshape(12, 4, 2), flat, atol=1e-5, rtol=0)


# ---------------------------------------------------------------- connectivity layer


def test_projection_onto_two_disks_is_the_nearest_point_of_the_lens():
    gen = torch.Generator().manual_seed(0)
    q = torch.randn(512, 2, generator=gen, dtype=torch.float64) * 2
    a = torch.randn(512, 2, generator=gen, dtype=torch.float64)
    b = a + torch.randn(512, 2, generator=gen, dtype=torch.float64)
    ra, rb = 1.0, 1.2
    proj = project_onto_two_disks(q, a, ra, b, rb)
    lens = (b - a).norm(dim=-1) <= ra + rb
    assert ((proj - a).norm(dim=-1) <= ra + 1e-9).all()
    assert ((proj - b)[lens].norm(dim=-1) <= rb + 1e-9).all()
    # no sampled point of the lens is nearer
    angle = torch.rand(512, 400, generator=gen, dtype=torch.float64) * 2 * math.pi
    radius = torch.rand(512, 400, generator=gen, dtype=torch.float64).sqrt() * ra
    sample = a.unsqueeze(1) + torch.stack([radius * angle.cos(), radius * angle.sin()], -1)
    in_lens = (sample - b.unsqueeze(1)).norm(dim=-1) <= rb
    gap = (sample - q.unsqueeze(1)).norm(dim=-1).masked_fill(~in_lens, float("inf")).amin(-1)
    assert ((proj - q).norm(dim=-1)[lens] <= gap[lens] + 1e-9).all()


def test_spanning_tree_lists_parents_before_children():
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(64, 6, 2, generator=gen) * 4
    root = torch.randint(0, 6, (64,), generator=gen)
    parent, order = spanning_tree(x, root)
    assert (order[:, 0] == root).all() and (parent.gather(1, root[:, None]) == -1).all()
    rank = order.argsort(-1)
    child = parent >= 0
    assert (rank.gather(1, parent.clamp_min(0))[child] < rank[child]).all()
    assert (order.sort(-1).values == torch.arange(6)).all()


def test_leash_leaves_a_translation_unchanged():
    x = torch.tensor([[0.0, 0.0], [1.9, 0.0], [1.9, 1.9]])
    move = torch.tensor([0.6, -0.7]).expand(3, 2)
    out = leash_displacement(x, move, comm_range=2.0, step=1.0)
    torch.testing.assert_close(out, move, atol=1e-6, rtol=0)


def adversary_policy(kind: str, params: TaskParams, seed: int):
    """A policy that splits the team: everyone flies apart, or full-speed random headings."""
    gen = torch.Generator().manual_seed(seed)

    def policy(td):
        if kind == "apart":
            td["agents", "action"] = apart_action(td, params)
        else:
            heading = torch.rand(td["agents", "position"].shape[:-1], generator=gen) * 2 - 1
            td["agents", "action"] = torch.stack([heading, torch.ones_like(heading)], -1)
        return td

    return policy


@pytest.mark.parametrize("n_agents", [2, 4, 7])
@pytest.mark.parametrize("adversary", ["apart", "random"])
def test_layer_never_disconnects_a_connected_team(n_agents, adversary):
    for seed in range(3):
        env = EffectiveCoverageEnv(
            128, seed=seed, n_agents=n_agents, agent_init="connected", boundary_size=1000.0
        )
        bare = env.rollout(10, adversary_policy(adversary, env.params, seed))
        assert not bare["next", "connected"].all()  # the adversary does split the team
        policy = with_connectivity(adversary_policy(adversary, env.params, seed), env.params)
        td = env.rollout(120, policy)
        assert td.shape == (128, 120)
        assert td["next", "connected"].all(), f"seed {seed}"


@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_layer_keeps_a_pair_at_the_edge_of_range_connected(action_mode):
    # the pair starts 1.9999 apart and both fly apart at full speed, every step
    env = EffectiveCoverageEnv(
        1, seed=0, n_agents=2, n_pois=1, action_mode=action_mode, boundary_size=1000.0
    )
    td = env.reset(layout([[4.0, 5.0], [5.9999, 5.0]], [[0.0, 0.0]]))
    policy = with_connectivity(
        lambda t: t.set(("agents", "action"), apart_action(t, env.params)), env.params
    )
    out = env.rollout(120, policy, tensordict=td, auto_reset=False)
    assert out.shape == (1, 120) and out["next", "connected"].all()
    assert out["next", "agents", "position"][0, -1].sub(torch.tensor([5.0, 5.0])).norm() > 50


def test_layer_keeps_a_learned_actor_connected():
    env = EffectiveCoverageEnv(64, seed=4, agent_init="connected")
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(2, 16), torch.nn.Tanh(), torch.nn.Linear(16, 2))
    actor = TensorDictModule(
        torch.nn.Sequential(net, torch.nn.Tanh()),
        in_keys=[("agents", "observation")],
        out_keys=[("agents", "action")],
    )
    policy = with_connectivity(actor, env.params, proposal_key=("agents", "proposed_action"))
    td = env.rollout(60, policy)
    assert td["next", "connected"].all()
    assert ("agents", "proposed_action") in td.keys(True)


def test_repair_transform_moves_as_the_layer_and_keeps_the_policys_action():
    """The env behind ConnectivityRepair makes the moves of the policy behind the layer, while
    its rollout holds the action the policy wrote (what an on-policy loss must see)."""
    from torchrl.envs import TransformedEnv

    def scatter(td):  # the same pseudo-random actions in both rollouts
        step = int(td["step_count"][0])
        gen = torch.Generator().manual_seed(step)
        return td.set(("agents", "action"), torch.rand(16, 4, 2, generator=gen) * 2 - 1)

    base = EffectiveCoverageEnv(16, seed=3)  # uniform starts: the layer regathers first
    repaired = TransformedEnv(base, ConnectivityRepair(base.params)).rollout(30, scatter)
    layered = EffectiveCoverageEnv(16, seed=3).rollout(30, with_connectivity(scatter, base.params))
    torch.testing.assert_close(
        repaired["next", "agents", "position"], layered["next", "agents", "position"]
    )
    assert repaired["next", "connected"][:, 10:].all()
    proposed = torch.stack(
        [scatter(td.clone())["agents", "action"] for td in repaired.unbind(1)], 1
    )
    torch.testing.assert_close(repaired["agents", "action"], proposed)
    assert (repaired["agents", "action"] != layered["agents", "action"]).any()


def test_layer_regathers_a_scattered_team_and_then_keeps_it_connected():
    env = EffectiveCoverageEnv(128, seed=0)  # uniform starts: mostly disconnected
    td = env.rollout(60, with_connectivity(GreedyController(env.params), env.params))
    connected = td["next", "connected"].squeeze(-1)
    assert not connected[:, 0].all()
    assert connected[:, 8:].all()


def test_layer_on_a_greedy_team_keeps_most_coverage():
    env = EffectiveCoverageEnv(64, seed=0, agent_init="connected")
    for assignment in ("nearest", "matching"):
        policy = make_controller("greedy", env.params, connectivity=True, assignment=assignment)
        td = env.rollout(120, policy)
        assert td["next", "connected"].all()
        assert td["next", "coverage_rate"][:, -1].mean() >= 0.9, assignment


def test_team_covers_everything_and_stays_connected():
    env = EffectiveCoverageEnv(64, seed=1, agent_init="connected")
    td = env.rollout(120, TeamController(env.params))
    assert td["next", "connected"].all()
    assert td["next", "coverage_rate"][:, -1].min() == 1.0


def test_team_target_observation_is_the_team_controllers_plan():
    # E* of 3 and 6: E / E* is inexact there, so the capacities must come from E* - E itself
    env = EffectiveCoverageEnv(
        64,
        seed=2,
        observation=["team_target"],
        information="global",
        agent_init="connected",
        desired_coverage=[3.0, 6.0] * 10,
    )
    controller = TeamController(env.params)
    td = env.reset()
    for _ in range(30):  # along a team rollout, so some PoIs are covered and the plan changes
        plan = controller.displacement(
            td["agents", "position"], td["pois", "position"], td["pois", "coverage"]
        )
        torch.testing.assert_close(
            clamp_norm(td["agents", "observation"], max_step(env.params)), plan
        )
        td = env.step(controller(td))["next"]
    assert 0 < td["coverage_rate"].mean() < 1


def test_filter_rejects_an_unknown_root():
    with pytest.raises(ValueError, match="root"):
        ConnectivityFilter(TaskParams(), root="tallest")


@pytest.mark.parametrize("margin", [1.0, -0.1, float("nan"), "0.1"])
def test_filter_rejects_a_margin_outside_0_1(margin):
    with pytest.raises(ValueError, match=r"margin=.* must be a number in \[0, 1\)"):
        ConnectivityFilter(TaskParams(), margin=margin)


# ---------------------------------------------------------------- registry


def test_make_controller_knows_every_controller_and_rejects_others():
    env = EffectiveCoverageEnv(3, seed=0, agent_init="connected")
    for name in CONTROLLERS:
        bare = make_controller(name, env.params)
        assert type(bare) is CONTROLLERS[name]
        layered = make_controller(name, env.params, connectivity=True)
        assert type(layered[0]) is CONTROLLERS[name]
        assert type(layered[1]) is ConnectivityFilter
        for policy in (bare, layered):
            td = policy(env.reset())
            assert td["agents", "action"].shape == (3, 4, 2)
            assert td["agents", "action"].abs().max() <= 1.0
        # the layered step (the last one) from a connected start keeps the team connected
        assert env.step(td)["next", "connected"].all(), name
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("oracle", env.params)

"""The graph actor (``model=gnn``): message passing on the range graph, hand-checked; agent i
hears only agents within k hops; any team size; both trainers train, save and resume it."""

from __future__ import annotations

import pytest
import torch
from omegaconf import open_dict

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY
from effcov.observations import feature_start
from tests.tiny_runs import MADDPG_TINY, MAPPO_TINY, compose_cfg
from trainers.models import load_policy, make_actor
from trainers.models.graph import GraphActorNet

R = 2.0


def _net(rounds: int, width: int = 5) -> GraphActorNet:
    torch.manual_seed(0)
    net = GraphActorNet(width, (0, 2), R, torch.ones(width), 16, 1, rounds, 2)
    with torch.no_grad():  # outputs of a useful size (the head starts small)
        net.head[-1].weight.mul_(100.0)
    return net


def _chain(far_feature: float) -> torch.Tensor:
    """Agents 0 - 1 - 2 on a line, 1.5 apart (R = 2): 0 and 2 hear each other only through 1."""
    obs = torch.zeros(1, 3, 5)
    obs[0, :, 0] = torch.tensor([0.0, 1.5, 3.0])
    obs[0, 2, 2:] = far_feature  # what agent 2 senses
    return obs


def test_the_far_end_of_a_chain_hears_the_near_end_only_after_two_rounds():
    for rounds, hears in ((1, False), (2, True), (3, True)):
        net = _net(rounds)
        a, b = net(_chain(0.0)), net(_chain(1.0))
        assert not torch.equal(a[0, 1], b[0, 1])  # agent 1 is 2's neighbour: always
        assert (not torch.equal(a[0, 0], b[0, 0])) == hears, rounds


def test_one_round_is_the_mean_and_maximum_of_the_neighbours_messages_by_hand():
    """Agents 0 - 1 - 2 a chain, 3 alone, in two graphs of a batch: each agent's state after one
    round, computed agent by agent from the layers (an agent without links hears zeros)."""
    net = _net(1)
    obs = torch.rand(2, 4, 5, generator=torch.Generator().manual_seed(3))
    obs[..., :2] = torch.tensor([[0.0, 0.0], [1.5, 0.0], [3.0, 0.0], [9.0, 9.0]])
    obs[1, :, :2] += 20.0  # the second graph elsewhere: the same links
    neighbours = {0: [1], 1: [0, 2], 2: [1], 3: []}
    expected = torch.empty(2, 4, 2)
    with torch.no_grad():
        for g in range(2):
            h = net.encode(obs[g] * net.inv_scale)
            for i, heard in neighbours.items():
                messages = [
                    net.message(
                        torch.cat(
                            [
                                h[j],
                                (offset := (obs[g, j, :2] - obs[g, i, :2]) / R),
                                offset.norm().reshape(1),
                            ]
                        )
                    )
                    for j in heard
                ]
                stacked = torch.stack(messages) if messages else torch.zeros(1, 16)
                mean, most = stacked.mean(0), stacked.amax(0)
                expected[g, i] = net.head(h[i] + net.update(torch.cat([h[i], mean, most])))
        torch.testing.assert_close(net(obs), expected, rtol=1e-5, atol=1e-6)


def test_the_links_are_the_range_graph_by_hand():
    two_chains = torch.cat([_chain(0.0), _chain(0.0)])  # graph 1's agents are 3, 4, 5
    receiver, sender, offset = _net(1).edges(two_chains)
    links = sorted(zip(receiver.tolist(), sender.tolist(), strict=True))
    assert links == [(0, 1), (1, 0), (1, 2), (2, 1), (3, 4), (4, 3), (4, 5), (5, 4)]
    first = (receiver == 0).nonzero().item()
    assert offset[first].tolist() == [0.75, 0.0]  # (x_1 - x_0) / R


def _env(n_agents: int = 4, n_envs: int = 2, **task) -> EffectiveCoverageEnv:
    return EffectiveCoverageEnv(
        n_envs=n_envs, seed=0, n_agents=n_agents, observation="sensing", **task
    )


def test_an_agent_out_of_reach_changes_nothing_for_this_one():
    """Agents 0-1 linked, 2-3 linked, the pairs apart: moving agent 3 (and what it senses)
    within its own component leaves agents 0 and 1's actions equal to the bit; with k = 2 an
    agent 2 hops away does reach agent 0."""
    env = _env()
    actor = make_actor(env, 16, 1, share_params=True, architecture="gnn", rounds=2)
    net = actor[0].module
    at = feature_start("own_position", env.params)
    obs = env.reset()[OBS_KEY][:1].clone()
    obs[0, :, at : at + 2] = torch.tensor([[1.0, 1.0], [2.5, 1.0], [8.0, 8.0], [9.0, 8.0]])
    moved = obs.clone()
    moved[0, 3, at : at + 2] = torch.tensor([8.0, 9.5])
    moved[0, 3, at + 2 :] += 0.3
    before, after = net(obs), net(moved)
    assert torch.equal(before[0, :2], after[0, :2])
    assert not torch.equal(before[0, 2:], after[0, 2:])
    chain = obs.clone()  # 0 - 1 - 2 within 1.5 of each other, 3 far
    chain[0, :, at : at + 2] = torch.tensor([[1.0, 1.0], [2.5, 1.0], [4.0, 1.0], [9.0, 9.0]])
    changed = chain.clone()
    changed[0, 2, at + 2 :] += 0.3
    assert not torch.equal(net(chain)[0, 0], net(changed)[0, 0])  # 2 hops: heard at k = 2


def test_permuting_the_agents_permutes_the_actions():
    env = _env(n_agents=6, n_envs=3)
    actor = make_actor(env, 16, 2, share_params=True, architecture="gnn", rounds=2)
    td = env.reset()
    actions = actor(td.clone())[ACTION_KEY]
    order = torch.tensor([3, 0, 5, 1, 4, 2])
    permuted = td.clone()
    permuted[OBS_KEY] = td[OBS_KEY][:, order]
    torch.testing.assert_close(actor(permuted)[ACTION_KEY], actions[:, order])


@pytest.fixture(scope="module")
def gnn_runs(tmp_path_factory):
    from trainers.maddpg import train as train_maddpg
    from trainers.mappo import train as train_mappo

    out = {}
    for app, tiny, train in (
        ("maddpg", MADDPG_TINY, train_maddpg),
        ("mappo", MAPPO_TINY, train_mappo),
    ):
        run_dir = tmp_path_factory.mktemp(app)
        cfg = compose_cfg(app, "+experiment=cca", "model=gnn", *tiny)
        out[app] = (cfg, train(cfg, run_dir), run_dir, train)
    return out


@pytest.mark.parametrize("app", ["maddpg", "mappo"])
def test_a_tiny_run_writes_its_files_and_resumes_to_the_same_numbers(app, gnn_runs, tmp_path):
    cfg, summary, run_dir, train = gnn_runs[app]
    assert (run_dir / "summary.json").is_file() and (run_dir / "policy.pt").is_file()
    first = sorted((run_dir / "checkpoints").glob("checkpoint-*"))[0]
    with open_dict(cfg):
        cfg.resume = str(first)
    resumed = train(cfg, tmp_path)
    for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
        assert resumed[key] == summary[key]


@pytest.mark.parametrize("n_agents", [16, 32])
def test_a_policy_trained_at_four_agents_acts_on_larger_teams(n_agents, gnn_runs):
    policy_file = gnn_runs["maddpg"][2] / "policy.pt"
    record = torch.load(policy_file, weights_only=True)
    assert record["model"]["rounds"] == 1  # the file says how far an agent hears
    assert record["env"]["observation"] == "team_sensing"
    task = {**record["env"], "n_agents": n_agents, "n_pois": 40}
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **task)
    policy = load_policy(policy_file, env)
    td = env.reset()
    action = policy(td.clone())[ACTION_KEY]
    assert action.shape == (2, n_agents, 2) and torch.isfinite(action).all()
    # the trained weights at the larger N: relabelling the agents relabels their actions
    order = torch.randperm(n_agents, generator=torch.Generator().manual_seed(n_agents))
    relabelled = td.clone().set(OBS_KEY, td[OBS_KEY][:, order])
    torch.testing.assert_close(policy(relabelled)[ACTION_KEY], action[:, order])


def test_a_policy_file_whose_features_the_env_does_not_give_fails_naming_them(gnn_runs):
    task = {**torch.load(gnn_runs["maddpg"][2] / "policy.pt", weights_only=True)["env"]}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **{**task, "observation": "local"})
    with pytest.raises(ValueError, match="observation=.team_sensing."):
        load_policy(gnn_runs["maddpg"][2] / "policy.pt", env)


def test_model_gnn_on_an_observation_it_cannot_read_fails_at_start():
    from trainers.maddpg import train

    cfg = compose_cfg("maddpg", "+experiment=cca", "model=gnn", "env.observation=local")
    with pytest.raises(ValueError, match=r"model=gnn .* whose \['agents_in_range'\] grow with N"):
        train(cfg, "/nonexistent/never-written")


@pytest.mark.parametrize("model", ["gnn", "set"])
def test_an_actor_per_agent_with_a_network_for_any_n_fails_at_start(model):
    from trainers.maddpg import train

    cfg = compose_cfg("maddpg", "+experiment=cca", f"model={model}", "algo.share_actor=false")
    with pytest.raises(ValueError, match=f"algo.share_actor=false with model={model}"):
        train(cfg, "/nonexistent/never-written")


def test_the_graph_actor_reads_the_team_features_that_travel_over_links():
    obs = "[own_position,team_centroid,team_pois_nearest,pois_nearest]"
    cfg = compose_cfg("maddpg", "+experiment=cca", "model=gnn", f"env.observation={obs}")
    trained = make_actor(
        EffectiveCoverageEnv(n_envs=2, seed=0, **dict(cfg.env)), 16, 2, True, None, "gnn", 1
    )
    other = EffectiveCoverageEnv(n_envs=2, seed=0, **{**dict(cfg.env), "n_agents": 7})
    actor = make_actor(other, 16, 2, True, None, "gnn", 1)
    actor[0].load_state_dict(trained[0].state_dict())  # the same network at another N
    td = other.reset()
    action = actor(td.clone())[ACTION_KEY]
    assert action.shape == (2, 7, 2)
    torch.testing.assert_close(action, torch.tanh(trained[0](td.clone())["agents", "param"]))
    # agent 3's team features reach agent 3 and, in one round, its neighbours within R alone
    at = feature_start("own_position", other.params)
    position = td[OBS_KEY][..., at : at + 2]
    neighbours = (position - position[:, 3:4]).norm(dim=-1) <= R  # agent 3 itself included
    assert neighbours.sum() > len(neighbours)  # some teammate is linked to agent 3
    for feature in ("team_centroid", "team_pois_nearest"):
        at = feature_start(feature, other.params)
        changed = td.clone()
        changed[OBS_KEY][:, 3, at : at + 2] += 1.0
        moved = (actor(changed)[ACTION_KEY] != action).any(-1)
        assert torch.equal(moved, neighbours), feature


@pytest.mark.parametrize("rounds", [0, -1])
def test_fewer_than_one_round_fails_naming_the_setting(rounds):
    from trainers.models import check_model

    cfg = compose_cfg("maddpg", "+experiment=cca", "model=gnn", f"model.rounds={rounds}")
    with pytest.raises(ValueError, match=f"model.rounds={rounds}"):
        check_model(cfg.model)


@pytest.mark.parametrize("values", ["distinct", "ties", "zeros"])
def test_the_neighbour_maximum_has_the_gradients_of_torchs_scatter_reduce_to_the_bit(values):
    from trainers.models.graph import neighbour_max

    gen = torch.Generator().manual_seed(0)
    rows, width, links = 40, 5, 90
    receiver = torch.randint(0, rows - 5, (links,), generator=gen)  # the last 5 hear nothing
    slots = receiver.unsqueeze(-1).expand(-1, width)
    messages = torch.randn(links, width, generator=gen).tanh()
    if values != "distinct":  # equal maxima share the gradient
        messages = (messages * 2).round().clamp(-1, 1)
    if values == "zeros":  # a maximum of exactly 0: torch counts the zero it replaced too
        messages = messages.clamp(max=0.0)
    grad = torch.randn(rows, width, generator=gen)
    ours, theirs = messages.clone().requires_grad_(), messages.clone().requires_grad_()
    out = neighbour_max(ours, slots, rows)
    torch_out = torch.zeros(rows, width).scatter_reduce_(
        0, slots, theirs, "amax", include_self=False
    )
    (out * grad).sum().backward()
    (torch_out * grad).sum().backward()
    assert torch.equal(out.view(torch.int32), torch_out.view(torch.int32))
    assert torch.equal(ours.grad.view(torch.int32), theirs.grad.view(torch.int32))
    assert (theirs.grad != 0).any() and torch.equal(out[-5:], torch.zeros(5, width))

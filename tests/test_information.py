"""``information="component"`` and ``"memory"``: what reaches an agent over its links, against
hand layouts and numpy; both equal ``global`` wherever the team is connected; one CCA/NCA
contrast.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from effcov import EffectiveCoverageEnv
from effcov.information import own_contribution
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY, HEARD_KEY, KNOWLEDGE_KEY, OBS_KEY
from effcov.params import TaskParams
from tests.tiny_runs import compose_cfg
from trainers.reward import learner_reward

R2 = 0.8**2  # r^2 of the paper's sensing radius
EVERY_FEATURE = [
    "own_position",
    "agents_in_range",
    "pois_all",
    "pois_nearest",
    "pois_in_radius",
    "team_centroid",
    "team_pois_nearest",
    "team_pois_own_order",
    "team_pois_nearer",
    "team_pois_open",
    "team_pois_outer",
    "team_connected",
    "agent_toward_goal",
]
"""Every feature an agent can compute from what reaches it over its links."""


def sensing(agent, poi) -> float:
    """Eq. (1) by hand: (r^2 - l)^2 / r^4 within r, with l the squared distance."""
    sq = float(np.sum((np.asarray(agent) - np.asarray(poi)) ** 2))
    return max(R2 - sq, 0.0) ** 2 / R2**2


def layout(agents, pois) -> TensorDict:
    a = torch.as_tensor(agents, dtype=torch.float32)
    p = torch.as_tensor(pois, dtype=torch.float32)
    a, p = (a.unsqueeze(0), p.unsqueeze(0)) if a.ndim == 2 else (a, p)
    return TensorDict(
        {
            "agents": TensorDict({"position": a}, batch_size=a.shape[:2]),
            "pois": TensorDict({"position": p}, batch_size=p.shape[:2]),
        },
        batch_size=a.shape[:1],
    )


def step(env, td, moves):
    """One step with cartesian actions ``moves`` [B, N, 2] (d_max = 1: the displacement)."""
    td[ACTION_KEY] = torch.as_tensor(moves, dtype=torch.float32).expand(env.n_envs, -1, -1)
    return step_mdp(env.step(td), keep_other=True)


def env_of(n_envs=1, information="component", **params):
    return EffectiveCoverageEnv(
        n_envs=n_envs, seed=0, action_mode="cartesian", information=information, **params
    )


def connected_start_env(n_envs, information, observation, radius, **params):
    """Teams that start connected, under random cartesian actions (the global seed set)."""
    torch.manual_seed(1)  # the same random actions
    return EffectiveCoverageEnv(
        n_envs=n_envs,
        seed=0,
        observation=observation,
        information=information,
        team_pois_radius=radius,
        agent_init="connected",
        action_mode="cartesian",
        **params,
    )


# Two components of two agents: {0, 1} around PoI 0 and {2, 3} around PoI 1, 6.4 apart.
APART_AGENTS = [[1.0, 1.0], [2.0, 1.0], [6.0, 6.0], [7.0, 6.0]]
APART_POIS = [[1.4, 1.0], [6.5, 6.0]]
HOVER = [[0.0, 0.0]] * 4


def test_two_components_each_see_only_their_own_by_hand():
    env = env_of(n_agents=4, n_pois=2, observation=["team_centroid", "pois_all"])
    td = step(env, env.reset(layout(APART_AGENTS, APART_POIS)), HOVER)
    c = np.array([[sensing(a, p) for p in APART_POIS] for a in APART_AGENTS])  # [N, M]
    assert c[0, 0] == pytest.approx(0.5625) and c[2, 1] == pytest.approx(0.3713378906)
    knowledge = td[KNOWLEDGE_KEY][0].numpy()  # [i, j, m]
    for i in range(4):
        mine = [0, 1] if i < 2 else [2, 3]
        expected = np.zeros((4, 2))
        expected[mine] = c[mine]
        np.testing.assert_allclose(knowledge[i], expected, rtol=1e-6)
    obs = td[OBS_KEY][0].numpy()
    # agent 0: its component's centroid (1.5, 1); PoI 0 as its component sensed it, PoI 1
    # untouched as far as it knows (the truth is 0.743 sensed)
    believed_0 = np.array([c[0, 0] + c[1, 0], 0.0])
    x0 = np.array(APART_AGENTS[0])
    expected_0 = np.r_[
        [0.5, 0.0],
        np.array(APART_POIS[0]) - x0,
        (4.0 - believed_0[0]) / 4.0,
        np.array(APART_POIS[1]) - x0,
        1.0,
    ]
    np.testing.assert_allclose(obs[0], expected_0, rtol=1e-5)
    # agent 2 sees the other side: PoI 0 untouched, PoI 1 sensed by its component
    assert obs[2, 4] == 1.0
    assert obs[2, 7] == pytest.approx((4.0 - c[2, 1] - c[3, 1]) / 4.0, rel=1e-5)


def test_a_teammate_moved_in_the_other_component_changes_nothing_for_this_one():
    agents = torch.tensor([APART_AGENTS, APART_AGENTS])
    agents[1, 3] = torch.tensor([7.0, 7.0])  # still linked to agent 2, far from agents 0 and 1
    pois = torch.tensor([APART_POIS, APART_POIS])
    env = env_of(n_envs=2, n_agents=4, n_pois=2, observation=EVERY_FEATURE, n_nearest_pois=2)
    td = env.reset(layout(agents, pois))
    for _ in range(3):
        td = step(env, td, HOVER)
    obs = td[OBS_KEY]
    assert not td["connected"].any()
    torch.testing.assert_close(obs[0, :2], obs[1, :2], rtol=0, atol=0)
    assert not torch.equal(obs[0, 2:], obs[1, 2:])  # the moved agent's own side does change


def test_after_the_components_rejoin_both_maps_hold_both_contributions():
    agents = [[1.0, 1.0], [2.0, 1.0], [4.5, 1.0], [5.5, 1.0]]  # 2.5 between agents 1 and 2
    pois = [[1.4, 1.0], [5.0, 1.0]]
    env = env_of(n_agents=4, n_pois=2, observation=["pois_all"])
    td = step(env, env.reset(layout(agents, pois)), HOVER)
    assert not td["connected"].item()
    assert td[KNOWLEDGE_KEY][0, 0, 2:].abs().sum() == 0  # agent 0 knows nothing of 2 and 3
    moved = [[0.0, 0.0], [0.0, 0.0], [-1.0, 0.0], [0.0, 0.0]]  # agent 2 steps to (3.5, 1)
    td = step(env, td, moved)
    assert td["connected"].item()
    after = [[1.0, 1.0], [2.0, 1.0], [3.5, 1.0], [5.5, 1.0]]
    c = np.array(
        [[sensing(a, p) + sensing(b, p) for p in pois] for a, b in zip(agents, after, strict=True)]
    )
    for i in range(4):
        np.testing.assert_allclose(td[KNOWLEDGE_KEY][0, i].numpy(), c, rtol=1e-6)
    deficit = td[OBS_KEY][0].view(4, 2, 3)[..., 2].numpy()  # every agent's deficits
    np.testing.assert_allclose(deficit, np.tile((4.0 - c.sum(0)) / 4.0, (4, 1)), rtol=1e-6)


def test_an_agent_alone_believes_only_what_it_sensed_itself():
    agents = [[1.0, 1.0], [8.0, 8.0]]
    pois = [[1.2, 1.0], [8.0, 8.3]]
    env = env_of(n_agents=2, n_pois=2, observation=["pois_all"])
    td = env.reset(layout(agents, pois))
    for _ in range(2):
        td = step(env, td, [[0.0, 0.0], [0.0, 0.0]])
    deficit = td[OBS_KEY][0].view(2, 2, 3)[..., 2].numpy()
    own = 2 * np.array([sensing(agents[0], pois[0]), sensing(agents[1], pois[1])])
    np.testing.assert_allclose(deficit, [[(4 - own[0]) / 4, 1.0], [1.0, (4 - own[1]) / 4]], 1e-6)


def test_memory_keeps_the_last_position_heard_of_a_teammate_that_left_by_hand():
    env = env_of(information="memory", n_agents=2, n_pois=1, observation=["team_centroid"])
    td = env.reset(layout([[1.0, 1.0], [2.0, 1.0]], [[9.0, 9.0]]))
    td = step(env, td, [[0.0, 0.0], [1.0, 0.0]])  # (1, 1) and (3, 1): 2 apart, linked
    assert td["connected"].item()
    td = step(env, td, [[0.0, 0.0], [1.0, 0.0]])  # (1, 1) and (4, 1): apart
    assert not td["connected"].item()
    heard = td[HEARD_KEY][0].tolist()
    assert heard[0] == [[1.0, 1.0, 2.0], [3.0, 1.0, 1.0]]  # agent 1 as last heard, at step 1
    assert heard[1] == [[1.0, 1.0, 1.0], [4.0, 1.0, 2.0]]
    # agent 0: centroid of (1, 1) and (3, 1); agent 1: of (1, 1) and (4, 1)
    assert td[OBS_KEY][0].tolist() == [[1.0, 0.0], [-1.5, 0.0]]
    component = env_of(n_agents=2, n_pois=1, observation=["team_centroid"])
    td = component.reset(layout([[1.0, 1.0], [2.0, 1.0]], [[9.0, 9.0]]))
    for _ in range(2):
        td = step(component, td, [[0.0, 0.0], [1.0, 0.0]])
    assert td[OBS_KEY][0].tolist() == [[0.0, 0.0], [0.0, 0.0]]  # alone: its own position


def test_memory_starts_from_every_start_position_and_relays_the_freshest_by_hand():
    env = env_of(information="memory", n_agents=3, n_pois=1, observation=["team_centroid"])
    td = env.reset(layout([[1.0, 1.0], [2.5, 1.0], [8.0, 1.0]], [[9.0, 9.0]]))
    assert not td["connected"].item()
    np.testing.assert_allclose(td[OBS_KEY][0, 0].numpy(), [(11.5 / 3) - 1.0, 0.0], rtol=1e-6)
    td = step(env, td, [[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])  # 1 at (3.5, 1), 2 at (7, 1)
    td = step(env, td, [[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])  # 1 at (4.5, 1) meets 2 at (6, 1)
    assert td[HEARD_KEY][0, 0, 2].tolist() == [8.0, 1.0, 0.0]  # agent 0 alone since step 1
    assert td[HEARD_KEY][0, 1, 2].tolist() == [6.0, 1.0, 2.0]
    td = step(env, td, [[0.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    td = step(env, td, [[0.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])  # 1 back at (2.5, 1), by agent 0
    assert td[HEARD_KEY][0, 0, 2].tolist() == [6.0, 1.0, 2.0]  # relayed by agent 1
    assert td[HEARD_KEY][0, 2, 1].tolist() == [4.5, 1.0, 2.0]  # where agent 2 last heard of 1


@pytest.mark.parametrize("information", ["component", "memory"])
@pytest.mark.parametrize("n_agents", [3, 4, 7])
@pytest.mark.parametrize(
    "observation,radius",
    [("team_local", 0.0), ("entities", 0.0), (EVERY_FEATURE, 4.0)],
)
def test_links_equal_global_to_the_bit_wherever_the_team_is_connected(
    information, n_agents, observation, radius
):
    rollouts = {}
    for kind in ("global", information):
        env = connected_start_env(64, kind, observation, radius, n_agents=n_agents)
        rollouts[kind] = env.rollout(40)
    g, c = rollouts["global"], rollouts[information]
    assert torch.equal(g["next", AGENT_POSITION_KEY], c["next", AGENT_POSITION_KEY])
    connected = g["next", "connected"].squeeze(-1)
    assert 0 < connected.float().mean() < 1  # both kinds of step occur
    same = (g["next", OBS_KEY] == c["next", OBS_KEY]).flatten(-2).all(-1)
    assert same[connected].all()
    assert not same[~connected].all()


@pytest.mark.parametrize("information", ["global", "component", "memory"])
@pytest.mark.parametrize("radius", [0.0, 4.0])
def test_the_team_pois_found_once_a_connected_team_equal_every_agents_own(
    information, radius, monkeypatch
):
    from effcov.observations import _Scene

    features = [f for f in EVERY_FEATURE if information != "component" or f != "pois_all"]
    scene_init = _Scene.__init__
    rollouts = {}
    for once in (True, False):
        if not once:  # no view known to be shared: every agent's computed on its own
            monkeypatch.setattr(_Scene, "__init__", lambda self, *a: scene_init(self, *a[:8]))
        rollouts[once] = connected_start_env(48, information, features, radius).rollout(20)
    connected = rollouts[True]["next", "connected"].squeeze(-1)  # [B, T]
    assert (connected.any(0) & (~connected).any(0)).sum() >= 5  # split and connected at once
    assert torch.equal(rollouts[True]["next", OBS_KEY], rollouts[False]["next", OBS_KEY])


def test_own_knowledge_is_the_true_contribution_by_numpy():
    env = env_of(n_envs=8, n_agents=4, n_pois=6, observation="team", n_nearest_pois=3)
    torch.manual_seed(0)
    rollout = env.rollout(30)
    pos = rollout["next", AGENT_POSITION_KEY].numpy()  # [B, T, N, 2] after each move
    pois = rollout["pois", "position"][:, 0].numpy()  # [B, M, 2]
    sq = ((pos[:, :, :, None] - pois[:, None, None]) ** 2).sum(-1)  # [B, T, N, M]
    contribution = np.cumsum(np.maximum(R2 - sq, 0.0) ** 2 / R2**2, axis=1)
    own = own_contribution(rollout["next", KNOWLEDGE_KEY].flatten(0, 1)).view(sq.shape)
    np.testing.assert_allclose(own.numpy(), contribution, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        rollout["next", "pois", "coverage"].numpy(), contribution.sum(2), rtol=1e-5, atol=1e-5
    )


def test_no_knowledge_is_kept_where_no_feature_reads_the_coverage():
    for params in ({"observation": "local", "information": "global"}, {"observation": "position"}):
        assert KNOWLEDGE_KEY not in EffectiveCoverageEnv(seed=0, **params).reset().keys(True)
    assert KNOWLEDGE_KEY in EffectiveCoverageEnv(seed=0, observation="local").reset().keys(True)


def test_unknown_information_fails_naming_it_and_the_choices():
    with pytest.raises(ValueError, match=r"information='links' is not one of \('component'"):
        EffectiveCoverageEnv(observation="team", information="links")


@pytest.mark.parametrize("feature", ["agents_all", "team_target"])
def test_a_feature_no_link_can_carry_fails_under_component_naming_both(feature):
    for information in ("component", "memory"):
        with pytest.raises(ValueError, match=f"'{feature}' needs information='global'"):
            EffectiveCoverageEnv(observation=["own_position", feature], information=information)
    EffectiveCoverageEnv(observation=["own_position", feature], information="global")


def _flat(cfg) -> dict:
    out = {}

    def walk(node, prefix):
        for key, value in node.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            else:
                out[f"{prefix}{key}"] = value

    walk(OmegaConf.to_container(cfg, resolve=False), "")  # interpolations as written
    return out


@pytest.mark.parametrize("trainer", ["maddpg", "mappo"])
def test_cca_and_nca_differ_in_the_experiment_name_and_p_star_alone(trainer):
    cca = _flat(compose_cfg(trainer, "+experiment=cca"))
    nca = _flat(compose_cfg(trainer, "+experiment=nca"))
    differ = {k for k in cca.keys() | nca.keys() if cca.get(k) != nca.get(k)}
    assert differ == {"experiment_name", "env.connectivity_penalty"}
    assert (cca["env.connectivity_penalty"], nca["env.connectivity_penalty"]) == (-1.0, 0.0)
    assert cca["env.information"] == "memory"


@pytest.mark.parametrize("trainer", ["maddpg", "mappo"])
def test_leaving_the_boundary_costs_the_same_under_p_star_0_and_minus_1(trainer):
    reward = torch.full((1, 2, 4, 1), 0.5)
    hit = torch.tensor([[[False], [True]]])
    batch = TensorDict({"next": {"agents": {"reward": reward}, "boundary_hit": hit}}, [1, 2])
    out = {}
    for experiment in ("cca", "nca"):
        cfg = compose_cfg(
            trainer,
            f"+experiment={experiment}",
            "algo.shaping.distance=0",
            "algo.shaping.coverage=0",
        )
        params = TaskParams(**OmegaConf.to_container(cfg.env))
        out[experiment] = learner_reward(batch, params, cfg.algo)
    torch.testing.assert_close(out["cca"], out["nca"], rtol=0, atol=0)
    assert (out["cca"][0, 1] < out["cca"][0, 0]).all()  # an exit does cost something


@pytest.mark.parametrize("n_agents", [3, 9, 12])
def test_the_merged_maps_are_each_components_max_by_numpy_on_both_paths(n_agents, monkeypatch):
    """Random layouts of up to 12 agents: each agent's merged row for agent j and PoI m is the
    max over its component's members (components by networkx), on the dense path and on the
    per-component one alike."""
    import networkx as nx

    from effcov import geometry, information

    gen = torch.Generator().manual_seed(n_agents)
    b, m = 16, 5
    positions = torch.rand(b, n_agents, 2, generator=gen) * 6.0
    knowledge = torch.rand(b, n_agents, n_agents, m, generator=gen)
    members = geometry.reachability(geometry.adjacency(positions, 2.0))
    expected = np.zeros(knowledge.shape, dtype=np.float32)
    for e in range(b):
        dist = np.linalg.norm(positions[e, :, None] - positions[e, None], axis=-1)
        graph = nx.from_numpy_array((dist <= 2.0) & ~np.eye(n_agents, dtype=bool))
        for component in nx.connected_components(graph):
            rows = sorted(component)
            expected[e, rows] = knowledge[e, rows].numpy().max(0)
    for dense in (0, 64):
        monkeypatch.setattr(information, "DENSE_MERGE_AGENTS", dense)
        np.testing.assert_array_equal(information.merge_knowledge(knowledge, members), expected)


@pytest.mark.parametrize("n", [4, 12])  # 12: above DENSE_MERGE_AGENTS, the per-component merge
@pytest.mark.parametrize("split_share", [0.0, 0.25, 0.75, 1.0])
def test_the_exchange_equals_the_dense_merges_to_the_bit_however_much_is_split(split_share, n):
    """:func:`effcov.information.exchange` (closed form where the team is connected, dense for
    the split teams) against every env through the component search and the dense merges,
    for batches where none, a quarter, three quarters or all of the teams are split."""
    from effcov import geometry, information

    gen = torch.Generator().manual_seed(int(split_share * 4))
    b, m = 16, 5
    n_split = int(split_share * b)
    spread = 0.5 if n > 4 else 1.0  # every agent within R of every other
    positions = torch.rand(b, 1, 2, generator=gen) * 6 + torch.rand(b, n, 2, generator=gen) * spread
    positions[:n_split, 0] += 5.0  # agent 0 out of range of the others
    connected = geometry.graph_connected(geometry.adjacency(positions, 2.0))
    assert int((~connected).sum()) == n_split
    knowledge = torch.rand(b, n, n, m, generator=gen)
    knowledge.diagonal(dim1=1, dim2=2).add_(1.0)  # each agent's own row is the largest
    heard = torch.cat([torch.rand(b, n, n, 2, generator=gen), torch.zeros(b, n, n, 1)], -1)
    heard[..., 2] = torch.randint(0, 5, (b, n, n), generator=gen).float()
    heard.diagonal(dim1=1, dim2=2)[:, 2] = 7.0  # each agent's own entry is the freshest
    coverage = knowledge.diagonal(dim1=1, dim2=2).sum(-1)  # [B, M]

    members, merged, believed, merged_heard = information.exchange(
        positions, connected, 2.0, knowledge, coverage, heard
    )
    expected_members = geometry.reachability(geometry.adjacency(positions, 2.0))
    expected = information.merge_knowledge(knowledge, expected_members)
    assert torch.equal(members, expected_members)
    assert torch.equal(merged, expected)
    assert torch.equal(believed, information.believed_coverage(coverage, expected))
    assert torch.equal(merged_heard, information.merge_heard(heard, expected_members))
    assert torch.equal(believed[n_split:], coverage[n_split:, None].expand(-1, n, -1))


@pytest.mark.parametrize("information", ["memory", "global"])
def test_team_rendezvous_is_the_centroid_at_the_last_connected_step_by_hand(information):
    # agent 1 hovers at (7, 5); agent 0 walks from (1, 5) toward it, within R = 2 at step 4,
    # then back: the start centroid (4, 5) until step 4, the centroid there (6, 5) after
    env = env_of(
        information=information,
        n_agents=2,
        n_pois=1,
        observation=["own_position", "team_rendezvous"],
    )
    td = env.reset(layout([[1.0, 5.0], [7.0, 5.0]], [[5.0, 0.0]]))
    points, connected = [td["rendezvous"][0].tolist()], [bool(td["connected"])]
    for move in [1.0] * 4 + [-1.0] * 2:
        td = step(env, td, [[move, 0.0], [0.0, 0.0]])
        points.append(td["rendezvous"][0].tolist())
        connected.append(bool(td["connected"]))
        own = td[AGENT_POSITION_KEY][0]
        assert torch.equal(td[OBS_KEY][0, :, 2:], td["rendezvous"][0] - own)
    assert connected == [False] * 4 + [True] + [False] * 2
    assert points == [[4.0, 5.0]] * 4 + [[6.0, 5.0]] * 3


def test_team_rendezvous_needs_what_every_agent_knew_and_refuses_component():
    with pytest.raises(ValueError, match="team_rendezvous.*information='component'"):
        env_of(information="component", observation=["own_position", "team_rendezvous"])
    from effcov.observations import observe

    params = TaskParams(n_agents=2, n_pois=1, observation=["team_rendezvous"])
    one = torch.ones(1, 1)
    with pytest.raises(ValueError, match="needs the rendezvous point"):
        observe(params, torch.zeros(1, 2, 2), torch.zeros(1, 1, 2), one, one)

"""Entity (set) networks: permutation invariance, masks, any N and M, both trainers (model=set)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY
from tests.tiny_runs import QUIET_RUN, compose_cfg
from trainers.algorithms.mappo import MAPPOLearner
from trainers.evaluate import evaluate
from trainers.maddpg import train as train_maddpg
from trainers.mappo import train as train_mappo
from trainers.models import load_policy, make_actor, make_critic
from trainers.models.set import (
    EntityEncoder,
    SetActorNet,
    SetSumQ,
    SetTeamValue,
    agent_columns,
    own_width,
)

K = 2  # n_nearest_pois of these tests
OWN = own_width(K)


def _entities(n: int, m: int, batch: int = 3, seed: int = 0) -> torch.Tensor:
    env = EffectiveCoverageEnv(
        n_envs=batch,
        seed=seed,
        n_agents=n,
        n_pois=m,
        n_nearest_pois=K,
        observation="entities",
        agent_init="connected",
    )
    return env.reset()[OBS_KEY]


def _permute(obs: torch.Tensor, n: int, m: int, nb_perm, poi_perm, k: int = K) -> torch.Tensor:
    own = own_width(k)
    split = own + 3 * (n - 1)
    nb = obs[..., own:split].unflatten(-1, (n - 1, 3))[..., nb_perm, :].flatten(-2)
    po = obs[..., split:].unflatten(-1, (m, 3))[..., poi_perm, :].flatten(-2)
    return torch.cat([obs[..., :own], nb, po], -1)


@pytest.mark.parametrize("net_cls", [SetActorNet, SetTeamValue])
def test_set_networks_are_invariant_to_the_order_of_neighbours_and_pois(net_cls):
    torch.manual_seed(0)
    n, m = 5, 12
    obs = _entities(n, m)
    net = net_cls(16, 2, position_scale=10.0, offset_scale=1.0, n_nearest=K)
    gen = torch.Generator().manual_seed(1)
    shuffled = _permute(
        obs, n, m, torch.randperm(n - 1, generator=gen), torch.randperm(m, generator=gen)
    )
    torch.testing.assert_close(net(shuffled), net(obs))
    q = SetSumQ(16, 2, position_scale=10.0, offset_scale=1.0, n_nearest=K, joint=True)
    action = torch.rand(3, n, 2)
    torch.testing.assert_close(q(shuffled, action), q(obs, action))
    # the agents' order permutes a per-agent output and leaves a team output unchanged
    order = torch.randperm(n, generator=gen)
    torch.testing.assert_close(q(obs[:, order], action[:, order]), q(obs, action))


def test_masked_slots_are_ignored():
    torch.manual_seed(0)
    n, m = 4, 6
    obs = _entities(n, m).clone()
    enc = EntityEncoder(8, position_scale=10.0, offset_scale=1.0, n_nearest=K)
    split = OWN + 3 * (n - 1)
    nb = obs[..., OWN:split].unflatten(-1, (n - 1, 3))
    po = obs[..., split:].unflatten(-1, (m, 3))
    po[..., 0, 2] = 0.0  # PoI 0 covered: masked
    nb[..., 0, 2] = 0.0  # neighbour 0 out of range: masked
    base = enc(torch.cat([obs[..., :OWN], nb.flatten(-2), po.flatten(-2)], -1))
    po2, nb2 = po.clone(), nb.clone()
    po2[..., 0, :2] += 7.0  # move the masked PoI and neighbour anywhere
    nb2[..., 0, :2] -= 3.0
    moved = enc(torch.cat([obs[..., :OWN], nb2.flatten(-2), po2.flatten(-2)], -1))
    torch.testing.assert_close(moved, base)
    # a masked set of every slot pools to zeros
    po3 = po.clone()
    po3[..., 2] = 0.0
    out = enc(torch.cat([obs[..., :OWN], nb.flatten(-2), po3.flatten(-2)], -1))
    assert torch.equal(out[..., -16:], torch.zeros_like(out[..., -16:]))


def test_a_set_policy_saved_at_n4_acts_at_n6_and_m40(tmp_path):
    cfg = compose_cfg(
        "maddpg",
        "+experiment=cca",
        "model=set",
        *QUIET_RUN,
        "algo.updates_per_batch=2",
        "algo.batch_size=16",
    )
    assert cfg.env.observation == "entities"
    summary = train_maddpg(cfg, tmp_path / "run")
    assert summary["frames"] == 80
    big = EffectiveCoverageEnv(
        n_envs=2,
        seed=0,
        n_agents=6,
        n_pois=40,
        observation="entities",
        action_mode="cartesian",
        state="positions_coverage_pois",
    )
    policy = load_policy(tmp_path / "run" / "policy.pt", big)
    td = big.reset()
    action = policy(td.clone())[ACTION_KEY]
    assert action.shape == (2, 6, 2) and action.abs().max() <= 1
    # the trained sets at N = 6 and M = 40: the order of neighbours and PoIs changes nothing
    gen = torch.Generator().manual_seed(0)
    shuffled = _permute(
        td[OBS_KEY],
        6,
        40,
        torch.randperm(5, generator=gen),
        torch.randperm(40, generator=gen),
        big.params.n_nearest_pois,
    )
    assert not torch.equal(shuffled, td[OBS_KEY])
    torch.testing.assert_close(policy(td.clone().set(OBS_KEY, shuffled))[ACTION_KEY], action)
    eval_cfg = compose_cfg(
        "evaluate",
        f"policy={tmp_path / 'run' / 'policy.pt'}",
        "env.n_agents=6",
        "env.n_pois=40",
        "episodes=3",
        "env.max_steps=5",
        "gif_episodes=0",
    )
    payload = evaluate(eval_cfg, tmp_path / "eval")
    assert set(payload["results"]) == {"run"}


@pytest.mark.parametrize(
    "value_overrides",
    [[], ["model.critic=set", "algo.critic_input=observations"]],
    ids=["flat", "set"],
)
def test_mappo_trains_a_set_policy(tmp_path, value_overrides):
    cfg = compose_cfg(
        "mappo",
        "+experiment=cca",
        "model=set",
        *value_overrides,
        *QUIET_RUN,
        "algo.epochs=1",
        "algo.minibatch_size=20",
        "algo.critic_hidden_units=16",
    )
    summary = train_mappo(cfg, tmp_path / "run")
    assert summary["updates"] == 2 * 2
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "run" / "policy.pt", env)  # the file rebuilds the set actor
    assert any(isinstance(m, SetActorNet) for m in policy.modules())
    value = MAPPOLearner(cfg, env).value  # the team value this configuration trains
    assert any(isinstance(m, SetTeamValue) for m in value.modules()) == bool(value_overrides)


def test_model_set_without_the_entities_observation_fails_naming_it():
    env = EffectiveCoverageEnv(n_envs=1, observation="local")
    with pytest.raises(ValueError, match="env.observation=entities"):
        make_actor(env, 8, 1, True, architecture="set")
    with pytest.raises(ValueError, match="model.architecture"):
        make_actor(env, 8, 1, True, architecture="graph")
    cfg = compose_cfg("mappo", "+experiment=cca", "model=set", "model.critic=set", *QUIET_RUN)
    with pytest.raises(ValueError, match="algo.critic_input=observations"):
        train_mappo(cfg, Path("/nonexistent/never-written"))


def test_the_flat_critic_of_model_set_reads_the_agents_columns_alone():
    n, m = 4, 6
    env = EffectiveCoverageEnv(
        n_envs=3, seed=0, n_agents=n, n_pois=m, n_nearest_pois=K, observation="entities"
    )
    critic = make_critic(env, 16, 2, False, "agent_sum_joint", architecture="set")
    td = env.reset().set(ACTION_KEY, torch.rand(3, n, 2))
    q = critic(td.clone())["agents", "state_action_value"]
    obs = td[OBS_KEY].clone()
    obs[..., agent_columns(n, K) :] += 5.0  # every PoI slot moved
    moved = critic(td.clone().set(OBS_KEY, obs))["agents", "state_action_value"]
    torch.testing.assert_close(moved, q)
    obs[..., 0] += 1.0  # the own position is read
    assert not torch.allclose(
        critic(td.clone().set(OBS_KEY, obs))["agents", "state_action_value"], q
    )
    sets = make_critic(env, 16, 2, False, "agent_sum_joint", architecture="set", critic="set")
    assert isinstance(sets.module, SetSumQ)


@pytest.mark.parametrize("architecture, critic", [("mlp", "set"), ("set", "graph")])
def test_a_critic_the_architecture_does_not_offer_fails_naming_model_critic(architecture, critic):
    env = EffectiveCoverageEnv(n_envs=1, observation="entities")
    with pytest.raises(ValueError, match="model.critic"):
        make_critic(env, 8, 1, False, "agent_sum", architecture=architecture, critic=critic)


@pytest.mark.parametrize("n_agents, n_pois, k", [(4, 20, 2), (3, 10, 5), (8, 40, 1)])
def test_the_entity_layout_matches_the_observation_features(n_agents, n_pois, k):
    from effcov.observations import feature_start, observation_scale
    from effcov.params import make_params

    params = make_params(observation="entities", n_agents=n_agents, n_pois=n_pois,
                         n_nearest_pois=k)  # fmt: skip
    own = own_width(k)
    assert own == feature_start("agents_in_range", params)  # the own part ends there
    assert agent_columns(n_agents, k) == feature_start("pois_all", params)
    encoder = EntityEncoder(hidden_units=4, position_scale=10.0, offset_scale=1.5, n_nearest=k)
    torch.testing.assert_close(encoder.own_scale, observation_scale(params, 1.5)[:own].float())


def test_a_set_policy_on_another_k_fails_naming_n_nearest_pois(tmp_path):
    from trainers.models.policy_file import save_policy

    env = EffectiveCoverageEnv(n_envs=1, seed=0, n_nearest_pois=K, observation="entities")
    model = {"hidden_units": 8, "depth": 1, "share_params": True, "architecture": "set"}
    path = tmp_path / "policy.pt"
    save_policy(path, make_actor(env, 8, 1, True, architecture="set"), vars(env.params), model)
    other = EffectiveCoverageEnv(n_envs=1, seed=0, n_nearest_pois=K + 1, observation="entities")
    with pytest.raises(ValueError, match=f"n_nearest_pois={K} \\(the env has {K + 1}\\)"):
        load_policy(path, other)
    load_policy(path, EffectiveCoverageEnv(n_envs=1, seed=0, n_agents=6, n_nearest_pois=K,
                                           observation="entities"))  # fmt: skip

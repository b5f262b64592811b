"""MASAC (``algo=masac``): a tiny run and its policy file, the SAC loss's shapes and
semantics on a small batch, and the settings that fail at start."""

from __future__ import annotations

import json

import pytest
import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules.distributions.utils import rsample_and_log_prob

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY, VALUE_KEY
from tests.tiny_runs import OFF_POLICY_TINY, compose_cfg, small_learner, zero_action_episode
from trainers.algorithms import ALGORITHMS
from trainers.algorithms.masac import MASACLearner
from trainers.evaluate import evaluate
from trainers.maddpg import train
from trainers.models import load_policy

SAC = ("algo=masac", "algo.batch_size=4", "algo.random_frames=0")


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_a_tiny_masac_run_writes_a_policy_that_acts_deterministically_in_the_box(tmp_path):
    cfg = compose_cfg(
        "maddpg", "+experiment=cca", "algo=masac", *OFF_POLICY_TINY, "algo.actor_warmup_frames=40"
    )
    assert ALGORITHMS[cfg.algo.name].learner is MASACLearner
    summary = train(cfg, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["algorithm"] == summary["algorithm"] == "masac"
    assert on_disk["frames"] == 80 and on_disk["updates"] == 4
    env = EffectiveCoverageEnv(n_envs=3, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(td.clone())
    first = out[ACTION_KEY]
    assert first.shape == (3, env.n_agents, 2) and first.abs().max() <= 1.0
    torch.testing.assert_close(first, torch.tanh(out["agents", "loc"]))  # tanh(loc): no sampling
    with set_exploration_type(ExplorationType.RANDOM):  # the collector's: samples, in the box
        sampled = policy(td.clone())[ACTION_KEY]
    assert sampled.abs().max() <= 1.0 and not torch.equal(sampled, first)
    # python -m trainers.evaluate policy=<policy.pt>: the same numbers twice (no sampling)
    eval_cfg = compose_cfg(
        "evaluate", f"policy={tmp_path / 'policy.pt'}", "episodes=4", "gif_episodes=0"
    )
    runs = [evaluate(eval_cfg, tmp_path / name)["results"] for name in ("a", "b")]
    assert runs[0] == runs[1]


def _learner(*overrides: str):
    return small_learner(*overrides, learner=MASACLearner)


def _sample(learner, env, steps: int = 6):
    batch = zero_action_episode(env, [1.0] * steps, [False] * steps)
    return learner.process_batch(batch).reshape(-1), batch


def test_sac_loss_pairs_each_agents_log_prob_with_its_q_and_tunes_alpha():
    learner, env = _learner(*SAC, "algo.actor_warmup_frames=0", "algo.updates_per_batch=3")
    loss = learner.loss
    assert float(loss.target_entropy) == -2.0  # minus one agent's action size, not -2N
    sample, batch = _sample(learner, env)
    out = loss(sample.clone())
    for key in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"):
        assert out[key].shape == () and torch.isfinite(out[key])
    # the actor loss by hand: mean over samples and agents of alpha log pi_i - min_k Q_k,i
    torch.manual_seed(3)
    actor_loss, meta = loss.actor_loss(sample.clone())
    torch.manual_seed(3)
    with set_exploration_type(ExplorationType.RANDOM):
        action, log_prob = rsample_and_log_prob(learner.actor.get_dist(sample.clone()))
    assert log_prob.shape == meta["log_prob"].shape == (6, env.n_agents)  # one per agent
    qs = []
    for params in loss.qvalue_network_params.unbind(0):
        with params.to_module(learner.critic):
            probe = sample.select(OBS_KEY).clone().set(ACTION_KEY, action)
            qs.append(learner.critic(probe).get(VALUE_KEY))  # [B, N, 1]
    min_q = torch.minimum(*qs).squeeze(-1)
    hand = (loss.log_alpha.exp() * log_prob - min_q).mean()
    torch.testing.assert_close(actor_loss, hand)
    # an update steps every group: the entropy coefficient, the actor and the critics
    alpha, actor = float(loss.log_alpha.detach()), [p.clone() for p in learner.actor_params]
    critic = [p.clone() for p in learner.critic_params]
    logs = learner.update(batch, frames=100)
    assert logs["updates"] == 3 and all(torch.isfinite(torch.tensor(list(logs.values()))))
    assert float(loss.log_alpha.detach()) != alpha
    assert any(not torch.equal(a, b) for a, b in zip(actor, learner.actor_params, strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(critic, learner.critic_params, strict=True))
    assert set(learner.parameter_groups()) == {"actor", "critic", "alpha"}


def test_alpha_is_held_with_the_actor_while_the_critics_warm_up():
    learner, env = _learner(*SAC, "algo.actor_warmup_frames=1000")
    alpha, actor = float(learner.loss.log_alpha.detach()), [p.clone() for p in learner.actor_params]
    learner.update(_sample(learner, env)[1], frames=100)
    assert float(learner.loss.log_alpha.detach()) == alpha
    assert all(torch.equal(a, b) for a, b in zip(actor, learner.actor_params, strict=True))


def test_a_configured_target_entropy_reaches_the_loss():
    learner, _ = _learner(*SAC, "algo.target_entropy=-3")
    assert float(learner.loss.target_entropy) == -3.0


@pytest.mark.parametrize(
    "override,key",
    [
        ("algo.alpha_init=0", "algo.alpha_init"),
        ("algo.alpha_init=-0.5", "algo.alpha_init"),
        ("algo.lr_alpha=-0.001", "algo.lr_alpha"),
        ("algo.target_entropy=high", "algo.target_entropy"),
        ("algo.min_scale=0", "algo.min_scale"),
        ("algo.min_scale=0.5", "algo.min_scale"),  # = init_scale: the softplus needs less
    ],
)
def test_bad_sac_settings_fail_at_start_naming_the_key(override, key):
    with pytest.raises(ValueError, match=key):
        _learner("algo=masac", override)

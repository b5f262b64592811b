"""MADDPG's parts checked against hand computations: n-step targets, the team critic, random
warm-up actions, the critic diagnostics, the target update and the shared actor."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY, STEPS_KEY, VALUE_KEY
from tests.tiny_runs import (
    MADDPG_TINY,
    OFF_POLICY_TINY,
    ZeroActor,
    compose_cfg,
    small_learner,
    train_and_resume,
    zero_action_episode,
)
from trainers.algorithms.maddpg import RandomActions, critic_diagnostics
from trainers.models import make_critic


def test_n_step_targets_match_a_hand_computation_across_a_termination():
    gamma = 0.9
    learner, env = small_learner("algo.n_steps=3", f"algo.gamma={gamma}")
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0]
    terminated = [False, False, True, False, False]  # a 3-step episode, then a 2-step one
    batch = zero_action_episode(env, rewards, terminated)
    data, keep = learner.process_batch(batch), learner.kept(batch)
    assert keep.all()
    r = data.get(("next", "agents", "reward"))[0, :, 0, 0]
    expected = [1 + gamma * 2 + gamma**2 * 4, 2 + gamma * 4, 4.0, 8 + gamma * 16, 16.0]
    torch.testing.assert_close(r, torch.tensor(expected))
    steps = data.get(STEPS_KEY)[0, :, 0, 0]
    assert steps.tolist() == [3, 2, 1, 2, 1]
    term = data.get(("next", "agents", "terminated"))[0, :, 0, 0]
    assert term.tolist() == [True, True, True, False, False]
    # each next observation is the one the window ends on
    next_obs = batch.get(("next", OBS_KEY))[0]
    torch.testing.assert_close(data.get(("next", OBS_KEY))[0], next_obs[[2, 2, 2, 4, 4]])
    # the critic's target: sum + gamma^k Q'(s_{t+k}, mu'(s_{t+k})) unless terminated
    flat = data.reshape(-1)
    loss = learner.loss
    target = loss.value_estimator.value_estimate(
        flat.clone(), target_params=loss._cached_target_params
    )
    with torch.no_grad(), loss.target_actor_network_params.to_module(loss.actor_network):
        nxt = loss.actor_network(flat.get("next").clone())
    with torch.no_grad(), loss.target_value_network_params.to_module(loss.value_network):
        q_next = loss.value_network(nxt).get(VALUE_KEY)[:, 0, 0]
    k = torch.tensor([3.0, 2.0, 1.0, 2.0, 1.0])
    alive = torch.tensor([0.0, 0.0, 0.0, 1.0, 1.0])
    hand = torch.tensor(expected) + gamma**k * alive * q_next
    torch.testing.assert_close(target[:, 0, 0], hand)


def test_one_step_stores_the_batch_unchanged():
    learner, env = small_learner("algo.n_steps=1")
    batch = zero_action_episode(env, [1.0, 2.0, 3.0], [False, False, False])
    data, _ = learner.process_batch(batch), learner.kept(batch)
    torch.testing.assert_close(
        data.get(("next", "agents", "reward")), batch.get(("next", "agents", "reward"))
    )
    assert STEPS_KEY not in data.keys(True)


@pytest.mark.parametrize(
    "overrides, stores_state",
    [((), False), (("algo.critic_input=state",), True), (("algo=matd3",), False)],
)
def test_the_buffer_keeps_the_state_only_for_a_critic_that_reads_it(overrides, stores_state):
    learner, env = small_learner(*overrides)
    batch = zero_action_episode(env, [1.0, 2.0, 3.0], [False, False, False])
    learner.update(batch, frames=batch.numel())
    keys = set(learner.buffer.storage._storage.keys(True, True))
    assert (("state" in keys) and (("next", "state") in keys)) == stores_state
    assert ("next", *OBS_KEY) in keys and ACTION_KEY in keys
    total, _ = learner.step_losses(learner.buffer.sample(2))  # the loss finds what it reads
    assert torch.isfinite(total)


def test_team_critic_is_one_q_for_every_agent_and_reads_every_action():
    env = EffectiveCoverageEnv(n_envs=5, seed=0, observation="team")
    critic = make_critic(env, 16, 2, share_params=True)
    td = env.reset()
    action = torch.rand(5, env.n_agents, 2, requires_grad=True)
    td.set(ACTION_KEY, action)
    q = critic(td).get(VALUE_KEY)
    assert q.shape == (5, env.n_agents, 1)
    assert torch.equal(q, q[:, :1].expand_as(q))
    (grad,) = torch.autograd.grad(q[:, 0].sum(), action)
    assert torch.all(grad.abs().sum((0, 2)) > 0)


def test_random_actions_cover_the_box_while_active_and_keep_their_state():
    spec = EffectiveCoverageEnv(n_envs=1).full_action_spec_unbatched[ACTION_KEY]
    warmup = RandomActions(spec, active=True)
    td = TensorDict({ACTION_KEY: torch.zeros(4000, 4, 2)}, [4000])
    action = warmup(td.clone()).get(ACTION_KEY)
    assert action.min() >= -1 and action.max() <= 1
    np.testing.assert_allclose(action.mean().item(), 0.0, atol=0.02)
    np.testing.assert_allclose(action.var().item(), 1 / 3, atol=0.02)  # uniform on [-1, 1]
    warmup.active = False
    assert torch.equal(warmup(td.clone()).get(ACTION_KEY), td.get(ACTION_KEY))
    other = RandomActions(spec, active=True)
    other.load_state_dict(warmup.state_dict())
    assert other.active is False


def test_the_learner_explores_uniformly_for_the_first_random_frames():
    learner, env = small_learner("algo.random_frames=100")
    assert learner.warmup.active
    batch = zero_action_episode(env, [0.0] * 3, [False] * 3)
    learner.update(batch, frames=50)
    assert learner.warmup.active
    learner.update(batch, frames=100)
    assert not learner.warmup.active


def _pull_critic(constant: float | None = None):
    """Q = -sum_i ||x_i + a_i - p_0||^2 (every agent pulled to PoI 0), or a constant."""

    def q(agents, pois, action):
        if constant is not None:
            value = torch.full(agents.shape[:-2], constant) + 0 * action.sum((-1, -2))
        else:
            value = -(agents + action - pois[..., :1, :]).square().sum((-1, -2))
        return value[..., None, None].expand(*agents.shape[:-1], 1)

    return TensorDictModule(
        q, in_keys=[("agents", "position"), ("pois", "position"), ACTION_KEY], out_keys=[VALUE_KEY]
    )


def test_diagnostics_read_a_critic_that_points_at_the_poi_and_one_that_is_biased():
    env = EffectiveCoverageEnv(
        n_envs=8,
        seed=0,
        n_agents=2,
        n_pois=1,
        n_nearest_pois=1,
        observation="local",
        action_mode="waypoint",
    )
    batch = env.rollout(10, break_when_any_done=False)
    reward = torch.full((8, 10, 2, 1), 0.5)
    diag = critic_diagnostics(ZeroActor(), _pull_critic(), batch, reward, 0.9, env.params)
    assert diag["diag/grad_cosine"] == pytest.approx(1.0, abs=1e-5)
    assert diag["diag/aim_cosine"] == 0.0  # a hovering actor aims nowhere
    assert diag["diag/saturation"] == 0.0 and diag["diag/action_norm"] == 0.0
    # a constant Q of 3 against Monte-Carlo returns of 0.5 sum_k 0.9^k (first half, t < 5)
    biased = critic_diagnostics(ZeroActor(), _pull_critic(3.0), batch, reward, 0.9, env.params)
    mc = np.mean([0.5 * sum(0.9**k for k in range(10 - t)) for t in range(5)])
    assert biased["diag/mc_return"] == pytest.approx(mc, rel=1e-5)
    assert biased["diag/q_bias"] == pytest.approx(3.0 - mc, rel=1e-5)


def test_n_steps_below_one_fails_naming_the_key():
    with pytest.raises(ValueError, match="n_steps"):
        small_learner("algo.n_steps=0")


@pytest.mark.parametrize("critic_input", ["agent_sum", "agent_sum_joint"])
def test_additive_critic_ignores_the_agents_order(critic_input):
    env = EffectiveCoverageEnv(n_envs=6, seed=0, observation="team", action_mode="cartesian")
    critic = make_critic(env, 16, 2, share_params=False, critic_input=critic_input)
    td = env.rollout(3, break_when_any_done=False)[:, -1]
    td.set(ACTION_KEY, torch.rand(6, env.n_agents, 2) * 2 - 1)
    q = critic(td.clone()).get(VALUE_KEY)
    assert torch.equal(q, q[:, :1].expand_as(q))  # one team value
    if critic_input == "agent_sum":  # a sum over agents: any order of them gives the same Q
        perm = torch.tensor([2, 0, 3, 1])
        shuffled = td.clone()
        shuffled.set(OBS_KEY, td.get(OBS_KEY)[:, perm])
        shuffled.set(ACTION_KEY, td.get(ACTION_KEY)[:, perm])
        torch.testing.assert_close(critic(shuffled).get(VALUE_KEY), q)


@pytest.mark.parametrize(
    ("overrides", "joint"),
    [
        (["env.connectivity_penalty=-1"], True),  # CCA
        ([], True),  # NCA: the same critic
        (["env.connectivity_penalty=-1", "algo.critic_input=agent_sum"], False),
        (["algo.critic_input=agent_sum"], False),
        (["env.connectivity_penalty=-1", "model=set", "env.observation=entities"], True),  # pooled
        (["model=set", "env.observation=entities"], True),
    ],
)
def test_the_joint_term_follows_critic_input_alone_not_p_star(overrides, joint):
    critic = small_learner(*overrides)[0].critic
    assert (critic.module.joint is not None) == joint


def test_unknown_critic_input_fails_naming_the_key():
    with pytest.raises(ValueError, match=r"algo.critic_input='joint' is not one of"):
        small_learner("algo.critic_input=joint")


def test_additive_critic_gives_each_agent_the_gradient_of_its_own_term():
    env = EffectiveCoverageEnv(n_envs=4, seed=0, observation="local", action_mode="cartesian")
    critic = make_critic(env, 16, 2, share_params=False, critic_input="agent_sum")

    def grad_of_agent_0(obs):
        action = torch.zeros(4, env.n_agents, 2, requires_grad=True)
        td = env.reset().set(OBS_KEY, obs).set(ACTION_KEY, action)
        (grad,) = torch.autograd.grad(critic(td).get(VALUE_KEY)[:, 0].sum(), action)
        return grad[:, 0]

    obs = env.reset().get(OBS_KEY)
    base = grad_of_agent_0(obs)
    others = obs.clone()
    others[:, 1:] += 3.0  # the other agents' views change: agent 0's gradient does not
    torch.testing.assert_close(grad_of_agent_0(others), base)
    own = obs.clone()
    own[:, 0] += 3.0  # its own view changes: so does its gradient
    assert not torch.allclose(grad_of_agent_0(own), base)


@pytest.mark.parametrize(
    "algo,extra",
    [
        ("maddpg", MADDPG_TINY),
        ("matd3", MADDPG_TINY),
        ("masac", [*OFF_POLICY_TINY, "algo.actor_warmup_frames=40"]),  # sac: actor and alpha
    ],  # step in the second batch, whose actions the stochastic actor samples
)
def test_each_algo_trains_two_batches_and_resumes_to_the_same_numbers(tmp_path, algo, extra):
    import json

    from trainers.maddpg import train

    cfg = compose_cfg("maddpg", "+experiment=cca", f"algo={algo}", *extra, "algo.random_frames=40")
    full, resumed = train_and_resume(train, cfg, tmp_path)
    assert (tmp_path / "full" / "policy.pt").is_file()
    assert json.loads((tmp_path / "full" / "summary.json").read_text())["frames"] == 80
    for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
        assert resumed[key] == full[key]
    # the command line of the README: resume= alone, whatever algorithm the run trained
    from trainers.config import TrainConfig
    from trainers.resume import resumed_config

    bare = compose_cfg("maddpg", f"resume={tmp_path / 'full' / 'checkpoints'}")
    restored = resumed_config(bare, TrainConfig)
    assert OmegaConf.to_container(restored.algo) == OmegaConf.to_container(cfg.algo)


def test_unknown_algo_or_delay_fails_naming_the_key():
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException, match="algo"):
        compose_cfg("maddpg", "algo=maddpgg")
    with pytest.raises(ValueError, match="algo.policy_delay"):
        small_learner("algo=matd3", "algo.policy_delay=0")
    with pytest.raises(ValueError, match="algo=matd3 needs a critic on the observations"):
        small_learner("algo=matd3", "algo.critic_input=state")


def test_a_bad_noise_annealing_fails_naming_the_key():
    with pytest.raises(ValueError, match="algo.noise_annealing_frames=0 is not allowed"):
        small_learner("algo.noise_annealing_frames=0")


def test_noise_anneals_linearly_in_frames_one_batch_at_a_time():
    # 4 envs x 10 steps = 40 frames a batch; 0.8 -> 0.1 over 100 frames: 0.8 - 0.7 * 40k / 100
    learner, _ = small_learner(
        "algo.n_envs=4",
        "env.max_steps=10",
        "algo.noise_sigma_init=0.8",
        "algo.noise_sigma_end=0.1",
        "algo.noise_annealing_frames=100",
    )
    sigmas = [learner.after_batch(40)["train/sigma"] for _ in range(4)]
    assert sigmas == pytest.approx([0.52, 0.24, 0.1, 0.1], abs=1e-6)


def test_the_target_update_moves_every_target_tau_of_the_way_to_its_source():
    learner, _ = small_learner()
    loss, tau = learner.loss, learner.algo.tau
    pairs = [
        (loss.actor_network_params, loss.target_actor_network_params),
        (loss.value_network_params, loss.target_value_network_params),
    ]
    with torch.no_grad():  # the parameters away from their targets (buffers are fixed)
        for source, _ in pairs:
            for name in source.keys(True, True):
                if isinstance(source[name], torch.nn.Parameter):
                    source[name].add_(torch.randn_like(source[name]))
    before = [t.detach().clone() for _, t in pairs]
    learner.target_update.step()
    moved = 0
    for (source, target), old in zip(pairs, before, strict=True):
        for name in source.keys(True, True):
            if isinstance(source[name], torch.nn.Parameter):
                expected = old[name] + tau * (source[name].detach() - old[name])
                torch.testing.assert_close(target[name], expected, rtol=0, atol=1e-6)
                moved += 1
            else:
                torch.testing.assert_close(target[name], old[name], rtol=0, atol=0)
    assert moved == len(list(learner.actor.parameters())) + len(learner.critic_params)


def test_the_shared_actor_is_an_mlp_on_each_agents_own_row():
    from torchrl.modules import MLP, MultiAgentMLP

    from trainers.models.actors import agent_mlp
    from trainers.models.common import Tanh

    env = EffectiveCoverageEnv(n_envs=3, seed=0)
    torch.manual_seed(0)
    shared = agent_mlp(env, 5, 2, 16, 2, share_params=True)
    assert isinstance(shared, MLP)
    reference = MultiAgentMLP(
        5,
        2,
        env.params.n_agents,
        centralized=False,
        share_params=True,
        depth=2,
        num_cells=16,
        activation_class=Tanh,
    )
    reference.params.update_(TensorDict.from_module(shared).data)  # the same weights
    obs = torch.randn(7, env.params.n_agents, 5)
    torch.testing.assert_close(shared(obs), reference(obs), rtol=0, atol=0)
    moved = obs.clone()
    moved[:, 1] += 1.0  # agent 1's input alone changes: agent 1's output alone changes
    changed = (shared(moved) != shared(obs)).any(-1)
    assert changed[:, 1].all() and not changed[:, [0, 2, 3]].any()
    unshared = agent_mlp(env, 5, 2, 16, 2, share_params=False)
    assert isinstance(unshared, MultiAgentMLP) and not unshared.share_params


def test_the_hidden_tanh_and_its_gradient_match_torch_tanh_plain_and_under_vmap():
    from trainers.models.common import Tanh

    x = torch.linspace(-6.0, 6.0, 24, dtype=torch.float32).reshape(2, 12)
    grad = torch.linspace(-1.0, 1.0, 24).reshape(2, 12)
    reference = x.clone().requires_grad_(True)
    torch.tanh(reference).backward(grad)
    plain = x.clone().requires_grad_(True)
    Tanh()(plain).backward(grad)
    batched = x.clone().requires_grad_(True)
    torch.vmap(Tanh())(batched).backward(grad)  # the unshared agents' networks run so
    for ours in (plain, batched):
        torch.testing.assert_close(ours.grad, reference.grad, rtol=0, atol=1e-6)
    with torch.no_grad():
        torch.testing.assert_close(Tanh()(x), torch.tanh(x), rtol=0, atol=1e-6)

"""The MAPPO trainer and the parts both trainers share (trainers.loop), on tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import torch.distributions as D
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from effcov import EffectiveCoverageEnv
from effcov.evaluation import evaluate_policy
from effcov.keys import (
    ACTION_KEY,
    LOG_PROB_KEY,
    OBS_KEY,
    STATE_VALUE_KEY,
)
from effcov.observations import feature_start
from tests.tiny_runs import CONF_DIR, MAPPO_TINY, compose_cfg, train_and_resume
from trainers.algorithms.mappo import BATCH_KEYS, MAPPOLearner
from trainers.loop import collection_env
from trainers.mappo import train
from trainers.models import load_policy, make_actor, make_stochastic_actor, make_team_value
from trainers.models.pointer import (
    PointerActorNet,
    PointerChoice,
    SlotScorer,
    pointer_slots,
    slot_inputs,
)
from trainers.reward import learner_reward


@pytest.mark.parametrize("experiment,penalty", [("cca", -1.0), ("nca", 0.0)])
def test_mappo_trains_end_to_end_and_writes_what_maddpg_writes(tmp_path, experiment, penalty):
    cfg = compose_cfg("mappo", f"+experiment={experiment}", *MAPPO_TINY, "env.observation=team")
    assert cfg.env.connectivity_penalty == penalty
    summary = train(cfg, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["return"] == pytest.approx(summary["return"])
    # 2 batches of 40 frames, 2 epochs of 40 // 20 = 2 minibatches each
    assert on_disk["frames"] == 80 and on_disk["updates"] == 2 * 2 * 2
    assert list((tmp_path / "checkpoints").iterdir())
    assert (tmp_path / experiment / "scalars" / "loss" / "entropy.csv").is_file()
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert policy(env.reset())[ACTION_KEY].abs().max() <= 1.0


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["algo.connectivity_ramp=1"],
    ],
)
def test_mappo_resumed_run_gives_the_same_numbers_as_an_uninterrupted_one(tmp_path, extra):
    # with the ramp the resumed run charges its second batch the same share of p* (1/2)
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, *extra)
    full, resumed = train_and_resume(train, cfg, tmp_path)
    for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
        assert resumed[key] == full[key]
    a = torch.load(tmp_path / "full" / "policy.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "resumed" / "policy.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")))
def test_every_experiment_composes_for_mappo(name):
    cfg = compose_cfg("mappo", f"+experiment={name}")
    assert cfg.experiment_name == name and cfg.algo.epochs >= 1
    OmegaConf.to_container(cfg, resolve=True)


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF_DIR / "ablation").glob("*.yaml")))
def test_each_ablation_switches_off_exactly_one_choice_of_the_warm_preset(name):
    default = OmegaConf.to_container(compose_cfg("mappo", "+experiment=cca_warm"), resolve=True)
    cfg = OmegaConf.to_container(
        compose_cfg("mappo", "+experiment=cca_warm", f"+ablation={name}"), resolve=True
    )
    changed = {
        f"{group}.{key}"
        for group in ("env", "algo")
        for key in default[group]
        if cfg[group][key] != default[group][key]
    } | ({"pretrain"} if cfg["pretrain"] != default["pretrain"] else set())
    expected = {
        "none": set(),
        "no_warm_start": {"pretrain"},
        "no_team_target": {"env.observation"},
        "no_team_observation": {"env.observation"},
        "paper_observation": {"env.observation"},
        "polar_action": {"env.action_mode"},
        "no_pois_in_state": {"env.state"},
        "no_boundary_penalty": {"algo.boundary_penalty"},
        "no_reward_scale": {"algo.reward_scale"},
    }
    assert changed == expected[name]


def _env(**kw):
    return EffectiveCoverageEnv(n_envs=3, seed=0, observation="team", **kw)


@pytest.mark.parametrize("share", [False, True])
def test_stochastic_actor_reads_only_its_own_observation(share):
    env = _env()
    actor = make_stochastic_actor(env, 16, 2, share_params=share)
    td = env.reset()
    loc = actor(td.clone())["agents", "loc"]
    td[OBS_KEY][:, 1] += 5.0  # change agent 1's observation only
    moved = actor(td)["agents", "loc"]
    torch.testing.assert_close(moved[:, [0, 2, 3]], loc[:, [0, 2, 3]])
    assert not torch.allclose(moved[:, 1], loc[:, 1])


def test_the_teammates_actor_reads_every_teammate_and_follows_a_relabelling_of_the_team():
    env = _env()
    torch.manual_seed(0)
    actor = make_stochastic_actor(env, 16, 2, share_params=True, architecture="teammates")
    with torch.no_grad():  # weights away from the small initial output layer
        for p in actor.parameters():
            p.normal_(0, 0.5)
    td = env.reset()
    loc = actor(td.clone())["agents", "loc"]
    moved_td = td.clone()
    moved_td[OBS_KEY][:, 1] += 5.0  # agent 1's observation only: every agent's action moves
    moved = actor(moved_td)["agents", "loc"]
    assert all(not torch.allclose(moved[:, i], loc[:, i]) for i in range(4))
    # relabel the agents i -> i + 1 (mod 4): the actions are relabelled the same way, since
    # each agent reads its teammates in index order from its own
    rolled = td.clone()
    rolled[OBS_KEY] = td[OBS_KEY].roll(1, dims=1)
    torch.testing.assert_close(actor(rolled)["agents", "loc"], loc.roll(1, dims=1))


def test_mappo_trains_the_teammates_actor_and_its_policy_file_loads(tmp_path):
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, "model=teammates")
    train(cfg, tmp_path)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    state = torch.load(tmp_path / "policy.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(policy.state_dict()[k], v) for k, v in state.items())
    width = env.observation_spec[OBS_KEY].shape[-1]  # the first layer reads N observations
    first = next(p for p in policy.parameters() if p.dim() == 2)
    assert first.shape[-1] == 4 * width


def _point_at(actor, slot: int) -> None:
    """Make a pointer actor's MLP output a large logit for ``slot`` and nothing else."""
    *_, weight, bias = (p for name, p in actor.named_parameters() if ".mlp." in name)
    with torch.no_grad():
        weight.zero_()
        bias.zero_()
        bias[slot] = 20.0


def _two_poi_layout():
    """Four agents, the team's two PoIs in each agent's own order: the env, its reset, the
    agents, the PoIs and each agent's PoI index per slot."""
    obs = ["own_position", "agents_in_range", "team_centroid", "team_pois_own_order"]
    env = EffectiveCoverageEnv(
        n_envs=1, seed=0, observation=obs, action_mode="waypoint", n_pois=3, n_nearest_pois=2
    )
    agents = torch.tensor([[[1.0, 1.0], [2.6, 1.0], [1.0, 2.5], [2.0, 2.0]]])
    pois = torch.tensor([[[1.5, 1.5], [3.0, 1.0], [9.0, 9.0]]])
    td = env.reset(TensorDict({"agents": {"position": agents}, "pois": {"position": pois}}, [1]))
    # by hand: the team's two PoIs nearest the centroid (1.65, 1.625) are PoIs 0 and 1; agent 1
    # (at (2.6, 1)) has PoI 1 nearest, the others PoI 0
    nearest = torch.tensor([[0, 1], [1, 0], [0, 1], [0, 1]])
    return env, td, agents, pois, nearest


def test_the_pointer_actor_heads_for_the_poi_it_points_at():
    env, td, agents, pois, nearest = _two_poi_layout()
    actor = make_stochastic_actor(env, 16, 2, share_params=True, architecture="pointer")
    for slot in (0, 1):
        _point_at(actor, slot)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            action = actor(td.clone())[ACTION_KEY]
        target = agents + env.params.waypoint_range * action  # the waypoint
        torch.testing.assert_close(target, pois[:, nearest[:, slot]], atol=1e-4, rtol=0)


def test_the_pointer_actor_needs_a_poi_list_and_a_reach():
    full = EffectiveCoverageEnv(
        n_envs=1, seed=0, observation="full", information="global", action_mode="waypoint"
    )
    with pytest.raises(ValueError, match="model=pointer needs one of"):
        make_stochastic_actor(full, 16, 2, True, architecture="pointer")
    with pytest.raises(ValueError, match="model=pointer needs env.action_mode"):
        make_stochastic_actor(_env(action_mode="polar"), 16, 2, True, architecture="pointer")


def test_the_choice_actor_heads_for_the_poi_it_chooses():
    env, td, agents, pois, nearest = _two_poi_layout()
    actor = make_stochastic_actor(
        env, 16, 2, share_params=True, architecture="pointer_choice", init_scale=0.05
    )
    for slot in (0, 1):
        _point_at(actor, slot)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            action = actor(td.clone())[ACTION_KEY]
        target = agents + env.params.waypoint_range * action
        torch.testing.assert_close(target, pois[:, nearest[:, slot]], atol=1e-4, rtol=0)
        with set_exploration_type(ExplorationType.RANDOM):  # logit 20: always that slot
            action = actor(td.clone())[ACTION_KEY]
        target = agents + env.params.waypoint_range * action
        assert (target - pois[:, nearest[:, slot]]).norm(dim=-1).max() < 0.6


def test_the_choice_actor_without_correction_heads_for_the_chosen_poi_itself():
    env, td, agents, pois, nearest = _two_poi_layout()
    kw = dict(share_params=True, architecture="pointer_choice", correction=False)
    actor = make_stochastic_actor(env, 16, 2, **kw)
    *_, bias = (p for name, p in actor.named_parameters() if ".mlp." in name)
    assert bias.shape[-1] == env.params.n_nearest_pois  # the logits alone
    for slot in (0, 1):
        _point_at(actor, slot)
        with torch.no_grad():
            bias[2:] = 0.5  # beyond the logits: nothing is left to move the waypoint
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            action = actor(td.clone())[ACTION_KEY]
        target = agents + env.params.waypoint_range * action
        torch.testing.assert_close(target, pois[:, nearest[:, slot]], atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="model.correction=false is for model=pointer_choice"):
        make_stochastic_actor(env, 16, 2, True, architecture="pointer", correction=False)


def test_the_masked_choice_actor_skips_covered_slots_and_hovers_only_when_all_are():
    env, td, agents, pois, nearest = _two_poi_layout()
    kw = dict(share_params=True, architecture="pointer_choice", correction=False)
    masked = make_stochastic_actor(
        env, 16, 2, mask_covered=True, init_scale=0.02, min_scale=0.01, **kw
    )
    plain = make_stochastic_actor(env, 16, 2, **kw)
    start, k = pointer_slots(env.params)
    obs = td[OBS_KEY].clone()
    obs[..., start + 3 : start + 3 * k] = 0.0  # slot 1 of every agent shown covered (zeros)
    one_left = td.clone().set(OBS_KEY, obs)
    for actor in (masked, plain):
        _point_at(actor, 1)  # the logits prefer the covered slot
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        skip = masked(one_left.clone())[ACTION_KEY]
        hover = plain(one_left.clone())[ACTION_KEY]
    target = agents + env.params.waypoint_range * skip
    torch.testing.assert_close(target, pois[:, nearest[:, 0]], atol=1e-4, rtol=0)
    torch.testing.assert_close(hover, torch.zeros_like(hover), atol=1e-6, rtol=0)
    with set_exploration_type(ExplorationType.RANDOM):  # slot 1 has probability 0
        sampled = masked(one_left.expand(64).clone())[ACTION_KEY]
    miss = agents + env.params.waypoint_range * sampled - pois[:, nearest[:, 0]]
    assert miss.norm(dim=-1).max() < 0.3  # hovering would miss by 0.4 (agent 1) to 0.7
    obs[..., start : start + 3 * k] = 0.0  # every slot covered: the masked actor hovers too
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        action = masked(td.clone().set(OBS_KEY, obs))[ACTION_KEY]
    torch.testing.assert_close(action, torch.zeros_like(action), atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="model.mask_covered=true is for model=pointer_choice"):
        make_stochastic_actor(env, 16, 2, True, architecture="pointer", mask_covered=True)


def test_pointer_choice_log_prob_is_the_squashed_mixture_density():
    gen = torch.Generator().manual_seed(0)
    loc = torch.randn(5, 3, 2, generator=gen, dtype=torch.float64)  # 5 agents, K = 3 slots
    scale = torch.rand(2, generator=gen, dtype=torch.float64) + 0.2
    logits = torch.randn(5, 3, generator=gen, dtype=torch.float64)
    dist = PointerChoice(loc, scale.expand(5, 3, 2), logits)
    reference = D.TransformedDistribution(
        D.MixtureSameFamily(
            D.Categorical(logits=logits), D.Independent(D.Normal(loc, scale.expand(5, 3, 2)), 1)
        ),
        [D.TanhTransform()],
    )
    action = torch.rand(5, 2, generator=gen, dtype=torch.float64) * 1.8 - 0.9
    torch.testing.assert_close(dist.log_prob(action), reference.log_prob(action))
    # the deterministic action is the likeliest slot's tanh(loc)
    best = logits.argmax(-1)
    torch.testing.assert_close(dist.deterministic_sample, torch.tanh(loc[torch.arange(5), best]))


def test_pointer_choice_samples_each_slot_as_often_as_its_probability():
    loc = torch.tensor([[[2.0, 0.0], [-2.0, 0.0]]])  # slot 0 to the right, slot 1 to the left
    logits = torch.log(torch.tensor([[0.8, 0.2]]))
    torch.manual_seed(0)
    action = PointerChoice(loc, torch.full_like(loc, 0.05), logits).sample((20000,))
    assert abs(float((action[..., 0] > 0).double().mean()) - 0.8) < 0.01


@pytest.mark.parametrize(
    "key,value,shown",
    [
        ("correction", "false", "False"),
        ("mask_covered", "false", "False"),
        ("choice_logits", "per_slot", "per_slot"),
    ],
)
def test_a_choice_setting_without_the_choice_actor_is_named_and_leaves_no_run_dir(
    tmp_path, key, value, shown
):
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, f"model.{key}={value}")
    with pytest.raises(ValueError, match=f"model.{key}={shown} is for model=pointer_choice"):
        train(cfg, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def _slot_choice_env(n_envs: int = 16) -> EffectiveCoverageEnv:
    observation = ["own_position", "team_pois_own_order", "team_pois_open"]
    return EffectiveCoverageEnv(
        n_envs=n_envs, seed=0, observation=observation, action_mode="waypoint", n_nearest_pois=3
    )


def test_the_slot_scorer_holds_the_first_open_slot_rule_in_a_few_weights():
    env = _slot_choice_env()
    actor = make_stochastic_actor(
        env, 16, 2, True, architecture="pointer_choice", correction=False, choice_logits="per_slot"
    )
    (scorer,) = (m for m in actor.modules() if isinstance(m, SlotScorer))
    k = env.params.n_nearest_pois
    with torch.no_grad():  # hidden unit 0 = open - 0.1 rank; the logit is tanh of it
        for p in scorer.parameters():
            p.zero_()
        scorer.slot.weight[0, 3] = 1.0  # each slot's columns: offset x, y, deficit, open
        scorer.slot.weight[0, 4:] = -0.1 * torch.arange(k)
        scorer.out.weight[0, 0] = 1.0
    td = env.reset()
    gen = torch.Generator().manual_seed(0)
    obs = td[OBS_KEY].clone()
    open_start = feature_start("team_pois_open", env.params)
    flags = (torch.rand(*obs.shape[:-1], k, generator=gen) < 0.4).float()
    obs[..., open_start : open_start + k] = flags
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        action = actor(td.set(OBS_KEY, obs))[ACTION_KEY]
    start, _ = pointer_slots(env.params)
    reach = env.params.waypoint_range
    for b, i in np.ndindex(*obs.shape[:2]):  # the rule, slot by slot
        row = flags[b, i].tolist()
        first = row.index(1.0) if 1.0 in row else 0
        offset = obs[b, i, start + 3 * first : start + 3 * first + 2]
        expected = (offset / reach).clamp(-PointerActorNet.LIMIT, PointerActorNet.LIMIT)
        torch.testing.assert_close(action[b, i], expected, atol=1e-5, rtol=0)
    assert 0 < float(flags.sum(-1).eq(0).float().mean()) < 1  # some agents see no open slot


def test_a_slot_score_reads_its_own_slot_and_the_context_alone():
    env = _slot_choice_env()
    columns = slot_inputs(env.params)
    assert len(columns) == 3 * 4  # K = 3 slots of offset, deficit and the open flag
    scorer = SlotScorer(columns, n_slots=3, hidden_units=8)
    torch.nn.init.normal_(scorer.out.weight)
    gen = torch.Generator().manual_seed(0)
    obs = torch.randn(6, env.observation_spec[OBS_KEY].shape[-1], generator=gen)
    context = torch.randn(6, 8, generator=gen)
    changed = obs.clone()
    changed[:, columns[4:8]] += 1.0  # slot 1's columns
    before, after = scorer(obs, context), scorer(changed, context)
    torch.testing.assert_close(after[:, [0, 2]], before[:, [0, 2]])
    assert (after[:, 1] - before[:, 1]).abs().min() > 0
    free = [c for c in range(obs.shape[-1]) if c not in columns]
    elsewhere = obs.clone()
    elsewhere[:, free] += 1.0  # outside the slots: only through the context
    torch.testing.assert_close(scorer(elsewhere, context), before)


def test_mappo_trains_the_slot_scored_choice_and_its_file_rebuilds_it(tmp_path):
    extra = ["model=pointer_choice", "model.choice_logits=per_slot", "model.correction=false"]
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, *extra)
    train(cfg, tmp_path)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    (net,) = (m for m in policy.modules() if isinstance(m, PointerActorNet))
    assert isinstance(net.scorer, SlotScorer)
    assert net.scorer.columns.tolist() == slot_inputs(env.params)
    cfg.model.choice_logits = "attention"
    with pytest.raises(ValueError, match=r"model.choice_logits='attention'; allowed: \('flat'"):
        MAPPOLearner(cfg, env)


def test_pointer_choice_is_mappo_only_with_a_state_independent_spread():
    env = EffectiveCoverageEnv(
        n_envs=1, seed=0, observation="team", action_mode="waypoint", n_nearest_pois=3
    )
    with pytest.raises(ValueError, match="MAPPO only"):
        make_actor(env, 16, 2, True, architecture="pointer_choice")
    with pytest.raises(ValueError, match="model=pointer_choice needs a state-independent"):
        make_stochastic_actor(
            env, 16, 2, True, architecture="pointer_choice", state_dependent_scale=True
        )


@pytest.mark.parametrize(
    "model,correction", [("pointer", None), ("pointer_choice", True), ("pointer_choice", False)]
)
def test_mappo_trains_the_pointer_actor_and_its_policy_file_loads(tmp_path, model, correction):
    extra = [] if correction is None else [f"model.correction={str(correction).lower()}"]
    extra += ["model.mask_covered=true"] if correction is False else []
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, f"model={model}", *extra)
    train(cfg, tmp_path)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    # the file rebuilds a pointer actor: K logits and the 2 pre-activations of the correction
    nets = [m for m in policy.modules() if isinstance(m, PointerActorNet)]
    assert len(nets) == 1 and nets[0].choice == (model == "pointer_choice")
    assert nets[0].correction == (correction is not False)
    assert nets[0].mask_covered == (correction is False)
    *_, bias = (p for name, p in policy.named_parameters() if ".mlp." in name)
    assert bias.shape[-1] == env.params.n_nearest_pois + (0 if correction is False else 2)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        assert policy(env.reset())[ACTION_KEY].abs().max() <= 1.0


def test_stochastic_actor_samples_in_the_box_and_is_tanh_loc_when_deterministic():
    env = _env()
    actor = make_stochastic_actor(env, 16, 2, share_params=True, init_scale=2.0)
    td = env.reset()
    with set_exploration_type(ExplorationType.RANDOM):
        sampled = actor(td.clone())
    assert sampled[ACTION_KEY].abs().max() <= 1.0
    # the log-density of each agent's action, by numpy: a Gaussian at atanh(a), less the
    # tanh's log-Jacobian log(1 - a^2), summed over the two action dimensions
    a, loc, scale = (
        sampled.get(k).detach().double().numpy()
        for k in (ACTION_KEY, ("agents", "loc"), ("agents", "scale"))
    )
    pre = np.arctanh(a)
    gauss = -0.5 * ((pre - loc) / scale) ** 2 - np.log(scale) - 0.5 * np.log(2 * np.pi)
    expected = (gauss - np.log1p(-(a**2))).sum(-1)
    np.testing.assert_allclose(sampled[LOG_PROB_KEY].detach().numpy(), expected, atol=1e-4)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        det = actor(td.clone())
    torch.testing.assert_close(det[ACTION_KEY], torch.tanh(det["agents", "loc"]))


def test_evaluate_policy_samples_the_actor_only_when_asked():
    env = _env()
    actor = make_stochastic_actor(env, 16, 2, share_params=True, init_scale=2.0)
    params = {"observation": "team"}
    _, det = evaluate_policy(actor, params, episodes=2, seed=0)
    runs = []
    for seed in (0, 0, 1):
        torch.manual_seed(seed)
        runs.append(evaluate_policy(actor, params, episodes=2, seed=0, deterministic=False)[1])
    # the deterministic rollout is tanh(loc); a sampled one is not, and repeats with the seed
    loc = ("agents", "loc")
    torch.testing.assert_close(det[ACTION_KEY], torch.tanh(det[loc]))
    assert not torch.allclose(runs[0][ACTION_KEY], torch.tanh(runs[0][loc]))
    torch.testing.assert_close(runs[0][ACTION_KEY], runs[1][ACTION_KEY])
    assert not torch.allclose(runs[0][ACTION_KEY], runs[2][ACTION_KEY])


def _team_normal_log_density(loc, scale, rho, action):
    """numpy: the joint log-density of tanh-squashed actions whose pre-tanh values are
    Gaussian with covariance sigma_i sigma_k ((1 - rho) [i = k] + rho) per action dimension."""
    n = loc.shape[0]
    pre = np.arctanh(action)
    total = -np.log(1.0 - np.tanh(pre) ** 2).sum()
    for dim in range(loc.shape[1]):
        sigma = scale[:, dim]
        cov = np.outer(sigma, sigma) * ((1.0 - rho) * np.eye(n) + rho)
        diff = pre[:, dim] - loc[:, dim]
        _, logdet = np.linalg.slogdet(cov)
        total += -0.5 * (diff @ np.linalg.solve(cov, diff) + logdet + n * np.log(2 * np.pi))
    return total


def test_action_spread_never_goes_below_its_floor():
    env = _env()
    actor = make_stochastic_actor(env, 16, 2, share_params=True, init_scale=0.5, min_scale=0.1)
    spread = actor(env.reset())["agents", "scale"]
    torch.testing.assert_close(spread, torch.full_like(spread, 0.5))
    for module in actor.modules():
        if hasattr(module, "state_independent_scale"):
            module.state_independent_scale.data.fill_(-20.0)  # exp(-20) << 0.1
    spread = actor(env.reset())["agents", "scale"]
    torch.testing.assert_close(spread, torch.full_like(spread, 0.1))
    with pytest.raises(ValueError, match="min_scale"):
        make_stochastic_actor(env, 16, 2, share_params=True, init_scale=0.1, min_scale=0.5)


def test_team_value_is_one_value_of_the_state_for_every_agent():
    env = _env(state="positions_coverage_pois")
    value = make_team_value(env, 16, 2)
    td = env.reset()
    out = value(td.clone())[STATE_VALUE_KEY]
    assert out.shape == (3, 4, 1)
    torch.testing.assert_close(out, out[:, :1].expand(3, 4, 1))
    td[OBS_KEY] += 3.0  # observations are not the value's input
    torch.testing.assert_close(value(td.clone())[STATE_VALUE_KEY], out)
    td["state"] += 1.0
    assert not torch.allclose(value(td)[STATE_VALUE_KEY], out)


def test_boundary_penalty_is_added_only_at_the_step_that_leaves_the_boundary():
    env = _env()
    reward = torch.full((2, 3, 4, 1), 0.5)
    hit = torch.zeros(2, 3, 1, dtype=torch.bool)
    hit[1, 2] = True
    batch = TensorDict(
        {"next": {"agents": {"reward": reward}, "boundary_hit": hit}}, batch_size=[2, 3]
    )
    algo = ramp_algo()
    algo.reward_scale, algo.connectivity_ramp = 1.0, 0.0
    shaped = learner_reward(batch, env.params, OmegaConf.merge(algo, {"boundary_penalty": -20.0}))
    expected = reward.clone()
    expected[1, 2] -= 20.0
    torch.testing.assert_close(shaped, expected)
    torch.testing.assert_close(learner_reward(batch, env.params, algo), reward)


def test_cca_safe_trains_and_tests_behind_the_connectivity_layer(tmp_path, caplog):
    cfg = compose_cfg("mappo", "+experiment=cca_safe", *MAPPO_TINY, "env.agent_init=connected")
    summary = train(cfg, tmp_path)
    assert summary["safety"] == "connectivity"
    # from connected starts the layer keeps every training and test episode connected
    assert summary["connection_rate"]["mean"] == 1.0
    logged = (tmp_path / "cca_safe" / "scalars" / "train" / "connection_rate.csv").read_text()
    assert [float(row.split(",")[1]) for row in logged.split()] == [1.0, 1.0]
    bare = train(
        compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, "env.agent_init=connected"),
        tmp_path / "b",
    )
    assert bare["safety"] is None
    # policy.pt records the layer; evaluating it without the layer says so
    from trainers.evaluate import build_policy
    from trainers.models.policy_file import read_policy_file

    assert read_policy_file(tmp_path / "policy.pt")["model"]["safety"] == "connectivity"
    assert "safety" not in read_policy_file(tmp_path / "b" / "policy.pt")["model"]
    task = {"max_steps": 5}
    for spec, warned in (("policy.pt", True), ("policy.pt+connectivity", False)):
        caplog.clear()
        with caplog.at_level("WARNING"):
            build_policy(str(tmp_path / spec), task, safety=False)
        assert ("trained behind the connectivity layer" in caplog.text) is warned
    with caplog.at_level("WARNING"):
        caplog.clear()
        build_policy(str(tmp_path / "b" / "policy.pt"), task, safety=False)
    assert "trained behind" not in caplog.text


def ramp_algo() -> DictConfig:
    """The ``algo`` keys ``learner_reward`` reads: a 500-frame connectivity ramp of 1000 frames,
    a reward scale of 0.1 and no other term."""
    return OmegaConf.create(
        {
            "shaping": {"coverage": 0.0, "distance": 0.0},
            "gamma": 0.99,
            "boundary_penalty": 0.0,
            "reward_scale": 0.1,
            "connectivity_ramp": 0.5,
            "total_frames": 1000,
        }
    )


def test_the_connectivity_ramp_eases_p_star_on_disconnected_steps_only():
    params = EffectiveCoverageEnv(n_envs=1, seed=0, n_agents=2).params  # p* = -1
    algo = ramp_algo()
    # two steps: the first ends disconnected (eq. 6 paid 0.2 - 1), the second connected (0.3)
    batch = TensorDict(
        {
            "next": {
                "connected": torch.tensor([[False], [True]]),
                "agents": {"reward": torch.tensor([-0.8, 0.3]).view(2, 1, 1).expand(2, 2, 1)},
            }
        },
        [2],
    )
    # the learner's p* at 0 / 250 / 500+ frames of a 500-frame ramp: 0, -0.5, -1
    for frames, apart in ((0, 0.2), (250, -0.3), (500, -0.8), (900, -0.8), (None, -0.8)):
        reward = learner_reward(batch, params, algo, frames)
        expected = 0.1 * torch.tensor([apart, 0.3]).view(2, 1, 1).expand(2, 2, 1)
        torch.testing.assert_close(reward, expected)
    algo.connectivity_ramp = 0.0  # no ramp: the env's p* from the first frame
    torch.testing.assert_close(learner_reward(batch, params, algo, 0)[0], torch.full((2, 1), -0.08))


def test_a_connectivity_ramp_outside_0_1_is_named_and_one_inside_trains(tmp_path):
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, "algo.connectivity_ramp=1.5")
    with pytest.raises(
        ValueError, match=r"algo.connectivity_ramp=1.5 is not allowed: it must be in \[0, 1\]"
    ):
        train(cfg, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
    summary = train(
        compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, "algo.connectivity_ramp=0.5"), tmp_path
    )
    assert summary["frames"] == 80


def _sil_learner(*overrides: str) -> tuple[MAPPOLearner, EffectiveCoverageEnv]:
    cfg = compose_cfg(
        "mappo",
        "+experiment=cca",
        *MAPPO_TINY,
        "env.observation=team",
        "algo.self_imitation.weight=1",
        *overrides,
    )
    env = EffectiveCoverageEnv(n_envs=4, seed=0, **cfg.env)
    return MAPPOLearner(cfg, env), env


def _constant_value(learner: MAPPOLearner, value: float) -> None:
    with torch.no_grad():
        params = list(learner.value.named_parameters())
        for _, p in params:
            p.zero_()
        [p for name, p in params if "bias" in name][-1].fill_(value)


@pytest.mark.parametrize("warmup, actor_moves", [(40, False), (39, True)])
def test_actor_warmup_trains_only_the_value_until_its_frames(warmup, actor_moves):
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, f"algo.actor_warmup_frames={warmup}")
    env = EffectiveCoverageEnv(n_envs=4, seed=0, **OmegaConf.to_container(cfg.env))
    learner = MAPPOLearner(cfg, env)
    with torch.no_grad():  # 40 frames, with the keys the losses read
        batch = collection_env(env).rollout(10, learner.actor, break_when_any_done=False)
    actor = [p.detach().clone() for p in learner.actor_params]
    value = [p.detach().clone() for p in learner.value_params]
    learner.update(batch, frames=40)
    moved = [not torch.equal(a, p) for a, p in zip(actor, learner.actor_params, strict=True)]
    assert any(moved) == actor_moves
    assert any(not torch.equal(v, p) for v, p in zip(value, learner.value_params, strict=True))


def test_a_negative_actor_warmup_is_named():
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, "algo.actor_warmup_frames=-1")
    env = EffectiveCoverageEnv(n_envs=4, seed=0, **OmegaConf.to_container(cfg.env))
    with pytest.raises(ValueError, match="algo.actor_warmup_frames=-1"):
        MAPPOLearner(cfg, env)


class _Drift(torch.nn.Module):
    """Every agent steps the same way each step (towards +x, +y): episodes leave the
    boundary at different steps, from different starts."""

    def forward(self, td):
        shape = td.get(OBS_KEY).shape[:-1]
        td.set(ACTION_KEY, torch.ones(*shape, 2))
        return td.set(LOG_PROB_KEY, torch.zeros(shape))


@pytest.mark.parametrize("max_steps, one_call", [(60, True), (8, False)])
def test_gae_from_one_value_call_equals_the_two_calls_of_the_loss(max_steps, one_call):
    cfg = compose_cfg("mappo", "+experiment=cca", *MAPPO_TINY, f"env.max_steps={max_steps}")
    env = EffectiveCoverageEnv(n_envs=6, seed=0, **OmegaConf.to_container(cfg.env))
    learner = MAPPOLearner(cfg, env)
    with torch.no_grad():  # episodes that end inside the rows: at the boundary or at 8 steps
        batch = collection_env(env).rollout(40, _Drift(), break_when_any_done=False)
    ends = batch.get(("next", "terminated")) if one_call else batch.get(("next", "truncated"))
    assert ends[:, :-1].any()
    data = batch.select(*BATCH_KEYS)
    data.set(("next", "agents", "reward"), learner_reward(batch, learner.params, learner.algo))
    two = data.clone()
    with torch.no_grad():
        learner.loss.value_estimator(two, params=learner.loss.critic_network_params)
        assert learner.values_in_one_call(data) == one_call
    out = learner.process_batch(batch)
    for key in ("advantage", "value_target"):
        torch.testing.assert_close(out.get(key), two.get(key), rtol=1e-6, atol=1e-6)

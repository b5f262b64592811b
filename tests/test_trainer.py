"""The MADDPG trainer on tiny budgets: end to end, networks' dependencies, resume, configs."""

from __future__ import annotations

import json

import pytest
import torch
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY, VALUE_KEY
from tests.tiny_runs import CONF_DIR, MADDPG_TINY, compose_cfg, train_and_resume
from trainers.maddpg import train
from trainers.models import load_policy, make_actor, make_critic
from trainers.reward import learner_reward


@pytest.mark.parametrize(
    "experiment,penalty,model",
    [
        ("cca", -1.0, "mlp"),
        ("nca", 0.0, "mlp"),
        ("cca", -1.0, "teammates"),
        ("cca", -1.0, "pointer"),
    ],
)
def test_experiment_trains_end_to_end_and_writes_summary(tmp_path, experiment, penalty, model):
    cfg = compose_cfg("maddpg", f"+experiment={experiment}", *MADDPG_TINY, f"model={model}")
    assert cfg.env.connectivity_penalty == penalty
    summary = train(cfg, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["coverage_rate"] == pytest.approx(summary["coverage_rate"])
    for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
        assert set(on_disk[key]) == {"mean", "ci_low", "ci_high"}
        assert on_disk[key]["ci_low"] <= on_disk[key]["mean"] <= on_disk[key]["ci_high"]
    assert on_disk["frames"] == 80 and on_disk["updates"] == 4
    assert 0.0 <= on_disk["boundary_hit_rate"] <= 1.0
    assert list((tmp_path / "checkpoints").iterdir())
    csv_files = list(tmp_path.rglob("*.csv"))
    assert any(f.parent.name == "eval" and f.name == "coverage_rate.csv" for f in csv_files)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    assert policy(env.reset())[ACTION_KEY].abs().max() <= 1.0


def _tiny_env(**kw):
    return EffectiveCoverageEnv(n_envs=3, seed=0, observation="local", **kw)


@pytest.mark.parametrize("share", [False, True])
def test_each_actor_reads_only_its_own_observation(share):
    env = _tiny_env()
    actor = make_actor(env, 16, 2, share_params=share)
    td = env.reset()
    obs = td[OBS_KEY].clone().requires_grad_(True)
    td[OBS_KEY] = obs
    action = actor(td)[ACTION_KEY]  # [B, N, 2]
    n = env.n_agents
    for i in range(n):
        (grad,) = torch.autograd.grad(action[:, i].sum(), obs, retain_graph=True)
        per_agent = grad.abs().sum((0, 2))
        assert per_agent[i] > 0
        assert torch.all(per_agent[torch.arange(n) != i] == 0)


@pytest.mark.parametrize("share", [False, True])
def test_each_critic_reads_every_agents_action(share):
    env = _tiny_env()
    critic = make_critic(env, 16, 2, share_params=share)
    td = env.reset()
    action = torch.rand(3, env.n_agents, 2, requires_grad=True)
    td[ACTION_KEY] = action
    value = critic(td)[VALUE_KEY]  # [B, N, 1]
    for i in range(env.n_agents):
        (grad,) = torch.autograd.grad(value[:, i].sum(), action, retain_graph=True)
        assert torch.all(grad.abs().sum((0, 2)) > 0), f"Q_{i} ignores some agent's action"


@pytest.mark.parametrize("critic_input", ["state", "observations"])
def test_critic_reads_its_input_and_not_the_other(critic_input):
    env = _tiny_env(state="positions_coverage_pois")
    critic = make_critic(env, 16, 2, share_params=False, critic_input=critic_input)
    td = env.reset()
    td[ACTION_KEY] = torch.zeros(3, env.n_agents, 2)
    value = critic(td.clone())[VALUE_KEY]
    other = td.clone()
    other[OBS_KEY if critic_input == "state" else "state"] += 2.0
    torch.testing.assert_close(critic(other)[VALUE_KEY], value)
    read = td.clone()
    read["state" if critic_input == "state" else OBS_KEY] += 2.0
    assert not torch.allclose(critic(read)[VALUE_KEY], value)
    with pytest.raises(ValueError, match="critic_input"):
        make_critic(env, 16, 2, share_params=False, critic_input="obs")


def test_settings_that_leave_a_run_without_learning_are_named_in_a_warning(caplog):
    from trainers.algorithms.maddpg import MADDPGLearner

    cfg = compose_cfg("maddpg", *MADDPG_TINY)  # 80 frames; the default warm-up: 15,360
    env = EffectiveCoverageEnv(n_envs=4, seed=0, **OmegaConf.to_container(cfg.env))
    with caplog.at_level("WARNING"):
        MADDPGLearner(cfg, env)
    assert "algo.actor_warmup_frames=15360, algo.total_frames=80: only the critic" in caplog.text
    assert "algo.random_frames=30720, algo.total_frames=80: every action" in caplog.text
    assert "batch_size" not in caplog.text  # 16 <= 80: the buffer holds a batch
    batch = cfg.algo.n_envs * env.params.max_steps  # 40: the second batch is random below 41
    for random_frames, warned in ((batch + 1, True), (batch, False)):
        caplog.clear()
        cfg.algo.random_frames = random_frames
        with caplog.at_level("WARNING"):
            MADDPGLearner(cfg, env)
        assert ("algo.random_frames" in caplog.text) == warned


def test_actor_stays_fixed_during_the_warm_up_while_the_critic_learns():
    from trainers.algorithms.maddpg import MADDPGLearner

    cfg = compose_cfg(
        "maddpg",
        *MADDPG_TINY,
        "algo.actor_warmup_frames=100",
        "algo.batch_size=8",
        "algo.updates_per_batch=3",
    )
    env = EffectiveCoverageEnv(n_envs=4, seed=0, **OmegaConf.to_container(cfg.env))
    learner = MADDPGLearner(cfg, env)
    from trainers.loop import collection_env

    with torch.no_grad():
        batch = collection_env(env).rollout(10, learner.explore, break_when_any_done=False)
    actor_before = [p.clone() for p in learner.actor.parameters()]
    critic_before = [p.clone() for p in learner.critic_params]
    learner.update(batch, frames=40)  # inside the warm-up
    assert all(map(torch.equal, actor_before, learner.actor.parameters()))
    assert not all(map(torch.equal, critic_before, learner.critic_params))
    learner.update(batch, frames=120)  # after it
    assert not all(map(torch.equal, actor_before, learner.actor.parameters()))


def test_learner_reward_scales_eq_6_after_the_boundary_penalty():
    from tensordict import TensorDict

    cfg = compose_cfg(
        "maddpg",
        "algo.reward_scale=0.1",
        "algo.boundary_penalty=-20",
        "algo.shaping.distance=0",
        "algo.shaping.coverage=0",
    )
    reward = torch.full((2, 3, 4, 1), 0.5)
    hit = torch.zeros(2, 3, 1, dtype=torch.bool)
    hit[0, 1] = True
    batch = TensorDict(
        {"next": {"agents": {"reward": reward}, "boundary_hit": hit}}, batch_size=[2, 3]
    )
    expected = torch.full((2, 3, 4, 1), 0.05)
    expected[0, 1] = 0.1 * (0.5 - 20.0)
    torch.testing.assert_close(learner_reward(batch, _tiny_env().params, cfg.algo), expected)


def test_critic_loss_decreases_on_a_fixed_batch():
    from torchrl.objectives import DDPGLoss, ValueEstimators

    env = _tiny_env()
    actor, critic = make_actor(env, 32, 2, False), make_critic(env, 32, 2, False)
    td = env.rollout(10, break_when_any_done=False).reshape(-1)
    td["next", "agents", "done"] = td["next", "done"].unsqueeze(-2).expand(-1, 4, 1)
    td["next", "agents", "terminated"] = td["next", "terminated"].unsqueeze(-2).expand(-1, 4, 1)
    loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
    loss.set_keys(
        state_action_value=VALUE_KEY,
        reward=("agents", "reward"),
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.95)
    opt = torch.optim.Adam(critic.parameters(), lr=1e-2)
    first = float(loss(td)["loss_value"])
    for _ in range(100):
        opt.zero_grad()
        loss(td)["loss_value"].backward()
        opt.step()
    assert float(loss(td)["loss_value"]) < 0.2 * first


def test_resumed_run_gives_the_same_numbers_as_an_uninterrupted_one(tmp_path):
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    full, resumed = train_and_resume(train, cfg, tmp_path)
    saved = sorted(p.name for p in (tmp_path / "full" / "checkpoints").glob("checkpoint-*"))
    assert saved[0] == "checkpoint-000000000040"  # resumed from the first batch's
    for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
        assert resumed[key] == full[key]
    assert resumed["frames"] == full["frames"] and resumed["updates"] == full["updates"]
    a = torch.load(tmp_path / "full" / "policy.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "resumed" / "policy.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_checkpoint_saved_before_a_key_existed_resumes_with_that_keys_default(tmp_path):
    from torchrl.checkpoint import Checkpoint

    from trainers.config import TrainConfig
    from trainers.resume import resumed_config

    saved = OmegaConf.to_container(compose_cfg("maddpg", "+experiment=cca"), resolve=False)
    saved["algo"]["lr_actor"] = 0.123
    del saved["algo"]["updates_per_batch"]  # a key the saved run's version did not have
    path = Checkpoint(config=saved).save(tmp_path / "checkpoint-000000000040")
    cfg = compose_cfg("maddpg", "+experiment=cca", f"resume={path}")
    resumed = resumed_config(cfg, TrainConfig)
    assert resumed.algo.lr_actor == 0.123  # the saved run's value
    assert resumed.algo.updates_per_batch == cfg.algo.updates_per_batch  # the YAML default
    assert resumed.resume == str(path)


@pytest.mark.parametrize("drop", [True, False])
def test_boundary_episodes_reach_the_buffer_only_when_kept(tmp_path, drop, monkeypatch):
    # a boundary barely larger than the workspace: exploring agents leave it often
    cfg = compose_cfg(
        "maddpg",
        "+experiment=cca",
        *MADDPG_TINY,
        "env.boundary_size=10.5",
        f"algo.drop_boundary_episodes={drop}",
    )
    stored = []
    from torchrl.data import TensorDictReplayBuffer

    original = TensorDictReplayBuffer.extend

    def spy(self, data, *args, **kwargs):
        stored.append(data["next", "agents", "terminated"].any().item())
        return original(self, data, *args, **kwargs)

    def unstore(self, *args, **kwargs):  # emptied: what it held was never stored
        stored.pop()
        return original_empty(self, *args, **kwargs)

    original_empty = TensorDictReplayBuffer.empty
    monkeypatch.setattr(TensorDictReplayBuffer, "extend", spy)
    monkeypatch.setattr(TensorDictReplayBuffer, "empty", unstore)
    train(cfg, tmp_path)
    assert any(stored) is (not drop)


MAPPO_ONLY = {"cca_safe_choice"}  # the choice actor is stochastic; its preset sets MAPPO keys


@pytest.mark.parametrize("name", sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")))
def test_every_experiment_composes(name):
    cfg = compose_cfg("mappo" if name in MAPPO_ONLY else "maddpg", f"+experiment={name}")
    assert cfg.experiment_name == name
    OmegaConf.to_container(cfg, resolve=True)


def test_a_mappo_only_experiment_names_its_algorithm_under_any_trainer():
    # trainers.maddpg then says which trainer runs it (tests/test_validation.py)
    assert compose_cfg("maddpg", "+experiment=cca_safe_choice").algo.name == "mappo"


@pytest.mark.parametrize(
    "key",
    [
        "noise_sigma_init=0.5",
        "noise_sigma_end=0.2",
        "noise_annealing_frames=10",
        "preactivation_penalty=0.1",
    ],
)
def test_masac_has_no_exploration_noise_or_preactivation_setting_to_set(key):
    # its stochastic actors explore by sampling; a MADDPG setting it would not read fails
    with pytest.raises(
        ConfigCompositionException, match=f"Could not override 'algo.{key.split('=')[0]}'"
    ):
        compose_cfg("maddpg", "+experiment=cca", "algo=masac", f"algo.{key}")
    name, value = key.split("=")
    matd3 = compose_cfg("maddpg", "+experiment=cca", "algo=matd3", f"algo.{key}")  # MATD3's noise
    assert str(matd3.algo[name]) == value


@pytest.mark.parametrize(
    "env_group,action_mode",
    [(None, "cartesian"), ("team", "waypoint"), ("paper", "polar")],
)
def test_nca_keeps_the_observation_and_action_interface_of_the_env(env_group, action_mode):
    group = [f"env={env_group}"] if env_group else []
    cca = compose_cfg("maddpg", "+experiment=cca", *group)
    nca = compose_cfg("maddpg", "+experiment=nca", *group)
    assert (cca.env.connectivity_penalty, nca.env.connectivity_penalty) == (-1.0, 0.0)
    assert nca.env.action_mode == action_mode
    # beside p*, the NCA task and interface are the CCA ones
    expected = {**OmegaConf.to_container(cca.env), "connectivity_penalty": 0.0}
    assert OmegaConf.to_container(nca.env) == expected


def test_the_maddpg_defaults_learn_from_the_task_alone():
    for experiment in ("cca", "nca"):
        cfg = compose_cfg("maddpg", f"+experiment={experiment}")
        assert "team_target" not in cfg.env.observation and cfg.env.observation != "team_plan"
        assert cfg.pretrain is None
    warm = compose_cfg("maddpg", "+experiment=cca_warm")
    assert (warm.env.observation, warm.pretrain.teacher) == ("team_plan", "team")


def test_misspelt_override_fails_at_start():
    with pytest.raises(ConfigCompositionException):
        compose_cfg("maddpg", "algo.batch_sizee=3")
    with pytest.raises(ConfigCompositionException):
        compose_cfg("maddpg", "algo.batch_size=many")


def test_bad_env_value_fails_with_the_parameter_name(tmp_path):
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, "env.comm_range=-1")
    with pytest.raises(ValueError, match="comm_range"):
        train(cfg, tmp_path)


def test_a_run_multiplies_at_its_matmul_precision(tmp_path, monkeypatch):
    set_to = []
    monkeypatch.setattr(torch, "set_float32_matmul_precision", set_to.append)
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, "matmul_precision=medium")
    train(cfg, tmp_path)
    assert set_to == ["medium"]


def test_each_evaluation_draws_gif_episodes_episodes_one_file_each(tmp_path):
    cfg = compose_cfg("maddpg", "+experiment=nca", *MADDPG_TINY, "eval.gif_episodes=2")
    train(cfg, tmp_path)
    gifs = sorted(path.name for path in (tmp_path / "videos").glob("eval_*.gif"))
    frames = sorted({name.split("_")[1] for name in gifs})
    assert gifs == [f"eval_{f}_ep{i}.gif" for f in frames for i in (0, 1)]
    first = [(tmp_path / "videos" / name).read_bytes() for name in gifs[:2]]
    assert first[0] != first[1]  # two episodes of other layouts


@pytest.mark.parametrize("backend", ["wandb", "none"])
def test_other_logger_backends_train(tmp_path, backend, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    cfg = compose_cfg(
        "maddpg", "+experiment=nca", *MADDPG_TINY, f"logger={backend}", "eval.gif_episodes=1"
    )
    train(cfg, tmp_path)
    assert (tmp_path / "summary.json").is_file()
    assert list((tmp_path / "videos").glob("eval_*.gif"))
    if backend == "wandb":
        assert list(tmp_path.rglob("offline-run-*"))


def test_training_survives_batches_whose_every_episode_hits_the_boundary(tmp_path):
    # boundary = workspace: nearly every exploring episode leaves it within a few steps
    # polar actions: a fresh actor (a ~ 0) moves every agent d_max / 2 east each step
    cfg = compose_cfg(
        "maddpg", "+experiment=cca", *MADDPG_TINY, "env=paper", "env.boundary_size=10.0"
    )
    summary = train(cfg, tmp_path)
    assert summary["frames"] == 80
    assert summary["boundary_hit_rate"] > 0.5


@pytest.mark.parametrize(
    "kw",
    [
        {"observation": "position"},
        {"observation": "local"},
        {"observation": "full", "information": "global", "state": "positions_coverage_pois"},
        {"observation": ["pois_in_radius", "agents_all"], "information": "global", "n_agents": 3},
    ],
)
def test_input_scales_match_the_observation_and_state_and_bring_them_near_unit(kw):
    from effcov.observations import observation_scale, state_scale

    env = EffectiveCoverageEnv(n_envs=64, seed=0, **kw)
    td = env.rollout(30, break_when_any_done=False)
    obs, state = td["next", "agents", "observation"], td["next", "state"]
    assert observation_scale(env.params).shape == obs.shape[-1:]
    assert state_scale(env.params).shape == state.shape[-1:]
    assert (obs / observation_scale(env.params)).abs().max() < 3
    assert (state / state_scale(env.params)).abs().max() < 5
    fresh = make_actor(env, 16, 2, share_params=False)(env.reset())[ACTION_KEY]
    assert fresh.abs().max() < 0.05  # a fresh actor starts near the zero action


def test_one_agent_learns_to_cover_its_one_poi(tmp_path):
    """The task ladder's first rung (docs/maddpg.md): one agent that sees its one PoI learns,
    from the reward alone, to reach it and dwell until it is covered, within 4 batches."""
    cfg = compose_cfg(
        "maddpg",
        "+experiment=nca",
        "env.n_agents=1",
        "env.n_pois=1",
        "env.n_nearest_pois=1",
        "algo.n_envs=64",
        "algo.total_frames=30720",
        "algo.updates_per_batch=64",
        "algo.random_frames=7680",
        "algo.actor_warmup_frames=7680",
        "eval.episodes=50",
        "eval.final_episodes=50",
        "eval.every_frames=30720",
        "checkpoint.every_frames=30720",
        "logger=none",
        "eval.gif_episodes=0",
        "progress=false",
        "threads=1",
    )
    summary = train(cfg, tmp_path)
    assert summary["updates"] == 4 * 64
    assert summary["coverage_rate"]["mean"] >= 0.9  # an untrained actor: 0.00
    assert summary["min_steps"]["mean"] < 40  # reached and covered, not found by drifting


def test_maddpg_behind_the_connectivity_layer_stays_connected_in_training_and_test(tmp_path):
    cfg = compose_cfg(
        "maddpg",
        "+experiment=cca",
        *MADDPG_TINY,
        "+safety=connectivity",
        "env.agent_init=connected",
    )
    summary = train(cfg, tmp_path)
    assert summary["safety"] == "connectivity"
    assert summary["connection_rate"]["mean"] == 1.0
    logged = (tmp_path / "cca" / "scalars" / "train" / "connection_rate.csv").read_text()
    assert {float(row.split(",")[1]) for row in logged.split()} == {1.0}


def test_the_tensorboard_logger_writes_the_runs_scalars(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cfg = compose_cfg(
        "maddpg", "+experiment=nca", *MADDPG_TINY, "logger=tensorboard", "eval.gif_episodes=1"
    )
    summary = train(cfg, tmp_path)
    events = sorted((tmp_path / "tensorboard").rglob("events.out.tfevents.*"))
    assert events
    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/return", "eval/coverage_rate", "final/coverage_rate"} <= tags
    final = acc.Scalars("final/coverage_rate")[-1].value
    assert final == pytest.approx(summary["coverage_rate"]["mean"])
    gifs = sorted((tmp_path / "videos").glob("eval_*.gif"))
    episodes = acc.Images("eval/episode_0")  # TensorBoard's videos: animated GIFs
    assert [e.step for e in episodes] == [40, 80]
    assert episodes[-1].encoded_image_string == gifs[-1].read_bytes()


def test_a_named_checkpoints_folder_resumes_from_its_newest_complete_one_and_says_why(
    tmp_path, caplog
):
    from torchrl.checkpoint import Checkpoint

    from trainers.config import TrainConfig
    from trainers.resume import resumed_config

    saved = OmegaConf.to_container(compose_cfg("maddpg", "+experiment=cca"), resolve=False)
    folder = tmp_path / "checkpoints"
    good = Checkpoint(config=saved).save(folder / "checkpoint-000000000040")
    newer = folder / "checkpoint-000000000080"
    newer.mkdir()  # no manifest: not a complete checkpoint
    cfg = compose_cfg("maddpg", "+experiment=cca", f"resume={folder}")
    with caplog.at_level("WARNING", logger="trainers.resume"):
        resumed = resumed_config(cfg, TrainConfig)
    assert resumed.resume == str(good)
    assert "passes over a checkpoint" in caplog.text and "000000000080" in caplog.text
    assert newer.is_dir()  # a folder the user named keeps its files where they are

"""Every bad parameter raises ``ValueError`` at construction, and the message names it."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from effcov import EffectiveCoverageEnv, TaskParams

BAD_PARAMETERS = [
    # (parameter overrides, name the message must hold)
    ({"n_agents": 0}, "n_agents"),
    ({"n_agents": -2}, "n_agents"),
    ({"n_agents": 2.5}, "n_agents"),
    ({"n_agents": True}, "n_agents"),
    ({"n_pois": 0}, "n_pois"),
    ({"max_steps": 0}, "max_steps"),
    ({"coverage_substeps": 0}, "coverage_substeps"),
    ({"sensing_radius": 0.0}, "sensing_radius"),
    ({"sensing_radius": -0.8}, "sensing_radius"),
    ({"sensing_radius": math.nan}, "sensing_radius"),
    ({"comm_range": 0.0}, "comm_range"),
    ({"comm_range": -2.0}, "comm_range"),
    ({"comm_range": math.inf}, "comm_range"),
    ({"workspace_size": 0.0}, "workspace_size"),
    ({"boundary_size": 9.0}, "boundary_size"),  # smaller than the workspace (10)
    ({"workspace_size": 40.0}, "boundary_size"),  # workspace larger than the boundary (30)
    ({"peak_sensing": 0.0}, "peak_sensing"),
    ({"dt": 0.0}, "dt"),
    ({"dt": -1.0}, "dt"),
    ({"max_distance": 0.0}, "max_distance"),
    ({"waypoint_range": -1.0}, "waypoint_range"),
    ({"perception_radius": 0.0}, "perception_radius"),
    ({"team_pois_radius": -1.0}, "team_pois_radius"),
    ({"team_pois_radius": math.nan}, "team_pois_radius"),
    ({"action_mode": "force"}, "action_mode"),
    ({"action_mode": "Polar"}, "action_mode"),
    ({"observation": "paper"}, "observation"),
    ({"observation": ["own_position", "pois_everywhere"]}, "observation"),
    ({"observation": []}, "observation"),
    ({"observation": ["own_position", "own_position"]}, "observation"),
    ({"state": "everything"}, "state"),
    ({"agent_init": "grid"}, "agent_init"),
    ({"poi_layout": "clustered"}, "poi_layout"),
    ({"desired_coverage": 0.0}, "desired_coverage"),
    ({"desired_coverage": -4.0}, "desired_coverage"),
    ({"desired_coverage": [4.0] * 19}, "desired_coverage"),  # n_pois = 20
    ({"desired_coverage": [4.0] * 21}, "desired_coverage"),
    ({"desired_coverage": [4.0, 0.0, 4.0], "n_pois": 3}, "desired_coverage"),
    ({"desired_coverage": [4.0, -1.0, 4.0], "n_pois": 3}, "desired_coverage"),
    ({"desired_coverage": "high"}, "desired_coverage"),
    ({"connectivity_penalty": 0.5}, "connectivity_penalty"),
    ({"connectivity_penalty": math.nan}, "connectivity_penalty"),
    ({"coverage_reward": math.inf}, "coverage_reward"),
    ({"coverage_reward": -0.1}, "coverage_reward"),  # a reward per covered PoI
    ({"observation": "local", "n_nearest_pois": 21}, "n_nearest_pois"),  # > n_pois = 20
    ({"observation": ["pois_nearest"], "n_nearest_pois": 4, "n_pois": 3}, "n_nearest_pois"),
    ({"observation": ["team_pois_nearest"], "n_nearest_pois": 4, "n_pois": 3}, "n_nearest_pois"),
    ({"n_nearest_pois": 0}, "n_nearest_pois"),
    ({"terminate_on_full_coverage": "yes"}, "terminate_on_full_coverage"),
    ({"poi_seed": -1}, "poi_seed"),
    ({"comm_radius": 2.0}, "comm_radius"),  # unknown name (the parameter is comm_range)
    ({"R": 2.0}, "R"),
]


@pytest.mark.parametrize("overrides, name", BAD_PARAMETERS, ids=[f"{k}" for k, _ in BAD_PARAMETERS])
def test_bad_parameter_raises_value_error_naming_it(overrides, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        EffectiveCoverageEnv(n_envs=1, seed=0, **overrides)


@pytest.mark.parametrize(
    "overrides, name",
    [(k, n) for k, n in BAD_PARAMETERS if n not in ("comm_radius", "R")],
    ids=[f"{k}" for k, n in BAD_PARAMETERS if n not in ("comm_radius", "R")],
)
def test_task_params_validate_the_same_parameters(overrides, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        TaskParams(**overrides)


@pytest.mark.parametrize("n_envs", [0, -1, 1.5, True])
def test_bad_batch_size_raises_value_error_naming_n_envs(n_envs):
    with pytest.raises(ValueError, match="n_envs"):
        EffectiveCoverageEnv(n_envs=n_envs, seed=0)


@pytest.mark.parametrize("seed", [-1, 2**63, 1.5, "abc", True])
def test_a_bad_seed_raises_value_error_naming_it(seed):
    with pytest.raises(
        ValueError, match=re.escape(f"seed={seed!r} must be an integer in [0, 2^63)")
    ):
        EffectiveCoverageEnv(n_envs=1, seed=seed)
    env = EffectiveCoverageEnv(n_envs=1, seed=0)
    with pytest.raises(ValueError, match=re.escape(f"seed={seed!r} must be an integer")):
        env.set_seed(seed)  # a seed given later too


GOOD_PARAMETERS = [
    {"boundary_size": 10.0},  # boundary == workspace is allowed
    {"connectivity_penalty": 0.0},  # NCA
    {"n_agents": 1},
    {"n_pois": 1, "desired_coverage": [2.0]},
    {"n_nearest_pois": 50},  # pois_nearest not observed: K is unused
    {"observation": ["pois_nearest"], "n_nearest_pois": 20},  # K = M
    {"desired_coverage": 3},  # an int is a number
    {"desired_coverage": (1.0, 2.0), "n_pois": 2},
]


@pytest.mark.parametrize("overrides", GOOD_PARAMETERS, ids=[str(g) for g in GOOD_PARAMETERS])
def test_edge_values_that_are_allowed_build_an_env(overrides):
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **overrides)
    assert env.reset()["agents", "position"].shape == (2, env.n_agents, 2)


def _layout(agents: torch.Tensor | None, pois: torch.Tensor | None) -> TensorDict:
    td = TensorDict({}, batch_size=[2])
    if agents is not None:
        td["agents"] = TensorDict({"position": agents}, batch_size=agents.shape[:2])
    if pois is not None:
        td["pois"] = TensorDict({"position": pois}, batch_size=pois.shape[:2])
    return td


@pytest.mark.parametrize(
    "agents, pois, match",
    [
        (torch.zeros(2, 3, 2), None, r"\('agents', 'position'\)"),  # N = 4
        (torch.zeros(2, 4, 3), None, r"\('agents', 'position'\)"),
        (None, torch.zeros(2, 19, 2), r"\('pois', 'position'\)"),  # M = 20
        (None, torch.zeros(2, 20, 1), r"\('pois', 'position'\)"),
        (torch.full((2, 4, 2), math.nan), None, r"\('agents', 'position'\)"),
        (None, torch.full((2, 20, 2), math.inf), r"\('pois', 'position'\)"),
    ],
    ids=["agents-count", "agents-coords", "pois-count", "pois-coords", "agents-nan", "pois-inf"],
)
def test_bad_reset_layout_raises_value_error_naming_the_key(agents, pois, match):
    env = EffectiveCoverageEnv(n_envs=2, seed=0)
    with pytest.raises(ValueError, match=match):
        env.reset(_layout(agents, pois))


@pytest.mark.parametrize(
    "velocity, match",
    [(torch.zeros(2, 20, 3), "has shape"), (torch.full((2, 20, 2), math.nan), "holds NaN")],
)
def test_bad_reset_poi_velocity_raises_value_error_naming_the_key(velocity, match):
    env = EffectiveCoverageEnv(n_envs=2, seed=0, poi_speed=0.5)
    layout = TensorDict({"pois": TensorDict({"velocity": velocity}, [2, 20])}, [2])
    with pytest.raises(ValueError, match=r"\('pois', 'velocity'\) " + match):
        env.reset(layout)


def test_set_state_reset_without_a_layout_raises_value_error():
    env = EffectiveCoverageEnv(n_envs=2, seed=0)
    with pytest.raises(ValueError, match="set_state"):
        env.reset(TensorDict({}, batch_size=[2]), set_state=True)


@pytest.mark.parametrize(
    "trainer,override,message",
    [
        ("maddpg", "algo.gamma=1.5", "algo.gamma=1.5 is not allowed: it must be in [0, 1)"),
        ("maddpg", "algo.hidden_units=0", "algo.hidden_units=0 is not allowed"),
        ("maddpg", "algo.batch_size=0", "algo.batch_size=0 is not allowed"),
        ("maddpg", "algo.lr_actor=-1", "algo.lr_actor=-1.0 is not allowed: it must be > 0"),
        ("maddpg", "algo.tau=0", "algo.tau=0.0 is not allowed: it must be in (0, 1]"),
        ("maddpg", "algo.total_frames=39", "algo.total_frames=39 is less than one batch"),
        ("maddpg", "seed=-3", "seed=-3 is not allowed: it must be an integer in [0"),
        ("maddpg", f"seed={2**63}", f"seed={2**63} is not allowed: it must be an integer in [0"),
        (
            "maddpg",
            "experiment_name=''",
            "experiment_name='' is not allowed: it must be a non-empty",
        ),
        ("maddpg", "eval.episodes=0", "eval.episodes=0 is not allowed"),
        ("maddpg", "eval.seed=-1", "eval.seed=-1 is not allowed: it must be an integer in [0"),
        (
            "maddpg",
            "eval.episodes=4 eval.gif_episodes=5",
            "eval.gif_episodes=5 is not allowed: it must be at most eval.episodes=4",
        ),
        ("maddpg", "algo=matd3 algo.policy_delay=0", "algo.policy_delay=0 is not allowed"),
        ("maddpg", "algo=masac algo.alpha_init=0", "algo.alpha_init=0.0 is not allowed"),
        ("mappo", "algo.clip_epsilon=0", "algo.clip_epsilon=0.0 is not allowed"),
        ("mappo", "algo.epochs=0", "algo.epochs=0 is not allowed"),
        (
            "mappo",
            "algo.critic_input=agent_sum",
            "algo.critic_input='agent_sum' is not allowed: it must be one of ('state', 'obs",
        ),
        ("maddpg", "algo=off_policy", "the algo config names no algorithm (algo.name)"),
        ("maddpg", "model=gnn model.rounds=null", "model=gnn needs model.rounds, an integer"),
        (
            "mappo",
            "model=pointer_choice model.mask_covered=null",
            "model=pointer_choice needs model.mask_covered",
        ),
        (
            "mappo",
            "algo.gae_lambda=1.5",
            "algo.gae_lambda=1.5 is not allowed: it must be in [0, 1]",
        ),
        ("maddpg", "device=gpu", "device='gpu' is not a device: allowed are 'cpu' and 'cuda'"),
        ("mappo", "device=cuda:99", "device='cuda:99' is not on this machine: torch sees"),
        ("rollout_choice", "seed=-1", "seed=-1 is not allowed"),
        ("maddpg", "algo.lr_actor=inf", "algo.lr_actor=inf is not allowed: it must be > 0 and"),
        ("maddpg", "algo.reward_scale=inf", "algo.reward_scale=inf is not allowed"),
        ("maddpg", "algo.preactivation_penalty=inf", "algo.preactivation_penalty=inf is not"),
        ("maddpg", "algo.boundary_penalty=nan", "algo.boundary_penalty=nan is not allowed"),
        ("maddpg", "algo.boundary_penalty=5", "algo.boundary_penalty=5.0 is not allowed"),
        ("maddpg", "algo.shaping.coverage=nan", "algo.shaping.coverage=nan is not allowed"),
        ("mappo", "algo.shaping.distance=-1", "algo.shaping.distance=-1.0 is not allowed"),
        ("mappo", "algo.lr=inf", "algo.lr=inf is not allowed"),
        ("mappo", "algo.entropy_coeff=inf", "algo.entropy_coeff=inf is not allowed"),
        ("maddpg", "algo=matd3 algo.noise_clip=inf", "algo.noise_clip=inf is not allowed"),
        ("maddpg", "algo=masac algo.alpha_init=inf", "algo.alpha_init=inf is not allowed"),
        (
            "maddpg",
            "logger=wandb logger.wandb_mode=sometimes",
            "logger.wandb_mode='sometimes' is not allowed: it must be one of",
        ),
        ("mappo", "logger.backend=tensorbord", "logger.backend='tensorbord' is not allowed"),
        ("mappo", "+safety=connectivity safety.name=layer", "safety.name='layer' is not allowed"),
        ("mappo", "matmul_precision=low", "matmul_precision='low' is not allowed: it must be one"),
        ("rollout_choice", "matmul_precision=bf16", "matmul_precision='bf16' is not allowed"),
        ("rollout_choice", "budget=smoke algo.iterations=0", "algo.iterations=0"),
        ("rollout_choice", "algo.charge=nan", "algo.charge=nan"),
        ("rollout_choice", "algo.charge=-1", "algo.charge=-1.0"),
        ("maddpg", "+algo.gama=0.96", "algo.gama is not a setting of algo=maddpg (misspelt?"),
        ("mappo", "+algo.shaping.foo=1", "algo.shaping.foo is not a setting of algo=mappo"),
        (
            "maddpg",
            "+experiment=cca_safe_choice",
            "algo=mappo is trained by python -m trainers.mappo",
        ),
        ("mappo", "+sede=3", "sede is not a setting (misspelt?"),
        ("maddpg", "+eval.episode=3", "eval.episode is not a setting (misspelt?"),
        ("rollout_choice", "+algo.iteration=3", "algo.iteration is not a setting (misspelt?"),
        ("maddpg", "env.n_agents=0", "env.n_agents=0 must be an integer >= 1"),
        (
            "mappo",
            "env.n_pois=3",
            "env.n_nearest_pois=5 must be <= env.n_pois=3 for the pois_nearest feature",
        ),
        ("rollout_choice", "env.comm_range=0", "env.comm_range=0.0 must be > 0"),
    ],
)
def test_a_bad_training_setting_fails_at_start_naming_it(tmp_path, trainer, override, message):
    from tests.tiny_runs import QUIET_RUN, compose_cfg

    base = [] if trainer == "rollout_choice" else [*QUIET_RUN]
    module = __import__(f"trainers.{trainer}", fromlist=["train"])
    cfg = compose_cfg(trainer, *base, *override.split())
    with pytest.raises(ValueError, match=re.escape(message)):
        module.train(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()  # nothing written before the check


def test_a_policy_file_that_does_not_fit_fails_naming_the_file_and_the_mismatch(tmp_path):
    from tests.tiny_runs import MADDPG_TINY, compose_cfg
    from trainers.maddpg import train
    from trainers.models import load_policy

    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    train(cfg, tmp_path)
    path = tmp_path / "policy.pt"
    params = {**dict(cfg.env), "n_agents": 6}
    with pytest.raises(ValueError, match=r"trained on n_agents=4 \(the env has 6\)"):
        load_policy(path, EffectiveCoverageEnv(n_envs=1, seed=0, **params))
    for name, text in (("notes.pt", "hello"), ("summary.json", '{"frames": 80}')):
        not_a_policy = tmp_path / name
        not_a_policy.write_text(text)
        with pytest.raises(ValueError) as error:
            load_policy(not_a_policy, EffectiveCoverageEnv(n_envs=1, seed=0, **dict(cfg.env)))
        assert str(error.value) == (
            f"{not_a_policy} is not a policy file of effcov (a trainer's policy.pt, read as "
            "tensors and plain data, never code): not a file that torch.save writes."
        )  # no advice of torch's to load it as code


def test_a_policy_file_that_needs_code_to_unpickle_is_refused_without_running_it(tmp_path):
    import os

    from trainers.models import load_policy

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'ran'}",))

    path = tmp_path / "evil.pt"
    torch.save({"env": {}, "model": Payload(), "state_dict": {}}, path)
    with pytest.raises(ValueError, match="evil.pt is not a policy file of effcov") as error:
        load_policy(path, EffectiveCoverageEnv(n_envs=1, seed=0))
    assert "unsupported GLOBAL posix.system" in str(error.value)
    assert "weights_only" not in str(error.value)
    assert not (tmp_path / "ran").exists()


@pytest.mark.parametrize(
    "trainer,override,message",
    [
        ("maddpg", "algo.noise_sigma_init=0", "algo.noise_sigma_end=0.1 is not allowed: it must"),
        ("maddpg", "algo.batch_size=2000", "algo.batch_size=2000 is not allowed"),  # buffer 1000
        ("maddpg", "algo.offset_scale=inf", "algo.offset_scale=inf is not allowed: it must be"),
        ("maddpg", "model=set model.critic=set algo.offset_scale=0", "algo.offset_scale=0"),
        ("maddpg", "algo.gamma=0 algo.n_steps=3", "algo.n_steps=3 needs algo.gamma > 0"),
        ("maddpg", "algo=masac algo.target_entropy=nan", "algo.target_entropy=nan must be"),
        ("maddpg", "algo=masac algo.init_scale=inf", "algo.init_scale=inf must satisfy"),
        ("mappo", "algo.init_scale=inf", "algo.init_scale=inf is not allowed"),
        ("mappo", "algo.min_scale=0.5", "algo.min_scale=0.5 is not allowed: it must be at most"),
        ("mappo", "algo.minibatch_size=5000", "algo.minibatch_size=5000 is not allowed: it must"),
        ("maddpg", "+pretrain=team pretrain.lr=-1", "pretrain lr=-1.0 must be a finite number"),
        ("maddpg", "+pretrain=team pretrain.noise=nan", "pretrain noise=nan must be a finite"),
    ],
)
def test_a_bad_learner_setting_fails_before_training_naming_it(
    tmp_path, trainer, override, message
):
    from tests.tiny_runs import MADDPG_TINY, MAPPO_TINY, OFF_POLICY_TINY, compose_cfg

    tiny = {"maddpg": MADDPG_TINY, "mappo": MAPPO_TINY}[trainer]
    tiny = OFF_POLICY_TINY if "algo=masac" in override else tiny  # no exploration noise
    pretrain = ["pretrain.episodes=2", "pretrain.epochs=1"] if "pretrain" in override else []
    module = __import__(f"trainers.{trainer}", fromlist=["train"])
    cfg = compose_cfg(trainer, *tiny, "logger=none", *override.split(), *pretrain)
    with pytest.raises(ValueError, match=re.escape(message)):
        module.train(cfg, tmp_path / "run")
    written = [p.name for p in (tmp_path / "run").rglob("*")] if (tmp_path / "run").exists() else []
    assert written == []  # no checkpoint, policy.pt or summary.json


def _saved_policy(tmp_path, name="policy.pt", **trained):
    from trainers.models import make_actor, save_policy

    trained = {"observation": "local", "max_steps": 5, **trained}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **trained)
    model = {"hidden_units": 8, "depth": 1, "share_params": True}
    save_policy(tmp_path / name, make_actor(env, **model), trained, {"family": "maddpg", **model})
    return tmp_path / name, env


def _first_weight(payload):
    return next(k for k in payload["state_dict"] if not k.endswith(("low", "high")))


BAD_POLICY_FILES = {
    # a change to a valid payload, and what the error says after the file's name
    "model-extra": (lambda p: p["model"].update(bogus=1), "builds no actor"),
    "model-size": (lambda p: p["model"].update(hidden_units=-4), "builds no actor"),
    "model-str": (lambda p: p.update(model="mlp"), "is not a policy file of effcov"),
    "env-list": (lambda p: p.update(env=[1, 2]), "is not a policy file of effcov"),
    "env-value": (lambda p: p["env"].update(observation="paper"), "is not a task: observation"),
    "weights-list": (lambda p: p.update(state_dict=[1, 2]), "is not a policy file of effcov"),
    "weight-shape": (
        lambda p: p["state_dict"].update({_first_weight(p): torch.zeros(3, 3)}),
        "weights do not fit",
    ),
    "weight-nan": (
        lambda p: p["state_dict"][_first_weight(p)].fill_(math.nan),
        "is not finite",
    ),
}


@pytest.mark.parametrize("change", BAD_POLICY_FILES, ids=list(BAD_POLICY_FILES))
def test_a_damaged_policy_file_fails_naming_the_file(tmp_path, change):
    from trainers.models import load_policy

    path, env = _saved_policy(tmp_path)
    payload = torch.load(path, weights_only=True)
    edit, words = BAD_POLICY_FILES[change]
    edit(payload)
    torch.save(payload, path)
    with pytest.raises(ValueError, match=rf"{re.escape(str(path))}.*{re.escape(words)}"):
        load_policy(path, env)


def test_a_policy_file_whose_interface_the_env_cannot_run_fails_naming_the_file(tmp_path):
    from trainers.evaluate import build_policy

    path, _ = _saved_policy(tmp_path, n_nearest_pois=5)
    with pytest.raises(ValueError, match=rf"policy {re.escape(str(path))} .*n_nearest_pois=5"):
        build_policy(str(path), {"n_pois": 3, "max_steps": 5}, safety=False)


@pytest.mark.parametrize(
    "spec, message",
    [
        ("team:spread=abc", "spread='abc' must be a finite number"),
        ("effective_coverage:gain=-1", "gain=-1 must be a finite number > 0"),
        ("effective_coverage:gain=abc", "gain='abc' must be a finite number > 0"),
        ("effective_coverage:escape_threshold=-1", "escape_threshold=-1 must be"),
        ("random:seed=-1", "seed=-1 must be an integer in [0, 2^63)"),
        ("random:seed=abc", "seed='abc' must be an integer in [0, 2^63)"),
        ("team:spread=[1", "controller 'team': 'spread=[1' is not a value"),
        (f"random:seed={2**64}", f"seed={2**64} must be an integer in [0, 2^63)"),
    ],
)
def test_a_bad_controller_argument_fails_naming_it(spec, message):
    from effcov.controllers import make_controller

    with pytest.raises(ValueError, match=re.escape(message)):
        make_controller(spec, TaskParams())


def test_an_unknown_controller_argument_fails_saying_which_are_allowed():
    from effcov.controllers import make_controller

    message = "controller 'team': unknown argument(s) ['bogus']; allowed: ['root', 'spread']"
    with pytest.raises(ValueError, match=re.escape(message)):
        make_controller("team:bogus=1", TaskParams())


def test_an_export_that_fails_leaves_no_file(tmp_path, monkeypatch):
    from trainers.export import export

    path, _ = _saved_policy(tmp_path)

    def cut_short(model, args, f, **kwargs):
        Path(f).write_bytes(b"half an onnx graph")
        raise RuntimeError("stopped")

    monkeypatch.setattr(torch.onnx, "export", cut_short)
    with pytest.raises(RuntimeError, match="stopped"):
        export(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.pt"]


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"episodes": 0}, "episodes=0 must be an integer >= 1"),
        ({"episodes": 2.0}, "episodes=2.0 must be an integer >= 1"),
        ({"env_params": {"seed": 3}}, "env_params may not hold ['seed']"),
    ],
)
def test_evaluate_policy_names_a_bad_argument(kwargs, message):
    from effcov.evaluation import evaluate_policy

    kwargs = {"env_params": {"max_steps": 3}, **kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        evaluate_policy(None, **kwargs)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"threads": True}, "threads=True is not allowed: it must be an integer >= 0"),
        ({"eval": {"episodes": True}}, "eval.episodes=True is not allowed: it must be an integer"),
        ({"checkpoint": {"keep_last": 0}}, "checkpoint.keep_last=0 is not allowed"),
    ],
)
def test_check_run_refuses_bools_and_out_of_range_integers(settings, message):
    """Run settings given from Python as plain data (no typed schema to refuse a bool)."""
    from omegaconf import OmegaConf

    from trainers.config import check_run

    with pytest.raises(ValueError, match=re.escape(message)):
        check_run(OmegaConf.create(settings))

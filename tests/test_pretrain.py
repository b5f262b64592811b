"""Behaviour-cloning warm start (trainers.pretrain) and its use by both trainers."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from effcov import EffectiveCoverageEnv
from effcov.controllers import GreedyController, TeamController, make_controller
from effcov.keys import ACTION_KEY
from tests.tiny_runs import compose_cfg
from trainers.algorithms.maddpg import MADDPGLearner
from trainers.maddpg import train as train_maddpg
from trainers.mappo import train as train_mappo
from trainers.models import make_actor, make_stochastic_actor
from trainers.pretrain import behaviour_clone

TASK = {
    "n_agents": 2,
    "n_pois": 3,
    "observation": "team",
    "n_nearest_pois": 2,
    "action_mode": "waypoint",
    "max_steps": 20,
}
CLONE = {"epochs": 1, "batch_size": 4096, "lr": 1e-3, "noise": 0.3}  # a cloning's settings


@pytest.mark.parametrize("build", [make_actor, make_stochastic_actor])
def test_cloned_actor_imitates_the_teacher_on_fresh_states(build):
    torch.manual_seed(0)
    env = EffectiveCoverageEnv(n_envs=4, seed=0, **TASK)
    actor = build(env, 32, 2, True)
    stats = behaviour_clone(
        actor, env, "team:spread=0", episodes=64, epochs=40, batch_size=256, lr=3e-3, noise=0.3
    )
    assert stats["pretrain/loss"] < 0.5 * stats["pretrain/initial_loss"]
    assert stats["pretrain/transitions"] == 64 * 20 * 1  # episodes x steps
    # on episodes the clone never saw, its actions are close to the teacher's
    test_env = EffectiveCoverageEnv(n_envs=64, seed=99, **TASK)
    teacher = make_controller("team", test_env.params, spread=0.0)
    td = test_env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        student = actor(td.clone())[ACTION_KEY]
        label = teacher(td.clone())[ACTION_KEY]
    untrained = build(test_env, 32, 2, True)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        fresh = untrained(td.clone())[ACTION_KEY]
    assert (student - label).square().mean() < 0.5 * (fresh - label).square().mean()


def test_bad_pretrain_settings_fail_with_their_names():
    env = EffectiveCoverageEnv(n_envs=2, seed=0, **TASK)
    actor = make_actor(env, 8, 1, True)
    with pytest.raises(ValueError, match="episodes"):
        behaviour_clone(actor, env, "team", episodes=0, **CLONE)
    with pytest.raises(ValueError, match="pretrain teacher='tem': unknown controller 'tem'"):
        behaviour_clone(actor, env, "tem", episodes=2, **CLONE)


TINY = [
    "algo.n_envs=4",
    "env.max_steps=10",
    "env.observation=team",
    "env.action_mode=waypoint",
    "algo.total_frames=40",
    "algo.hidden_units=16",
    "+pretrain=team",
    "pretrain.episodes=8",
    "pretrain.epochs=2",
    "pretrain.batch_size=64",
    "eval.episodes=4",
    "eval.final_episodes=4",
    "logger=csv",
    "eval.gif_episodes=0",
    "progress=false",
]


def _spy_on_cloning(monkeypatch) -> list[dict]:
    """Each behaviour cloning a run starts: its teacher spec, keyword arguments, the controller
    the spec built and the returned stats."""
    import trainers.callbacks
    import trainers.pretrain

    calls = []
    clone, build = trainers.callbacks.behaviour_clone, trainers.pretrain.make_controller

    def spy_clone(actor, env, teacher, **kwargs):
        calls.append({"teacher": teacher, "kwargs": kwargs})
        calls[-1]["stats"] = clone(actor, env, teacher, **kwargs)
        return calls[-1]["stats"]

    def spy_build(name, params, **kwargs):
        calls[-1]["controller"] = build(name, params, **kwargs)
        return calls[-1]["controller"]

    monkeypatch.setattr(trainers.callbacks, "behaviour_clone", spy_clone)
    monkeypatch.setattr(trainers.pretrain, "make_controller", spy_build)
    return calls


@pytest.mark.parametrize(
    "app,train,extra",
    [
        ("maddpg", train_maddpg, ["algo.batch_size=16", "algo.updates_per_batch=1"]),
        ("mappo", train_mappo, ["algo.minibatch_size=20", "algo.epochs=1"]),
    ],
)
def test_both_trainers_warm_start_and_log_the_cloning_loss(
    tmp_path, app, train, extra, monkeypatch
):
    cloned = _spy_on_cloning(monkeypatch)
    cfg = compose_cfg(app, "+experiment=cca", *TINY, *extra)
    summary = train(cfg, tmp_path)
    (call,) = cloned  # once, before RL
    assert call["teacher"] == "team" and call["kwargs"]["episodes"] == 8
    stats = call["stats"]
    assert stats["pretrain/transitions"] == 8 * 10  # pretrain.episodes x env.max_steps
    assert stats["pretrain/loss"] < stats["pretrain/initial_loss"]
    for name, value in stats.items():  # the log holds what the cloning measured, at step 0
        (row,) = next(tmp_path.rglob(f"{name}.csv")).read_text().split()
        assert row.split(",")[0] == "0" and float(row.split(",")[1]) == pytest.approx(value)
    assert 0.0 < summary["pretrain_time_s"]


def test_mappo_cca_warm_starts_from_the_spreading_team_and_nca_learns_from_scratch():
    cca = compose_cfg("mappo", "+experiment=cca_warm")
    assert cca.pretrain.teacher == "team"  # the spreading controller of team_target
    assert cca.env.observation == "team_plan"  # the student sees the plan it clones
    assert compose_cfg("mappo", "+experiment=nca").pretrain is None
    assert compose_cfg("maddpg", "+experiment=cca").pretrain is None
    assert compose_cfg("mappo", "+experiment=cca").pretrain is None


def test_any_teacher_spec_warm_starts_the_mappo_default(tmp_path, monkeypatch):
    cloned = _spy_on_cloning(monkeypatch)
    for teacher in ("greedy", "team:spread=0"):
        cfg = compose_cfg(
            "mappo",
            "+experiment=cca",
            *TINY,
            "algo.minibatch_size=20",
            f"pretrain.teacher='{teacher}'",  # Hydra needs the quotes around '='
        )
        assert train_mappo(cfg, tmp_path / teacher.replace(":", "_"))["pretrain_time_s"] > 0
    # each spec reached the cloning and built the controller it names, with its argument
    assert [call["teacher"] for call in cloned] == ["greedy", "team:spread=0"]
    greedy, team = (call["controller"] for call in cloned)
    assert type(greedy) is GreedyController
    assert type(team) is TeamController and team.spread == 0
    assert all(c["stats"]["pretrain/loss"] < c["stats"]["pretrain/initial_loss"] for c in cloned)
    bad = "pretrain.teacher='team:sprad=1'"
    cfg = compose_cfg("mappo", "+experiment=cca", *TINY, "algo.minibatch_size=20", bad)
    with pytest.raises(ValueError, match="sprad"):
        train_mappo(cfg, tmp_path / "bad")


def test_without_a_teacher_no_pretrain_time_is_reported(tmp_path):
    tiny = [o for o in TINY if not o.startswith(("+pretrain", "pretrain."))]
    cfg = compose_cfg("mappo", "+experiment=nca", *tiny, "algo.minibatch_size=20")
    assert train_mappo(cfg, tmp_path)["pretrain_time_s"] == 0.0


def test_maddpg_target_actor_starts_from_the_warm_started_actor():
    cfg = compose_cfg("maddpg", *TINY)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="team", action_mode="waypoint")
    learner = MADDPGLearner(cfg, env)
    behaviour_clone(learner.actor, env, "team", episodes=4, **CLONE)
    online = learner.loss.actor_network_params
    target = learner.loss.target_actor_network_params
    assert any(
        not torch.equal(a, b)
        for a, b in zip(online.values(True, True), target.values(True, True), strict=True)
    )
    learner.after_pretrain()
    assert all(
        torch.equal(a, b)
        for a, b in zip(online.values(True, True), target.values(True, True), strict=True)
    )

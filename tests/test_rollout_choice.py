"""The linear slot scorer and its rollout policy-iteration trainer (trainers.rollout_choice)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from effcov import EffectiveCoverageEnv
from effcov.actions import action_to_displacement
from effcov.controllers import with_connectivity
from effcov.evaluation import evaluate_policy
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY, OBS_KEY
from effcov.observations import feature_start, observation_size
from effcov.params import make_params
from tests.tiny_runs import compose_cfg, train_and_resume
from trainers.evaluate import build_policy
from trainers.models.slot_choice import NEEDED_FEATURES, LinearSlotChoice
from trainers.rollout_choice import CommittedChoice, fit_weights, learner_return, train

TASK = {"observation": list(NEEDED_FEATURES), "n_nearest_pois": 3, "n_agents": 1}
ROLLOUT_TINY = [
    "env.max_steps=30",
    "env.n_pois=6",
    "algo.iterations=2",
    "algo.states=8",
    "algo.times=[0,4,8]",
    "eval.episodes=4",
    "eval.final_episodes=4",
    "progress=false",
    "logger=csv",
    "eval.gif_episodes=0",
]


def _obs(offsets, deficits, opened, outer):
    """One agent's observation of NEEDED_FEATURES with the given slots [K, 2], [K], [K], [K]."""
    params = make_params(**TASK)
    obs = torch.zeros(1, 1, observation_size(params))
    slots = torch.cat([torch.tensor(offsets), torch.tensor(deficits)[:, None]], -1)
    start = feature_start("team_pois_own_order", params)
    obs[0, 0, start : start + 9] = slots.flatten()
    start = feature_start("team_pois_open", params)
    obs[0, 0, start : start + 3] = torch.tensor(opened)
    start = feature_start("team_pois_outer", params)
    obs[0, 0, start : start + 3] = torch.tensor(outer)
    return obs


OFFSETS = [[1.0, 0.0], [3.0, 4.0], [0.0, -2.0]]


@pytest.mark.parametrize(
    "weights, deficits, opened, expected",
    [
        ((0.0, 0.0, 0.0), [1.0, 2.0, 3.0], [0.0, 1.0, 1.0], 1),  # the first open slot
        ((1.0, 0.0, 0.0), [1.0, 2.0, 3.0], [0.0, 1.0, 1.0], 2),  # the outer one of the open
        ((0.0, -1.0, 0.0), [1.0, 2.0, 3.0], [0.0, 1.0, 1.0], 2),  # the nearer one of the open
        ((0.0, -1.0, 0.0), [0.0, 2.0, 3.0], [0.0, 0.0, 0.0], 2),  # none open: under-covered
        ((0.0, 0.0, 1.0), [4.0, 2.0, 3.0], [0.0, 0.0, 0.0], 0),  # ... the largest deficit
    ],
)
def test_the_scorer_takes_the_best_slot_of_the_highest_level(weights, deficits, opened, expected):
    outer = [9.0, 1.0, 3.0]  # the covered or closed first slot lies farthest out
    policy = LinearSlotChoice(make_params(**TASK), torch.tensor(weights))
    assert int(policy.choose(_obs(OFFSETS, deficits, opened, outer))) == expected


def test_the_scorer_heads_for_its_slot_at_full_speed():
    params = make_params(**TASK)
    policy = LinearSlotChoice(params)
    td = EffectiveCoverageEnv(n_envs=1, seed=0, **TASK).reset()
    td.set(OBS_KEY, _obs(OFFSETS, [1.0, 2.0, 3.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]))
    move = action_to_displacement(policy(td)[ACTION_KEY], params)
    # slot 1 lies at (3, 4), 5 away: a step of d_max = 1 along it
    torch.testing.assert_close(move, torch.tensor([[[0.6, 0.8]]]))


def test_a_committed_agent_heads_for_its_target_until_it_leaves_the_list():
    params = make_params(**TASK)
    policy = CommittedChoice(LinearSlotChoice(params))
    td = EffectiveCoverageEnv(n_envs=1, seed=0, **TASK).reset()
    td.set(AGENT_POSITION_KEY, torch.tensor([[[5.0, 5.0]]]))
    td.set(OBS_KEY, _obs(OFFSETS, [1.0, 2.0, 3.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]))
    policy.target, policy.committed = torch.tensor([[[5.0, 3.0]]]), torch.tensor([[True]])
    move = action_to_displacement(policy(td)[ACTION_KEY], params)
    torch.testing.assert_close(move, torch.tensor([[[0.0, -1.0]]]))  # slot 2, not open slot 0
    assert bool(policy.committed.all())
    td.set(OBS_KEY, _obs(OFFSETS, [1.0, 2.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]))
    move = action_to_displacement(policy(td)[ACTION_KEY], params)
    torch.testing.assert_close(move, torch.tensor([[[1.0, 0.0]]]))  # covered: back to slot 0
    assert not bool(policy.committed.any())


def test_the_fit_recovers_linear_values_up_to_a_constant_per_state():
    gen = torch.Generator().manual_seed(0)
    features = torch.randn(50, 5, 3, generator=gen)
    ok = torch.rand(50, 5, generator=gen) > 0.3
    weights = torch.tensor([0.5, -1.0, 2.0])
    q = features @ weights + torch.randn(50, 1, generator=gen) * 10  # the state's value
    q = torch.where(ok, q, torch.randn(50, 5, generator=gen) * 100)  # unopened slots: noise
    fitted, r2 = fit_weights(features, q, ok)
    torch.testing.assert_close(fitted, weights, atol=1e-4, rtol=1e-4)
    assert r2 == pytest.approx(1.0)
    assert fit_weights(features[:1], q[:1], ok[:1] & False) == (None, 0.0)


def test_a_tiny_run_writes_its_files_and_its_policy_file_replays_the_final_test(tmp_path):
    cfg = compose_cfg("rollout_choice", *ROLLOUT_TINY)
    summary = train(cfg, tmp_path)
    assert json.loads((tmp_path / "summary.json").read_text())["updates"] == 2
    assert summary["algorithm"] == "rollout_choice" and summary["safety"] == "connectivity"
    scalars = tmp_path / "rollout_choice" / "scalars"
    assert (scalars / "train" / "weight_team_pois_outer.csv").is_file()
    assert (scalars / "eval" / "min_steps.csv").is_file()
    env_params = OmegaConf.to_container(cfg.env, resolve=True)
    policy, params = build_policy(str(tmp_path / "policy.pt+connectivity"), env_params, False)
    metrics, _ = evaluate_policy(policy, params, episodes=4, seed=cfg.eval.seed)
    assert float(metrics["min_steps"].mean()) == pytest.approx(summary["min_steps"]["mean"])


def test_a_resumed_run_gives_the_same_numbers_as_an_uninterrupted_one(tmp_path):
    cfg = compose_cfg("rollout_choice", *ROLLOUT_TINY)
    full, resumed = train_and_resume(train, cfg, tmp_path)
    assert resumed["updates"] == full["updates"] == 2
    for key in ("min_steps", "return", "connection_rate"):
        assert resumed[key] == full[key]
    a = torch.load(tmp_path / "full" / "policy.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "resumed" / "policy.pt", weights_only=True)["state_dict"]
    assert torch.equal(a["weights"], b["weights"]) and bool(a["weights"].abs().sum() > 0)
    for name in ("learner_return", "fit_learner_return", "accepted"):  # iteration 2: own layouts
        scalars = Path("rollout_choice", "scalars", "train", f"{name}.csv")
        full_rows = (tmp_path / "full" / scalars).read_text().splitlines()
        assert (tmp_path / "resumed" / scalars).read_text().splitlines() == full_rows[1:]


@pytest.mark.parametrize(
    "override, message",
    [
        ("algo.iterations=0", "algo.iterations=0"),
        ("algo.states=0", "algo.states=0"),
        ("algo.times=[0,30]", "algo.times=[0, 30]"),
        ("env.poi_speed=0.05", "env.poi_speed=0.05"),
        ("env.terminate_on_full_coverage=true", "env.terminate_on_full_coverage=true"),
        ("env.observation=team", "env.observation="),
    ],
)
def test_bad_settings_fail_at_start_naming_the_key(tmp_path, override, message):
    cfg = compose_cfg("rollout_choice", *ROLLOUT_TINY, override)
    with pytest.raises(ValueError, match=message.replace("[", r"\[")):
        train(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_the_learners_return_is_the_eq6_return_less_the_charge_before_completion():
    task = {"observation": list(NEEDED_FEATURES), "n_pois": 6, "max_steps": 40}
    policy = with_connectivity(LinearSlotChoice(make_params(**task)), task)
    state = EffectiveCoverageEnv(n_envs=8, seed=3, **task).reset()
    total, states = learner_return(policy, task, state, 40, charge=2.0, keep=True)
    metrics, _ = evaluate_policy(policy, task, episodes=8, seed=3)
    assert bool(metrics["completed"].bool().any()) and len(states) == 40
    # the step that covers the last PoI is not charged; an incomplete episode pays every step
    charged = torch.where(metrics["completed"].bool(), metrics["min_steps"] - 1, 40.0)
    torch.testing.assert_close(total, metrics["return"] - 2.0 * charged)

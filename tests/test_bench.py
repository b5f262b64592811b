"""Every benchmark in bench/ answers --help and runs on a tiny size, printing its table."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.tiny_runs import MADDPG_TINY, compose_cfg

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
SCRIPTS = sorted(p.stem for p in BENCH.glob("*.py") if p.stem not in ("machine", "policy_cli"))
"""The runnable scripts (``machine`` and ``policy_cli`` are their shared helpers)."""


def run(script: str, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, str(BENCH / f"{script}.py"), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory) -> str:
    from trainers.maddpg import train

    run_dir = tmp_path_factory.mktemp("tiny")
    train(compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY), run_dir)
    return str(run_dir / "policy.pt")


@pytest.mark.parametrize("script", SCRIPTS)
def test_every_benchmark_answers_help(script):
    assert "usage:" in run(script, "--help")


def test_the_tiny_runs_cover_every_benchmark():
    assert set(SCRIPTS) == set(TINY)


TINY = {
    "env_throughput": ["--quick", "--seconds", "0.05", "--threads", "1"],
    "trainer_updates": ["--steps", "1", "--threads", "1", "--only", "agent_sum"],
    "controllers_probe": ["--n-envs", "2", "--steps", "5"],
    "episode_profile": ["{policy}", "team", "--episodes", "2"],
    "action_noise": ["{policy}", "--episodes", "2", "--sigmas", "0", "0.1"],
    "policy_motion": ["{policy}", "--episodes", "2"],
    "activation": ["--repeats", "1", "--threads", "1"],
    "matmul": ["--repeats", "1", "--threads", "1"],
    "nearest_pois": ["--envs", "4", "--inputs", "2", "--repeats", "1", "--threads", "1"],
    "graph_message_passing": ["--batch", "4", "--n", "3", "5", "--seconds", "0.01"],
    "observation_features": ["--envs", "8", "--steps", "2", "--threads", "1"],
    "time_split": [
        *("--only", "maddpg", "--batches", "2", "--steps", "2", "--threads", "1"),
        *(f"--set={o}" for o in ("algo.n_envs=4", "env.max_steps=10", "algo.batch_size=16")),
        *(f"--set={o}" for o in ("algo.updates_per_batch=2", "algo.random_frames=0")),
    ],
}


@pytest.mark.parametrize("script", sorted(TINY))
def test_each_benchmark_prints_its_table_on_a_tiny_size(script, policy_file):
    args = [a.replace("{policy}", policy_file) for a in TINY[script]]
    out = run(script, *args)
    assert "|" in out and "---" in out  # a markdown table


def test_the_feature_table_has_a_row_per_feature_of_the_preset():
    from effcov.params import make_params

    out = run("observation_features", "--observation", "team_sensing", "--envs", "4", "6",
              "--steps", "2", "--together", "--threads", "1")  # fmt: skip
    rows = [line.split("|")[1].strip() for line in out.splitlines() if line.startswith("| ")]
    features = list(make_params(observation="team_sensing").observation_features)
    assert rows[1:] == ["physics", "exchange", "observation", *features, "concatenation",
                        "observation / physics"]  # fmt: skip
    assert "team connected throughout" in out


@pytest.mark.parametrize("straight_step, expected", [(0.5, 1.0), (1.0, 0.5)])
def test_full_step_reversals_count_an_agent_stepping_back_and_forth(straight_step, expected):
    # agent 0 steps +d_max, -d_max, ... along x; agent 1 walks straight along y by
    # straight_step (a half step is not a full step and is not counted)
    from tensordict import TensorDict

    sys.path.insert(0, str(BENCH))
    from episode_profile import pace

    t = 6
    sign = torch.tensor([1.0, -1.0]).repeat(t // 2)  # [T]
    zigzag = torch.stack([sign, torch.zeros(t)], -1)
    straight = torch.tensor([0.0, straight_step]).expand(t, 2)
    move = torch.stack([zigzag, straight], 1).unsqueeze(0)  # [1, T, 2 agents, 2]
    start = torch.tensor([[5.0, 5.0], [2.0, 1.0]])
    position = start + torch.cat([torch.zeros(1, 1, 2, 2), move.cumsum(1)[:, :-1]], 1)
    coverage = torch.zeros(1, t, 1)  # the PoI stays under-covered throughout
    rollout = TensorDict(
        {
            ("agents", "position"): position,
            ("next", "agents", "position"): position + move,
            ("pois", "coverage"): coverage,
            ("next", "pois", "coverage"): coverage,
            ("pois", "position"): torch.full((1, t, 1, 2), 9.0),
        },
        [1, t],
    )
    row = pace(rollout, {"n_agents": 2, "n_pois": 1})
    assert row["full-step reversals"] == pytest.approx(expected)


def test_the_mappo_update_bench_times_the_actor_learning():
    # the bench's MAPPO steps are the trainer's after actor_warmup_frames: the actor moves
    sys.path.insert(0, str(BENCH))
    from trainer_updates import _learner, _time_mappo

    tiny = ["algo.n_envs=4", "env.max_steps=10", "algo.minibatch_size=20", "algo.epochs=1"]
    _, learner, batch = _learner("mappo", [*tiny, "algo.actor_warmup_frames=100"])
    before = [p.detach().clone() for p in learner.actor.parameters()]
    _time_mappo(learner, batch, steps=1, device="cpu")
    after = list(learner.actor.parameters())
    assert all(not torch.equal(b, a) for b, a in zip(before, after, strict=True))

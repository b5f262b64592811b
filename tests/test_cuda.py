"""``device=cuda``: the env, both trainers (collection, buffers, updates, tests, resume) and the
evaluation on a GPU. Skipped where torch sees no CUDA device."""

from __future__ import annotations

import json

import pytest
import torch

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY, OBS_KEY
from tests.tiny_runs import MADDPG_TINY, MAPPO_TINY, TINY_EVAL, compose_cfg, train_and_resume
from trainers.evaluate import evaluate

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")


def test_the_env_steps_on_the_gpu_and_matches_the_cpu_physics():
    gpu = EffectiveCoverageEnv(n_envs=8, seed=0, device="cuda")
    cpu = EffectiveCoverageEnv(n_envs=8, seed=0)
    start = cpu.reset()
    layout = start.select(AGENT_POSITION_KEY, ("pois", "position"))
    td_cpu, td_gpu = cpu.reset(layout.clone()), gpu.reset(layout.to("cuda"))
    assert td_gpu[OBS_KEY].device.type == "cuda"
    action = torch.rand(8, cpu.n_agents, 2, generator=torch.Generator().manual_seed(0)) * 2 - 1
    td_cpu[ACTION_KEY], td_gpu[ACTION_KEY] = action, action.to("cuda")
    out_cpu, out_gpu = cpu.step(td_cpu)["next"], gpu.step(td_gpu)["next"]
    for key in (AGENT_POSITION_KEY, ("pois", "coverage"), ("agents", "reward"), "connected"):
        torch.testing.assert_close(out_gpu[key].cpu(), out_cpu[key], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("trainer,tiny", [("maddpg", MADDPG_TINY), ("mappo", MAPPO_TINY)])
def test_a_tiny_run_on_the_gpu_writes_its_files_and_resumes_to_the_same_numbers(
    tmp_path, trainer, tiny
):
    train = __import__(f"trainers.{trainer}", fromlist=["train"]).train
    cfg = compose_cfg(trainer, "+experiment=cca", *tiny, "device=cuda")
    full, resumed = train_and_resume(train, cfg, tmp_path)
    assert json.loads((tmp_path / "full" / "summary.json").read_text())["frames"] == 80
    state = torch.load(tmp_path / "full" / "policy.pt", weights_only=True)  # no map_location
    assert state["state_dict"] and all(v.device.type == "cpu" for v in state["state_dict"].values())
    for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
        assert resumed[key] == full[key]


def test_evaluate_runs_a_controller_and_a_trained_policy_on_the_gpu(tmp_path):
    from trainers.maddpg import train

    train(compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, "device=cuda"), tmp_path / "run")
    policy_file = tmp_path / "run" / "policy.pt"
    cfg = compose_cfg("evaluate", *TINY_EVAL, f"compare=[team,{policy_file}]", "device=cuda")
    payload = evaluate(cfg, tmp_path / "eval")
    assert set(payload["results"]) == {"team", "run"}
    assert (tmp_path / "eval" / "episodes.csv").is_file()

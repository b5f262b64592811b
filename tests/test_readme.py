"""README's examples run as written: its extension examples, each marked
``<!-- example: name -->`` before its code block, and its smoke run."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from effcov import EffectiveCoverageEnv
from effcov.evaluation import evaluate_policy
from tests.tiny_runs import MADDPG_TINY, compose_cfg

README = Path(__file__).resolve().parents[1] / "README.md"


def example(name: str) -> str:
    """The code block after ``<!-- example: name -->`` in README."""
    match = re.search(rf"<!-- example: {name} -->\n```python\n(.*?)```", README.read_text(), re.S)
    assert match, f"README has no example {name!r}"
    return match.group(1)


@pytest.fixture
def registries():
    """Run an example, then take what it registered out again."""
    from effcov.controllers import CONTROLLERS
    from trainers.algorithms import ALGORITHMS
    from trainers.models import ACTOR_NETS

    before = [dict(r) for r in (ALGORITHMS, ACTOR_NETS, CONTROLLERS)]
    yield
    for registry, saved in zip((ALGORITHMS, ACTOR_NETS, CONTROLLERS), before, strict=True):
        registry.clear()
        registry.update(saved)


def test_the_algorithm_example_trains_with_four_critics(tmp_path, registries):
    exec(example("algorithm"), {})
    from trainers.maddpg import train

    cfg = compose_cfg("maddpg", "+experiment=cca", "algo=matd3", "algo.name=matd3_q4", *MADDPG_TINY)
    summary = train(cfg, tmp_path)
    assert summary["frames"] == 80 and (tmp_path / "policy.pt").is_file()
    from trainers.algorithms import ALGORITHMS

    env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
    learner = ALGORITHMS["matd3_q4"].learner(cfg, env)
    assert len(list(learner.loss.qvalue_network_params.keys(True, True))) > 0
    assert learner.loss.num_qvalue_nets == 4


def test_the_model_example_is_an_architecture_every_algorithm_trains(tmp_path, registries):
    exec(example("model"), {})
    from trainers.maddpg import train
    from trainers.models import load_policy

    cfg = compose_cfg("maddpg", "+experiment=nca", *MADDPG_TINY, "model.architecture=normed")
    train(cfg, tmp_path)
    env = EffectiveCoverageEnv(n_envs=3, seed=1, **OmegaConf.to_container(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    assert any(isinstance(m, torch.nn.LayerNorm) for m in policy.modules())
    assert policy(env.reset())["agents", "action"].abs().max() <= 1.0


def test_the_controller_example_covers_and_joins_the_layer(registries):
    exec(example("controller"), {})
    from tensordict import TensorDict

    from effcov.actions import action_to_displacement
    from effcov.controllers import make_controller, with_connectivity
    from effcov.params import TaskParams

    # by hand: PoIs (2, 0) and (4, 0) are under-covered, (6, 6) is covered (E* = 4): every
    # agent heads for (3, 0), at most d_max = 1 a step; once all are covered, it hovers
    task = TaskParams(n_agents=2, n_pois=3)
    centroid = make_controller("centroid", task)
    state = TensorDict(
        {
            ("agents", "position"): torch.tensor([[[0.0, 0.0], [3.0, 0.5]]]),
            ("pois", "position"): torch.tensor([[[2.0, 0.0], [4.0, 0.0], [6.0, 6.0]]]),
            ("pois", "coverage"): torch.tensor([[0.0, 1.0, 4.0]]),
        },
        [1],
    )
    move = action_to_displacement(centroid(state.clone())["agents", "action"], task)
    torch.testing.assert_close(move, torch.tensor([[[1.0, 0.0], [0.0, -0.5]]]))
    state["pois", "coverage"] = torch.full((1, 3), 4.0)
    move = action_to_displacement(centroid(state)["agents", "action"], task)
    assert torch.equal(move, torch.zeros(1, 2, 2))

    params = {"max_steps": 60, "agent_init": "connected"}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **params)
    for layer in (False, True):
        policy = make_controller("centroid", env.params)
        if layer:  # the example's controller behind the layer: connected starts stay connected
            policy = with_connectivity(policy, env.params)
        metrics, _ = evaluate_policy(policy, params, episodes=4, seed=0)
        assert float(metrics["coverage_rate"].mean()) > 0.0
        if layer:
            assert float(metrics["connection_rate"].mean()) == 1.0


@pytest.mark.parametrize(
    "trainer,overrides",
    [
        ("maddpg", ["+experiment=cca"]),
        ("maddpg", ["+experiment=nca", "algo=masac"]),
        ("mappo", ["+experiment=cca"]),
        ("rollout_choice", []),
    ],
)
def test_the_smoke_budget_writes_what_a_full_run_writes(tmp_path, trainer, overrides):
    module = __import__(f"trainers.{trainer}", fromlist=["train"])
    cfg = compose_cfg(trainer, *overrides, "budget=smoke", "progress=false", "eval.gif_episodes=0")
    summary = module.train(cfg, tmp_path)
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "policy.pt").is_file()
    assert list((tmp_path / "checkpoints").glob("checkpoint-*"))
    assert summary["episodes"] == cfg.eval.final_episodes == 8
    if trainer != "rollout_choice":
        assert summary["frames"] == 1920  # two batches of 8 episodes of 120 steps


def test_an_unknown_budget_is_named(tmp_path):
    from trainers.maddpg import train

    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    cfg.budget = "tiny"
    with pytest.raises(ValueError, match="budget='tiny' is not one of"):
        train(cfg, tmp_path)


def test_the_task_snippet_gives_the_shape_its_comment_says():
    block = re.search(r"```python\n(from effcov import EffectiveCoverageEnv\ntd = .*?)```",
                      README.read_text(), re.S)  # fmt: skip
    assert block, "README's task snippet is gone"
    namespace: dict = {}
    exec(block.group(1), namespace)
    shape = list(namespace["td"]["next", "agents", "reward"].shape)
    said = re.search(r"# \[([\d, ]+)\]", block.group(1)).group(1)
    assert shape == [int(v) for v in said.split(",")] == [1024, 120, 4, 1]

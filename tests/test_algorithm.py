"""The algorithms' shared shape: the clipped optimiser step, the learner's reward, the configs."""

from __future__ import annotations

import pytest
import torch
from hydra.errors import ConfigCompositionException, MissingConfigException
from omegaconf import OmegaConf
from tensordict import TensorDict
from torch import nn

import trainers.maddpg  # noqa: F401  (registers the schemas)
from effcov.params import TaskParams
from tests.tiny_runs import CONF_DIR, compose_cfg
from trainers.algorithms.base import Algorithm
from trainers.reward import learner_reward


class _TwoGroups(Algorithm):
    def __init__(self, max_grad_norm: float) -> None:
        self.algo = OmegaConf.create({"max_grad_norm": max_grad_norm})
        self.a, self.b = nn.Linear(2, 1, bias=False), nn.Linear(2, 1, bias=False)

    def parameter_groups(self) -> dict:
        return {"actor": list(self.a.parameters()), "critic": list(self.b.parameters())}


def test_optimiser_step_clips_each_group_on_its_own_and_skips_held_optimisers():
    algo = _TwoGroups(max_grad_norm=1.0)
    with torch.no_grad():
        algo.a.weight.fill_(0.0)
        algo.b.weight.fill_(0.0)
    opt_a = torch.optim.SGD(algo.a.parameters(), lr=1.0)
    opt_b = torch.optim.SGD(algo.b.parameters(), lr=1.0)
    x = torch.tensor([[3.0, 4.0]])
    # d/dw of (0.1 w.x) is 0.1 x (norm 0.5, kept); of (10 w.x) is 10 x (norm 50, clipped to 1)
    total = 0.1 * algo.a(x).sum() + 10.0 * algo.b(x).sum()
    algo.optimiser_step(total, [opt_a, opt_b])
    torch.testing.assert_close(algo.a.weight, -torch.tensor([[0.3, 0.4]]))
    torch.testing.assert_close(algo.b.weight, -torch.tensor([[0.6, 0.8]]))
    # a held optimiser does not step, the other does
    total = algo.a(x).sum() + algo.b(x).sum()
    algo.optimiser_step(total, [opt_a, opt_b], skip=[opt_a])
    torch.testing.assert_close(algo.a.weight, -torch.tensor([[0.3, 0.4]]))
    torch.testing.assert_close(algo.b.weight, -torch.tensor([[1.2, 1.6]]))


@pytest.mark.parametrize("experiment", ["cca", "nca"])
def test_maddpg_learner_reward_charges_minus_20_at_an_exit_under_either_p_star(experiment):
    cfg = compose_cfg(
        "maddpg", f"+experiment={experiment}", "algo.shaping.distance=0", "algo.shaping.coverage=0"
    )
    reward = torch.full((1, 2, 4, 1), 0.5)
    hit = torch.tensor([[[False], [True]]])
    batch = TensorDict({"next": {"agents": {"reward": reward}, "boundary_hit": hit}}, [1, 2])
    out = learner_reward(batch, TaskParams(**OmegaConf.to_container(cfg.env)), cfg.algo)
    torch.testing.assert_close(out[0, 0], torch.full((4, 1), 0.5))
    torch.testing.assert_close(out[0, 1], torch.full((4, 1), 0.5 - 20.0))


def test_shared_settings_are_written_once():
    shared = OmegaConf.load(CONF_DIR / "algo" / "shared.yaml")
    for algo in ("maddpg", "mappo"):
        own = OmegaConf.load(CONF_DIR / "algo" / f"{algo}.yaml")
        repeated = {k for k in shared if k in own and own[k] == shared[k]}
        assert not repeated, f"conf/algo/{algo}.yaml repeats {repeated} of shared.yaml"
    mappo = compose_cfg("mappo", "+experiment=nca").algo
    maddpg = compose_cfg("maddpg", "+experiment=nca").algo
    for key in ("max_grad_norm",):
        assert mappo[key] == maddpg[key] == shared[key]


def test_unknown_algo_fails_at_start_naming_the_choices():
    with pytest.raises((ConfigCompositionException, MissingConfigException), match="maddpg"):
        compose_cfg("maddpg", "algo=qmix")


def test_the_registry_builds_every_algorithm_of_its_trainer_on_a_tiny_config():
    from effcov import EffectiveCoverageEnv
    from trainers.algorithms import ALGORITHMS

    for name, entry in ALGORITHMS.items():
        cfg = compose_cfg(entry.trainer, "+experiment=cca", f"algo={name}", "algo.hidden_units=8")
        assert cfg.algo.name == name
        env = EffectiveCoverageEnv(n_envs=2, seed=0, **OmegaConf.to_container(cfg.env))
        learner = entry.learner(cfg, env)
        assert isinstance(learner, Algorithm)
        action = learner.actor(env.reset())["agents", "action"]
        assert action.shape == (2, env.n_agents, 2) and action.abs().max() <= 1.0


@pytest.mark.parametrize(
    "trainer,algo,other", [("mappo", "masac", "maddpg"), ("maddpg", "mappo", "mappo")]
)
def test_an_algo_of_another_trainer_fails_at_start_naming_the_trainer_that_runs_it(
    tmp_path, trainer, algo, other
):
    module = __import__(f"trainers.{trainer}", fromlist=["train"])
    cfg = compose_cfg(trainer, "+experiment=cca", f"algo={algo}")
    with pytest.raises(ValueError, match=f"algo={algo} is trained by python -m trainers.{other}"):
        module.train(cfg, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_the_resolved_algo_of_each_trainers_cca_run_has_at_most_30_settings():
    def leaves(node) -> int:
        return sum(leaves(v) if isinstance(v, dict) else 1 for v in node.values())

    for trainer in ("maddpg", "mappo"):
        algo = OmegaConf.to_container(compose_cfg(trainer, "+experiment=cca").algo)
        assert leaves(algo) <= 30, (trainer, sorted(algo))


MODEL_TASKS = {
    "mlp": {"observation": "team_local"},
    "teammates": {"observation": "team_local"},
    "set": {"observation": "entities"},
    "gnn": {"observation": "sensing"},
    "pointer": {"observation": "team", "action_mode": "waypoint"},
    "pointer_choice": {"observation": "team", "action_mode": "waypoint"},
}
"""A task each registered actor network reads (the pointer families need a PoI list and a
waypoint to head for; the set family the entities observation, the graph family sensing)."""


def test_the_model_registry_builds_every_architecture_on_a_tiny_task():
    from effcov import EffectiveCoverageEnv
    from trainers.models import ACTOR_NETS, make_actor, make_stochastic_actor

    assert set(ACTOR_NETS) == set(MODEL_TASKS)
    conf_models = {
        compose_cfg("mappo", f"model={p.stem}").model.architecture
        for p in (CONF_DIR / "model").glob("*.yaml")
    }
    assert conf_models == set(ACTOR_NETS)  # every registered family has its conf/model file
    for name, task in MODEL_TASKS.items():
        env = EffectiveCoverageEnv(n_envs=2, seed=0, n_nearest_pois=3, **task)
        builders = [make_stochastic_actor] + ([] if name == "pointer_choice" else [make_actor])
        for build in builders:
            action = build(env, 8, 1, True, architecture=name)(env.reset())["agents", "action"]
            assert action.shape == (2, env.n_agents, 2) and action.abs().max() <= 1.0

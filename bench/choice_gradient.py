"""Does MAPPO's own gradient point from a learned choice actor toward the open-slot rule?

Restores a MAPPO checkpoint of a ``model=pointer_choice`` run with ``team_pois_open`` in view
(its saved config, actor and value), collects ``--batches`` training batches with its
sampling policy (behind the layer if the run trained behind it), and estimates, per batch, the
derivative along one direction of the policy: ``beta`` added to the logit of the rule's slot
(:func:`open_slot_rule.first_open_slot`) for every agent and step. Columns:

- ``E[A_norm d log pi / d beta]``: the PPO objective's derivative at ratio 1, with the
  advantages of GAE at each ``--lambdas`` normalised as the trainer does, +- its standard
  error over the batch's envs;
- ``c_H dH / d beta``: the entropy bonus's derivative (``algo.entropy_coeff`` times the
  derivative of the actor's mean entropy); the loss follows the sum of the two.

A positive objective derivative means the learner's own gradient, with this value, points
toward the rule (``bench/choice_vs_rule.py`` measures the return along the same line).

Usage::

    python bench/choice_gradient.py <run>/checkpoints/checkpoint-000007372800 --batches 2
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from open_slot_rule import first_open_slot
from torchrl.checkpoint import Checkpoint, resolve_checkpoint_path
from torchrl.collectors import Collector
from torchrl.objectives.value import GAE

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, DONE_KEY, OBS_KEY, REWARD_KEY, TERMINATED_KEY
from trainers.config import MAPPOTrainConfig
from trainers.loop import collection_env, resumed_config
from trainers.mappo import MAPPOLearner
from trainers.models import PointerChoice

ADVANTAGE = ("agents", "probe_advantage")
CONF = Path(__file__).resolve().parents[1] / "conf"


def along_rule(dist: PointerChoice, rule: torch.Tensor, beta: torch.Tensor) -> PointerChoice:
    """``dist`` with ``beta`` added to the logit of the slots ``rule`` marks (one-hot)."""
    low, high = dist.mid - dist.half, dist.mid + dist.half
    return PointerChoice(dist.loc, dist.scale, dist.logits + beta * rule, low, high)


@torch.no_grad()
def derivatives(dist: PointerChoice, rule: torch.Tensor, action: torch.Tensor):
    """``d log pi(action) / d beta`` per agent-step and ``d mean entropy / d beta`` at
    ``beta = 0`` (forward mode)."""
    zero, one = torch.zeros(()), torch.ones(())
    _, score = torch.func.jvp(lambda b: along_rule(dist, rule, b).log_prob(action), (zero,), (one,))
    _, entropy = torch.func.jvp(
        lambda b: along_rule(dist, rule, b).entropy().mean(), (zero,), (one,)
    )
    return score, entropy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", help="a MAPPO run's checkpoint directory")
    parser.add_argument("--batches", type=int, default=2)
    parser.add_argument("--lambdas", type=float, nargs="+", default=[0.95, 0.99, 1.0])
    parser.add_argument("--seed", type=int, default=7, help="the collected episodes")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    path = resolve_checkpoint_path(args.checkpoint)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        composed = compose("mappo", overrides=[f"resume={path}"])
    cfg = resumed_config(composed, MAPPOTrainConfig)
    if cfg.model.architecture != "pointer_choice":
        parser.error(f"the run's model is {cfg.model.architecture}: it needs pointer_choice")
    algo = cfg.algo
    env_params = OmegaConf.to_container(cfg.env, resolve=True)
    base = EffectiveCoverageEnv(n_envs=algo.n_envs, seed=args.seed, **env_params)
    if "team_pois_open" not in base.params.observation_features:
        parser.error("the run's observation needs team_pois_open (the rule reads it)")
    learner = MAPPOLearner(cfg, base)
    Checkpoint(**learner.checkpoint_parts()).load(path)
    env = collection_env(base, safety=cfg.safety is not None)
    collector = Collector(
        env,
        learner.explore,
        frames_per_batch=algo.n_envs * base.params.max_steps,
        total_frames=-1,
        reset_at_each_iter=True,
        auto_register_policy_transforms=False,
    )
    estimators = {}
    for lmbda in args.lambdas:
        estimators[lmbda] = GAE(gamma=algo.gamma, lmbda=lmbda, value_network=learner.value)
        estimators[lmbda].set_keys(
            advantage=ADVANTAGE,
            value_target=("agents", "probe_value_target"),
            value=learner.loss.tensor_keys.value,
            reward=REWARD_KEY,
            done=DONE_KEY,
            terminated=TERMINATED_KEY,
        )
    print("| batch | GAE lambda | E[A_norm d log pi / d beta] | c_H dH / d beta |")
    print("|---|---|---|---|")
    for batch_index, batch in zip(range(args.batches), collector, strict=False):
        data = learner.process_batch(batch, algo.total_frames)
        rule = torch.nn.functional.one_hot(
            first_open_slot(data.get(OBS_KEY), base.params), base.params.n_nearest_pois
        ).to(data.get(OBS_KEY))
        dist, action = learner.actor.get_dist(data.clone()), data.get(ACTION_KEY)
        score, entropy = derivatives(dist, rule, action)
        for lmbda, estimator in estimators.items():
            with torch.no_grad():
                advantage = estimator(data.clone()).get(ADVANTAGE).squeeze(-1)
            advantage = (advantage - advantage.mean()) / advantage.std()
            per_env = (advantage * score).mean((1, 2))
            error = per_env.std() / math.sqrt(per_env.numel())
            print(
                f"| {batch_index} | {lmbda:g} | {float(per_env.mean()):+.5f} +- {float(error):.5f} "
                f"| {algo.entropy_coeff * float(entropy):+.5f} |"
            )


if __name__ == "__main__":
    main()

"""Evaluate a policy on seeded episodes and summarise metrics with bootstrap intervals.

The same ``seed`` gives the same layouts (agents and PoIs) to every policy, so results of two
policies pair episode by episode (:func:`torchrl.collectors.paired_comparison`).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import bootstrap_estimate, paired_comparison
from torchrl.envs.utils import ExplorationType, set_exploration_type

from effcov.controllers.random_policy import RandomController
from effcov.env import EffectiveCoverageEnv
from effcov.keys import HEARD_KEY, KNOWLEDGE_KEY
from effcov.metrics import episode_metrics
from effcov.params import check_int

KNOWLEDGE_KEYS = (KNOWLEDGE_KEY, HEARD_KEY, ("next", *KNOWLEDGE_KEY), ("next", *HEARD_KEY))
"""What each agent knows (its coverage map [N, N, M], its last-heard positions): carried from
step to step, left out of an evaluation's rollout (at N = 32, M = 80 it is 32 MB a step for 100
episodes)."""

METRIC_LABELS = {
    "coverage_rate": "coverage rate",
    "connection_rate": "connection rate",
    "min_steps": "min-steps",
    "components": "components",
    "return": "return",
    # the connection's two parts, bootstrapped last: the intervals above do not depend on them
    "join_steps": "join steps",
    "split_steps": "split steps",
}
"""The metrics an evaluation summarises, in order, and each one's column heading."""
SUMMARY_METRICS = tuple(METRIC_LABELS)
LOWER_IS_BETTER = ("join_steps", "split_steps", "min_steps", "components")


@torch.no_grad()
def evaluate_policy(
    policy: Callable[[TensorDictBase], TensorDictBase] | None,
    env_params: dict,
    *,
    episodes: int = 100,
    seed: int = 0,
    device: torch.device | str = "cpu",
    deterministic: bool = True,
) -> tuple[TensorDict, TensorDictBase]:
    """Run ``episodes`` episodes in one batched env and measure each.

    Args:
        policy: a module writing ``("agents", "action")`` (run in deterministic mode unless
            ``deterministic=False``), or
            ``None`` for uniformly random actions
            (:class:`~effcov.controllers.RandomController` seeded with ``seed``).
        env_params (dict): the task's parameters (:class:`effcov.TaskParams` fields).

    Keyword Args:
        episodes (int): number of episodes (one env each). Defaults to 100.
        seed (int): the env seed; the same seed gives the same layouts. Defaults to 0.
        device: where to run. Defaults to ``"cpu"``.
        deterministic (bool): the policy's deterministic action (``True``) or a sample of its
            distribution, as in training (``False``; seeded by the global torch seed).
            Defaults to ``True``.

    Returns:
        the per-episode metrics [episodes] (see :func:`effcov.metrics.episode_metrics`) and
        the rollout [episodes, T], without the agents' knowledge (:data:`KNOWLEDGE_KEYS`).

    Examples:
        >>> metrics, rollout = evaluate_policy(None, {"max_steps": 5}, episodes=4, seed=1)
        >>> sorted(metrics.keys())[:2]
        ['boundary_hit', 'completed']
    """
    check_int("episodes", episodes, minimum=1)
    taken = sorted({"n_envs", "seed", "device"} & set(env_params))
    if taken:
        raise ValueError(f"env_params may not hold {taken}: episodes, seed and device set them.")
    env = EffectiveCoverageEnv(n_envs=episodes, seed=seed, device=device, **env_params)
    if policy is None:
        policy = RandomController(env.params, seed=seed)
    mode = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    with set_exploration_type(mode):
        rollout = env.rollout(
            env.params.max_steps,
            policy,
            callback=_forget_knowledge,
            break_when_any_done=False,
            auto_cast_to_device=True,
            return_contiguous=False,
        )
    rollout = rollout.exclude(*KNOWLEDGE_KEYS)
    return episode_metrics(rollout, env.params.max_steps, env.params.comm_range), rollout


def _forget_knowledge(env, step: TensorDictBase) -> None:
    """Drop a stored step's knowledge (the next step reads its own reference to it)."""
    step.exclude(*KNOWLEDGE_KEYS, inplace=True)


def format_interval(stat: dict) -> str:
    """``mean [ci_low, ci_high]`` of a :func:`summarize` entry, three decimals.

    Examples:
        >>> format_interval({"mean": 0.5, "ci_low": 0.25, "ci_high": 0.75})
        '0.500 [0.250, 0.750]'
    """
    return f"{stat['mean']:.3f} [{stat['ci_low']:.3f}, {stat['ci_high']:.3f}]"


def summarize(metrics: TensorDictBase, *, seed: int = 0) -> dict:
    """Mean and bootstrap 95% interval of each metric, plus the boundary-hit rate.

    Returns a JSON-ready dict ``{"coverage_rate": {"mean", "ci_low", "ci_high"}, ...,
    "completed_rate": float, "boundary_hit_rate": float, "episodes": int}``.

    Examples:
        >>> keys = (*SUMMARY_METRICS, "completed", "boundary_hit")
        >>> metrics = TensorDict({k: torch.tensor([1.0, 0.0]) for k in keys}, batch_size=[2])
        >>> summary = summarize(metrics)
        >>> summary["coverage_rate"]["mean"], summary["boundary_hit_rate"], summary["episodes"]
        (0.5, 0.5, 2)
    """
    gen = torch.Generator().manual_seed(seed)
    out = {}
    for key in SUMMARY_METRICS:
        est = bootstrap_estimate(metrics[key].float().cpu(), statistic="mean", generator=gen)
        out[key] = {
            "mean": float(est["estimate"]),
            "ci_low": float(est["ci_low"]),
            "ci_high": float(est["ci_high"]),
        }
    out["completed_rate"] = float(metrics["completed"].float().mean())
    out["boundary_hit_rate"] = float(metrics["boundary_hit"].float().mean())
    out["episodes"] = int(metrics.batch_size[0])
    return out


def compare(first: TensorDictBase, second: TensorDictBase, *, seed: int = 0) -> dict:
    """Paired comparison ``first - second`` per metric (same seeded episodes).

    Returns ``{metric: {"difference", "ci_low", "ci_high", "probability_of_improvement"}}``:
    the mean paired difference with its bootstrap interval, and the fraction of episodes where
    ``first`` does better than ``second`` (ties count half): larger for rates and return,
    smaller for :data:`LOWER_IS_BETTER` metrics (min-steps).

    Examples:
        >>> ones = TensorDict({k: torch.ones(3) for k in SUMMARY_METRICS}, batch_size=[3])
        >>> result = compare(ones, ones * 0)  # first is 1 more in every episode
        >>> result["coverage_rate"], result["min_steps"]["probability_of_improvement"]
        ({'difference': 1.0, 'ci_low': 1.0, 'ci_high': 1.0, 'probability_of_improvement': 1.0}, 0.0)
    """
    gen = torch.Generator().manual_seed(seed)
    out = {}
    for key in SUMMARY_METRICS:
        res = paired_comparison(
            first[key].float().cpu(), second[key].float().cpu(), statistic="mean", generator=gen
        )
        larger = float(res["probability_of_improvement"])  # P(first > second), ties half
        out[key] = {
            "difference": float(res["estimate"]),
            "ci_low": float(res["ci_low"]),
            "ci_high": float(res["ci_high"]),
            "probability_of_improvement": 1.0 - larger if key in LOWER_IS_BETTER else larger,
        }
    return out

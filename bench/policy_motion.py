"""How trained policies move in their test episodes: one row per ``policy.pt``.

Runs each policy deterministically on the trainers' test episodes (``--episodes`` seeded
layouts, ``--seed`` as ``eval.seed``) of the task it was trained on. Columns: coverage rate,
completed rate (every PoI covered), and over the last 20 steps of the incomplete episodes
(where PoIs remain to cover) the mean cosine between an agent's consecutive actions (about
-1: the agent reverses every step, a period-2 oscillation) and the mean distance an agent
travelled against its net displacement.

Usage::

    python bench/policy_motion.py outputs/runs/<date>/<time>_cca/policy.pt [more policy.pt]
"""

from __future__ import annotations

import argparse

import torch

from effcov import EffectiveCoverageEnv
from effcov.evaluation import evaluate_policy
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY
from trainers.models import load_policy, policy_env_params

LAST = 20  # steps at the end of an episode over which travel and displacement are measured


def motion(policy_file: str, episodes: int, seed: int) -> dict:
    """The row of one policy file (module docstring)."""
    env_params = policy_env_params(policy_file)
    policy = load_policy(policy_file, EffectiveCoverageEnv(n_envs=1, seed=0, **env_params))
    metrics, rollout = evaluate_policy(policy, env_params, episodes=episodes, seed=seed)
    stuck = ~metrics["completed"].bool()
    last = min(LAST, rollout.shape[1] - 1)  # shorter episodes: all their steps but the first
    action = rollout.get(ACTION_KEY)[stuck, -last:]  # [E, last, N, 2]
    reversal = torch.nn.functional.cosine_similarity(action[:, 1:], action[:, :-1], dim=-1)
    position = rollout.get(AGENT_POSITION_KEY)[stuck]  # [E, T, N, 2]
    travel = (position[:, -last:] - position[:, -last - 1 : -1]).norm(dim=-1).sum(1)  # [E, N]
    net = (position[:, -1] - position[:, -last - 1]).norm(dim=-1)
    some = bool(stuck.any())
    row = {
        "coverage": float(metrics["coverage_rate"].float().mean()),
        "completed": 1.0 - float(stuck.float().mean()),
        "action cosine": float(reversal.mean()) if some else float("nan"),
        "travel / net": f"{float(travel.mean()):.2f} / {float(net.mean()):.2f}" if some else "-",
    }
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", nargs="+", help="policy.pt files of trained runs")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=12345, help="the layouts (eval.seed)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    columns = None
    for policy_file in args.policies:
        row = motion(policy_file, args.episodes, args.seed)
        if columns is None:
            columns = list(row)
            print("| policy | " + " | ".join(columns) + " |")
            print("|---" * (len(columns) + 1) + "|")
        cells = [f"{v:.3f}" if isinstance(v, float) else v for v in row.values()]
        print(f"| {policy_file} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

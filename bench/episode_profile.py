"""Where in an episode policies gain or lose: connection and coverage step by step.

Runs each policy (a ``policy.pt`` or a controller name such as ``team``) deterministically on
the trainers' test episodes (``--episodes`` seeded layouts, ``--seed`` as ``eval.seed``) of
the task the first policy file was trained on, and prints one row per policy: the share of
episodes connected after each of the first ``--first`` steps, the connection rate over the
steps after those (and over those steps before and after every PoI is covered), the coverage
rate at a few steps, and the mean min-steps. From uniform starts the first steps show how fast
a team gathers; the later columns how fast it covers.
The last three explain the pace, per step while a PoI is under-covered: the mean move as a
share of d_max, the coverage delivered that counts (towards E*_j of under-covered PoIs) and
the overshoot (what a PoI receives beyond E*_j in the step that completes it, e.g. from more
agents on it than it still needs); the share of PoI completions with all N agents within
r of the PoI (a team that moves as one stack from PoI to PoI scores 1); and the full-step
reversals: of an agent's consecutive moves both longer than 0.8 d_max while a PoI is
under-covered, the share whose second turns back by more than 120 degrees (an agent that
zigzags or hovers by stepping back and forth scores near 1, one that travels straight 0).

Usage::

    python bench/episode_profile.py <run>/policy.pt team greedy+connectivity
"""

from __future__ import annotations

import torch
from policy_cli import policies_parser, policies_task

from effcov import TaskParams
from effcov.evaluation import evaluate_policy
from trainers.evaluate import build_policy

COVERAGE_STEPS = (10, 20, 30, 40, 50)


def profile(spec: str, env_params: dict, episodes: int, seed: int, first: int) -> dict:
    """The row of one policy (module docstring)."""
    policy, params = build_policy(spec, env_params, safety=False)
    metrics, rollout = evaluate_policy(policy, params, episodes=episodes, seed=seed)
    connected = rollout.get(("next", "connected")).float().squeeze(-1)  # [E, T]
    coverage = rollout.get(("next", "coverage_rate")).squeeze(-1)
    row = {f"connected at {t + 1}": float(connected[:, t].mean()) for t in range(first)}
    row[f"connection after {first}"] = float(connected[:, first:].mean())
    done = torch.cat([coverage.new_zeros(coverage[:, :1].shape), coverage[:, :-1]], 1) >= 1.0
    later = torch.zeros_like(done)
    later[:, first:] = True  # steps after the first, split by whether every PoI was covered
    row["connection while covering"] = float(connected[later & ~done].mean())
    row["connection once covered"] = float(connected[later & done].mean())
    steps = [t for t in COVERAGE_STEPS if t <= coverage.shape[1]]  # within the episode
    row.update({f"coverage at {t}": float(coverage[:, t - 1].mean()) for t in steps})
    row["min-steps"] = float(metrics["min_steps"].float().mean())
    row.update(pace(rollout, params))
    return row


def pace(rollout, params: dict) -> dict:
    """Mean move / d_max, useful coverage and overshoot per step before completion, stacked
    completions and full-step reversals (module docstring)."""
    p = TaskParams(**params)
    position = rollout.get(("agents", "position"))  # [E, T, N, 2]
    after_move = rollout.get(("next", "agents", "position"))
    moved = (after_move - position).norm(dim=-1).mean(-1)
    before = rollout.get(("pois", "coverage"))  # [E, T, M]
    after = rollout.get(("next", "pois", "coverage"))
    target = torch.as_tensor(p.desired_coverage, dtype=before.dtype).expand_as(before)
    useful = (torch.minimum(after, target) - torch.minimum(before, target)).sum(-1)
    # what the PoIs completed in the step received beyond their E*
    overshoot = ((after - target).clamp_min(0.0) * (before < target)).sum(-1)
    active = (before < target).any(-1).float()  # [E, T]: some PoI still under-covered
    steps = active.sum()
    pois = rollout.get(("pois", "position")).unsqueeze(-3)  # [E, T, 1, M, 2]
    sensing = ((after_move.unsqueeze(-2) - pois).norm(dim=-1) < p.sensing_radius).sum(-2)
    completed = (before < target) & (after >= target)
    move = after_move - position  # [E, T, N, 2]
    first, second = move[:, :-1], move[:, 1:]
    full = (first.norm(dim=-1) > 0.8 * p.max_distance) & (
        second.norm(dim=-1) > 0.8 * p.max_distance
    )
    full &= (active[:, :-1] * active[:, 1:]).bool().unsqueeze(-1)  # both while covering
    back = torch.nn.functional.cosine_similarity(first, second, dim=-1) < -0.5
    return {
        "move / d_max": float((moved * active).sum() / steps) / p.max_distance,
        "useful coverage / step": float((useful * active).sum() / steps),
        "overshoot / step": float((overshoot * active).sum() / steps),
        "stacked completions": float((sensing[completed] == p.n_agents).float().mean()),
        "full-step reversals": float(back[full].float().mean()),
    }


def main() -> None:
    parser = policies_parser(__doc__.splitlines()[0])
    parser.add_argument("--first", type=int, default=6, help="steps shown one by one")
    args = parser.parse_args()
    env_params = policies_task(parser, args)
    columns = None
    for spec in args.policies:
        row = profile(spec, env_params, args.episodes, args.seed, args.first)
        if columns is None:
            columns = list(row)
            print("| policy | " + " | ".join(columns) + " |")
            print("|---" * (len(columns) + 1) + "|")
        print(f"| {spec} | " + " | ".join(f"{v:.3f}" for v in row.values()) + " |")


if __name__ == "__main__":
    main()

"""Baseline controllers on the paper preset: coverage, connection and min-steps, as markdown.

For each start (``agent_init`` uniform and connected) and each controller, with and without
the connectivity layer, runs ``--n-envs`` episodes of ``--steps`` steps (one episode per env,
env seed ``--seed``) and prints the episode metrics of docs/design.md, averaged:

* coverage: M*/M at the episode's last step;
* connection: the fraction of the T steps whose ``("next", "connected")`` is true (steps
  after a boundary termination count as not connected);
* min-steps: the first step with M* = M, else T.

Run: ``python bench/controllers_probe.py`` (about half a minute on one CPU core).
"""

from __future__ import annotations

import argparse
import time

import torch

from effcov import EffectiveCoverageEnv
from effcov.controllers import make_controller

CASES = [
    ("random", {}),
    ("greedy", {"assignment": "nearest"}),
    ("greedy", {"assignment": "matching"}),
    ("effective_coverage", {}),
    ("team", {}),
    ("team", {"spread": 0.0}),  # the whole team onto the under-covered PoI nearest its centroid
]


@torch.no_grad()
def episode_metrics(env: EffectiveCoverageEnv, policy, steps: int) -> dict[str, float]:
    """Mean coverage rate at the end, connection rate and min-steps over the env batch."""
    td = env.reset()
    n = env.n_envs
    alive = torch.ones(n, dtype=torch.bool)
    connected_steps = torch.zeros(n)
    coverage = torch.zeros(n)
    min_steps = torch.full((n,), float(steps))
    for t in range(1, steps + 1):
        td = env.step(policy(td))
        nxt = td["next"]
        rate = nxt["coverage_rate"].squeeze(-1)
        connected_steps += (nxt["connected"].squeeze(-1) & alive).float()
        coverage = torch.where(alive, rate, coverage)
        first = alive & (rate >= 1.0) & (min_steps == steps)
        min_steps = torch.where(first, torch.full_like(min_steps, t), min_steps)
        alive &= ~nxt["done"].squeeze(-1)
        td = env.step_mdp(td)
    return {
        "coverage": coverage.mean().item(),
        "connection": (connected_steps / steps).mean().item(),
        "min_steps": min_steps.mean().item(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-envs", type=int, default=100)
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    inits = ("uniform", "connected")
    rows = []
    start = time.perf_counter()
    for name, kwargs in CASES:
        for layer in (False, True):
            row = [name + "".join(f" ({v})" for v in kwargs.values()), "yes" if layer else "no"]
            for init in inits:
                env = EffectiveCoverageEnv(
                    args.n_envs, seed=args.seed, agent_init=init, max_steps=args.steps
                )
                policy = make_controller(name, env.params, connectivity=layer, **kwargs)
                m = episode_metrics(env, policy, args.steps)
                row += [f"{m['coverage']:.3f}", f"{m['connection']:.3f}", f"{m['min_steps']:.1f}"]
            rows.append(row)
    elapsed = time.perf_counter() - start

    print(
        f"Paper preset, {args.n_envs} episodes of {args.steps} steps per cell, env seed "
        f"{args.seed} ({elapsed:.0f} s).\n"
    )
    header = ["controller", "layer"]
    for init in inits:
        header += [f"{init} coverage", f"{init} connection", f"{init} min-steps"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()

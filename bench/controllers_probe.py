"""Baseline controllers on the paper preset: coverage, connection and min-steps, as markdown.

For each start (``agent_init`` uniform and connected) and each controller, with and without
the connectivity layer, runs ``--n-envs`` episodes of ``--steps`` steps (one episode per env,
env seed ``--seed``, :func:`effcov.evaluation.evaluate_policy`) and prints the episode
metrics of docs/design.md, averaged: coverage (M*/M at the episode's last step), connection
(the fraction of the T steps connected; steps after a boundary exit count as not connected)
and min-steps (the first step with M* = M, else T).

Run: ``python bench/controllers_probe.py`` (about half a minute on one CPU core).
"""

from __future__ import annotations

import argparse
import time

import torch

from effcov.controllers import make_controller
from effcov.evaluation import evaluate_policy

CASES = [
    ("random", {}),
    ("greedy", {"assignment": "nearest"}),
    ("greedy", {"assignment": "matching"}),
    ("effective_coverage", {}),
    ("team", {}),
    ("team", {"spread": 0.0}),  # the whole team onto the under-covered PoI nearest its centroid
]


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
                task = {"agent_init": init, "max_steps": args.steps}
                policy = make_controller(name, task, connectivity=layer, **kwargs)
                m, _ = evaluate_policy(policy, task, episodes=args.n_envs, seed=args.seed)
                means = [float(m[key].mean()) for key in ("coverage_rate", "connection_rate")]
                row += [f"{means[0]:.3f}", f"{means[1]:.3f}", f"{float(m['min_steps'].mean()):.1f}"]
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

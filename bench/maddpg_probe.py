"""MADDPG's learning probe: train in-process and print the test metrics and the critic
diagnostics (:meth:`trainers.maddpg.MADDPGLearner.diagnostics`) every few batches, one row each.

A rung of the task ladder is a set of overrides (``--rung``): ``nca1`` one agent and one PoI
under NCA, ``nca5`` one agent and five PoIs, ``nca`` and ``cca`` the full task (N = 4, M = 20).
Every other argument is a Hydra override of ``trainers.maddpg``'s config. The test is the
deterministic actor on ``--episodes`` seeded episodes (seed 1).

Usage::

    python bench/maddpg_probe.py --rung nca1 --batches 25 algo.shaping.distance=5
    python bench/maddpg_probe.py --rung cca --batches 40 --threads 1
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from effcov import EffectiveCoverageEnv
from effcov.evaluation import evaluate_policy
from trainers.loop import collection_env
from trainers.maddpg import learner_class

CONF = Path(__file__).resolve().parents[1] / "conf"
RUNGS = {
    "nca1": ["+experiment=nca", "env.n_agents=1", "env.n_pois=1", "env.n_nearest_pois=1"],
    "nca5": ["+experiment=nca", "env.n_agents=1", "env.n_pois=5"],
    "nca": ["+experiment=nca"],
    "cca": ["+experiment=cca"],
}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rung", choices=sorted(RUNGS), default="nca1")
    parser.add_argument("--batches", type=int, default=25, help="collected batches")
    parser.add_argument("--every", type=int, default=5, help="batches between rows")
    parser.add_argument("--episodes", type=int, default=50, help="test episodes per row")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of trainers.maddpg")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("maddpg", overrides=RUNGS[args.rung] + args.overrides)
    base = EffectiveCoverageEnv(n_envs=cfg.algo.n_envs, seed=0, **dict(cfg.env))
    env = collection_env(base)
    learner = learner_class(cfg.algo.loss)(cfg, base)
    print(f"{cpu_model()}, {torch.get_num_threads()} threads")
    print(f"rung {args.rung}, overrides: {' '.join(args.overrides) or 'none'}")
    print(
        "| frames | s | test coverage | test connection | min-steps | aim | dQ/da | sat | Q - MC |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    frames, start = 0, time.perf_counter()
    for i in range(args.batches):
        with torch.no_grad():
            batch = env.rollout(base.params.max_steps, learner.explore, break_when_any_done=False)
        frames += batch.numel()
        learner.update(batch, None, frames=frames)
        learner.after_batch(batch.numel())
        if (i + 1) % args.every and i + 1 != args.batches:
            continue
        diag = learner.diagnostics(batch)
        metrics, _ = evaluate_policy(learner.actor, dict(cfg.env), episodes=args.episodes, seed=1)
        print(
            f"| {frames} | {time.perf_counter() - start:.0f} "
            f"| {float(metrics['coverage_rate'].float().mean()):.3f} "
            f"| {float(metrics['connection_rate'].float().mean()):.3f} "
            f"| {float(metrics['min_steps'].float().mean()):.1f} "
            f"| {diag['diag/aim_cosine']:.2f} | {diag['diag/grad_cosine']:.2f} "
            f"| {diag['diag/saturation']:.2f} | {diag['diag/q_bias']:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

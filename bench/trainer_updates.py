"""Gradient-step cost of the trainers: milliseconds per update and transitions per second.

Each row builds a trainer's learner (the registered one of its ``algo``,
:data:`trainers.algorithms.ALGORITHMS`) from the Hydra defaults plus the row's overrides, fills it
with one collected batch of the trainer's default env (``team_cartesian`` for MADDPG, ``team``
for MAPPO), then times ``--steps`` gradient
steps exactly as the trainer takes them (MADDPG: one sampled minibatch through DDPGLoss,
backward, two clipped Adam steps, soft target update; MAPPO: one ClipPPOLoss minibatch step
on a batch whose GAE is computed). Columns: ms per step, transitions per second through the
loss, and the wall time of one training batch of updates at the defaults (MADDPG:
``updates_per_batch`` steps; MAPPO: ``epochs`` x minibatches).

Usage::

    python bench/trainer_updates.py               # the full table (use a quiet machine)
    python bench/trainer_updates.py --threads 1
    python bench/trainer_updates.py --threads 1 --only defaults gnn   # the graph actor's rows
    python bench/trainer_updates.py --only defaults algo --skip model=set   # no entity rows
    python bench/trainer_updates.py --device cuda                     # on a GPU
    python bench/trainer_updates.py --set matmul_precision=medium     # every row with it
"""

from __future__ import annotations

import argparse
import time

import torch
from hydra import compose, initialize_config_dir
from machine import machine_line, synchronize

from effcov import EffectiveCoverageEnv
from effcov.env import check_device
from trainers.algorithms import ALGORITHMS
from trainers.config import CONF_DIR, register_configs
from trainers.loop import collection_env, set_torch

register_configs()
ROWS = [
    ("maddpg", ["algo=maddpg_paper"]),  # one actor and one critic per agent (vmap), batch 1024
    ("maddpg", []),  # one shared actor, the additive critic plus a joint term (CCA), batch 256
    ("maddpg", ["algo.critic_input=agent_sum"]),  # the additive critic alone
    ("maddpg", ["algo.critic_input=observations"]),  # one joint critic per agent
    ("maddpg", ["algo.critic_input=observations", "algo.share_critic=true"]),  # one team critic
    ("maddpg", ["algo=matd3"]),
    ("mappo", []),
    ("mappo", ["algo.critic_hidden_units=256"]),
    ("mappo", ["algo.minibatch_size=2048"]),
    ("maddpg", ["model=gnn"]),  # the graph actor (message passing over the links), flat critic
    ("mappo", ["model=gnn"]),
    ("maddpg", ["model=set"]),  # the entity actor (any N and M), the flat critic
    ("maddpg", ["model=set", "model.critic=set"]),  # and the DeepSets critic
    ("mappo", ["model=set"]),  # the entity actor, the flat value on the state
    ("mappo", ["model=set", "model.critic=set", "algo.critic_input=observations"]),
]


def _learner(app: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(app, overrides=["+experiment=cca", *overrides])
    set_torch(cfg)  # the run's matmul precision (its threads: --threads)
    base = EffectiveCoverageEnv(n_envs=cfg.algo.n_envs, seed=0, device=cfg.device, **dict(cfg.env))
    env = collection_env(base)
    learner = ALGORITHMS[cfg.algo.name].learner(cfg, base)
    with torch.no_grad():
        batch = env.rollout(base.params.max_steps, learner.explore, break_when_any_done=False)
    return cfg, learner, batch


def _time_maddpg(learner, batch, steps: int, device: str) -> tuple[float, int]:
    algo = learner.algo
    learner.buffer.extend(learner.process_batch(batch, 0).reshape(-1))
    algo_steps = algo.updates_per_batch
    # time whole update() calls without storing more data: an empty batch stores nothing
    empty = batch[:0]
    learner.update(empty, frames=10**12)  # warm-up
    synchronize(device)
    t = time.perf_counter()
    calls = max(steps // algo_steps, 1)
    for _ in range(calls):
        learner.update(empty, frames=10**12)
    synchronize(device)
    per_step = (time.perf_counter() - t) / (calls * algo_steps)
    return per_step, algo.batch_size


def _time_mappo(learner, batch, steps: int, device: str) -> tuple[float, int]:
    # past actor_warmup_frames: the actor's loss is in every step, as in training
    frames = learner.algo.actor_warmup_frames + batch.numel()
    learner.update(batch, frames=frames)  # fills the minibatch buffer, warm-up
    synchronize(device)
    t = time.perf_counter()
    done = 0
    while done < steps:
        out = learner.update(batch, frames=frames)
        done += out["updates"]
    synchronize(device)
    per_step = (time.perf_counter() - t) / done  # includes GAE once per batch
    return per_step, learner.data.batch_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=128, help="gradient steps timed per row")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--device", default="cpu", help="cpu, or cuda where there is a GPU")
    parser.add_argument(
        "--only",
        nargs="*",
        default=[],
        help="only the rows whose overrides (or 'defaults') contain one of these",
    )
    parser.add_argument(
        "--skip",
        nargs="*",
        default=[],
        help="leave out the rows whose overrides contain one of these",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="a Hydra override"
    )
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    check_device(args.device)
    print(machine_line(args.device))
    if args.set:
        print("every row with: " + " ".join(args.set))
    print("| trainer | overrides | ms / step | transitions / s | s / training batch |")
    print("|---|---|---|---|---|")
    for app, overrides in ROWS:
        label = " ".join(overrides) or "defaults"
        if args.only and not any(part in label for part in args.only):
            continue
        if any(part in label for part in args.skip):
            continue
        cfg, learner, batch = _learner(app, [*overrides, *args.set, f"device={args.device}"])
        timer = _time_maddpg if app == "maddpg" else _time_mappo
        per_step, size = timer(learner, batch, args.steps, args.device)
        algo = cfg.algo
        if app == "maddpg":
            per_batch = per_step * algo.updates_per_batch
        else:
            per_batch = per_step * algo.epochs * learner.steps_per_epoch
        print(
            f"| {app} | {label} | {1e3 * per_step:.1f} | {size / per_step:,.0f} | {per_batch:.2f} |"
        )


if __name__ == "__main__":
    main()

"""Where a training run's time goes, and the compute floor of its gradient step.

Runs a short training run of each trainer at its defaults (``+experiment=cca``, ``--batches``
batches, one test at the end) and prints its ``summary.json`` time split
(:mod:`trainers.timing`): seconds and shares of the loop's wall time per part. Then the
gradient-step floor: the same networks (the run's own modules, copied) on a minibatch of the
same size, forward and backward with the same loss terms, gradient clipping and Adam steps in
a bare torch loop (tensors only: no tensordict, no loss module, no replay buffer), beside the
run's measured step (sampling, loss forward, backward, optimiser and target update, per
gradient step).

Usage::

    python bench/time_split.py                  # both trainers (a few minutes: a quiet machine)
    python bench/time_split.py --only maddpg --batches 3 --threads 1
    python bench/time_split.py --only maddpg --set algo.batch_size=1024
    python bench/time_split.py --set device=cuda   # on a GPU (the floor too)
    python bench/time_split.py --only mappo --set matmul_precision=medium
"""

from __future__ import annotations

import argparse
import copy
import json
import tempfile
import time

import torch
from hydra import compose, initialize_config_dir
from machine import machine_line, synchronize

from effcov import EffectiveCoverageEnv
from effcov.env import check_device
from effcov.keys import OBS_KEY
from trainers.algorithms import ALGORITHMS
from trainers.config import CONF_DIR, register_configs
from trainers.loop import set_torch
from trainers.timing import PARTS, STEP_PARTS

register_configs()


def compose_cfg(app: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(app, overrides=["+experiment=cca", *overrides])


def short_run(app: str, batches: int, threads: int, extra: list[str]) -> dict:
    """The summary of ``batches`` batches of ``app`` at its defaults (and ``extra``
    overrides), tested once at the end."""
    cfg = compose_cfg(app, extra)
    frames = batches * cfg.algo.n_envs * cfg.env.max_steps
    overrides = [
        f"algo.total_frames={frames}",
        f"eval.every_frames={frames}",
        f"checkpoint.every_frames={frames}",
        "logger=none",
        "eval.gif_episodes=0",
        "progress=false",
        f"threads={threads}",
        *extra,
    ]
    cfg = compose_cfg(app, overrides)
    module = __import__(f"trainers.{app}", fromlist=["train"])
    with tempfile.TemporaryDirectory() as run_dir:
        return module.train(cfg, run_dir)


def maddpg_floor(steps: int, extra: list[str]) -> float:
    """Seconds per gradient step of the default MADDPG networks in a bare torch loop: target
    actor and critic on the next observation, the critic on the stored action (TD loss), the
    critic on the actor's action (actor loss), the penalty on its pre-activations, one backward,
    each network's gradients clipped to ``algo.max_grad_norm`` (as the run's step does), two
    Adam steps, a soft target update."""
    cfg = compose_cfg("maddpg", extra)
    set_torch(cfg)  # the run's matmul precision (its threads: --threads)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, device=cfg.device, **dict(cfg.env))
    learner = ALGORITHMS["maddpg"].learner(cfg, env)
    actor = learner.actor[0].module  # the per-agent MLP (pre-activations)
    critic = learner.critic.module  # the agent-sum critic on (observation, action)
    target_actor, target_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    b, n = cfg.algo.batch_size, env.n_agents
    width = env.observation_spec[OBS_KEY].shape[-1]
    on = {"device": env.device}
    obs, next_obs = torch.randn(b, n, width, **on), torch.randn(b, n, width, **on)
    action = torch.rand(b, n, 2, **on) * 2 - 1
    reward = torch.randn(b, n, 1, **on)
    opt_actor = torch.optim.Adam(actor.parameters(), lr=cfg.algo.lr_actor, foreach=True)
    opt_critic = torch.optim.Adam(critic.parameters(), lr=cfg.algo.lr_critic, foreach=True)
    sources = list(actor.parameters()) + list(critic.parameters())
    targets = list(target_actor.parameters()) + list(target_critic.parameters())
    gamma, tau = cfg.algo.gamma, cfg.algo.tau

    def step() -> None:
        with torch.no_grad():
            y = reward + gamma * target_critic(next_obs, torch.tanh(target_actor(next_obs)))
        critic_loss = (critic(obs, action) - y).square().mean()
        pre = actor(obs)
        for p in critic.parameters():
            p.requires_grad_(False)
        actor_loss = -critic(obs, torch.tanh(pre)).mean()
        for p in critic.parameters():
            p.requires_grad_(True)
        penalty = pre.square().mean()
        opt_actor.zero_grad()
        opt_critic.zero_grad()
        (critic_loss + actor_loss + cfg.algo.preactivation_penalty * penalty).backward()
        for group in (actor.parameters(), critic.parameters()):  # each clipped on its own
            torch.nn.utils.clip_grad_norm_(group, cfg.algo.max_grad_norm, foreach=True)
        opt_actor.step()
        opt_critic.step()
        with torch.no_grad():
            torch._foreach_lerp_(targets, sources, tau)

    return _time(step, steps, env.device)


def mappo_floor(steps: int, extra: list[str]) -> float:
    """Seconds per minibatch step of the default MAPPO networks in a bare torch loop: the
    actor's Gaussian log-probability and the value on the minibatch, the clipped objective,
    the value loss, one backward, each network's gradients clipped, one Adam step."""
    cfg = compose_cfg("mappo", extra)
    set_torch(cfg)  # the run's matmul precision (its threads: --threads)
    env = EffectiveCoverageEnv(n_envs=2, seed=0, device=cfg.device, **dict(cfg.env))
    learner = ALGORITHMS["mappo"].learner(cfg, env)
    actor = learner.actor.module[0].module  # the per-agent MLP and its scale: (loc, scale)
    value = learner.value.module  # the team value on the critic's input
    b, n = cfg.algo.minibatch_size, env.n_agents
    width = env.observation_spec[OBS_KEY].shape[-1]
    value_in = learner.value.in_keys[0]
    value_width = env.observation_spec[value_in].shape[-1]
    on = {"device": env.device}
    obs = torch.randn(b, n, width, **on)
    value_obs = torch.randn(b, value_width, **on)
    action = torch.rand(b, n, 2, **on) * 1.8 - 0.9
    old_log_prob, advantage = torch.randn(b, n, **on), torch.randn(b, n, **on)
    returns = torch.randn(b, n, 1, **on)
    params = [*actor.parameters(), *value.parameters()]
    opt = torch.optim.Adam(params, lr=cfg.algo.lr, foreach=True)
    eps = cfg.algo.clip_epsilon

    def step() -> None:
        dist = torch.distributions.Normal(*actor(obs))
        log_prob = dist.log_prob(torch.atanh(action)).sum(-1)
        ratio = (log_prob - old_log_prob).exp()
        objective = torch.minimum(ratio * advantage, ratio.clamp(1 - eps, 1 + eps) * advantage)
        loss = -objective.mean() + (value(value_obs) - returns).square().mean()
        loss = loss - cfg.algo.entropy_coeff * dist.entropy().mean()
        opt.zero_grad()
        loss.backward()
        for group in (actor.parameters(), value.parameters()):  # each clipped on its own
            torch.nn.utils.clip_grad_norm_(group, cfg.algo.max_grad_norm, foreach=True)
        opt.step()

    return _time(step, steps, env.device)


def _time(step, steps: int, device: torch.device) -> float:
    for _ in range(5):
        step()
    synchronize(device)
    start = time.perf_counter()
    for _ in range(steps):
        step()
    synchronize(device)
    return (time.perf_counter() - start) / steps


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, default=4, help="batches of the short runs")
    parser.add_argument("--steps", type=int, default=200, help="timed steps of each floor")
    parser.add_argument("--threads", type=int, default=2, help="torch threads")
    parser.add_argument("--only", default="", help="only this trainer (maddpg or mappo)")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="a Hydra override"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    apps = [a for a in ("maddpg", "mappo") if args.only in ("", a)]
    if not apps:
        parser.error(f"--only {args.only!r}: choose maddpg or mappo")
    print(machine_line(check_device(compose_cfg(apps[0], args.set).device)))
    summaries = {app: short_run(app, args.batches, args.threads, args.set) for app in apps}
    print()
    print("| part | " + " | ".join(f"{app} s | {app} %" for app in apps) + " |")
    print("|---|" + "---:|---:|" * len(apps))
    for part in (*PARTS, "wall_time_s"):
        cells = []
        for app in apps:
            s = summaries[app]
            seconds = s["wall_time_s"] if part == "wall_time_s" else s["time_split_s"][part]
            cells.append(f"{seconds:.2f} | {100 * seconds / s['wall_time_s']:.1f}")
        print(f"| {part} | " + " | ".join(cells) + " |")
    print()
    print("| trainer | measured ms / gradient step | bare-torch floor ms | ratio |")
    print("|---|---:|---:|---:|")
    floors = {"maddpg": maddpg_floor, "mappo": mappo_floor}
    for app in apps:
        s = summaries[app]
        measured = sum(s["time_split_s"][p] for p in STEP_PARTS) / max(s["updates"], 1)
        floor = floors[app](args.steps, args.set)
        print(f"| {app} | {1e3 * measured:.2f} | {1e3 * floor:.2f} | {measured / floor:.2f} |")
    print()
    print(json.dumps({app: s["time_split_s"] for app, s in summaries.items()}))


if __name__ == "__main__":
    main()

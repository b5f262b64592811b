"""Where the observation's time goes: microseconds per env step of each feature, beside the
physics and the exchange over links.

The env of ``python -m trainers.maddpg +experiment=cca`` (``--observation`` and
``--information`` override its ``env.`` keys) steps ``--steps`` times with the fixed
alternating actions of ``bench/env_throughput.py`` (``--together``: a team connected
throughout, as a trained one flies), timed by the env's own split (``env/step``,
``env/exchange``, ``env/observation``; the physics is the rest of the step). The inputs of
each step's observation are kept, then each feature of
:data:`effcov.observations.FEATURES` is computed on every kept step in turn (fresh states: an
op timed on one input over and over reads faster than it runs), and their concatenation last.
A feature reuses what the features before it computed (the scene's cached quantities, such as
the team centroid), so a row is its own cost in the preset's order.

Usage::

    python bench/observation_features.py --threads 1                  # 128 and 512 envs
    python bench/observation_features.py --threads 1 --envs 512 --together
    python bench/observation_features.py --observation team_sensing --information memory
"""

from __future__ import annotations

import argparse
import time

import torch
from env_throughput import run_steps, starting_state
from hydra import compose, initialize_config_dir
from machine import machine_line
from torchrl._utils import timeit

from effcov import EffectiveCoverageEnv
from effcov import env as env_module
from effcov.observations import FEATURES, _Scene
from trainers.config import CONF_DIR, register_configs


def trainer_env(n_envs: int, overrides: list[str]) -> EffectiveCoverageEnv:
    """The env of ``python -m trainers.maddpg +experiment=cca`` with Hydra ``overrides``."""
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("maddpg", overrides=["+experiment=cca", *overrides])
    return EffectiveCoverageEnv(n_envs=n_envs, seed=0, **dict(cfg.env))


def measure(env: EffectiveCoverageEnv, steps: int, together: bool) -> dict[str, float]:
    """Seconds per step of the physics, the exchange, the whole observation and each feature."""
    kept = []
    observe = env_module.observe

    def keep(params, *views, shared=None):
        kept.append((params, views, shared))
        return observe(params, *views, shared=shared)

    td, actions = starting_state(env, together)
    td = run_steps(env, td, actions, 4)  # warm-up
    timeit.erase()
    env_module.observe = keep
    try:
        run_steps(env, td, actions, steps)
    finally:
        env_module.observe = observe
    split = {k: v / steps for k, v in timeit.todict(percall=False).items()}
    timeit.erase()
    per_step = {
        "physics": split["env/step"] - split.get("env/exchange", 0.0) - split["env/observation"],
        "exchange": split.get("env/exchange", 0.0),
        "observation": split["env/observation"],
    }
    names = env.params.observation_features
    seconds = dict.fromkeys((*names, "concatenation"), 0.0)
    for params, views, shared in kept:
        scene, parts = _Scene(params, *views, shared=shared), []
        for name in names:
            began = time.perf_counter()
            parts.append(FEATURES[name].compute(scene))
            seconds[name] += time.perf_counter() - began
        began = time.perf_counter()
        torch.cat(parts, -1)
        seconds["concatenation"] += time.perf_counter() - began
    return {**per_step, **{name: s / len(kept) for name, s in seconds.items()}}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[128, 512], help="n_envs columns")
    parser.add_argument("--observation", default=None, help="env.observation (default: team's)")
    parser.add_argument("--information", default=None, help="env.information (default: team's)")
    parser.add_argument("--together", action="store_true", help="a team connected throughout")
    parser.add_argument("--steps", type=int, default=120, help="timed steps per column")
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps {args.steps}: at least 1")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    overrides = [
        f"env.{key}={value}"
        for key, value in (("observation", args.observation), ("information", args.information))
        if value is not None
    ]
    envs = [trainer_env(n, overrides) for n in args.envs]
    columns = [measure(env, args.steps, args.together) for env in envs]
    params = envs[0].params
    start_kind = "a team connected throughout" if args.together else "uniform starts"
    features = ", ".join(params.observation_features)
    print(f"# Observation features ({features}) under {params.information}, {start_kind}")
    print()
    print(machine_line())
    print()
    print("| part | " + " | ".join(f"us a step at {n} envs" for n in args.envs) + " |")
    print("|---|" + "---:|" * len(args.envs))
    for part in columns[0]:
        print(f"| {part} | " + " | ".join(f"{c[part] * 1e6:,.1f}" for c in columns) + " |")
    ratios = " | ".join(f"{c['observation'] / c['physics']:.2f}" for c in columns)
    print(f"| observation / physics | {ratios} |")


if __name__ == "__main__":
    main()

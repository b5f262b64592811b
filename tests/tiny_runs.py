"""The trainers' Hydra configs composed in-process, the smallest budgets the tests train on, and
a small off-policy learner with hand-made episodes for its parts.

Examples:
    >>> from tests.tiny_runs import MADDPG_TINY, compose_cfg
    >>> cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    >>> cfg.algo.total_frames, cfg.env.max_steps
    (80, 10)
"""

from __future__ import annotations

from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY
from trainers.algorithms import ALGORITHMS
from trainers.config import CONF_DIR, register_configs

register_configs()


# Two batches of 40 frames (4 envs of 10-step episodes), a test after each, a checkpoint each.
TINY_RUN = [
    "algo.n_envs=4",
    "env.max_steps=10",
    "algo.total_frames=80",
    "algo.hidden_units=16",
    "eval.episodes=4",
    "eval.final_episodes=4",
    "eval.every_frames=40",
    "checkpoint.every_frames=40",
    "progress=false",
]
QUIET_RUN = [*TINY_RUN, "logger=none", "eval.gif_episodes=0"]
TINY_EVAL = ["episodes=6", "env.max_steps=15", "gif_episodes=1"]  # python -m trainers.evaluate
CSV_LOGGER = ["logger=csv", "eval.gif_episodes=0"]
OFF_POLICY_TINY = [
    *TINY_RUN,
    "algo.updates_per_batch=2",
    "algo.batch_size=16",
    "algo.buffer_size=1000",
    *CSV_LOGGER,
]  # MADDPG, MATD3 and MASAC
MADDPG_TINY = [*OFF_POLICY_TINY, "algo.noise_annealing_frames=200"]  # MADDPG and MATD3
MAPPO_TINY = [
    *TINY_RUN,
    "algo.epochs=2",
    "algo.minibatch_size=20",
    "algo.critic_hidden_units=16",
    *CSV_LOGGER,
]


def train_and_resume(train, cfg, run_dir: Path) -> tuple[dict, dict]:
    """The summaries of ``train(cfg)`` in ``run_dir/full`` and of the same run resumed from its
    first checkpoint in ``run_dir/resumed``."""
    full = train(cfg, run_dir / "full")
    first = sorted((run_dir / "full" / "checkpoints").glob("checkpoint-*"))[0]
    resumed = cfg.copy()
    with open_dict(resumed):
        resumed.resume = str(first)
    return full, train(resumed, run_dir / "resumed")


def compose_cfg(app: str, *overrides: str, hydra_cfg: bool = False):
    """``conf/<app>.yaml`` with ``overrides``, as ``python -m trainers.<app>`` would compose it."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(app, overrides=list(overrides), return_hydra_config=hydra_cfg)


def small_learner(*overrides: str, n_agents: int = 2, learner=None, n_envs: int = 1):
    """An off-policy learner (``learner``, by default the registered one of the composed
    ``algo``) on a small NCA task without shaping or boundary penalty, and its env."""
    cfg = compose_cfg(
        "maddpg",
        "+experiment=nca",
        f"env.n_agents={n_agents}",
        "env.n_pois=3",
        "env.n_nearest_pois=2",
        "algo.hidden_units=8",
        "algo.boundary_penalty=0",
        "algo.shaping.distance=0",
        "algo.shaping.coverage=0",
        *overrides,
    )
    env = EffectiveCoverageEnv(n_envs=n_envs, seed=0, **dict(cfg.env))
    return (learner or ALGORITHMS[cfg.algo.name].learner)(cfg, env), env


class ZeroActor(torch.nn.Module):
    """Every agent's action 0: it hovers."""

    def forward(self, td):
        return td.set(ACTION_KEY, torch.zeros(*td.get(OBS_KEY).shape[:-1], 2))


def zero_action_episode(env, rewards, terminated):
    """One env's batch [1, T] of zero actions, with the given per-step rewards and
    terminations written in (the step after a termination begins the next episode)."""
    t_len, n = len(rewards), env.n_agents
    batch = env.rollout(t_len, ZeroActor(), break_when_any_done=False)
    term = torch.tensor(terminated).view(1, t_len, 1)
    done = term.clone()
    done[:, -1] = True
    nxt = batch.get("next")
    nxt.set(("agents", "reward"), torch.tensor(rewards).view(1, t_len, 1, 1).expand(1, t_len, n, 1))
    for key, value in (("terminated", term), ("done", done)):
        nxt.set(key, value)
        nxt.set(("agents", key), value.unsqueeze(-2).expand(1, t_len, n, 1))
    nxt.set("boundary_hit", torch.zeros_like(term))
    batch.set("done", torch.cat([torch.zeros(1, 1, 1, dtype=torch.bool), term[:, :-1]], 1))
    return batch

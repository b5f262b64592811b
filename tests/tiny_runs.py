"""The trainers' Hydra configs composed in-process, and the smallest budgets the tests train on.

Examples:
    >>> import trainers.maddpg  # registers the config schemas
    >>> from tests.tiny_runs import MADDPG_TINY, compose_cfg
    >>> cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    >>> cfg.algo.total_frames, cfg.env.max_steps
    (80, 10)
"""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir

CONF = Path(__file__).resolve().parents[1] / "conf"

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
CSV_LOGGER = ["logger=csv", "logger.video=false"]
MADDPG_TINY = [
    *TINY_RUN,
    "algo.updates_per_batch=2",
    "algo.batch_size=16",
    "algo.buffer_size=1000",
    "algo.noise_annealing_frames=200",
    *CSV_LOGGER,
]
MAPPO_TINY = [
    *TINY_RUN,
    "algo.epochs=2",
    "algo.minibatch_size=20",
    "algo.critic_hidden_units=16",
    *CSV_LOGGER,
]


def compose_cfg(app: str, *overrides: str, hydra_cfg: bool = False):
    """``conf/<app>.yaml`` with ``overrides``, as ``python -m trainers.<app>`` would compose it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(app, overrides=list(overrides), return_hydra_config=hydra_cfg)

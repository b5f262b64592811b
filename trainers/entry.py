"""The command-line entry of a trainer: its ``train`` function and its Hydra ``main``.

``trainers.maddpg`` and ``trainers.mappo`` are each one call of :func:`trainer_entry`, with
``conf/<trainer>.yaml`` as the primary config.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from trainers.algorithms import algorithm_for
from trainers.config import CONF_DIR, TrainConfig, check_known_keys, register_configs, with_budget
from trainers.loop import run
from trainers.resume import resumed_config


def trainer_entry(trainer: str) -> tuple[Callable[[DictConfig, Path], dict], Callable[[], None]]:
    """``train(cfg, run_dir)`` and the Hydra ``main`` of the trainer named ``trainer``: train
    ``cfg.algo`` (an algorithm this trainer runs) as ``cfg`` says under ``run_dir`` and return
    the summary; ``main`` reads ``conf/<trainer>.yaml`` and the command line, and
    ``resume=<checkpoint>`` continues a run with its saved config, ``resume=auto`` the run of
    this run folder if it has a checkpoint.

    Examples:
        >>> train, main = trainer_entry("maddpg")  # what trainers/maddpg.py holds
        >>> callable(train) and callable(main)
        True
    """
    register_configs()

    def train(cfg: DictConfig, run_dir: Path) -> dict:
        check_known_keys(cfg, TrainConfig)
        entry = algorithm_for(cfg.algo, trainer)
        return run(with_budget(cfg, entry.config), run_dir, entry.learner)

    @hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name=trainer)
    def main(cfg: DictConfig) -> dict:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        return train(resumed_config(cfg, TrainConfig, run_dir), run_dir)

    return train, main

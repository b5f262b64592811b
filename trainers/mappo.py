"""The on-policy trainer: ``python -m trainers.mappo +experiment=cca|nca``.

Runs MAPPO (``algo=mappo``, :mod:`trainers.algorithms.mappo`) in the train loop of
:mod:`trainers.loop`, with the same env groups, evaluation, checkpoints and files as
``trainers.maddpg``.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from trainers.algorithms import algorithm_for
from trainers.config import TrainConfig, register_configs, with_budget
from trainers.loop import resumed_config, run

TRAINER = "mappo"

register_configs()


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train ``cfg.algo`` (one this trainer runs) as ``cfg`` says, writing everything under
    ``run_dir``; returns the summary."""
    entry = algorithm_for(cfg.algo, TRAINER)
    return run(with_budget(cfg, entry.config), run_dir, entry.learner)


@hydra.main(version_base="1.3", config_path="../conf", config_name="mappo")
def main(cfg: DictConfig) -> dict:
    """Hydra entry point; ``resume=<checkpoint>`` continues a run with its saved config,
    ``resume=auto`` the run of this run folder if it has a checkpoint."""
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    return train(resumed_config(cfg, TrainConfig, run_dir), run_dir)


if __name__ == "__main__":
    main()

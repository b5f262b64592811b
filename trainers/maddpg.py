"""The off-policy trainer: ``python -m trainers.maddpg +experiment=cca|nca``.

Runs MADDPG (``algo=maddpg``, the default; the paper's Algorithm 1), MATD3 (``algo=matd3``)
and MASAC (``algo=masac``) of :mod:`trainers.algorithms` in the train loop of
:mod:`trainers.loop`: a TorchRL :class:`~torchrl.collectors.Collector` over the batched env,
replay, evaluation, TorchRL loggers and :class:`~torchrl.checkpoint.RunCheckpointer`
checkpoints.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from trainers.algorithms import algorithm_for
from trainers.config import TrainConfig, register_configs, with_budget
from trainers.loop import resumed_config, run

TRAINER = "maddpg"

register_configs()


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train ``cfg.algo`` (one this trainer runs) as ``cfg`` says, writing everything under
    ``run_dir``; returns the summary."""
    entry = algorithm_for(cfg.algo, TRAINER)
    return run(with_budget(cfg, entry.config), run_dir, entry.learner)


@hydra.main(version_base="1.3", config_path="../conf", config_name="maddpg")
def main(cfg: DictConfig) -> dict:
    """Hydra entry point; ``resume=<checkpoint>`` continues a run with its saved config,
    ``resume=auto`` the run of this run folder if it has a checkpoint."""
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    return train(resumed_config(cfg, TrainConfig, run_dir), run_dir)


if __name__ == "__main__":
    main()

"""The command-line entry of a trainer: its ``train`` function and its Hydra ``main``.

``trainers.maddpg`` and ``trainers.mappo`` are each one call of :func:`trainer_entry`, with
``conf/<trainer>.yaml`` as the primary config.
"""

from __future__ import annotations

import functools
import itertools
import logging
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from trainers.algorithms import algorithm_for
from trainers.config import CONF_DIR, TrainConfig, check_known_keys, register_configs, with_budget
from trainers.loop import run
from trainers.resume import resumed_config

log = logging.getLogger(__name__)


def new_folder(path: str) -> str:
    """``path``, or ``path-2``, ``path-3``, ...: the first of them that does not exist yet,
    created here (``os.mkdir`` fails on an existing folder), so that runs started in the same
    second each get a folder of their own. The configs' ``hydra.run.dir`` and
    ``hydra.sweep.dir`` go through it as ``${new_folder:...}``, resolved once a run (or sweep).

    Examples:
        >>> import tempfile
        >>> root = tempfile.mkdtemp()
        >>> [Path(new_folder(f"{root}/12-00-00_cca")).name for _ in range(3)]
        ['12-00-00_cca', '12-00-00_cca-2', '12-00-00_cca-3']
    """
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    for k in itertools.count(1):
        folder = path if k == 1 else f"{path}-{k}"
        try:
            os.mkdir(folder)
        except FileExistsError:
            continue
        return folder
    raise AssertionError  # the count has no end


OmegaConf.register_new_resolver("new_folder", new_folder, use_cache=True, replace=True)


def one_line_errors(task: Callable[[DictConfig], dict]) -> Callable[[DictConfig], dict]:
    """The Hydra task ``task``, reporting bad input (a ValueError: a setting, a file) as one
    logged line and exit status 1 instead of Hydra's traceback, in a single run (a sweep's
    launcher reports its jobs' errors itself); ``HYDRA_FULL_ERROR=1`` keeps the traceback.
    A run that fails before writing anything leaves no run folder
    (:func:`remove_unused_run_folder`).

    Examples:
        >>> # python -m trainers.maddpg algo.gamma=1.5: "[...][ERROR] - algo.gamma=1.5 is not ..."
    """

    @functools.wraps(task)
    def task_reporting_bad_input(cfg: DictConfig) -> dict:
        try:
            return task(cfg)
        except ValueError as error:
            if os.environ.get("HYDRA_FULL_ERROR") == "1" or HydraConfig.get().mode != RunMode.RUN:
                raise
            log.error("%s", error)
            remove_unused_run_folder()
            raise SystemExit(1) from None

    return task_reporting_bad_input


def remove_unused_run_folder() -> None:
    """Remove what Hydra wrote into this run's folder (its ``.hydra/`` and the job's log) when
    that is all the folder holds, and then the folder, unless it is the working directory: a
    run that stopped before writing anything of its own leaves nothing behind.

    Examples:
        >>> # python -m trainers.maddpg algo.gamma=1.5: the error, exit 1, no new run folder
    """
    hydra_cfg = HydraConfig.get()
    folder = Path(hydra_cfg.runtime.output_dir)
    hydras = {hydra_cfg.output_subdir, f"{hydra_cfg.job.name}.log"} - {None}
    entries = list(folder.iterdir()) if folder.is_dir() else []
    if not entries or any(entry.name not in hydras for entry in entries):
        return
    for entry in entries:
        shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    if folder.resolve() != Path.cwd().resolve():
        folder.rmdir()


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
    @one_line_errors
    def main(cfg: DictConfig) -> dict:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        return train(resumed_config(cfg, TrainConfig, run_dir), run_dir)

    return train, main

"""Continuing a run from a checkpoint: which checkpoint (``resume=<path>`` or ``resume=auto``),
and the config it continues with (the saved one, with the command line's values on top).

Examples:
    >>> latest_checkpoint(None) is None  # no run folder: a fresh start
    True
"""

from __future__ import annotations

import logging
from collections.abc import Collection
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException
from torchrl.checkpoint import resume_config

from effcov.env import check_device
from trainers.algorithms import ALGORITHMS
from trainers.checkpoint_files import (
    PREFIX,
    CheckpointFileError,
    check_checkpoint,
    newest_complete_checkpoint,
    set_aside,
)

log = logging.getLogger(__name__)


def resumed_config(cfg: DictConfig, schema: type, run_dir: Path | None = None) -> DictConfig:
    """``cfg`` itself, or with ``cfg.resume`` set, the config saved in that checkpoint merged
    onto ``cfg`` and ``schema`` (keys added since the checkpoint get ``cfg``'s values, the defaults
    of the YAML files; types are checked). ``resume=auto`` continues from the newest complete
    checkpoint of ``run_dir/checkpoints`` (saying which newer ones it passed over, and why, and
    renaming them ``damaged-<name>``) and starts afresh if there is none (a requeued job run again
    with the same ``hydra.run.dir``). A checkpoint that cannot be resumed from fails naming the file
    and why (:func:`trainers.checkpoint_files.check_checkpoint`); so does one written on another
    ``device`` than the run asks for.

    Examples:
        >>> cfg = OmegaConf.create({"resume": None})  # no checkpoint named: the config itself
        >>> resumed_config(cfg, schema=dict) is cfg
        True
    """
    if cfg.resume == "auto":
        cfg = cfg.copy()
        cfg.resume = latest_checkpoint(run_dir)
    if not cfg.resume:
        return cfg
    path = Path(cfg.resume).expanduser()
    if (path / "checkpoints").is_dir():  # a run folder: its checkpoints
        path = path / "checkpoints"
    if path.is_dir() and not (path / "manifest.json").exists():  # a run's checkpoints folder
        folder = path
        path, skipped = newest_complete_checkpoint(folder)
        if path is None:
            raise ValueError(
                f"resume={cfg.resume}: no complete checkpoint-<frames> folder in {folder}. "
                + " ".join(skipped)
            )
        for reason in skipped:  # left where they are: the folder was named, not auto
            log.warning("resume=%s passes over a checkpoint: %s", cfg.resume, reason)
    try:
        check_checkpoint(path)
    except CheckpointFileError as error:
        raise ValueError(f"resume={cfg.resume}: {error}") from None
    saved = resume_config(cfg, path, overrides=value_overrides())
    written_on = resume_config(cfg, path, overrides=[]).get("device", "cpu")
    asked = saved.get("device", written_on)
    if _device_name(written_on) != _device_name(asked):
        raise ValueError(
            f"resume={cfg.resume}: the checkpoint was written with device={written_on} and this "
            f"run asks for device={asked}: resume it on the device it was written on."
        )
    cfg = _with_saved_algorithm(cfg, OmegaConf.select(saved, "algo.name"))
    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg, saved)
    except OmegaConfBaseException as error:  # a checkpoint of another trainer's algorithm
        algo = OmegaConf.select(saved, "algo.name")
        raise ValueError(
            f"resume={cfg.resume}: the checkpoint's config (algo={algo}) does not fit this "
            f"trainer's: {str(error).splitlines()[0]}"
        ) from None
    merged.resume = str(path)  # the checkpoint this run continues from, not the saved run's
    return merged


def _with_saved_algorithm(cfg: DictConfig, name: str | None) -> DictConfig:
    """``cfg`` with its ``algo`` the schema of the checkpoint's algorithm ``name`` where the
    command composed another one of the same trainer (``resume=`` of a MASAC run without
    ``algo=masac``), so the saved settings merge onto their own keys; a checkpoint of another
    trainer's algorithm is left to fail the merge, naming it."""
    composed, saved = OmegaConf.select(cfg, "algo.name"), ALGORITHMS.get(name)
    if saved is None or composed not in ALGORITHMS or composed == name:
        return cfg
    if saved.trainer != ALGORITHMS[composed].trainer:
        return cfg
    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.algo = OmegaConf.structured(ALGORITHMS[name].config)
    return cfg


def _device_name(device: str) -> str:
    """One name per device (``cuda`` and ``cuda:0`` are one, so are ``cpu`` and ``cpu:1``);
    a device this machine lacks fails naming it (:func:`effcov.env.check_device`)."""
    device = check_device(device)
    return "cpu" if device.type == "cpu" else f"cuda:{device.index or 0}"


def value_overrides(
    task: list[str] | None = None, groups: Collection[str] = ()
) -> list[str] | None:
    """The command line's ``key=value`` overrides that a resumed run applies over its saved
    config: the Hydra task overrides (or ``task``) without the config-group choices among them
    (``+experiment=cca``, ``model=gnn``: the saved config holds what they chose; each is left
    out and logged). None outside a Hydra application.

    Examples:
        >>> value_overrides(["+experiment=cca", "model=gnn", "seed=1"], {"experiment", "model"})
        ['seed=1']
    """
    if task is None:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hydra = HydraConfig.get()
        task, groups = list(hydra.overrides.task), hydra.runtime.choices
    kept = []
    for override in task:
        if override.partition("=")[0].lstrip("+~") in groups:
            log.info("resume: %r chose a config group; the saved config's choice stays", override)
        else:
            kept.append(override)
    return kept


def latest_checkpoint(run_dir: Path | None) -> str | None:
    """The newest complete checkpoint under ``run_dir/checkpoints``, or None; logs each newer
    one passed over and renames it ``damaged-<name>``.

    Examples:
        >>> latest_checkpoint(Path("/nonexistent")) is None
        True
    """
    if run_dir is None:
        return None
    folder = Path(run_dir) / "checkpoints"
    path, skipped = newest_complete_checkpoint(folder)
    for reason in skipped:
        log.warning("resume=auto passes over a checkpoint: %s", reason)
    for damaged in sorted(folder.glob(f"{PREFIX}*")):
        if damaged != path and (path is None or damaged.name > path.name):
            log.warning("resume=auto sets %s aside as %s", damaged.name, set_aside(damaged).name)
    if skipped:
        log.warning("resume=auto continues from %s", path or "the start (no complete checkpoint)")
    return None if path is None else str(path)

"""What a training run writes and keeps: loggers, progress bar, checkpointable counters, files."""

from __future__ import annotations

import logging
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.checkpoint import Checkpoint, CheckpointError, RunCheckpointer
from tqdm.auto import tqdm

from trainers.config import LOGGER_BACKENDS

log = logging.getLogger(__name__)


QUALITY = {"eval/coverage_rate": 0.97, "eval/connection_rate": 0.97}
"""The test means a run's time-to-quality waits for (each at least its value)."""


@dataclass
class RunState:
    """Counters of a run, checkpointed with it (``state_dict``/``load_state_dict``).

    Examples:
        >>> state = RunState(frames=100)
        >>> state.reached({"eval/coverage_rate": 0.99, "eval/connection_rate": 0.98}, 12.5)
        >>> state.time_to_quality()
        {'frames': 100, 'seconds': 12.5}
    """

    frames: int = 0
    episodes: int = 0
    updates: int = 0
    wall_time_s: float = 0.0  # the training loop's, the last batch's test and checkpoint included
    collect_time_s: float = 0.0
    update_time_s: float = 0.0
    pretrain_time_s: float = 0.0  # behaviour cloning before the first batch (not in wall_time_s)
    time_totals: dict = field(default_factory=dict)  # timeit seconds by name (trainers/timing.py)
    quality_frames: int = -1  # frames at the first test that met QUALITY (-1: none yet)
    quality_time_s: float = -1.0  # the wall time at the end of that test

    def add_times(self, totals: dict[str, float]) -> None:
        for name, seconds in totals.items():
            self.time_totals[name] = self.time_totals.get(name, 0.0) + seconds

    def reached(self, tests: dict[str, float], wall_s: float) -> None:
        """Record the first test whose means meet :data:`QUALITY`."""
        if self.quality_frames < 0 and all(tests[k] >= v for k, v in QUALITY.items()):
            self.quality_frames, self.quality_time_s = self.frames, wall_s

    def time_to_quality(self) -> dict | None:
        """Frames and seconds at the first test that met :data:`QUALITY`, or None."""
        if self.quality_frames < 0:
            return None
        return {"frames": self.quality_frames, "seconds": self.quality_time_s}

    def state_dict(self) -> dict:
        return asdict(self)

    def load_state_dict(self, state: dict) -> None:
        for key, value in state.items():
            setattr(self, key, type(getattr(self, key))(value))


class GeneratorState:
    """Makes a ``torch.Generator`` (the env's) checkpointable.

    Examples:
        >>> gen = torch.Generator().manual_seed(0)
        >>> state, first = GeneratorState(gen).state_dict(), torch.rand(2, generator=gen)
        >>> GeneratorState(gen).load_state_dict(state)  # back to before the draw
        >>> torch.equal(torch.rand(2, generator=gen), first)
        True
    """

    def __init__(self, generator: torch.Generator) -> None:
        self.generator = generator

    def state_dict(self) -> dict:
        return {"state": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.generator.set_state(state["state"].to(torch.uint8).cpu())


def restored_checkpointer(cfg: DictConfig, run_dir: Path, **parts) -> RunCheckpointer:
    """TorchRL's checkpointer of ``parts`` (objects with ``state_dict``) and the config, under
    ``run_dir/checkpoints`` every ``cfg.checkpoint.every_frames``, already restored from
    ``cfg.resume`` if that is set (a resumed run checkpoints on into the folder it resumed
    from: TorchRL's rotation).

    Examples:
        >>> import tempfile
        >>> cfg = OmegaConf.create({"checkpoint": {"every_frames": 10, "keep_last": 1},
        ...                         "resume": None})  # a fresh run: nothing to restore
        >>> checkpointer = restored_checkpointer(cfg, Path(tempfile.mkdtemp()), state=RunState())
        >>> checkpointer.save(10, force=True).name
        'checkpoint-000000000010'
    """
    checkpointer = RunCheckpointer(
        Checkpoint(config=OmegaConf.to_container(cfg, resolve=False), **parts),
        directory=Path(run_dir) / "checkpoints",
        interval=cfg.checkpoint.every_frames,
        keep_last=cfg.checkpoint.keep_last,
        optional=(),
        resume_path=cfg.resume,
    )
    try:
        checkpointer.restore()
    except CheckpointError as error:  # a part of another size: a changed setting that sizes it
        raise ValueError(
            f"resume={cfg.resume}: the checkpoint does not fit this run "
            f"({str(error).splitlines()[0]}); resume with the settings that size the networks "
            "and buffers as they were saved."
        ) from None
    return checkpointer


def make_logger(cfg: DictConfig, run_dir: Path):
    """TorchRL's CSV, wandb or TensorBoard logger from ``cfg.logger``, or ``None``.

    Examples:
        >>> import tempfile
        >>> cfg = OmegaConf.create({"logger": {"backend": "csv", "run_name": "cca"}})
        >>> type(make_logger(cfg, Path(tempfile.mkdtemp()))).__name__
        'CSVLogger'
    """
    backend = cfg.logger.backend
    if backend == "none":
        return None
    if backend == "csv":
        from torchrl.record.loggers import CSVLogger

        return CSVLogger(exp_name=cfg.logger.run_name, log_dir=str(run_dir))
    if backend == "wandb":
        from torchrl.record.loggers import WandbLogger

        mode = os.environ.get("WANDB_MODE", cfg.logger.wandb_mode)
        return WandbLogger(
            exp_name=cfg.logger.run_name,
            save_dir=str(run_dir),
            project=cfg.logger.project,
            offline=mode == "offline",
            mode=mode,
            config=_plain(cfg),
        )
    if backend == "tensorboard":
        from torchrl.record.loggers import TensorboardLogger

        return TensorboardLogger(exp_name=cfg.logger.run_name, log_dir=str(run_dir / "tensorboard"))
    raise ValueError(f"logger.backend={backend!r} is not one of {LOGGER_BACKENDS}.")


def _plain(cfg: DictConfig) -> dict:
    return OmegaConf.to_container(cfg, resolve=True)


def progress_bar(cfg: DictConfig, total: int, initial: int, unit: str = "frame") -> tqdm:
    """A progress bar with ETA over ``total`` ``unit``s (disabled with ``progress=false``).

    Examples:
        >>> cfg = OmegaConf.create({"progress": False, "experiment_name": "cca"})
        >>> bar = progress_bar(cfg, total=100, initial=0)
        >>> bar.total, bar.disable
        (100, True)
    """
    return tqdm(
        total=total,
        initial=initial,
        unit=unit,
        unit_scale=True,
        dynamic_ncols=True,
        disable=not cfg.progress,
        desc=cfg.experiment_name,
    )


def write_eval_gif(
    rollout, env_params: dict, path: Path, logger, step: int = 0, episode: int = 0
) -> None:
    """Draw evaluation episode ``episode`` to ``path`` (GIF) and hand it, as
    ``eval/episode_<episode>`` at ``step``, to a wandb logger (a video) or a TensorBoard one
    (the animated GIF as an image summary, the form TensorBoard shows videos in).

    Examples:
        >>> import tempfile
        >>> from effcov.evaluation import evaluate_policy
        >>> _, rollout = evaluate_policy(None, {"max_steps": 3}, episodes=1)
        >>> path = Path(tempfile.mkdtemp()) / "eval_ep0.gif"
        >>> write_eval_gif(rollout, {"max_steps": 3}, path, logger=None)  # no logger: the file
        >>> path.exists()
        True
    """
    from effcov.params import make_params
    from effcov.render import render_rollout, save_gif

    path.parent.mkdir(parents=True, exist_ok=True)
    frames = render_rollout(rollout, make_params(**env_params), env_index=episode, every=2)
    save_gif(frames, path)
    experiment = getattr(logger, "experiment", None)
    if experiment is None:
        return
    if type(logger).__name__ == "WandbLogger":
        import wandb

        experiment.log({f"eval/episode_{episode}": wandb.Video(str(path), format="gif")})
    elif type(logger).__name__ == "TensorboardLogger":
        from tensorboard.compat.proto.summary_pb2 import Summary

        height, width, channels = frames[0].shape
        image = Summary.Image(
            height=height, width=width, colorspace=channels, encoded_image_string=path.read_bytes()
        )
        summary = Summary(value=[Summary.Value(tag=f"eval/episode_{episode}", image=image)])
        experiment.file_writer.add_summary(summary, step)

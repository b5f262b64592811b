"""Curricula eased early in training: the env a learner collects from (``range_curriculum``)
and the learner's connectivity terms (``connectivity_ramp``, :mod:`trainers.reward`).

Every evaluation and the final test run on the task of ``cfg.env`` itself; only the training
env and the learner's reward change, once per batch, as a function of the frames collected so
far (so a resumed run collects on the same task as an uninterrupted one).
"""

from __future__ import annotations

from omegaconf import DictConfig


def schedule_progress(share: float, total_frames: int, frames: int | None) -> float:
    """How far a linear schedule over ``share`` of ``total_frames`` is at ``frames`` frames:
    0 at frame 0, 1 at ``share x total_frames`` and after; 1 throughout with a share of 0 and
    with ``frames`` None.

    Examples:
        >>> [schedule_progress(0.5, 1000, f) for f in (0, 250, 500, 900, None)]
        [0.0, 0.5, 1.0, 1.0, 1.0]
    """
    ramp_frames = share * total_frames
    if ramp_frames <= 0 or frames is None:
        return 1.0
    return min(frames / ramp_frames, 1.0)


def comm_range_at(algo: DictConfig, comm_range: float, frames: int) -> float:
    """The training env's R for a batch collected after ``frames`` frames: ``start`` x R at
    frame 0, shrinking linearly to ``comm_range`` (R) over ``share`` of ``total_frames``
    (``algo.range_curriculum``), R from there on. A larger R keeps a spread team connected, so
    the team can learn to cover spread out while every disconnection costs the full p*, and
    then to keep its links as they shorten.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algo = OmegaConf.create(
        ...     {"range_curriculum": {"start": 2.0, "share": 0.5}, "total_frames": 1000})
        >>> [comm_range_at(algo, 2.0, f) for f in (0, 250, 500, 900)]
        [4.0, 3.0, 2.0, 2.0]
    """
    curriculum = algo.range_curriculum
    remaining = 1.0 - schedule_progress(curriculum.share, algo.total_frames, frames)
    return comm_range * (1.0 + (curriculum.start - 1.0) * remaining)


def check_curricula(algo: DictConfig) -> None:
    """Raise a ValueError naming the key when ``algo.connectivity_ramp``,
    ``algo.incomplete_penalty_start`` or ``algo.range_curriculum`` is out of range."""
    if not 0.0 <= algo.connectivity_ramp <= 1.0:
        raise ValueError(
            f"algo.connectivity_ramp={algo.connectivity_ramp} must be in [0, 1]: the share of "
            "algo.total_frames over which the learner's connectivity terms grow from 0."
        )
    if not 0.0 <= algo.incomplete_penalty_start <= 1.0:
        raise ValueError(
            f"algo.incomplete_penalty_start={algo.incomplete_penalty_start} must be in [0, 1]: "
            "the share of algo.total_frames before which algo.incomplete_penalty is not charged."
        )
    curriculum = algo.range_curriculum
    if not curriculum.start >= 1.0:
        raise ValueError(
            f"algo.range_curriculum.start={curriculum.start} must be >= 1: the training env's R "
            "at frame 0 in units of env.comm_range (1: no curriculum)."
        )
    if not 0.0 <= curriculum.share <= 1.0:
        raise ValueError(
            f"algo.range_curriculum.share={curriculum.share} must be in [0, 1]: the share of "
            "algo.total_frames over which the training env's R shrinks to env.comm_range."
        )

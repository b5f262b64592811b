"""Hooks into the train loop for what serves one option, not every run.

:func:`trainers.loop.run` calls each callback of a run at fixed points; a callback may read
and change the learner, the training env and the run's config. :func:`callbacks_for` picks
a run's callbacks from its config.

Examples:
    >>> from omegaconf import OmegaConf
    >>> callbacks_for(OmegaConf.create({"pretrain": None, "resume": None}))
    []
"""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from effcov import EffectiveCoverageEnv
from trainers.algorithms.base import Algorithm
from trainers.pretrain import behaviour_clone

log = logging.getLogger(__name__)


class Callback:
    """A hook into :func:`trainers.loop.run`; each method is called with the run's parts.

    Examples:
        >>> Callback().on_setup(learner=None, env=None, cfg=None)  # the default: nothing to log
        {}
    """

    def on_setup(self, learner: Algorithm, env: EffectiveCoverageEnv, cfg: DictConfig) -> dict:
        """Once, after the learner is built and before the first batch is collected (not when a
        run resumes); returns scalars logged at frame 0."""
        return {}


class BehaviourCloning(Callback):
    """Fits the actor to a controller before RL (``+pretrain=team``, :mod:`trainers.pretrain`)
    and syncs the learner's targets to it.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> callback = BehaviourCloning(OmegaConf.create({"teacher": "team", "episodes": 2}))
        >>> callback.pretrain.teacher, isinstance(callback, Callback)
        ('team', True)
    """

    def __init__(self, pretrain: DictConfig):
        self.pretrain = pretrain

    def on_setup(self, learner: Algorithm, env: EffectiveCoverageEnv, cfg: DictConfig) -> dict:
        p = self.pretrain
        stats = behaviour_clone(
            learner.actor,
            env,
            p.teacher,
            episodes=p.episodes,
            epochs=p.epochs,
            batch_size=p.batch_size,
            lr=p.lr,
            noise=p.noise,
            seed=cfg.seed,
            progress=cfg.progress,
        )
        learner.after_pretrain()
        log.info("behaviour cloning from %s: %s", p.teacher, stats)
        return stats


def callbacks_for(cfg: DictConfig) -> list[Callback]:
    """The callbacks ``cfg`` asks for: behaviour cloning with ``cfg.pretrain`` set.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.create({"pretrain": {"teacher": "team"}})
        >>> [type(c).__name__ for c in callbacks_for(cfg)]
        ['BehaviourCloning']
    """
    callbacks = []
    if cfg.get("pretrain") is not None:
        callbacks.append(BehaviourCloning(cfg.pretrain))
    return callbacks

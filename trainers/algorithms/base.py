"""The shape every algorithm of the trainers has: its settings (:class:`AlgoConfig`) and the
hooks :func:`trainers.loop.run` calls (:class:`Algorithm`).

An :class:`Algorithm` owns its networks, its TorchRL loss and its optimisers; the train loop
owns everything else (collection, evaluation, logging, checkpoints, the run's files), so a new
algorithm is a config dataclass, a subclass with its hooks, a YAML file in ``conf/algo/`` and
an entry in :data:`trainers.algorithms.ALGORITHMS`:

* :attr:`explore` - the policy the collector runs (the actor plus exploration);
* :attr:`actor` - the deterministic policy that is evaluated and saved (``policy.pt``), and
  :attr:`model`, the keyword arguments that rebuild it (:func:`trainers.models.load_policy`);
* :attr:`loss` - the TorchRL loss module (``DDPGLoss``, ``TD3Loss``, ``ClipPPOLoss``);
* :meth:`parameter_groups` - the parameters by group, each clipped on its own;
* :meth:`process_batch` - a collected batch as the loss reads it (the learner's reward,
  :mod:`trainers.reward`, n-step sums or advantages);
* :meth:`update` - learning from one batch, with :meth:`optimiser_step` for every step;
* :meth:`checkpoint_parts`, :meth:`after_batch`, :meth:`after_pretrain`, :meth:`diagnostics`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import torch
from omegaconf import MISSING, DictConfig, OmegaConf
from tensordict import TensorDictBase
from torch import nn
from torchrl import timeit

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, DONE_KEY, OBS_KEY, REWARD_KEY, STATE_KEY, TERMINATED_KEY
from trainers.models.common import model_actor_settings

log = logging.getLogger(__name__)

TRANSITION_KEYS = (
    OBS_KEY,
    ACTION_KEY,
    STATE_KEY,
    ("next", OBS_KEY),
    ("next", STATE_KEY),
    ("next", *REWARD_KEY),
    ("next", *DONE_KEY),
    ("next", *TERMINATED_KEY),
)
"""What a learner keeps of a collected transition (both critics read state or observations)."""


Rule = tuple[Callable[[Any], bool], str]
"""A setting's check and what it allows, in words."""


def integer_at_least(low: int) -> Rule:
    """The :data:`Rule` of an integer setting (not a bool) of at least ``low``.

    Examples:
        >>> allowed, words = integer_at_least(1)
        >>> allowed(3), allowed(0), allowed(True), allowed(2.0), words
        (True, False, False, False, 'an integer >= 1')
    """
    return (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= low), (
        f"an integer >= {low}"
    )


POSITIVE: Rule = (lambda v: math.isfinite(v) and v > 0, "> 0 and finite")
NON_NEGATIVE: Rule = (lambda v: math.isfinite(v) and v >= 0, ">= 0 and finite")
NON_POSITIVE: Rule = (lambda v: math.isfinite(v) and v <= 0, "<= 0 and finite (a cost)")
DISCOUNT: Rule = (lambda v: 0 <= v < 1, "in [0, 1)")
SHARE: Rule = (lambda v: 0 <= v <= 1, "in [0, 1]")


def check_settings(
    algo: DictConfig, rules: dict[str, Rule], at_most: dict[str, str] | None = None
) -> None:
    """Raise a ValueError naming the first ``algo`` setting that breaks its rule, or that is
    above the setting ``at_most`` bounds it by.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> check_settings(OmegaConf.create({"gamma": 1.5}), {"gamma": DISCOUNT})
        Traceback (most recent call last):
        ...
        ValueError: algo.gamma=1.5 is not allowed: it must be in [0, 1).
        >>> check_settings(OmegaConf.create({"a": 3, "b": 2}), {}, {"a": "b"})
        Traceback (most recent call last):
        ...
        ValueError: algo.a=3 is not allowed: it must be at most algo.b=2.
    """
    for key, (allowed, words) in rules.items():
        value = OmegaConf.select(algo, key) if "." in key else algo[key]  # shaping.coverage
        if not allowed(value):
            raise ValueError(f"algo.{key}={value!r} is not allowed: it must be {words}.")
    for key, bound in (at_most or {}).items():
        if algo[key] > algo[bound]:
            raise ValueError(
                f"algo.{key}={algo[key]} is not allowed: it must be at most "
                f"algo.{bound}={algo[bound]}."
            )


@dataclass
class ShapingConfig:
    """The weights of the learner's reward shaping (:class:`trainers.reward.ShapingWeights`).

    Examples:
        >>> from trainers.config import CONF_DIR
        >>> shared = OmegaConf.load(CONF_DIR / "algo" / "shared.yaml")  # what fills it
        >>> OmegaConf.merge(OmegaConf.structured(ShapingConfig), shared.shaping).distance
        0.0
    """

    coverage: float = MISSING
    distance: float = MISSING


@dataclass
class AlgoConfig:
    """What every algorithm has. The values live in YAML, each written once:
    conf/algo/shared.yaml for those all algorithms share, conf/algo/<algo>.yaml for the rest;
    ``name`` is the algorithm's key in :data:`trainers.algorithms.ALGORITHMS`.

    Examples:
        >>> from trainers.config import CONF_DIR
        >>> shared = OmegaConf.load(CONF_DIR / "algo" / "shared.yaml")
        >>> cfg = OmegaConf.merge(OmegaConf.structured(AlgoConfig), shared)
        >>> cfg.max_grad_norm, OmegaConf.is_missing(cfg, "gamma")  # gamma: conf/algo/<algo>.yaml
        (1.0, True)
    """

    RULES: ClassVar[dict[str, Rule]] = {
        "n_envs": integer_at_least(1),
        "total_frames": integer_at_least(1),
        "gamma": DISCOUNT,
        "hidden_units": integer_at_least(1),
        "depth": integer_at_least(1),
        "max_grad_norm": POSITIVE,
        "reward_scale": POSITIVE,
        "connectivity_ramp": SHARE,
        "boundary_penalty": NON_POSITIVE,
        "shaping.coverage": NON_NEGATIVE,
        "shaping.distance": NON_NEGATIVE,
    }
    """Each setting's allowed values, checked when a learner is built (subclasses add theirs)."""

    AT_MOST: ClassVar[dict[str, str]] = {}
    """Settings bounded by another setting, checked with :attr:`RULES`."""

    name: str = MISSING
    n_envs: int = MISSING
    total_frames: int = MISSING
    gamma: float = MISSING
    hidden_units: int = MISSING
    depth: int = MISSING
    share_actor: bool = MISSING
    critic_input: str = MISSING
    max_grad_norm: float = MISSING
    reward_scale: float = MISSING
    boundary_penalty: float = MISSING
    connectivity_ramp: float = MISSING
    shaping: ShapingConfig = field(default_factory=ShapingConfig)


def _warn_idle(algo: DictConfig, batch_frames: int) -> None:
    """Warn, naming them, of settings that leave a run of ``batch_frames`` a batch without
    learning: an actor warm-up to the end, random actions in every batch (a batch is random
    while fewer than ``random_frames`` frames came before it), a minibatch larger than the run.
    """
    total = algo.total_frames
    idle = {
        "actor_warmup_frames": (total, "only the critic learns, the actor keeps its start weights"),
        "random_frames": (total - batch_frames + 1, "every action of training is uniform random"),
        "batch_size": (total + 1, "the buffer never holds a batch: no gradient step"),
    }
    for key, (at_least, what) in idle.items():
        value = algo.get(key)
        if value is not None and value >= at_least:
            log.warning("algo.%s=%d, algo.total_frames=%d: %s.", key, value, total, what)


class Algorithm:
    """Base class of the trainers' algorithms (module docstring).

    Args:
        cfg (DictConfig): the run's config; ``cfg.algo`` holds the algorithm's settings.
        env (EffectiveCoverageEnv): the training env (its specs size the networks).

    Examples:
        >>> from trainers.algorithms import ALGORITHMS
        >>> all(issubclass(entry.learner, Algorithm) for entry in ALGORITHMS.values())
        True
    """

    CONFIG: type[AlgoConfig] = AlgoConfig
    """The algorithm's config dataclass: its schema, its settings' rules, its smoke budget."""

    explore: nn.Module
    actor: nn.Module
    model: dict
    loss: nn.Module

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        check_settings(cfg.algo, self.CONFIG.RULES, self.CONFIG.AT_MOST)
        _warn_idle(cfg.algo, cfg.algo.n_envs * env.params.max_steps)
        self.algo = cfg.algo
        self.params = env.params
        self.model_settings = model_actor_settings(cfg.model)  # the architecture's own keys

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """The trained parameters by group (``actor``, ``critic``, ``value``); each group's
        gradient norm is clipped to ``algo.max_grad_norm`` on its own, so a critic's large
        gradients never shrink the actor's."""
        raise NotImplementedError

    def process_batch(self, batch: TensorDictBase, frames: int | None = None) -> TensorDictBase:
        """A collected batch [n_envs, T] as the loss reads it (``frames``: collected before it,
        for the learner's schedules; None: their end)."""
        raise NotImplementedError

    def update(self, batch: TensorDictBase, frames: int) -> dict:
        """Learn from one collected batch [n_envs, T] (``frames`` collected so far with it);
        returns scalars to log (``updates``: gradient steps)."""
        raise NotImplementedError

    def checkpoint_parts(self) -> dict:
        """Stateful parts (``state_dict``/``load_state_dict``) to checkpoint, by name."""
        raise NotImplementedError

    def after_batch(self, frames: int) -> dict:
        """Called once per batch after the update, with the frames collected so far
        (exploration schedules); scalars to log."""
        return {}

    def after_pretrain(self) -> None:
        """Called after a behaviour-cloning warm start changed :attr:`actor` (sync targets)."""

    def diagnostics(self, batch: TensorDictBase) -> dict:
        """Scalars logged at each evaluation, computed on the latest batch."""
        return {}

    def optimiser_step(
        self,
        total: torch.Tensor,
        optimisers: Sequence[torch.optim.Optimizer],
        skip: Sequence[torch.optim.Optimizer] = (),
    ) -> None:
        """One gradient step: zero every optimiser's gradients, back-propagate ``total``,
        clip each of :meth:`parameter_groups` to ``algo.max_grad_norm``, then step every
        optimiser not in ``skip`` (an actor held during a warm-up or a policy delay)."""
        for optimiser in optimisers:
            optimiser.zero_grad(set_to_none=True)
        with timeit("update/backward"):
            total.backward()
        with timeit("update/optimiser"):
            for params in self.parameter_groups().values():
                torch.nn.utils.clip_grad_norm_(params, self.algo.max_grad_norm, foreach=True)
            for optimiser in optimisers:
                if not any(optimiser is s for s in skip):
                    optimiser.step()


def actor_kwargs(algo: DictConfig, architecture: str, *keys: str) -> dict:
    """The keyword arguments of an algorithm's actor builder (:mod:`trainers.models`): the
    shared network size and sharing, ``architecture``, and the named ``algo`` settings.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algo = OmegaConf.create(dict(hidden_units=64, depth=2, share_actor=True, min_scale=0.1))
        >>> actor_kwargs(algo, "mlp", "min_scale")["min_scale"]
        0.1
    """
    shared = {
        "hidden_units": algo.hidden_units,
        "depth": algo.depth,
        "share_params": algo.share_actor,
        "architecture": architecture,
    }
    return {**shared, **{key: algo[key] for key in keys}}

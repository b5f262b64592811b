"""Where a training run's wall time goes: the parts of :data:`PARTS`, timed with TorchRL's
``timeit`` where the work happens (the env's step, exchange and observation, the learners'
sampling, loss, backward, optimiser and target update) and by the loop (collection, the
policy in collection, updates, tests, logging and checkpoints), written to ``summary.json``
as ``time_split_s`` and logged as ``time/<part>``.

The parts are disjoint and add up to the loop's wall time: ``collector`` is collection less
the env and the collection policy, ``update_other`` an update less its timed steps, ``other``
the wall time outside collection, updates, tests, logging and checkpoints.

Examples:
    >>> from trainers.timing import split
    >>> parts = split({"collect": 10.0, "env/step": 6.0, "env/exchange": 1.0,
    ...                "env/observation": 3.0, "policy": 2.0, "update": 5.0, "update/loss": 3.0},
    ...               wall_s=16.0)
    >>> parts["env_physics"], parts["collector"], parts["update_other"], parts["other"]
    (2.0, 2.0, 2.0, 1.0)
"""

from __future__ import annotations

from contextlib import contextmanager

import torch
from torchrl import timeit

PARTS = (
    "env_physics",  # the env's step less the two below: motion, coverage, lambda2, reward
    "env_exchange",  # what the agents exchange over their links (component and memory information)
    "env_observation",  # the observation features
    "policy",  # the collection policy's forward and exploration noise
    "collector",  # the rest of collection: transforms, step_mdp, writing the batch
    "replay_sample",  # sampling minibatches from the buffer
    "loss_forward",  # the losses' forward passes
    "loss_backward",  # backward passes
    "optimiser",  # gradient clipping and the optimisers' steps
    "target_update",  # soft target updates
    "update_other",  # the rest of an update: storing the batch, n-step returns, GAE
    "evaluation",  # the tests during training
    "logging_checkpoints",  # loggers and checkpoint writes
    "other",  # everything else of the loop's wall time
)
"""The parts of a run's wall time, in the order they are reported."""

STEP_PARTS = ("replay_sample", "loss_forward", "loss_backward", "optimiser", "target_update")
"""The parts of :data:`PARTS` that make up a gradient step."""

_TIMED = {
    "env_exchange": "env/exchange",
    "env_observation": "env/observation",
    "replay_sample": "update/sample",
    "loss_forward": "update/loss",
    "loss_backward": "update/backward",
    "optimiser": "update/optimiser",
    "target_update": "update/target",
    "evaluation": "evaluation",
    "logging_checkpoints": "logging_checkpoints",
    "policy": "policy",
}


def split(totals: dict[str, float], wall_s: float) -> dict[str, float]:
    """The parts of :data:`PARTS` (seconds) from the ``timeit`` totals of a run and its wall
    time.

    Examples:
        >>> parts = split({"collect": 3.0, "env/step": 2.0}, wall_s=4.0)
        >>> len(parts), parts["env_physics"], parts["collector"], parts["other"]
        (14, 2.0, 1.0, 1.0)
    """
    get = totals.get
    parts = {part: get(name, 0.0) for part, name in _TIMED.items()}
    parts["env_physics"] = get("env/step", 0.0) - parts["env_exchange"] - parts["env_observation"]
    parts["collector"] = get("collect", 0.0) - get("env/step", 0.0) - parts["policy"]
    parts["update_other"] = get("update", 0.0) - sum(parts[p] for p in STEP_PARTS)
    accounted = get("collect", 0.0) + get("update", 0.0)
    accounted += parts["evaluation"] + parts["logging_checkpoints"]
    parts["other"] = wall_s - accounted
    return {part: parts[part] for part in PARTS}


def totals() -> dict[str, float]:
    """The seconds each ``timeit`` name has recorded since the last :func:`reset`.

    Examples:
        >>> reset()
        >>> with timeit("update/loss"):
        ...     pass
        >>> list(totals())
        ['update/loss']
    """
    return {name: value[1] for name, value in timeit._REG.items()}


def reset() -> None:
    """Forget every ``timeit`` record (at the start of a run).

    Examples:
        >>> with timeit("collect"):
        ...     pass
        >>> reset()
        >>> totals()
        {}
    """
    timeit._REG.clear()


def take() -> dict[str, float]:
    """:func:`totals`, then :func:`reset`: the seconds recorded since the last take.

    Examples:
        >>> reset()
        >>> with timeit("evaluation"):
        ...     pass
        >>> list(take()), totals()
        (['evaluation'], {})
    """
    out = totals()
    reset()
    return out


def discard(*names: str) -> None:
    """Forget the ``timeit`` records of ``names`` (time already counted in another part).

    Examples:
        >>> reset()
        >>> with timeit("policy"), timeit("collect"):
        ...     pass
        >>> discard("policy", "absent")
        >>> list(totals())
        ['collect']
    """
    for name in names:
        timeit._REG.pop(name, None)


class CollectionClock:
    """Times collection (``collect``) and, within it, the collection policy (``policy``):
    forward hooks on ``policy`` count only while :meth:`collecting` is open, so the same
    module run by a loss or a test is not counted.

    Examples:
        >>> import torch
        >>> clock = CollectionClock(torch.nn.Identity())
        >>> with clock.collecting():
        ...     _ = clock.policy(torch.zeros(1))
        >>> sorted(name for name in totals() if name in ("collect", "policy"))
        ['collect', 'policy']
    """

    def __init__(self, policy: torch.nn.Module) -> None:
        self.policy = policy
        self.active = False
        policy.register_forward_pre_hook(self._start)
        policy.register_forward_hook(self._end)

    def _start(self, module, args) -> None:
        if self.active:
            timeit.mark_start("policy")

    def _end(self, module, args, out) -> None:
        if self.active:
            timeit.mark_end("policy")

    @contextmanager
    def collecting(self):
        self.active = True
        try:
            with timeit("collect"):
                yield
        finally:
            self.active = False

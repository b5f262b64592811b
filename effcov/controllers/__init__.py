"""Model-based baseline controllers, with the interface of a learned actor.

Every controller is a :class:`~tensordict.nn.TensorDictModuleBase` that reads the env's
physical state, ``("agents", "position")`` [B, N, 2], ``("pois", "position")`` [B, M, 2] and
``("pois", "coverage")`` [B, M], and writes ``("agents", "action")`` [B, N, 2] in the env's
``action_mode``: it drops into ``env.rollout``, collectors and evaluators wherever a trained
actor does. All are batched (no Python loop over environments or PoIs).

| name | module | what it does |
|---|---|---|
| ``random`` | :mod:`.random_policy` | i.i.d. uniform actions, seeded |
| ``greedy`` | :mod:`.greedy` | fly to the nearest (or a matched) under-covered PoI, hover there |
| ``effective_coverage`` | :mod:`.effective_coverage` | Hussein & Stipanovic's gradient law |
| ``team`` | :mod:`.team` | a connected formation touring the under-covered PoIs |

:func:`with_connectivity` puts the connectivity layer (:mod:`.connectivity`) after any
policy, learned or not; :func:`make_controller` builds one by name.

Examples:
    >>> from effcov import EffectiveCoverageEnv
    >>> from effcov.controllers import make_controller
    >>> env = EffectiveCoverageEnv(n_envs=8, seed=0, agent_init="connected")
    >>> policy = make_controller("greedy", env.params, connectivity=True)
    >>> td = env.rollout(120, policy)
    >>> bool(td["next", "connected"].all())
    True
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping

import yaml
from tensordict.nn import TensorDictModuleBase

from effcov.actions import (
    action_to_displacement,
    clamp_norm,
    displacement_to_action,
    max_step,
)
from effcov.controllers.base import Controller
from effcov.controllers.connectivity import (
    ConnectivityFilter,
    ConnectivityRepair,
    leash_displacement,
    with_connectivity,
)
from effcov.controllers.effective_coverage import EffectiveCoverageController
from effcov.controllers.greedy import GreedyController
from effcov.controllers.random_policy import RandomController
from effcov.controllers.team import TeamController
from effcov.params import TaskParams
from effcov.planning import greedy_matching

CONTROLLERS = {
    "random": RandomController,
    "greedy": GreedyController,
    "effective_coverage": EffectiveCoverageController,
    "team": TeamController,
}
"""The controllers :func:`make_controller` knows, by name."""


def _controller_option(option: str, name: str) -> tuple[str, object]:
    """``"key=value"`` of a controller spec as ``(key, value)``, the value read as YAML."""
    key, eq, value = option.partition("=")
    if not (key and eq and value):
        raise ValueError(
            f"controller {name!r}: {option!r} is not an argument key=value (e.g. 'team:spread=0')."
        )
    try:
        return key, yaml.safe_load(value)
    except yaml.YAMLError as error:
        raise ValueError(f"controller {name!r}: {option!r} is not a value: {error}") from None


def make_controller(
    name: str,
    params: TaskParams | Mapping | None,
    *,
    connectivity: bool = False,
    **kwargs,
) -> TensorDictModuleBase:
    """Build the controller ``name`` for the task ``params``, optionally with the layer.

    Args:
        name (str): a key of :data:`CONTROLLERS`, optionally followed by the controller's
            own arguments as ``:key=value`` parts (``"team:spread=0"``; values read as YAML,
            so ``0`` is a number and ``matching`` a string).
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        connectivity (bool, optional): wrap the controller with :func:`with_connectivity`
            (the layer's own options: call it directly). Defaults to ``False``.
        **kwargs: the controller's own keyword arguments (e.g. ``seed`` for ``random``,
            ``assignment`` for ``greedy``, ``gain`` for ``effective_coverage``); they win
            over the same key in ``name``.

    Returns:
        a TensorDict module writing ``("agents", "action")``.

    Examples:
        >>> from effcov.params import TaskParams
        >>> make_controller("random", TaskParams(), seed=3).seed
        3
        >>> make_controller("team:spread=0", TaskParams()).spread
        0
    """
    name, *options = name.split(":")
    kwargs = {**dict(_controller_option(option, name) for option in options), **kwargs}
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; known: {sorted(CONTROLLERS)}")
    arguments = inspect.signature(CONTROLLERS[name]).parameters
    allowed = sorted(k for k, a in arguments.items() if a.kind is inspect.Parameter.KEYWORD_ONLY)
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise ValueError(f"controller {name!r}: unknown argument(s) {unknown}; allowed: {allowed}.")
    controller = CONTROLLERS[name](params, **kwargs)
    return with_connectivity(controller, params) if connectivity else controller


__all__ = [
    "CONTROLLERS",
    "ConnectivityFilter",
    "ConnectivityRepair",
    "Controller",
    "EffectiveCoverageController",
    "GreedyController",
    "RandomController",
    "TeamController",
    "action_to_displacement",
    "clamp_norm",
    "displacement_to_action",
    "greedy_matching",
    "leash_displacement",
    "make_controller",
    "max_step",
    "with_connectivity",
]

"""Greedy PoI chasing: each agent flies to an under-covered PoI and hovers on it until covered.

The classic baseline of dynamic-coverage papers (e.g. the "nearest-target" policies that
Hussein & Stipanovic's perturbation law reduces to, and the task-assignment baselines of
multi-robot coverage). With ``U = {j : E_j < E*_j}``, agent i's target is

* ``assignment="nearest"``: ``t_i = argmin_{j in U} ||x_i - p_j||`` (agents may share one);
* ``assignment="matching"``: a one-to-one assignment of agents to PoIs of ``U`` that keeps
  distances short: :func:`~effcov.planning.greedy_matching`, the greedy approximation of the
  Hungarian (min-sum) assignment, run batched. Agents left without a PoI (``|U| < N``) take their
  nearest one of ``U``.

and it moves ``u_i = t_i - x_i`` saturated at d_max: it lands exactly on its PoI (P = M_p,
the peak) and stays there, since a PoI at distance 0 stays the nearest (and is matched
first) until it is covered. Once ``U`` is empty, every agent hovers.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from effcov.actions import clamp_norm
from effcov.controllers.base import Controller
from effcov.params import TaskParams
from effcov.planning import ASSIGNMENTS, assigned_targets


class GreedyController(Controller):
    """Each agent flies to an under-covered PoI (nearest or matched) and hovers until covered.

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        assignment (str, optional): ``"nearest"`` (each agent its nearest under-covered PoI)
            or ``"matching"`` (distinct PoIs, :func:`~effcov.planning.greedy_matching`). Defaults to
            ``"nearest"``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=4, seed=0)
        >>> td = env.rollout(120, GreedyController(env.params))
        >>> td["next", "coverage_rate"][:, -1].mean().item()
        1.0
    """

    def __init__(self, params: TaskParams | Mapping | None, *, assignment: str = "nearest") -> None:
        super().__init__(params)
        if assignment not in ASSIGNMENTS:
            raise ValueError(f"assignment={assignment!r} is not one of {ASSIGNMENTS}.")
        self.assignment = assignment

    def displacement(
        self, agents: torch.Tensor, pois: torch.Tensor, coverage: torch.Tensor
    ) -> torch.Tensor:
        target, _ = assigned_targets(agents, pois, self.remaining(coverage) > 0, self.assignment)
        return clamp_norm(target - agents, self.max_step)

    def extra_repr(self) -> str:
        return f"assignment={self.assignment!r}, " + super().extra_repr()

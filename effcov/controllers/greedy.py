"""Greedy PoI chasing: each agent flies to an under-covered PoI and hovers on it until covered.

The classic baseline of dynamic-coverage papers (e.g. the "nearest-target" policies that
Hussein & Stipanovic's perturbation law reduces to, and the task-assignment baselines of
multi-robot coverage). With ``U = {j : E_j < E*_j}``, agent i's target is

* ``assignment="nearest"``: ``t_i = argmin_{j in U} ||x_i - p_j||`` (agents may share one);
* ``assignment="matching"``: a one-to-one assignment of agents to PoIs of ``U`` that keeps
  distances short: :func:`greedy_matching`, the greedy approximation of the Hungarian
  (min-sum) assignment, run batched. Agents left without a PoI (``|U| < N``) take their
  nearest one of ``U``.

and it moves ``u_i = t_i - x_i`` saturated at d_max: it lands exactly on its PoI (P = M_p,
the peak) and stays there, since a PoI at distance 0 stays the nearest (and is matched
first) until it is covered. Once ``U`` is empty, every agent hovers.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from effcov.actions import clamp_norm
from effcov.controllers.base import Controller, nearest_target
from effcov.geometry import pairwise_sq_distances
from effcov.params import TaskParams

ASSIGNMENTS = ("nearest", "matching")


def greedy_matching(
    cost: torch.Tensor, allowed: torch.Tensor, capacity: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batched greedy assignment of N agents to targets: cheapest free pair first.

    Rounds over agents (a loop over agents, never over environments); each round takes, in
    every batch element, the cheapest allowed pair (agent, target) among unassigned agents and
    targets with capacity left, and uses up one unit of that target's capacity. On ties the
    lowest flat index wins, so the result is deterministic. With unit capacities this is the
    classic greedy approximation of the min-sum (Hungarian) assignment.

    Args:
        cost (torch.Tensor): ``[..., N, M]`` (e.g. squared distances).
        allowed (torch.Tensor): bool, broadcastable to ``cost``: the pairs that may be used.
        capacity (torch.Tensor, optional): long ``[..., M]``, how many agents each target
            takes. Defaults to one each.

    Returns:
        ``(target, assigned)``: ``target`` long ``[..., N]`` (0 where unassigned) and
        ``assigned`` bool ``[..., N]``.

    Examples:
        >>> import torch
        >>> cost = torch.tensor([[1.0, 2.0], [0.5, 5.0]])  # agent 1 is closest to target 0
        >>> greedy_matching(cost, torch.ones(2, 2, dtype=torch.bool))
        (tensor([1, 0]), tensor([True, True]))
        >>> greedy_matching(cost, torch.ones(2, 2, dtype=torch.bool), torch.tensor([2, 0]))
        (tensor([0, 0]), tensor([True, True]))
    """
    *batch, n, m = cost.shape
    cost = cost.masked_fill(~allowed, float("inf")).reshape(-1, n, m).clone()
    b = cost.shape[0]
    if capacity is None:
        left = torch.ones(b, m, dtype=torch.long, device=cost.device)
        rounds = min(n, m)
    else:
        left = capacity.expand(*batch, m).reshape(b, m).clone()
        rounds = n
    rows = torch.arange(b, device=cost.device)
    target = torch.zeros(b, n, dtype=torch.long, device=cost.device)
    assigned = torch.zeros(b, n, dtype=torch.bool, device=cost.device)
    for _ in range(rounds):
        free = cost.masked_fill((left <= 0).unsqueeze(-2), float("inf"))
        best, flat = free.view(b, -1).min(-1)
        ok = torch.isfinite(best)
        agent, poi = (flat // m)[ok], (flat % m)[ok]
        hit = rows[ok]
        target[hit, agent] = poi
        assigned[hit, agent] = True
        cost[hit, agent, :] = float("inf")
        left[hit, poi] -= 1
    return target.view(*batch, n), assigned.view(*batch, n)


def assigned_targets(
    agents: torch.Tensor, pois: torch.Tensor, open_mask: torch.Tensor, assignment: str
) -> tuple[torch.Tensor, torch.Tensor]:
    """Each agent's target among the open PoIs: ``(target [..., N, 2], found [..., N])``.

    ``assignment`` is ``"nearest"`` or ``"matching"`` (module docstring). Where no PoI is open
    the target is the agent's own position (a hover).

    Examples:
        >>> import torch
        >>> agents = torch.tensor([[0.0, 0.0], [0.1, 0.0]])
        >>> pois = torch.tensor([[0.0, 0.0], [1.0, 0.0]])
        >>> open_mask = torch.tensor([True, True])
        >>> assigned_targets(agents, pois, open_mask, "nearest")[0]  # both take PoI 0
        tensor([[0., 0.],
                [0., 0.]])
        >>> assigned_targets(agents, pois, open_mask, "matching")[0]  # agent 1 takes PoI 1
        tensor([[0., 0.],
                [1., 0.]])
    """
    nearest, found = nearest_target(agents, pois, open_mask)
    if assignment == "nearest":
        return nearest, found
    if assignment != "matching":
        raise ValueError(f"assignment={assignment!r} is not one of {ASSIGNMENTS}.")
    index, matched = greedy_matching(pairwise_sq_distances(agents, pois), open_mask.unsqueeze(-2))
    target = torch.gather(pois, -2, index.unsqueeze(-1).expand(*index.shape, 2))
    return torch.where(matched.unsqueeze(-1), target, nearest), found


class GreedyController(Controller):
    """Each agent flies to an under-covered PoI (nearest or matched) and hovers until covered.

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        assignment (str, optional): ``"nearest"`` (each agent its nearest under-covered PoI)
            or ``"matching"`` (distinct PoIs, :func:`greedy_matching`). Defaults to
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
        target, _ = assigned_targets(agents, pois, self.deficit(coverage) > 0, self.assignment)
        return clamp_norm(target - agents, self.max_step)

    def extra_repr(self) -> str:
        return f"assignment={self.assignment!r}, " + super().extra_repr()

"""Plans: where each agent should go, from the physical state alone.

The targets the model-based controllers steer to (:mod:`effcov.controllers`) and that the
``team_target`` observation feature hands a learner (:mod:`effcov.observations`). Every plan
is batched over any leading dimensions; assignments take rounds over agents, never a loop over
environments. ``remaining`` is the raw coverage still needed, ``max(E*_j - E_j, 0)``.

* :func:`nearest_target`: each agent's nearest open PoI.
* :func:`greedy_matching`: the greedy approximation of the min-sum assignment, with capacities.
* :func:`assigned_targets`: the ``greedy`` controller's targets (nearest or matched).
* :func:`team_targets`: the ``team`` controller's formation targets (anchor, then spread).
"""

from __future__ import annotations

import torch

from effcov.geometry import pairwise_sq_distances

ASSIGNMENTS = ("nearest", "matching")
DEFAULT_SPREAD = 1.5
"""The ``team`` plan's work-list radius around the anchor, in units of R."""


def nearest_target(
    agents: torch.Tensor, pois: torch.Tensor, open_mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Each agent's nearest open PoI: its position ``[..., N, 2]`` and whether one exists.

    Args:
        agents (torch.Tensor): ``[..., N, 2]``.
        pois (torch.Tensor): ``[..., M, 2]``.
        open_mask (torch.Tensor): bool ``[..., M]``, the PoIs that count (e.g. under-covered).

    Returns:
        ``(target, found)``: ``target`` ``[..., N, 2]`` (the agent's own position where no PoI
        is open, so that ``target - agents`` is a hover) and ``found`` bool ``[..., N]``.

    Examples:
        >>> import torch
        >>> pois = torch.tensor([[3.0, 0.0], [1.0, 0.0]])
        >>> target, found = nearest_target(torch.zeros(1, 2), pois, torch.tensor([True, True]))
        >>> target, found
        (tensor([[1., 0.]]), tensor([True]))
    """
    d2 = pairwise_sq_distances(agents, pois).masked_fill(~open_mask.unsqueeze(-2), float("inf"))
    index = d2.argmin(-1)  # [..., N]
    target = torch.gather(pois, -2, index.unsqueeze(-1).expand(*index.shape, 2))
    found = open_mask.any(-1, keepdim=True).expand(index.shape)
    return torch.where(found.unsqueeze(-1), target, agents), found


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


def agents_needed(remaining: torch.Tensor, per_agent_coverage: float) -> torch.Tensor:
    """How many agents still help each PoI: ``ceil(remaining / per_agent_coverage)`` (an
    agent adds at most ``per_agent_coverage``, ``M_p dt``, per step), the PoI's capacity in a
    matching.

    Examples:
        >>> import torch
        >>> agents_needed(torch.tensor([0.0, 1.0, 2.5]), 1.0)
        tensor([0., 1., 3.])
    """
    return torch.ceil(remaining / per_agent_coverage)


def team_targets(
    agents: torch.Tensor,
    pois: torch.Tensor,
    remaining: torch.Tensor,
    *,
    radius: float,
    per_agent_coverage: float,
) -> torch.Tensor:
    """Each agent's target ``[..., N, 2]`` under steps 1-2 of :mod:`effcov.controllers.team`.

    Args:
        agents (torch.Tensor): ``[..., N, 2]``.
        pois (torch.Tensor): ``[..., M, 2]``.
        remaining (torch.Tensor): ``max(E*_j - E_j, 0)`` ``[..., M]``.

    Keyword Args:
        radius (float): rho, the reach of the work list around the anchor.
        per_agent_coverage (float): what one agent adds to a PoI per step at best
            (``M_p dt``), which sets each PoI's capacity.

    Returns:
        the targets (the agents' own positions once every PoI is covered).

    Examples:
        >>> import torch
        >>> agents = torch.tensor([[0.0, 0.0], [0.5, 0.0]])
        >>> pois = torch.tensor([[0.0, 1.0], [5.0, 5.0]])
        >>> team_targets(agents, pois, torch.tensor([4.0, 4.0]), radius=3.0,
        ...              per_agent_coverage=1.0)  # both stack on the PoI near the team
        tensor([[0., 1.],
                [0., 1.]])
    """
    open_mask = remaining > 0
    centroid = agents.mean(-2, keepdim=True)
    to_centroid = pairwise_sq_distances(centroid, pois).squeeze(-2)  # [..., M]
    anchor_index = to_centroid.masked_fill(~open_mask, float("inf")).argmin(-1)  # [...]
    anchor = torch.gather(pois, -2, anchor_index[..., None, None].expand(*anchor_index.shape, 1, 2))
    near = pairwise_sq_distances(anchor, pois).squeeze(-2) <= radius * radius
    work = open_mask & near
    capacity = agents_needed(remaining, per_agent_coverage).long().masked_fill(~work, 0)
    index, matched = greedy_matching(
        pairwise_sq_distances(agents, pois), work.unsqueeze(-2), capacity
    )
    target = torch.gather(pois, -2, index.unsqueeze(-1).expand(*index.shape, 2))
    target = torch.where(matched.unsqueeze(-1), target, anchor)
    return torch.where(open_mask.any(-1)[..., None, None], target, agents)

"""Potential-based reward shaping for learners (the reported reward stays eq. 6).

``F(s, s') = gamma * Phi(s') - Phi(s)`` added to a transition's reward keeps the optimal
policies of the task (Ng, Harada & Russell, ICML 1999). A terminal state (an exit through the
virtual boundary) keeps its potential by default, so leaving is not paid the remaining cost
as a bonus (:class:`ShapingWeights`). The potential is a weighted sum of negative costs of a
state:

* ``connectivity``: how far the team is from connected, the length by which the edges of the
  agents' Euclidean minimum spanning tree exceed R, in units of R (0 iff connected);
* ``coverage``: the total deficit sum_j max(E*_j - E_j, 0) / E*_j, in PoIs;
* ``distance``: the agents' mean distance to their nearest under-covered PoI, in units of
  the workspace size (0 when every PoI is covered);
* ``team_distance``: the agents' mean distance to the team's goal, the under-covered PoI
  nearest the team's centroid (the first PoI of the ``team_pois_nearest`` feature), in units
  of the workspace size: one target for the whole team, so approaching it keeps a connected
  team together;
* ``outlying``: how spread out the work left is, sum_j deficit_j ||p_j - u|| over the PoIs, u
  the centroid of the under-covered ones, in units of the workspace size: sensing an outlying
  PoI lowers it more than sensing one near the middle of what is left.

Examples:
    >>> import torch
    >>> pos = torch.tensor([[[0.0, 0.0], [3.0, 0.0]]])  # two agents 3 apart, R = 2
    >>> mst_excess(pos, comm_range=2.0)
    tensor([1.])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from effcov.geometry import masked_centroid, pairwise_sq_distances
from effcov.keys import AGENT_POSITION_KEY, COVERAGE_KEY, POI_POSITION_KEY
from effcov.params import TaskParams

TERMINAL_POTENTIALS = ("keep", "zero")
"""``terminal_potential``: the potential a terminal state (an exit through the virtual boundary)
counts with: ``keep`` its own Phi(s'), ``zero`` Phi = 0 (an absorbing state of zero potential)."""


@dataclass
class ShapingWeights:
    """Weights of the potential's terms (all zero, the default, means no shaping) and the
    potential of terminal states (:data:`TERMINAL_POTENTIALS`).

    With ``terminal_potential="zero"`` an exit is paid ``-Phi(s)``, the whole remaining cost
    (about +42 at the start of an episode with the MADDPG defaults' weights) at once, while
    staying earns it only through a bootstrapped value the critic has yet to learn: a learner
    can settle on leaving the workspace. ``keep`` pays an exit like any other move.
    """

    connectivity: float = 0.0
    coverage: float = 0.0
    distance: float = 0.0
    team_distance: float = 0.0
    outlying: float = 0.0
    terminal_potential: str = "keep"

    def __post_init__(self) -> None:
        if self.terminal_potential not in TERMINAL_POTENTIALS:
            raise ValueError(
                f"shaping.terminal_potential={self.terminal_potential!r} is not one of "
                f"{TERMINAL_POTENTIALS}."
            )

    def any(self) -> bool:
        weights = (
            self.connectivity,
            self.coverage,
            self.distance,
            self.team_distance,
            self.outlying,
        )
        return any(w != 0.0 for w in weights)


def mst_excess(positions: torch.Tensor, comm_range: float) -> torch.Tensor:
    """sum over the minimum spanning tree's edges of max(0, length - R): [...] for [..., N, 2].

    Prim's algorithm batched over the leading dimensions: N - 1 rounds of tensor ops.
    """
    n = positions.shape[-2]
    batch = positions.shape[:-2]
    if n < 2:
        return positions.new_zeros(batch)
    dist = pairwise_sq_distances(positions, positions).clamp_min(0).sqrt()
    in_tree = torch.zeros(*batch, n, dtype=torch.bool, device=positions.device)
    in_tree[..., 0] = True
    best = dist[..., 0, :].clone()  # distance of each agent to the tree
    total = positions.new_zeros(batch)
    for _ in range(n - 1):
        length, nxt = best.masked_fill(in_tree, torch.inf).min(-1)
        total = total + (length - comm_range).clamp_min(0)
        in_tree = in_tree.scatter(-1, nxt.unsqueeze(-1), True)
        row = dist.gather(-2, nxt[..., None, None].expand(*batch, 1, n)).squeeze(-2)
        best = torch.minimum(best, row)
    return total


def potential(
    agents: torch.Tensor,
    pois: torch.Tensor,
    coverage: torch.Tensor,
    params: TaskParams,
    weights: ShapingWeights,
) -> torch.Tensor:
    """Phi of states: agents [..., N, 2], PoIs [..., M, 2], coverage [..., M] -> [...]."""
    phi = agents.new_zeros(agents.shape[:-2])
    if weights.connectivity:
        excess = mst_excess(agents, params.comm_range) / params.comm_range
        phi = phi - weights.connectivity * excess
    desired = torch.tensor(params.desired_coverage_list, device=agents.device)
    deficit = (1.0 - coverage / desired).clamp_min(0.0)
    if weights.coverage:
        phi = phi - weights.coverage * deficit.sum(-1)
    if weights.distance:
        dist = pairwise_sq_distances(agents, pois).clamp_min(0).sqrt()  # [..., N, M]
        open_ = (deficit > 0).unsqueeze(-2)
        nearest = dist.masked_fill(~open_, torch.inf).amin(-1)  # [..., N]
        nearest = torch.where(open_.any(-1), nearest, torch.zeros_like(nearest))
        phi = phi - weights.distance * nearest.mean(-1) / params.workspace_size
    if weights.team_distance:
        open_ = deficit > 0  # [..., M]
        centroid = agents.mean(-2, keepdim=True)  # [..., 1, 2]
        to_centroid = pairwise_sq_distances(centroid, pois).squeeze(-2)  # [..., M]
        goal = to_centroid.masked_fill(~open_, torch.inf).argmin(-1)  # [...]
        goal_xy = pois.gather(-2, goal[..., None, None].expand(*goal.shape, 1, 2))
        dist = (agents - goal_xy).square().sum(-1).sqrt().mean(-1)  # [...]
        dist = torch.where(open_.any(-1), dist, torch.zeros_like(dist))
        phi = phi - weights.team_distance * dist / params.workspace_size
    if weights.outlying:
        u = masked_centroid(pois, deficit > 0)  # [..., 2]
        spread = (deficit * (pois - u.unsqueeze(-2)).norm(dim=-1)).sum(-1)  # [...]
        phi = phi - weights.outlying * spread / params.workspace_size
    return phi


def shaping_term(
    batch: TensorDictBase, params: TaskParams, weights: ShapingWeights, gamma: float
) -> torch.Tensor:
    """F = gamma Phi(s') - Phi(s) of every transition of ``batch``: [*B, 1]; with
    ``weights.terminal_potential="zero"``, F = gamma Phi(s') (1 - terminated) - Phi(s)."""
    nxt = batch.get("next")

    def phi(td: TensorDictBase) -> torch.Tensor:
        return potential(
            td.get(AGENT_POSITION_KEY),
            td.get(POI_POSITION_KEY),
            td.get(COVERAGE_KEY),
            params,
            weights,
        )

    after = phi(nxt)
    if weights.terminal_potential == "zero":
        after = after * (~nxt.get("terminated").squeeze(-1)).float()
    return (gamma * after - phi(batch)).unsqueeze(-1)

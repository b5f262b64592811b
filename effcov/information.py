"""What each agent knows of its team under ``information="component"``.

The agents exchange information only within R (the paper's premise): at every step each
connected component of the range graph floods what its members know, so every member of a
component knows the positions of the others in it and their coverage maps.

The coverage map is knowledge that outlives a link. The knowledge tensor ``K`` [B, N, N, M]
holds ``K[b, i, j, m]``, what agent i knows of agent j's cumulative contribution
``dt sum_t P(x_j, p_m)`` to PoI m. An agent's own row is exact (it knows what it sensed);
each step the members of a component merge their rows by an element-wise max (contributions
only grow, so the largest value anyone holds is the most recent), so after a reconnection
both sides hold both contributions. Agent i's belief of E_m is the true E_m less what it
misses of the others' contributions, exactly E_m when it knows them all.

Examples:
    >>> import torch
    >>> from effcov import geometry
    >>> adj = torch.tensor([[[False, True, False], [True, False, False], [False] * 3]])
    >>> members = geometry.reachability(adj)  # agents 0 and 1 linked, agent 2 alone
    >>> members.int().tolist()
    [[[1, 1, 0], [1, 1, 0], [0, 0, 1]]]
    >>> own = torch.tensor([[[1.0], [2.0], [4.0]]])  # each agent's contribution to one PoI
    >>> knowledge = merge_knowledge(add_own(torch.zeros(1, 3, 3, 1), own), members)
    >>> knowledge[0, :, :, 0].tolist()
    [[1.0, 2.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 4.0]]
    >>> believed_coverage(torch.tensor([[7.0]]), knowledge)[0, :, 0].tolist()
    [3.0, 3.0, 4.0]
"""

from __future__ import annotations

import torch


def add_own(knowledge: torch.Tensor, increment: torch.Tensor) -> torch.Tensor:
    """``knowledge`` [B, N, N, M] with each agent's own contribution grown by ``increment``
    [B, N, M] (a new tensor)."""
    out = knowledge.clone()
    out.diagonal(dim1=1, dim2=2).add_(increment.transpose(1, 2))
    return out


def merge_knowledge(knowledge: torch.Tensor, members: torch.Tensor) -> torch.Tensor:
    """Every agent's knowledge [B, N, N, M] after its component (``members`` [B, N, N], from
    :func:`effcov.geometry.reachability`) merged its rows by an element-wise max.

    O(B N^2 M): each component is reduced once, at its lowest-indexed member."""
    label = members.to(knowledge.dtype).argmax(-1)  # [B, N]: the component's first agent
    index = label[:, :, None, None].expand_as(knowledge)
    merged = torch.zeros_like(knowledge).scatter_reduce_(1, index, knowledge, "amax")
    return merged.gather(1, index)


def own_contribution(knowledge: torch.Tensor) -> torch.Tensor:
    """Each agent's exact contribution to each PoI [B, N, M] (its own row)."""
    return knowledge.diagonal(dim1=1, dim2=2).transpose(1, 2)


def believed_coverage(coverage: torch.Tensor, knowledge: torch.Tensor) -> torch.Tensor:
    """Each agent's belief of E_m [B, N, M]: the true ``coverage`` [B, M] less the part of the
    others' contributions that has not reached it (exactly ``coverage`` when none is
    missing)."""
    missing = (own_contribution(knowledge).unsqueeze(1) - knowledge).sum(2)  # [B, N, M]
    return coverage.unsqueeze(1) - missing

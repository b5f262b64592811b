"""What each agent knows of its team under ``information="component"`` and ``"memory"``.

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

Under ``"memory"`` positions are knowledge as well: ``H`` [B, N, N, 3] holds
``H[b, i, j] = (x, y, t)``, the last position agent i heard of agent j and the step t it was
heard at. An agent's own entry is its current position; each step a component's members keep,
for every agent j, the freshest entry any of them holds (every entry stamped t is j's true
position at t, so the freshest entry is unique). At reset every agent knows every start position
(a team is deployed from known positions).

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

from effcov import geometry


def add_own(knowledge: torch.Tensor, increment: torch.Tensor) -> torch.Tensor:
    """``knowledge`` [B, N, N, M] with each agent's own contribution grown by ``increment``
    [B, N, M] (a new tensor).

    Examples:
        >>> knowledge = add_own(torch.zeros(1, 2, 2, 1), torch.tensor([[[1.0], [2.0]]]))
        >>> knowledge[0, :, :, 0].tolist()  # on the diagonal: each agent's own row
        [[1.0, 0.0], [0.0, 2.0]]
    """
    out = knowledge.clone()
    out.diagonal(dim1=1, dim2=2).add_(increment.transpose(1, 2))
    return out


def merge_knowledge(knowledge: torch.Tensor, members: torch.Tensor) -> torch.Tensor:
    """Every agent's knowledge [B, N, N, M] after its component (``members`` [B, N, N], from
    :func:`effcov.geometry.reachability`) merged its rows by an element-wise max.

    Contributions are >= 0, so the max over agent i's members is the max over every agent of
    the rows times the 0/1 membership: one dense reduction, O(B N^3 M), for teams of up to
    :data:`DENSE_MERGE_AGENTS`; larger teams reduce each component once, at its lowest-indexed
    member, O(B N^2 M). Both give the same values to the bit.

    Examples:
        >>> knowledge = torch.tensor([[[[1.0], [0.0]], [[0.0], [2.0]]]])  # each knows its own
        >>> merge_knowledge(knowledge, torch.ones(1, 2, 2, dtype=torch.bool))[0, :, :, 0].tolist()
        [[1.0, 2.0], [1.0, 2.0]]
        >>> merge_knowledge(knowledge, torch.eye(2, dtype=torch.bool)[None])[0, :, :, 0].tolist()
        [[1.0, 0.0], [0.0, 2.0]]
    """
    if knowledge.shape[1] <= DENSE_MERGE_AGENTS:
        held = members[:, :, :, None, None].to(knowledge.dtype)  # [B, N(i), N(k), 1, 1]
        return (knowledge.unsqueeze(1) * held).amax(2)
    label = members.to(knowledge.dtype).argmax(-1)  # [B, N]: the component's first agent
    index = label[:, :, None, None].expand_as(knowledge)
    merged = torch.zeros_like(knowledge).scatter_reduce_(1, index, knowledge, "amax")
    return merged.gather(1, index)


DENSE_MERGE_AGENTS = 8
"""Up to this many agents :func:`merge_knowledge` reduces densely (faster for small teams)."""


def own_contribution(knowledge: torch.Tensor) -> torch.Tensor:
    """Each agent's exact contribution to each PoI [B, N, M] (its own row).

    Examples:
        >>> knowledge = torch.tensor([[[[1.0], [5.0]], [[0.0], [2.0]]]])  # agent 0 holds 5 of 1
        >>> own_contribution(knowledge)[0, :, 0].tolist()
        [1.0, 2.0]
    """
    return knowledge.diagonal(dim1=1, dim2=2).transpose(1, 2)


def believed_coverage(coverage: torch.Tensor, knowledge: torch.Tensor) -> torch.Tensor:
    """Each agent's belief of E_m [B, N, M]: the true ``coverage`` [B, M] less the part of the
    others' contributions that has not reached it (exactly ``coverage`` when none is
    missing).

    Examples:
        >>> knowledge = torch.tensor([[[[1.0], [0.0]], [[0.0], [2.0]]]])  # each knows its own
        >>> believed_coverage(torch.tensor([[3.0]]), knowledge)[0, :, 0].tolist()  # E = 1 + 2
        [1.0, 2.0]
    """
    missing = (own_contribution(knowledge).unsqueeze(1) - knowledge).sum(2)  # [B, N, M]
    return coverage.unsqueeze(1) - missing


def hear_own(heard: torch.Tensor, positions: torch.Tensor, step: torch.Tensor) -> torch.Tensor:
    """``heard`` [B, N, N, 3] with each agent's own entry set to its position [B, N, 2] at
    ``step`` [B, 1] (a new tensor).

    Examples:
        >>> positions = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])
        >>> heard = hear_own(torch.zeros(1, 2, 2, 3), positions, torch.tensor([[5]]))
        >>> heard[0, 0].tolist(), heard[0, 1].tolist()  # (x, y, t) on the diagonal
        ([[1.0, 2.0, 5.0], [0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0], [3.0, 4.0, 5.0]])
    """
    out = heard.clone()
    stamp = step.to(positions.dtype).unsqueeze(1).expand(-1, positions.shape[1], 1)
    out.diagonal(dim1=1, dim2=2).copy_(torch.cat([positions, stamp], -1).transpose(1, 2))
    return out


def merge_heard(heard: torch.Tensor, members: torch.Tensor) -> torch.Tensor:
    """Every agent's last-heard positions [B, N, N, 3] after its component (``members``
    [B, N, N]) kept, for each agent, the freshest entry any member holds.

    Examples:
        >>> heard = torch.tensor([[[[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]],
        ...                        [[1.0, 0.0, 3.0], [5.0, 1.0, 3.0]]]])  # agent 1 heard later
        >>> linked = torch.ones(1, 2, 2, dtype=torch.bool)
        >>> merge_heard(heard, linked)[0, 0].tolist()  # agent 0 now holds agent 1's entries
        [[1.0, 0.0, 3.0], [5.0, 1.0, 3.0]]
    """
    stamp = heard[..., 2].transpose(1, 2).unsqueeze(1)  # [B, 1, N(j), N(k)]: k's stamp of j
    fresh = stamp.masked_fill(~members.unsqueeze(2), -1.0)  # [B, N(i), N(j), N(k)]
    source = fresh.argmax(-1)  # [B, N(i), N(j)]: over the last dim (the fast reduction)
    return heard.gather(1, source.unsqueeze(-1).expand(-1, -1, -1, 3))


def exchange(
    positions: torch.Tensor,
    connected: torch.Tensor,
    comm_range: float,
    knowledge: torch.Tensor,
    coverage: torch.Tensor,
    heard: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """One step's exchange over the range graph of ``positions`` [B, N, 2]: the members
    [B, N, N] of each agent's component, its knowledge [B, N, N, M] merged
    (:func:`merge_knowledge`), its belief of E [B, N, M] (:func:`believed_coverage` of the
    true ``coverage`` [B, M]) and, with ``heard``, its last-heard positions
    (:func:`merge_heard`).

    Where the team is ``connected`` [B] (the test of eq. 5) the exchange is closed-form: one
    component, every row the column-wise max, the belief the true coverage, every position the
    current one. When at most half the batch is split, only the split teams go through the
    component search and the dense merges (a mostly connected batch costs little more than
    ``global``); otherwise, and under ``torch.compile`` (static shapes), every env does. The
    values are the dense path's to the bit either way (the max of the same numbers, a sum of
    zeros).

    Examples:
        >>> pos = torch.tensor([[[0.0, 0.0], [1.0, 0.0]]])  # two agents 1 apart
        >>> knowledge = torch.tensor([[[[2.0], [0.0]], [[0.0], [3.0]]]])  # each knows its own
        >>> members, merged, believed, _ = exchange(
        ...     pos, torch.tensor([True]), 2.0, knowledge, torch.tensor([[5.0]]))
        >>> merged[0, :, :, 0].tolist(), believed[0, :, 0].tolist()
        ([[2.0, 3.0], [2.0, 3.0]], [5.0, 5.0])
    """
    b, n = positions.shape[:2]
    apart = None if torch.compiler.is_compiling() else (~connected).nonzero().squeeze(-1)
    if apart is None or 2 * apart.numel() > b:  # mostly split: the dense path for every env
        members = geometry.reachability(geometry.adjacency(positions, comm_range))
        merged = merge_knowledge(knowledge, members)
        heard = None if heard is None else merge_heard(heard, members)
        return members, merged, believed_coverage(coverage, merged), heard
    members = torch.ones(b, n, n, dtype=torch.bool, device=positions.device)
    merged = knowledge.amax(1, keepdim=True).repeat(1, n, 1, 1)
    believed = coverage.unsqueeze(1).repeat(1, n, 1)
    out_heard = None
    if heard is not None:  # each agent's own entry, just stamped, is the freshest
        own = heard.diagonal(dim1=1, dim2=2).transpose(1, 2)  # [B, N(j), 3]
        out_heard = own.unsqueeze(1).repeat(1, n, 1, 1)
    if apart.numel() == 0:
        return members, merged, believed, out_heard
    split = geometry.reachability(geometry.adjacency(positions[apart], comm_range))
    members[apart] = split
    merged[apart] = merged_split = merge_knowledge(knowledge[apart], split)
    believed[apart] = believed_coverage(coverage[apart], merged_split)
    if heard is not None:
        out_heard[apart] = merge_heard(heard[apart], split)
    return members, merged, believed, out_heard

"""Geometry and graph maths of the task: the sensing model (eq. 1) and algebraic connectivity.

Everything here is a pure tensor function that broadcasts over any leading batch dimensions,
so the env, the baseline controllers and the tests share one implementation.

Connectivity is the paper's test lambda2(L) > 0 on the binary range graph
A_ik = 1 iff i != k and ||x_i - x_k|| <= R, with L = D - A. For up to
:data:`LOOKUP_MAX_AGENTS` agents, lambda2 is read from a table holding the exact (float64)
value for every one of the 2^(N(N-1)/2) possible graphs, so a step costs one gather instead of
a batched eigen-decomposition; above that it falls back to ``torch.linalg.eigvalsh`` in float64.
Where only the flag is needed, :func:`edges_connected` (wrapped by :func:`graph_connected`)
decides it exactly by a batched graph search (no eigenvalues): the env's route, on
:func:`range_edges`, for teams above the table's size.
"""

from __future__ import annotations

import functools

import torch

CONNECTED_TOL = 1e-6
"""A graph is connected iff lambda2 > CONNECTED_TOL (docs/design.md)."""

LOOKUP_MAX_AGENTS = 6
"""Largest team whose lambda2 comes from the exact lookup table (2^15 graphs for 6 agents)."""


def sensing_quality(
    sq_dist: torch.Tensor, sensing_radius: float, peak_sensing: float
) -> torch.Tensor:
    """Sensing quality of eq. (1) from the squared agent-PoI distance ``l``.

    ``P = M_p / r^4 (l - r^2)^2`` if ``l <= r^2``, else 0.

    Examples:
        >>> import torch
        >>> sensing_quality(torch.tensor([0.0, 0.64, 1.0]), 0.8, 1.0)
        tensor([1., 0., 0.])
    """
    return sensing_quality_(sq_dist.clone(), sensing_radius, peak_sensing)


def sensing_quality_(
    sq_dist: torch.Tensor, sensing_radius: float, peak_sensing: float
) -> torch.Tensor:
    """In-place :func:`sensing_quality`: overwrites and returns ``sq_dist``.

    Examples:
        >>> import torch
        >>> sq_dist = torch.tensor([0.0, 0.16, 1.0])  # r = 0.8: (0.64 - 0.16)^2 / 0.64^2
        >>> out = sensing_quality_(sq_dist, 0.8, 1.0)
        >>> out.tolist(), out is sq_dist
        ([1.0, 0.5625, 0.0], True)
    """
    r2 = sensing_radius * sensing_radius
    if sq_dist.requires_grad and torch.is_grad_enabled():  # autograd follows in-place ops, not out=
        sq_dist.neg_().add_(r2)  # the same bits as r2 - sq_dist
    else:  # the env's step: one op
        torch.sub(r2, sq_dist, out=sq_dist)
    return sq_dist.clamp_min_(0.0).square_().mul_(peak_sensing / (r2 * r2))


def pairwise_sq_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distances between points ``a`` [..., N, 2] and ``b`` [..., M, 2]: [..., N, M].

    Computed coordinate by coordinate (exact: a point at zero distance gives exactly 0).

    Examples:
        >>> import torch
        >>> a, b = torch.tensor([[0.0, 0.0], [3.0, 4.0]]), torch.tensor([[0.0, 4.0]])
        >>> pairwise_sq_distances(a, b).tolist()
        [[16.0], [9.0]]
    """
    dx = a[..., :, None, 0] - b[..., None, :, 0]
    dy = a[..., :, None, 1] - b[..., None, :, 1]
    return dx * dx + dy * dy


def masked_centroid(points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The centroid [..., 2] of the points [..., M, 2] that ``mask`` [..., M] keeps (the
    origin where it keeps none).

    Examples:
        >>> points = torch.tensor([[0.0, 0.0], [2.0, 0.0], [9.0, 9.0]])
        >>> masked_centroid(points, torch.tensor([True, True, False]))
        tensor([1., 0.])
    """
    weight = mask.to(points.dtype)
    total = (points * weight.unsqueeze(-1)).sum(-2)
    return total / weight.sum(-1, keepdim=True).clamp_min(1.0)


def adjacency(positions: torch.Tensor, comm_range: float) -> torch.Tensor:
    """Binary range graph of ``positions`` [..., N, 2]: bool [..., N, N], no self-loops.

    Examples:
        >>> import torch
        >>> positions = torch.tensor([[0.0, 0.0], [1.5, 0.0], [5.0, 0.0]])
        >>> adjacency(positions, 2.0).int().tolist()  # only 0 and 1 within R = 2
        [[0, 1, 0], [1, 0, 0], [0, 0, 0]]
    """
    n = positions.shape[-2]
    within = pairwise_sq_distances(positions, positions) <= comm_range * comm_range
    return within & ~torch.eye(n, dtype=torch.bool, device=positions.device)


def reachability(adj: torch.Tensor) -> torch.Tensor:
    """Which nodes share a connected component, each node with itself: bool [..., N, N] of
    graphs ``adj`` (bool [..., N, N], symmetric), by ceil(log2 N) squarings of the
    reachability matrix.

    Examples:
        >>> import torch
        >>> adj = torch.zeros(3, 3, dtype=torch.bool)
        >>> adj[0, 1] = adj[1, 0] = True  # 0-1 linked; 2 alone
        >>> reachability(adj).int().tolist()
        [[1, 1, 0], [1, 1, 0], [0, 0, 1]]
    """
    n = adj.shape[-1]
    reach = (adj | torch.eye(n, dtype=torch.bool, device=adj.device)).float()
    for _ in range(max(n - 1, 1).bit_length()):  # walks of up to 2^k >= N - 1 edges
        reach = (reach @ reach).clamp_max(1.0)
    return reach > 0


def laplacian(adj: torch.Tensor, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Graph Laplacian ``L = D - A`` of an adjacency [..., N, N].

    Examples:
        >>> import torch
        >>> path = torch.tensor([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=torch.bool)
        >>> laplacian(path).tolist()
        [[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]]
    """
    a = adj.to(dtype)
    return torch.diag_embed(a.sum(-1)) - a


def lambda2_eig(adj: torch.Tensor) -> torch.Tensor:
    """Second-smallest Laplacian eigenvalue of ``adj`` [..., N, N] by ``eigvalsh`` in float64.

    Returns float64 [...]; 0 for a single agent.

    Examples:
        >>> import torch
        >>> triangle = ~torch.eye(3, dtype=torch.bool)  # complete graph on 3 nodes: lambda2 = 3
        >>> round(lambda2_eig(triangle).item(), 6), lambda2_eig(torch.zeros(1, 1)).item()
        (3.0, 0.0)
    """
    if adj.shape[-1] < 2:
        return torch.zeros(adj.shape[:-2], dtype=torch.float64, device=adj.device)
    return torch.linalg.eigvalsh(laplacian(adj))[..., 1]


def pair_indices(n_agents: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """The pairs (i, k), i < k, in row-major order: long [2, N(N-1)/2].

    Examples:
        >>> pair_indices(3).tolist()  # (0, 1), (0, 2), (1, 2)
        [[0, 0, 1], [1, 2, 2]]
    """
    return torch.triu_indices(n_agents, n_agents, offset=1, device=device)


def shift_pairs(n_agents: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """The pairs (i, (i + s) mod N) for shifts s = 1 .. N // 2, shift-major: long [2, S N].

    Every pair of agents appears (for even N the pairs of shift N / 2 appear twice): the
    order of :func:`range_edges`, which reads them without a gather.

    Examples:
        >>> shift_pairs(4).tolist()
        [[0, 1, 2, 3, 0, 1, 2, 3], [1, 2, 3, 0, 2, 3, 0, 1]]
    """
    i = torch.arange(n_agents, device=device)
    shifts = torch.arange(1, n_agents // 2 + 1, device=device).unsqueeze(1)
    return torch.stack([i.repeat(n_agents // 2), (i + shifts).remainder(n_agents).flatten()])


def range_edges(xy: torch.Tensor, comm_range: float) -> torch.Tensor:
    """Whether each pair of :func:`shift_pairs` is within ``comm_range``: bool [S N, B]
    (uint8 0/1 under ``torch.compile``).

    ``xy`` is agents laid out [2, N, B] (batch last). Agent i + s is row i of a strided
    window on ``xy`` with its first S rows appended, so the differences take one subtraction
    and no gather. The compare runs in place on the floats (one that writes bools is 4x slower
    on CPU), and their 0/1 become bools (5x faster on CPU than becoming bytes);
    ``torch.compile`` cannot vectorise bool reinterpretation, so it gets bytes.

    Examples:
        >>> import torch
        >>> xy = torch.tensor([[0.0, 1.0, 5.0], [0.0, 0.0, 0.0]]).unsqueeze(-1)  # [2, 3, 1]
        >>> range_edges(xy, 2.0).squeeze(-1).tolist()  # pairs (0, 1), (1, 2), (2, 0)
        [True, False, False]
    """
    _, n, b = xy.shape
    s = n // 2
    ring = torch.cat([xy, xy[:, :s]], 1)  # [2, N + S, B], contiguous
    ahead = ring.as_strided((2, s, n, b), (ring.stride(0), b, b, 1), b)  # [c, s, i] = x_{i+s+1}
    compiling = torch.compiler.is_compiling()
    if compiling:  # functional, so the differences fuse and are not stored
        d = ahead - xy.unsqueeze(1)
        sq = d[0] * d[0] + d[1] * d[1]
    else:
        d = torch.sub(ahead, xy.unsqueeze(1), out=xy.new_empty(2, s, n, b))
        sq = d[0].square_().add_(d[1].square_())
    indicator = torch.uint8 if compiling else torch.bool
    return sq.le_(comm_range * comm_range).to(indicator).reshape(s * n, b)


@functools.lru_cache(maxsize=8)
def _lambda2_table_cpu(n_agents: int) -> torch.Tensor:
    pairs = pair_indices(n_agents)
    n_pairs = pairs.shape[1]
    codes = torch.arange(2**n_pairs)
    bits = (codes[:, None] >> torch.arange(n_pairs)) & 1
    adj = torch.zeros(2**n_pairs, n_agents, n_agents, dtype=torch.bool)
    adj[:, pairs[0], pairs[1]] = bits.bool()
    adj = adj | adj.transpose(-1, -2)
    return lambda2_eig(adj)


def lambda2_table(n_agents: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """lambda2 of every graph on ``n_agents`` nodes, indexed by the bit code of its edges.

    Bit ``p`` of the code is the edge ``pair_indices(n_agents)[:, p]``. float64 [2^(N(N-1)/2)].

    Examples:
        >>> lambda2_table(2)  # no edge, one edge
        tensor([0., 2.], dtype=torch.float64)
    """
    if not 2 <= n_agents <= LOOKUP_MAX_AGENTS:
        raise ValueError(
            f"n_agents={n_agents}: the lambda2 table exists for 2 to {LOOKUP_MAX_AGENTS} agents."
        )
    return _lambda2_table_cpu(n_agents).to(device)


def lambda2(adj: torch.Tensor) -> torch.Tensor:
    """Algebraic connectivity of the graphs ``adj`` (bool [..., N, N], symmetric): float64 [...].

    Exact lookup for N <= :data:`LOOKUP_MAX_AGENTS`, float64 ``eigvalsh`` above.

    Examples:
        >>> import torch
        >>> path = torch.tensor([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=torch.bool)
        >>> round(lambda2(path).item(), 6)  # path graph on 3 nodes: 1
        1.0
    """
    n = adj.shape[-1]
    if n < 2 or n > LOOKUP_MAX_AGENTS:
        return lambda2_eig(adj)
    pairs = pair_indices(n, adj.device)
    edges = adj[..., pairs[0], pairs[1]]
    return lambda2_table(n, adj.device)[edge_code(edges)]


def edge_code(edges: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Bit code of edge indicators ``edges`` (bool, the pairs along ``dim``): long.

    Examples:
        >>> import torch
        >>> edge_code(torch.tensor([True, False, True])).item()  # 2^0 + 2^2
        5
    """
    n_pairs = edges.shape[dim]
    shape = [1] * edges.ndim
    shape[dim] = n_pairs
    weights = (2 ** torch.arange(n_pairs, device=edges.device)).view(shape)
    return (edges.long() * weights).sum(dim)


def is_connected(lambda2_value: torch.Tensor, n_agents: int) -> torch.Tensor:
    """Connectivity from lambda2 (docs/design.md: lambda2 > 1e-6; a single agent is connected).

    Examples:
        >>> import torch
        >>> is_connected(torch.tensor([0.0, 1.0]), 3).tolist()
        [False, True]
        >>> is_connected(torch.zeros(1), 1).tolist()  # a single agent
        [True]
    """
    if n_agents == 1:
        return torch.ones_like(lambda2_value, dtype=torch.bool)
    return lambda2_value > CONNECTED_TOL


def graph_connected(adj: torch.Tensor) -> torch.Tensor:
    """Whether each graph ``adj`` (bool [..., N, N], symmetric) is connected: bool [...].

    Exactly the test ``lambda2 > CONNECTED_TOL`` (a connected graph on N <= 64 nodes has
    lambda2 >= 2(1 - cos(pi / N)) > 2e-3), by :func:`edges_connected`'s graph search.

    Examples:
        >>> import torch
        >>> path = torch.tensor([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=torch.bool)
        >>> graph_connected(torch.stack([path, torch.eye(3, dtype=torch.bool)])).tolist()
        [True, False]
    """
    n = adj.shape[-1]
    if n == 1:
        return torch.ones(adj.shape[:-2], dtype=torch.bool, device=adj.device)
    pairs = pair_indices(n, adj.device)
    edges = adj[..., pairs[0], pairs[1]]  # [..., P]
    flat = edges.reshape(-1, edges.shape[-1]).t()  # [P, B]
    return edges_connected(flat, pairs, n).view(adj.shape[:-2])


def edges_connected(edges: torch.Tensor, pairs: torch.Tensor, n_agents: int) -> torch.Tensor:
    """Whether each graph given by its edge indicators is connected: bool [B].

    ``edges`` is bool or uint8 0/1 [P, B] over the pairs ``pairs`` [2, P] (:func:`pair_indices`
    or :func:`shift_pairs`; a pair may repeat), batch last as the env lays out its agents. A
    breadth-first search from node 0 on bit-packed graphs: 64 graphs share each int64 word
    (:func:`pack_bits`), so a round is one AND over [N, N, B / 64] words and log2(N) ORs
    folding the reached nodes' neighbours together. Eager, the rounds run in place and stop
    when no graph's reached set grows; under ``torch.compile`` they are written functionally
    and all N - 2 run (the largest graph distance from node 0 is N - 1), so the search has
    no data-dependent exit and compiles into one graph.

    Examples:
        >>> import torch
        >>> pairs = pair_indices(3)  # (0, 1), (0, 2), (1, 2)
        >>> edges = torch.tensor([[True, False], [False, False], [True, True]])
        >>> edges_connected(edges, pairs, 3).tolist()  # a path 0-1-2; 1-2 alone
        [True, False]
    """
    b = edges.shape[-1]
    if n_agents == 1:
        return torch.ones(b, dtype=torch.bool, device=edges.device)
    words = pack_bits(edges)  # [P, W]
    rows = 1 << (n_agents - 1).bit_length()  # a power of two: each fold halves exactly
    adj = words.new_zeros(rows, rows, words.shape[-1])  # adj[i, k]: the graphs with edge i-k
    adj[pairs[0], pairs[1]] = words
    adj[pairs[1], pairs[0]] = words
    if torch.compiler.is_compiling():
        reached = _reached_fixed_rounds(adj, n_agents)
    else:
        reached = _reached_until_stable(adj, n_agents)
    return _every_row_set(reached[:n_agents], b)


def _reached_until_stable(adj: torch.Tensor, n_agents: int) -> torch.Tensor:
    """The nodes reached from node 0 [rows, W]: rounds in place until nothing grows."""
    rows = adj.shape[0]
    sets = adj.new_zeros(2, rows, adj.shape[-1])  # the reached nodes, and the next round's
    sets[0, 0] = -1  # node 0, in every graph (padded rows stay empty)
    spread = torch.empty_like(adj)
    # every view a round reads, made once: a round is then 3 + log2(rows) ops and no slicing
    halves = [rows >> (k + 1) for k in range(rows.bit_length() - 1)]
    folds = [(spread[:h], spread[h : 2 * h]) for h in halves]  # OR over i, halves in place
    first = spread[0]
    rounds = [(sets[c], sets[c].unsqueeze(1), sets[1 - c]) for c in (0, 1)]
    for step in range(n_agents - 1):
        reached, column, grown = rounds[step % 2]
        torch.bitwise_and(column, adj, out=spread)  # i reached, edge i-k
        for low, high in folds:
            torch.bitwise_or(low, high, out=low)
        torch.bitwise_or(reached, first, out=grown)
        if torch.equal(grown, reached):
            break
        reached = grown
    return reached


def _reached_fixed_rounds(adj: torch.Tensor, n_agents: int) -> torch.Tensor:
    """The nodes reached from node 0 [rows, W]: node 0 and its neighbours, then N - 2 rounds."""
    reached = adj[0].clone()
    reached[0] = -1
    for _ in range(n_agents - 2):
        reached = reached | _fold(reached.unsqueeze(1) & adj, torch.bitwise_or)
    return reached


def _fold(x: torch.Tensor, op) -> torch.Tensor:
    """``x[0] op x[1] op ...`` over the first dimension, in log2 rounds of halves."""
    while x.shape[0] > 1:
        half = x.shape[0] // 2
        rest = x[2 * half :]
        x = op(x[:half], x[half : 2 * half])
        if rest.shape[0]:
            x = torch.cat([x, rest])
    return x[0]


_LANE_SHIFTS = torch.arange(8)
_LANE_BITS = 0x0101010101010101  # bit 0 of each of a word's 8 bytes


def pack_bits(x: torch.Tensor) -> torch.Tensor:
    """Bool or uint8 0/1 [..., B] -> int64 [..., ceil(B / 64)]: graph ``b`` is one bit of word
    ``b // 64`` (graph 64 m + 8 j + i at bit 8 i + j of word m: the bytes are read as words
    and 8 of them interleaved, two cheap ops; bitwise graph logic ignores the order).

    Examples:
        >>> import torch
        >>> x = torch.tensor([True, False, True] + [False] * 60 + [True])
        >>> words = pack_bits(x)  # graph 63: bit 63, the sign bit
        >>> words.shape, bool(words < 0), torch.equal(unpack_bits(words, 64), x)
        (torch.Size([1]), True, True)
    """
    b = x.shape[-1]
    n_words = -(-b // 64)
    if n_words * 64 != b:
        x = torch.nn.functional.pad(x, (0, n_words * 64 - b))
    # graph 8k + i: bit 8i of word k; flat first, so that a row of one graph's edges (a [1, B]
    # view whose first stride is 1) reads as words too
    lanes = x.contiguous().view(torch.uint8).reshape(-1).view(torch.int64)
    shifts = _LANE_SHIFTS.to(x.device)
    return (lanes.view(*x.shape[:-1], n_words, 8) << shifts).sum(-1)  # distinct bits: OR


def _every_row_set(words: torch.Tensor, b: int) -> torch.Tensor:
    """Whether graph ``b``'s bit is set in every row of ``words`` [R, W]: bool [b] (the rows'
    bytes of :func:`unpack_bits`, their minimum over the rows)."""
    return _lanes(words)[..., :b].amin(0) != 0


def _lanes(words: torch.Tensor) -> torch.Tensor:
    """int64 [..., W] -> uint8 0/1 [..., 64 W], graph ``b`` at ``b`` (:func:`pack_bits`)."""
    lanes = (words.unsqueeze(-1) >> _LANE_SHIFTS.to(words.device)) & _LANE_BITS
    return lanes.view(torch.uint8).flatten(-2)


def unpack_bits(words: torch.Tensor, b: int) -> torch.Tensor:
    """The inverse of :func:`pack_bits`: int64 [..., W] -> bool [..., b].

    Examples:
        >>> import torch
        >>> unpack_bits(torch.tensor([1 + (1 << 8)]), 3).tolist()  # bits 0 and 8: graphs 0 and 1
        [True, True, False]
        >>> unpack_bits(pack_bits(torch.tensor([False, True, True])), 3).tolist()
        [False, True, True]
    """
    return _lanes(words)[..., :b] != 0  # not a bool view: compilable

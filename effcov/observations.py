"""Named observation features of an agent, and the critic's state.

An observation is the concatenation of the features listed in ``TaskParams.observation``
(a preset of :data:`OBSERVATION_PRESETS` or a list of names), each a pure function of the
physical state. :data:`FEATURES` is the registry: each feature's width, the typical magnitude
of its entries and its computation together, so a new feature is one entry. Relative
positions are ``other - own``; a PoI's deficit is ``max(E* - E, 0) / E*`` (1 for an untouched
PoI, 0 for a covered one). What "the team" and "the deficits" are depends on
``TaskParams.information``: under ``component`` agent i's team is its connected component of
the range graph and its deficits come from its own coverage map, merged over its links
(:mod:`effcov.information`); under ``memory`` (the default) its team is every agent at the
position it last heard of it, with the same map; under ``global``, the whole team and the true
coverage. The three agree to the bit wherever the team is connected.

| feature | per agent | size |
|---|---|---|
| ``own_position`` | x_i (the paper's observation) | 2 |
| ``agents_all`` | x_k - x_i for every other agent k, in index order | 2 (N-1) |
| ``agents_in_range`` | the same, zeroed beyond R, plus a 0/1 in-range flag | 3 (N-1) |
| ``pois_all`` | p_j - x_i and deficit_j for every PoI | 3 M |
| ``pois_nearest`` | the K nearest PoIs, under-covered ones first, nearest first | 3 K |
| ``pois_in_radius`` | every PoI, zeroed beyond ``perception_radius``, plus a flag | 4 M |
| ``team_centroid`` | c - x_i, c the centroid of the agents i knows (its team) | 2 |
| ``team_pois_nearest`` | the K PoIs nearest c, under-covered first; covered ones zeros | 3 K |
| ``team_pois_own_order`` | the PoIs of ``team_pois_nearest``, each agent's nearest first | 3 K |
| ``team_pois_nearer`` | per PoI of ``team_pois_nearest``: share of teammates nearer to it | K |
| ``team_pois_open`` | per PoI of ``team_pois_own_order``: 1 if more agents still help it | K |
| ``team_pois_outer`` | per PoI of ``team_pois_own_order``: its distance from ``u`` | K |
| ``team_connected`` | 1 if the team's range graph is connected (eq. 5), else 0 | 1 |
| ``team_rendezvous`` | v - x_i, v the team's centroid when it was last connected | 2 |
| ``agent_toward_goal`` | x_l - x_i, ``|x_l - x_i| / R``, root flag; l: link to the goal | 4 |
| ``agent_id`` | one-hot of the agent's index i | N |
| ``team_target`` | t_i - x_i, the agent's target in the ``team`` controller's plan | 2 |

The ``team_*`` features are team-relative: every agent sees the same K PoIs (those nearest the
team's centroid), so a shared target is one input away; that is the structure of the scripted
``team`` controller. With ``team_pois_radius`` > 0 they show the PoIs of those K that lie
farther than it from the team's goal (the first of them) as covered, after the others: a work
list around the goal, as the ``team`` controller keeps one. ``team_pois_nearer`` tells each
agent, for each of those PoIs, how many of the other N - 1 agents are nearer to it than itself
(ties go to the lower index), as a share of N - 1 (0 for a covered slot): a geometric fact of
the positions, no plan, from which agents that all see the same PoIs can tell which of them is
already being served. ``team_pois_open`` reads the same count against what each PoI of
``team_pois_own_order`` still takes: 1 where the PoI is under-covered and fewer teammates are
nearer to it than the agents it still needs, ``ceil((E*_j - E_j) / (M_p dt))`` (an agent on a
PoI adds at most ``M_p dt`` per step), else 0: whether one more agent there still helps.
``team_pois_outer`` gives each PoI of ``team_pois_own_order`` its distance from ``u``, the
centroid of every under-covered PoI of the field (0 for a covered slot): how far out it lies,
so that a team can clear the outlying PoIs while it is near them instead of coming back for them.

``agent_toward_goal`` points each agent at its link toward the team's goal (the under-covered
PoI nearest the centroid; the centroid once every PoI is covered): the nearest teammate nearer
that goal than itself (ties to the lower index), or zeros and a root flag of 1 for the agent
nearest the goal. Those links form a spanning tree whenever each is within R, so a team whose
every agent keeps its own link within R is connected, and a disconnected team always has an
agent whose link is longer than R: a geometric fact of the positions, no plan.

``team_rendezvous`` points each agent at the team's centroid at the last step its range graph
was connected (eq. 5), and at the start centroid before the team first connects: a point every
agent knows alike, since at that step every agent heard every position over its links (and at
the start every agent knows every start position), so a team that split has one place to meet
where the last-heard positions of ``team_centroid`` differ from agent to agent.

``team_target`` hands each agent its role in the plan of the model-based ``team`` controller
(:func:`effcov.planning.team_targets`, spread 1.5 R): the under-covered PoI it is
matched to near the team's goal, or the goal itself; zeros once every PoI is covered. It is
the plan only, without the controller's connectivity layer: keeping the team connected is
left to the learner. The matching takes N rounds of batched tensor ops (a loop over agents,
never over environments).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import torch

from effcov import geometry
from effcov.planning import DEFAULT_SPREAD, agents_needed, team_targets

TaskParams = Any
"""An :class:`effcov.params.TaskParams` (its fields are read here; that module imports this one)."""


class _Scene:
    """One batch of physical state seen from every agent; shared pieces computed once.

    Agents [B, N, 2] and PoIs [B, M, 2]; what each agent i knows of its team: ``members``
    [B, N, N] (the agents it counts), where it believes each is ``known_pos`` [B, N, N, 2]
    and its deficits ``max(E* - E, 0) / E*``
    and remaining coverage ``max(E* - E, 0)`` [B, N, M]. Under ``information="global"`` every
    agent holds every agent and the true coverage; under ``"component"``, its connected
    component and its own coverage map; under ``"memory"``, every agent at its last-heard
    position and its own coverage map. Team quantities are per agent, [B, N, ...], computed
    the same way under every information, so that they agree to the bit where the knowledge
    agrees.
    ``rendezvous`` [B, 2] (or None) is the team's point of the ``team_rendezvous`` feature.
    ``shared`` [B] (or None: none known) marks the envs where every agent holds the same view
    (members, their positions, the deficits): there the team's PoIs are found once, from agent
    0's view, and are the same for every agent to the bit.
    """

    def __init__(
        self,
        params,
        agent_pos,
        poi_pos,
        deficit,
        remaining,
        members,
        known_pos,
        rendezvous,
        shared=None,
    ):
        self.params, self.agent_pos, self.poi_pos = params, agent_pos, poi_pos
        self.deficit, self.remaining, self.members = deficit, remaining, members
        self.known_pos, self.rendezvous, self.shared = known_pos, rendezvous, shared
        self.b, self.n, _ = agent_pos.shape

    @staticmethod
    def own(x: torch.Tensor) -> torch.Tensor:
        """Agent i's entry of agent i's view: [B, N, N, ...] -> [B, N, ...]."""
        return x.diagonal(dim1=1, dim2=2).movedim(-1, 1)

    @cached_property
    def agent_rel(self) -> torch.Tensor:
        """x_k - x_i of the other agents, in index order [B, N, N-1, 2]."""
        others = self.agent_pos[:, _others(self.n, self.agent_pos.device)]
        return others - self.agent_pos.unsqueeze(2)

    @cached_property
    def poi_rel(self) -> torch.Tensor:
        """p_j - x_i [B, N, M, 2]."""
        return self.poi_pos.unsqueeze(1) - self.agent_pos.unsqueeze(2)

    @cached_property
    def poi_d2(self) -> torch.Tensor:
        """||p_j - x_i||^2 [B, N, M], coordinate by coordinate (the values of ``poi_rel``'s
        squared norms, without reducing over its pairs)."""
        return geometry.pairwise_sq_distances(self.agent_pos, self.poi_pos)

    @cached_property
    def poi_def(self) -> torch.Tensor:
        """deficit_j as agent i knows it [B, N, M, 1]."""
        return self.deficit.unsqueeze(-1)

    @cached_property
    def centroid(self) -> torch.Tensor:
        """The centroid of the agents each agent knows [B, N, 2]."""
        return geometry.masked_centroid(self.known_pos, self.members)

    @cached_property
    def team_pois(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The K PoIs nearest each agent's team centroid, under-covered first: positions
        [B, N, K, 2], deficits [B, N, K] and remaining coverage [B, N, K]; with
        ``team_pois_radius`` > 0 those farther than it from the first (the team's goal) get
        deficit and remaining 0 and move after the others, shown as covered. Searched once per
        env where the agents share their view (``shared``) and per agent elsewhere, or per
        agent in every env when most are split."""
        p, centroid, pois = self.params, self.centroid, self.poi_pos
        deficit, remaining = self.deficit, self.remaining
        split = None if self.shared is None else (~self.shared).nonzero().squeeze(-1)
        if split is None or 2 * split.numel() > self.b:  # mostly split: every agent's own
            return _team_pois(p, _team_order(p, centroid, pois, deficit), pois, deficit, remaining)
        first = _team_order(p, centroid[:, :1], pois, deficit[:, :1])  # agent 0's view [B, 1, K]
        if split.numel() == 0:  # every team connected: agent 0's view is every agent's
            once = _team_pois(p, first, pois, deficit[:, :1], remaining[:, :1])
            return tuple(x.expand(-1, self.n, *x.shape[2:]) for x in once)
        # agent 0's search for every agent, the other agents' own in the split envs
        order = first.expand(-1, self.n, -1).clone()
        order[split, 1:] = _team_order(p, centroid[split, 1:], pois[split], deficit[split, 1:])
        return _team_pois(p, order, pois, deficit, remaining)

    @cached_property
    def team_own_order(self) -> torch.Tensor:
        """Each agent's order of its team's PoIs, its nearest under-covered one first [B, N, K]."""
        chosen, deficit, _ = self.team_pois
        d2 = (chosen - self.agent_pos.unsqueeze(2)).square().sum(-1)  # [B, N, K]
        covered = deficit <= 0
        return _under_covered_nearest(d2, covered, self.params.n_nearest_pois)

    @cached_property
    def team_pois_nearer_count(self) -> torch.Tensor:
        """How many of its teammates are nearer than agent i to each of its team's PoIs (ties
        go to the lower index; only the agents it knows count)
        [B, N, K]."""
        chosen = self.team_pois[0]
        # agent l's distance to agent i's PoIs [B, N(i), N(l), K]
        d2 = (chosen.unsqueeze(2) - self.known_pos.unsqueeze(3)).square().sum(-1)
        mine = self.own(d2).unsqueeze(2)  # agent i's own [B, N, 1, K]
        lower = torch.ones(self.n, self.n, dtype=torch.bool, device=d2.device).tril(-1)  # l < i
        nearer = (d2 < mine) | ((d2 == mine) & lower[:, :, None])  # [B, N, N, K]
        return (nearer & self.members.unsqueeze(-1)).sum(2)

    def flat(self, x: torch.Tensor) -> torch.Tensor:
        return x.reshape(self.b, self.n, -1)


@dataclass(frozen=True)
class Feature:
    """One observation feature: its width, its entries' typical magnitudes, its computation.

    ``scale(params, w, o)`` lists the magnitudes with ``w`` the workspace size (absolute
    positions) and ``o`` the offset scale (relative positions); deficits and flags are 1.

    Examples:
        >>> from effcov.params import make_params
        >>> feature = FEATURES["agents_in_range"]  # (dx, dy, flag) per other agent
        >>> feature.size(make_params(n_agents=3)), feature.scale(make_params(n_agents=2), 10.0, 1.0)
        (6, [1.0, 1.0, 1.0])
    """

    size: Callable[[TaskParams], int]
    scale: Callable[[TaskParams, float, float], list[float]]
    compute: Callable[[_Scene], torch.Tensor]


def _team_order(params, centroid, poi_pos, deficit):
    """Indices [B, R, K] of the K PoIs nearest each of R views' centroids [B, R, 2], under-covered
    first (PoIs [B, M, 2], each view's deficits [B, R, M])."""
    d2 = geometry.pairwise_sq_distances(centroid, poi_pos)
    return _under_covered_nearest(d2, deficit <= 0, params.n_nearest_pois)


def _team_pois(params, order, poi_pos, deficit, remaining):
    """:attr:`_Scene.team_pois` of the PoIs ``order`` [B, R, K] of R views (PoIs [B, M, 2],
    each view's deficits and remaining coverage [B, R, M])."""
    rows = order.shape[1]
    chosen = poi_pos.unsqueeze(1).expand(-1, rows, -1, -1)
    chosen = chosen.gather(2, order.unsqueeze(-1).expand(-1, -1, -1, 2))
    deficit, remaining = deficit.gather(2, order), remaining.gather(2, order)
    radius = params.team_pois_radius
    if radius > 0:
        far = (chosen - chosen[:, :, :1]).square().sum(-1) > radius**2  # [B, R, K]
        deficit, remaining = deficit.masked_fill(far, 0.0), remaining.masked_fill(far, 0.0)
        rank = (deficit <= 0).to(torch.uint8).argsort(dim=-1, stable=True)
        chosen = chosen.gather(2, rank.unsqueeze(-1).expand(-1, -1, -1, 2))
        deficit, remaining = deficit.gather(2, rank), remaining.gather(2, rank)
    return chosen, deficit, remaining


def _others(n: int, device: torch.device) -> torch.Tensor:
    """Index [N, N-1] of the other agents of each agent, in index order."""
    idx = torch.arange(n, device=device)
    return idx.expand(n, n)[~torch.eye(n, dtype=torch.bool, device=device)].view(n, n - 1)


def _under_covered_nearest(
    dist: torch.Tensor, covered: torch.Tensor, k: int, way: str | None = None
) -> torch.Tensor:
    """Indices [..., k] of the PoIs by distance ``dist`` [..., M] (float32, >= 0), nearest first,
    with every covered PoI (``covered`` [..., M]) after every under-covered one and ties in
    index order: the k least of one integer key per PoI, ``covered`` above the distance's
    float32 bits (ordered as the values are, for values >= 0) above the index, so every key
    differs and the pick is exactly what a stable sort would give.

    Three ways (``way``; None: by size, as below), each exact: up to :data:`ROUNDS_MAX` picks,
    k rounds that each take every row's least key and mask it, by ``"argmin"`` of int64 keys
    on fewer than :data:`FLOAT64_ROWS_MIN` rows, by ``"float64"`` minimums on more (the keys
    held as float64, exact below 2^53, with the PoIs outermost in memory: M - 1 vectorised
    element-wise minimums where PyTorch's CPU ``argmin`` over a last dimension of 20 is not;
    the index is the key's low bits); more picks by one ``"topk"``. Timings: ``python
    bench/nearest_pois.py`` (docs/results.md, "Env throughput").

    Examples:
        >>> dist = torch.tensor([[3.0, 1.0, 2.0, 1.0]])
        >>> _under_covered_nearest(dist, torch.tensor([[False, True, False, False]]), 3)
        tensor([[3, 2, 0]])
    """
    m = dist.shape[-1]
    k = min(k, m)
    index_bits = max(m - 1, 1).bit_length()
    bits = dist.float().view(torch.int32)
    if way is None:
        way = "topk" if k > ROUNDS_MAX else "argmin"
        if way == "argmin" and dist.numel() >= FLOAT64_ROWS_MIN * m and index_bits <= 21:
            way = "float64"  # 1 + 31 + 21 bits: the float64 keys' exact range
    elif way not in NEAREST_WAYS:
        raise ValueError(f"way={way!r}: one of {NEAREST_WAYS} or None (by size).")
    if way == "float64":
        return _least_keys_float64(bits, covered, k, index_bits)
    key = (covered.long() << 62) | (bits.long() << 31) | torch.arange(m, device=dist.device)
    if way == "topk":
        return key.topk(k, dim=-1, largest=False, sorted=True).indices
    picked = key.new_empty((*key.shape[:-1], k))
    for rank in range(k):  # k rounds, each over every env, agent and PoI at once
        nearest = key.argmin(-1, keepdim=True)
        picked[..., rank : rank + 1] = nearest
        key.scatter_(-1, nearest, torch.iinfo(torch.int64).max)
    return picked


NEAREST_WAYS = ("argmin", "float64", "topk")
"""The ways :func:`_under_covered_nearest` can pick (each gives the same indices)."""


def _least_keys_float64(
    bits: torch.Tensor, covered: torch.Tensor, k: int, index_bits: int
) -> torch.Tensor:
    """:func:`_under_covered_nearest`'s k rounds on float64 keys from the distances' int32
    bits [..., M] (contiguous indices [..., k])."""
    m, dims = bits.shape[-1], bits.dim()
    # the other dimensions in their memory order (outermost first), the PoIs' in front of them
    # in the key's memory: a minimum over the PoIs is then element-wise over contiguous rows
    order = sorted(range(dims - 1), key=lambda d: -bits.stride(d))
    bits, covered = bits.permute(*order, -1), covered.permute(*order, -1)
    key = bits.new_empty((m, *bits.shape[:-1]), dtype=torch.float64).movedim(0, -1).copy_(bits)
    index = torch.arange(m, dtype=torch.float64, device=bits.device)
    key.mul_(2.0**index_bits).add_(index).add_(covered, alpha=2.0 ** (31 + index_bits))
    picked = torch.empty((k, *bits.shape[:-1]), dtype=torch.long, device=bits.device)
    for rank in range(k):  # k rounds, each over every env, agent and PoI at once
        torch.bitwise_and(key.amin(-1).long(), (1 << index_bits) - 1, out=picked[rank])
        if rank + 1 < k:
            key.scatter_(-1, picked[rank].unsqueeze(-1), math.inf)
    back = sorted(range(dims), key=[*order, dims - 1].__getitem__)  # the callers' order
    return picked.movedim(0, -1).permute(*back).contiguous()


ROUNDS_MAX = 8
"""Up to this many nearest PoIs :func:`_under_covered_nearest` picks by rounds of minimums."""

FLOAT64_ROWS_MIN = 1024
"""From this many rows (envs x views) :func:`_under_covered_nearest`'s rounds run on float64
keys: below it their extra operations cost more than they save."""


def _agents_in_range(s: _Scene) -> torch.Tensor:
    near = (s.agent_rel.square().sum(-1, keepdim=True) <= s.params.comm_range**2).to(
        s.agent_pos.dtype
    )
    return s.flat(torch.cat([s.agent_rel * near, near], -1))


def _pois_in_radius(s: _Scene) -> torch.Tensor:
    seen = (s.poi_d2.unsqueeze(-1) <= s.params.perception_radius**2).to(s.agent_pos.dtype)
    return s.flat(torch.cat([s.poi_rel * seen, s.poi_def * seen, seen], -1))


def _pois_nearest(s: _Scene) -> torch.Tensor:
    order = _under_covered_nearest(s.poi_d2, s.deficit <= 0, s.params.n_nearest_pois)
    out = s.agent_pos.new_empty((*order.shape, 3))  # (p_j - x_i, deficit_j) [B, N, K, 3]
    for c in range(2):  # coordinate by coordinate: no slow paths over a last dimension of 2
        chosen = s.poi_pos[..., c].unsqueeze(1).expand(-1, s.n, -1).gather(2, order)
        torch.sub(chosen, s.agent_pos[..., c : c + 1], out=out[..., c])
    torch.gather(s.deficit, 2, order, out=out[..., 2])
    return s.flat(out)


def _team_pois_nearest(s: _Scene) -> torch.Tensor:
    chosen, deficit, _ = s.team_pois
    dfc = deficit.unsqueeze(-1)  # [B, N, K, 1]
    # a covered PoI's slot is all zeros: nothing left to do there
    rel = (chosen - s.agent_pos.unsqueeze(2)) * (dfc > 0)  # [B, N, K, 2]
    return s.flat(torch.cat([rel, dfc], -1))


def _team_pois_own_order(s: _Scene) -> torch.Tensor:
    chosen, deficit, _ = s.team_pois
    rel = chosen - s.agent_pos.unsqueeze(2)  # [B, N, K, 2]
    order = s.team_own_order
    dfc = deficit.gather(2, order).unsqueeze(-1)
    rel = rel.gather(2, order.unsqueeze(-1).expand(-1, -1, -1, 2)) * (dfc > 0)
    return s.flat(torch.cat([rel, dfc], -1))


def _team_pois_nearer(s: _Scene) -> torch.Tensor:
    deficit = s.team_pois[1]
    share = s.team_pois_nearer_count.to(deficit.dtype) / max(s.n - 1, 1)
    return share * (deficit > 0)


def _team_pois_open(s: _Scene) -> torch.Tensor:
    _, deficit, remaining = s.team_pois
    needed = agents_needed(remaining, s.params.peak_sensing * s.params.dt)  # [B, N, K]
    open_ = (deficit > 0) & (s.team_pois_nearer_count < needed)  # [B, N, K]
    return open_.gather(2, s.team_own_order).to(deficit.dtype)


def _team_pois_outer(s: _Scene) -> torch.Tensor:
    chosen, deficit, _ = s.team_pois
    u = geometry.masked_centroid(s.poi_pos.unsqueeze(1), s.deficit > 0)  # [B, N, 2]
    outer = (chosen - u.unsqueeze(2)).norm(dim=-1) * (deficit > 0)  # [B, N, K]
    return outer.gather(2, s.team_own_order)


def _team_target(s: _Scene) -> torch.Tensor:
    p = s.params
    target = team_targets(
        s.agent_pos,
        s.poi_pos,
        s.remaining[:, 0],  # information="global" only: the true coverage
        radius=DEFAULT_SPREAD * p.comm_range,
        per_agent_coverage=p.peak_sensing * p.dt,
    )
    return target - s.agent_pos


def _team_connected(s: _Scene) -> torch.Tensor:
    # the same under every information: agent i's component holds all N agents iff the team's
    # range graph is connected
    adj = geometry.adjacency(s.agent_pos, s.params.comm_range)  # [B, N, N]
    flag = geometry.graph_connected(adj).to(s.agent_pos.dtype)  # [B]
    return flag[:, None, None].expand(s.b, s.n, 1)


def _agent_toward_goal(s: _Scene) -> torch.Tensor:
    chosen, deficit, _ = s.team_pois
    goal = torch.where(deficit[:, :, :1] > 0, chosen[:, :, 0], s.centroid)  # [B, N, 2]
    # agent l's distance to agent i's goal [B, N(i), N(l)]
    to_goal = (s.known_pos - goal.unsqueeze(2)).square().sum(-1)
    mine = to_goal.diagonal(dim1=1, dim2=2).unsqueeze(2)  # agent i's own [B, N, 1]
    lower = torch.ones(s.n, s.n, dtype=torch.bool, device=to_goal.device).tril(-1)  # l < i
    nearer = (to_goal < mine) | ((to_goal == mine) & lower)  # l nearer i's goal than i
    nearer = nearer & s.members  # [B, N, N]: among the agents i knows
    d2 = (s.known_pos - s.agent_pos.unsqueeze(2)).square().sum(-1)  # [B, N(i), N(l)]
    parent = d2.masked_fill(~nearer, float("inf")).argmin(-1)  # [B, N]
    root = ~nearer.any(-1, keepdim=True)  # [B, N, 1]: no teammate nearer the goal
    offset = s.known_pos.gather(2, parent[:, :, None, None].expand(-1, -1, 1, 2)).squeeze(2)
    offset = offset - s.agent_pos
    offset = offset.masked_fill(root, 0.0)
    distance = offset.norm(dim=-1, keepdim=True) / s.params.comm_range
    return torch.cat([offset, distance, root.to(offset.dtype)], -1)


def _agent_id(s: _Scene) -> torch.Tensor:
    eye = torch.eye(s.n, dtype=s.agent_pos.dtype, device=s.agent_pos.device)
    return eye.expand(s.b, s.n, s.n)


FEATURES: dict[str, Feature] = {
    "own_position": Feature(
        size=lambda p: 2,
        scale=lambda p, w, o: [w, w],
        compute=lambda s: s.agent_pos,
    ),
    "agents_all": Feature(
        size=lambda p: 2 * (p.n_agents - 1),
        scale=lambda p, w, o: [o, o] * (p.n_agents - 1),
        compute=lambda s: s.flat(s.agent_rel),
    ),
    "agents_in_range": Feature(
        size=lambda p: 3 * (p.n_agents - 1),
        scale=lambda p, w, o: [o, o, 1.0] * (p.n_agents - 1),
        compute=_agents_in_range,
    ),
    "pois_all": Feature(
        size=lambda p: 3 * p.n_pois,
        scale=lambda p, w, o: [o, o, 1.0] * p.n_pois,
        compute=lambda s: s.flat(torch.cat([s.poi_rel, s.poi_def], -1)),
    ),
    "pois_nearest": Feature(
        size=lambda p: 3 * p.n_nearest_pois,
        scale=lambda p, w, o: [o, o, 1.0] * p.n_nearest_pois,
        compute=_pois_nearest,
    ),
    "pois_in_radius": Feature(
        size=lambda p: 4 * p.n_pois,
        scale=lambda p, w, o: [o, o, 1.0, 1.0] * p.n_pois,
        compute=_pois_in_radius,
    ),
    "team_centroid": Feature(
        size=lambda p: 2,
        scale=lambda p, w, o: [o, o],
        compute=lambda s: s.centroid - s.agent_pos,
    ),
    "team_pois_nearest": Feature(
        size=lambda p: 3 * p.n_nearest_pois,
        scale=lambda p, w, o: [o, o, 1.0] * p.n_nearest_pois,
        compute=_team_pois_nearest,
    ),
    "team_pois_own_order": Feature(
        size=lambda p: 3 * p.n_nearest_pois,
        scale=lambda p, w, o: [o, o, 1.0] * p.n_nearest_pois,
        compute=_team_pois_own_order,
    ),
    "team_pois_nearer": Feature(
        size=lambda p: p.n_nearest_pois,
        scale=lambda p, w, o: [1.0] * p.n_nearest_pois,
        compute=_team_pois_nearer,
    ),
    "team_pois_open": Feature(
        size=lambda p: p.n_nearest_pois,
        scale=lambda p, w, o: [1.0] * p.n_nearest_pois,
        compute=_team_pois_open,
    ),
    "team_pois_outer": Feature(
        size=lambda p: p.n_nearest_pois,
        scale=lambda p, w, o: [o] * p.n_nearest_pois,
        compute=_team_pois_outer,
    ),
    "team_connected": Feature(
        size=lambda p: 1,
        scale=lambda p, w, o: [1.0],
        compute=_team_connected,
    ),
    "team_rendezvous": Feature(
        size=lambda p: 2,
        scale=lambda p, w, o: [o, o],
        compute=lambda s: s.rendezvous.unsqueeze(1) - s.agent_pos,
    ),
    "agent_toward_goal": Feature(
        size=lambda p: 4,
        scale=lambda p, w, o: [o, o, 1.0, 1.0],
        compute=_agent_toward_goal,
    ),
    "agent_id": Feature(
        size=lambda p: p.n_agents,
        scale=lambda p, w, o: [1.0] * p.n_agents,
        compute=_agent_id,
    ),
    "team_target": Feature(
        size=lambda p: 2,
        scale=lambda p, w, o: [o, o],
        compute=_team_target,
    ),
}
"""The observation features by name (module docstring's table)."""

NEAREST_FEATURES = (
    "pois_nearest",
    "team_pois_nearest",
    "team_pois_own_order",
    "team_pois_nearer",
    "team_pois_open",
    "team_pois_outer",
)
"""The features that show ``n_nearest_pois`` PoIs (so need ``n_nearest_pois <= n_pois``)."""

INFORMATIONS = ("component", "memory", "global")
"""What the team features are computed over: ``component``, agent i's connected component of
the range graph and its own coverage map (what reached it over its links); ``memory``, the
whole team at the positions last heard over links, and the same coverage map; ``global``, the
whole team and the true coverage."""

MAP_FREE_FEATURES = (
    "own_position",
    "agents_all",
    "agents_in_range",
    "agent_id",
    "team_connected",
    "team_rendezvous",
)
"""The features that read no coverage map (so, under ``component``, no knowledge to keep)."""

TEAM_POSITION_FEATURES = (
    "team_centroid",
    "team_pois_nearest",
    "team_pois_own_order",
    "team_pois_nearer",
    "team_pois_open",
    "team_pois_outer",
    "agent_toward_goal",
)
"""The features that read the team's positions (so, under ``memory``, the last-heard ones)."""

GLOBAL_FEATURES = ("agents_all", "team_target")
"""The features that need ``information="global"``: every teammate's position however far
(``agents_all``) and the ``team`` controller's plan of the whole team (``team_target``)."""

OBSERVATION_PRESETS = {
    "position": ("own_position",),
    "local": ("own_position", "agents_in_range", "pois_nearest"),
    "sensing": ("own_position", "pois_nearest"),
    "team_sensing": ("own_position", "team_centroid", "team_pois_nearest", "pois_nearest"),
    "full": ("own_position", "agents_all", "pois_all"),
    "team": ("own_position", "agents_in_range", "team_centroid", "team_pois_nearest"),
    "team_local": (
        "own_position",
        "agents_in_range",
        "team_centroid",
        "team_pois_nearest",
        "pois_nearest",
    ),
    "entities": (
        "own_position",
        "team_centroid",
        "team_pois_nearest",
        "pois_nearest",
        "agents_in_range",
        "pois_all",
    ),
    "team_plan": (
        "own_position",
        "agents_in_range",
        "team_centroid",
        "team_pois_nearest",
        "team_target",
    ),
}
"""Named observations: ``env.observation=team`` is the list of features it names."""


def feature_size(name: str, params: TaskParams) -> int:
    """Width of feature ``name`` for the task ``params``.

    Examples:
        >>> from effcov.params import make_params
        >>> feature_size("agents_in_range", make_params(n_agents=3))  # 3 per other agent
        6
    """
    return FEATURES[name].size(params)


def feature_start(name: str, params: TaskParams) -> int:
    """The first column of feature ``name`` in the observation of the task ``params``.

    Examples:
        >>> from effcov.params import make_params
        >>> params = make_params(observation="local", n_agents=3, n_nearest_pois=2)
        >>> feature_start("pois_nearest", params)  # after own_position (2), agents_in_range (6)
        8
    """
    features = params.observation_features
    return sum(feature_size(f, params) for f in features[: features.index(name)])


def observation_size(params: TaskParams) -> int:
    """Width of an agent's observation.

    Examples:
        >>> from effcov.params import make_params
        >>> observation_size(make_params(observation="local", n_agents=3, n_nearest_pois=2))
        14
    """
    return sum(feature_size(f, params) for f in params.observation_features)


def state_size(params: TaskParams) -> int:
    """Width of the critic's state: 2N positions, M coverage levels, optionally 2M PoI positions.

    Examples:
        >>> from effcov.params import make_params
        >>> with_pois = make_params(n_agents=2, n_pois=3, state="positions_coverage_pois")
        >>> state_size(make_params(n_agents=2, n_pois=3)), state_size(with_pois)
        (7, 13)
    """
    size = 2 * params.n_agents + params.n_pois
    if params.state == "positions_coverage_pois":
        size += 2 * params.n_pois
    return size


def observe(
    params: TaskParams,
    agent_pos: torch.Tensor,
    poi_pos: torch.Tensor,
    deficit: torch.Tensor,
    remaining: torch.Tensor,
    members: torch.Tensor | None = None,
    known_pos: torch.Tensor | None = None,
    rendezvous: torch.Tensor | None = None,
    shared: torch.Tensor | None = None,
) -> torch.Tensor:
    """Observations [B, N, obs] from agent positions [B, N, 2], PoIs [B, M, 2], deficits
    ``max(E* - E, 0) / E*`` and the remaining coverage ``max(E* - E, 0)`` (the ``team`` plan's
    PoI capacities, computed as the controller does).

    Under ``information="global"`` the deficits and the remaining coverage are the true ones
    [B, M] and ``members`` is None. Under ``"component"`` they are each agent's own belief
    [B, N, M] and ``members`` [B, N, N] marks the agents of each agent's connected component.
    Under ``"memory"`` ``members`` is every agent and ``known_pos`` [B, N, N, 2] where each
    agent last heard each agent was (None: where they are). ``rendezvous`` [B, 2] is the
    point of the ``team_rendezvous`` feature (required by it). ``shared`` [B] marks the envs
    whose agents all hold the same view (under ``component`` and ``memory``: a connected team;
    under ``global``: every env), where the team's PoIs are found once; the values are the same.

    Examples:
        >>> from effcov.params import make_params
        >>> params = make_params(n_agents=2, n_pois=1, observation=["team_centroid"])
        >>> pos, poi = torch.tensor([[[0.0, 0.0], [4.0, 0.0]]]), torch.zeros(1, 1, 2)
        >>> one = torch.ones(1, 1)
        >>> observe(params, pos, poi, one, one)  # the team's centroid (2, 0)
        tensor([[[ 2.,  0.],
                 [-2.,  0.]]])
        >>> apart = torch.eye(2, dtype=torch.bool).unsqueeze(0)  # two components of one
        >>> observe(params, pos, poi, one.expand(1, 2, 1), one.expand(1, 2, 1), apart)
        tensor([[[0., 0.],
                 [0., 0.]]])
    """
    features = params.observation_features
    if features == ("own_position",):
        return agent_pos
    if members is None:  # global: every agent knows the whole team and the true coverage
        b, n = agent_pos.shape[:2]
        # materialised: a reduction over a broadcast view may add in another order
        deficit = deficit.unsqueeze(1).expand(b, n, -1).contiguous()
        remaining = remaining.unsqueeze(1).expand(b, n, -1).contiguous()
        members = torch.ones(b, n, n, dtype=torch.bool, device=agent_pos.device)
        shared = torch.ones(b, dtype=torch.bool, device=agent_pos.device)
    if known_pos is None:
        known_pos = agent_pos.unsqueeze(1).expand(-1, agent_pos.shape[1], -1, -1)
    if rendezvous is None and params.keeps_rendezvous:
        raise ValueError("the team_rendezvous feature needs the rendezvous point [B, 2].")
    scene = _Scene(
        params, agent_pos, poi_pos, deficit, remaining, members, known_pos, rendezvous, shared
    )
    return torch.cat([FEATURES[name].compute(scene) for name in features], -1)


def observation_scale(params: TaskParams, offset_scale: float | None = None) -> torch.Tensor:
    """Typical magnitude of each observation entry [obs]: positions by the workspace size W,
    offsets (relative positions) by ``offset_scale`` (default W), deficits and flags by 1.

    Dividing by it puts positions near [0, 1]; with ``offset_scale`` W, offsets near [-1, 1],
    and with a smaller one (d_max, say) a PoI one step away is an input of order 1, so a
    network resolves the last step onto it without large first-layer weights.

    Examples:
        >>> from effcov.params import make_params
        >>> observation_scale(make_params(observation="local", n_agents=2, n_nearest_pois=1))
        tensor([10., 10., 10., 10.,  1., 10., 10.,  1.])
        >>> observation_scale(make_params(observation="local", n_agents=2, n_nearest_pois=1), 1.0)
        tensor([10., 10.,  1.,  1.,  1.,  1.,  1.,  1.])
    """
    w = params.workspace_size
    o = w if offset_scale is None else float(offset_scale)
    if not 0 < o < math.inf:
        raise ValueError(f"offset_scale={offset_scale!r} must be a finite number > 0 (or None: W).")
    return torch.tensor(
        [v for f in params.observation_features for v in FEATURES[f].scale(params, w, o)]
    )


def state_scale(params: TaskParams) -> torch.Tensor:
    """Typical magnitude of each critic-state entry [S]: positions by the workspace size,
    E_j by E*_j.

    Examples:
        >>> from effcov.params import make_params
        >>> state_scale(make_params(n_agents=1, n_pois=2, desired_coverage=[2.0, 3.0])).tolist()
        [10.0, 10.0, 2.0, 3.0]
    """
    w = params.workspace_size
    parts = [w] * (2 * params.n_agents) + params.desired_coverage_list
    if params.state == "positions_coverage_pois":
        parts += [w] * (2 * params.n_pois)
    return torch.tensor(parts)

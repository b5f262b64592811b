"""A connectivity-maintenance layer for any policy: a spanning-tree leash with a safety check.

The layer takes the moves some policy wants (a learned actor's action, a model-based
controller's, noise added or not) and changes them as little as it can so that the range
graph stays connected. It works on one step, in three parts:

1. **Spanning tree.** Prim's algorithm on the current positions, from a root agent, gives a
   Euclidean minimum spanning tree (``parent[k]`` and an order with parents first). When the
   graph G(t) is connected every tree edge is at most R long (the MST minimises the longest
   edge), so the tree is a spanning tree of G(t).
2. **Leash.** The root makes its desired move. Then, parents first, each agent k goes to the
   point of ``D(x_k, s) cap D(x'_parent, R (1 - margin))`` nearest its desired position
   ``x_k + u_k`` (``s`` the longest step, ``D(c, rho)`` the closed disk;
   :func:`project_onto_two_disks`). The intersection is never empty when the edge was at
   most ``R (1 - margin)`` long: ``x_k + (x'_parent - x_parent)`` (copy the parent's move) lies in
   both. (For a longer edge, left by a start or by rounding, an empty intersection sends the
   agent to the point of its step disk nearest its parent, which never lengthens the edge.)
   So every tree edge stays within R and G(t+1), which contains the tree, is connected.
   A follower is dragged along rather than stopped, so a team whose members pull apart
   keeps travelling with its root instead of stalling, and a follower reaches its own goal
   whenever that goal lies within reach of the leash.
3. **Safety check.** The repaired moves are turned into actions and back
   (:mod:`~effcov.actions`), the next positions predicted exactly as the env
   computes them, and their graph tested with a slightly shorter range ``R (1 - 1e-5)``.
   Where that test fails although G(t) is connected (float rounding at an edge of length
   ~R, say), the env's agents hover instead: a zero move keeps the positions, and so the
   connected graph, bit for bit. Hence, from a connected start, connectivity is never lost.

The root is, by default, the agent whose desired move is shortest: an agent hovering on a
PoI it is covering, or about to reach its goal, is never dragged away, and the others serve
their own goals within their leash. (Rooting at the longest desired move instead lets a
far-off goal drag agents off half-covered PoIs: with distinct greedy targets, from connected
starts on the paper preset, full coverage then takes ~87 steps instead of ~52.)
When G(t) is disconnected (e.g. a uniform start), the layer regathers: every agent heads for
the centre of the team's bounding box at full speed (a saturated contraction towards one
point never lengthens a distance, so no edge breaks meanwhile) until the graph is connected;
then the policy's moves apply again.

Related connectivity-maintenance methods: the spanning-tree (tree-edge preserving)
constraints of Zavlanos & Pappas, "Distributed connectivity control of mobile networks",
IEEE T-RO 2008, and the one-step predictive filters of safety layers (Dalal et al., "Safe
exploration in continuous action spaces", 2018); the smooth alternative, gradient ascent on
a C^1 lambda2 (Zavlanos & Pappas, "Potential fields for maintaining connectivity of mobile
networks", IEEE T-RO 2007), guarantees connectivity only in continuous time.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.envs import Transform

from effcov import geometry
from effcov.actions import (
    action_to_displacement,
    clamp_norm,
    displacement_to_action,
    max_step,
)
from effcov.controllers.base import as_params
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY
from effcov.params import TaskParams

ROOTS = ("nearest", "farthest", "first")
CHECK_TOLERANCE = 1e-5
"""The safety check tests the predicted graph with range ``R (1 - CHECK_TOLERANCE)``."""


def project_onto_disk(
    points: torch.Tensor, centres: torch.Tensor, radius: float | torch.Tensor
) -> torch.Tensor:
    """The nearest point of the closed disk ``D(centre, radius)`` to each point, ``[..., 2]``.

    Examples:
        >>> import torch
        >>> project_onto_disk(torch.tensor([3.0, 0.0]), torch.zeros(2), 1.0)
        tensor([1., 0.])
    """
    return centres + clamp_norm(points - centres, radius)


def project_onto_two_disks(
    points: torch.Tensor,
    a: torch.Tensor,
    radius_a: float | torch.Tensor,
    b: torch.Tensor,
    radius_b: float | torch.Tensor,
) -> torch.Tensor:
    """Euclidean projection onto ``D(a, radius_a) cap D(b, radius_b)``, batched: ``[..., 2]``.

    Exact: the projection is the point itself, its projection onto one disk when that lies in
    the other, or the nearer corner of the lens (the circles' intersections). Where the lens
    is empty, the point of ``D(a, radius_a)`` nearest ``b`` (the first disk wins).

    Args:
        points (torch.Tensor): ``[..., 2]``.
        a (torch.Tensor): centres of the first disks ``[..., 2]``.
        radius_a (float or torch.Tensor): their radii (``[...]`` if a tensor).
        b (torch.Tensor): centres of the second disks ``[..., 2]``.
        radius_b (float or torch.Tensor): their radii.

    Returns:
        the projected points.

    Examples:
        >>> import torch
        >>> q = torch.tensor([0.0, 3.0])
        >>> project_onto_two_disks(q, torch.zeros(2), 1.0, torch.tensor([1.0, 0.0]), 1.0)
        tensor([0.5000, 0.8660])
    """
    tol = 1e-6
    ra = torch.as_tensor(radius_a, dtype=points.dtype, device=points.device)
    rb = torch.as_tensor(radius_b, dtype=points.dtype, device=points.device)
    ra, rb = ra.expand(points.shape[:-1]), rb.expand(points.shape[:-1])

    def inside(x, centre, radius):
        return (x - centre).norm(dim=-1) <= radius * (1 + tol) + tol

    pa = project_onto_disk(points, a, ra)
    pb = project_onto_disk(points, b, rb)
    ab = b - a
    dist = ab.norm(dim=-1)
    safe = dist.clamp_min(1e-12)
    along = (ra.square() - rb.square() + dist.square()) / (2 * safe)
    half = (ra.square() - along.square()).clamp_min(0.0).sqrt()
    unit = ab / safe.unsqueeze(-1)
    perp = torch.stack([-unit[..., 1], unit[..., 0]], -1)
    base = a + along.unsqueeze(-1) * unit
    corners = (base + half.unsqueeze(-1) * perp, base - half.unsqueeze(-1) * perp)
    lens = (dist <= ra + rb) & (dist >= (ra - rb).abs())

    inf = torch.full_like(dist, float("inf"))
    candidates = [
        (points, torch.where(inside(points, a, ra) & inside(points, b, rb), 0.0, inf)),
        (pa, torch.where(inside(pa, b, rb), (pa - points).norm(dim=-1), inf)),
        (pb, torch.where(inside(pb, a, ra), (pb - points).norm(dim=-1), inf)),
    ]
    for corner in corners:
        candidates.append((corner, torch.where(lens, (corner - points).norm(dim=-1), inf)))
    best = candidates[0][0]
    best_cost = candidates[0][1]
    for point, cost in candidates[1:]:
        better = cost < best_cost
        best = torch.where(better.unsqueeze(-1), point, best)
        best_cost = torch.where(better, cost, best_cost)
    fallback = project_onto_disk(b, a, ra)
    return torch.where(torch.isfinite(best_cost).unsqueeze(-1), best, fallback)


def spanning_tree(positions: torch.Tensor, root: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Euclidean minimum spanning tree by Prim's algorithm from ``root``, batched.

    N - 1 rounds (a loop over agents); each adds, in every batch element, the agent nearest
    the tree so far.

    Args:
        positions (torch.Tensor): ``[B, N, 2]``.
        root (torch.Tensor): long ``[B]``.

    Returns:
        ``(parent, order)``: ``parent`` long ``[B, N]`` (-1 for the root) and ``order`` long
        ``[B, N]``, the agents in the order they joined (the root first, every parent before
        its children).

    Examples:
        >>> import torch
        >>> line = torch.tensor([[[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]]])
        >>> spanning_tree(line, torch.tensor([0]))
        (tensor([[-1,  2,  0]]), tensor([[0, 2, 1]]))
    """
    b, n, _ = positions.shape
    rows = torch.arange(b, device=positions.device)
    d2 = geometry.pairwise_sq_distances(positions, positions)
    in_tree = torch.zeros(b, n, dtype=torch.bool, device=positions.device)
    in_tree[rows, root] = True
    parent = torch.full((b, n), -1, dtype=torch.long, device=positions.device)
    order = [root]
    for _ in range(n - 1):
        frontier = in_tree.unsqueeze(-1) & ~in_tree.unsqueeze(-2)  # from tree to outside
        flat = d2.masked_fill(~frontier, float("inf")).view(b, -1).argmin(-1)
        inner, outer = flat // n, flat % n
        parent[rows, outer] = inner
        in_tree[rows, outer] = True
        order.append(outer)
    return parent, torch.stack(order, -1)


def connected(positions: torch.Tensor, comm_range: float) -> torch.Tensor:
    """Whether the range graph of ``positions`` ``[..., N, 2]`` is connected: bool ``[...]``.

    The env's test (``lambda2 > 1e-6``, a single agent connected), by the graph search of
    :func:`effcov.geometry.graph_connected` (no eigenvalues at any N).

    Examples:
        >>> import torch
        >>> chain = torch.tensor([[[0.0, 0.0], [1.5, 0.0], [3.0, 0.0]],  # links 1.5 <= R
        ...                       [[0.0, 0.0], [2.5, 0.0], [3.0, 0.0]]])  # 0 is 2.5 from 1
        >>> connected(chain, 2.0).tolist()
        [True, False]
    """
    return geometry.graph_connected(geometry.adjacency(positions, comm_range))


def _check_root_and_margin(root: str, margin: float) -> None:
    """A ValueError naming ``root`` or ``margin`` unless the root is one of :data:`ROOTS` and
    the margin a number in [0, 1) (the leash ``R (1 - margin)`` positive and at most R)."""
    if root not in ROOTS:
        raise ValueError(f"root={root!r} is not one of {ROOTS}.")
    if not (isinstance(margin, (int, float)) and not isinstance(margin, bool) and 0 <= margin < 1):
        raise ValueError(f"margin={margin!r} must be a number in [0, 1) (a share of R).")


def leash_displacement(
    positions: torch.Tensor,
    desired: torch.Tensor,
    *,
    comm_range: float,
    step: float,
    root: str = "nearest",
    margin: float = 1e-3,
) -> torch.Tensor:
    """Moves as near ``desired`` as the spanning-tree leash allows (parts 1-2 of the module).

    Args:
        positions (torch.Tensor): agents ``[..., N, 2]``.
        desired (torch.Tensor): the moves the policy wants ``[..., N, 2]``.

    Keyword Args:
        comm_range (float): R.
        step (float): the longest move (:func:`~effcov.actions.max_step`).
        root (str, optional): which agent leads where the graph is connected:
            ``"nearest"`` (the shortest desired move: an agent that is covering, or about to
            reach its goal, is never dragged away), ``"farthest"`` (the longest) or ``"first"``
            (agent 0). Defaults to ``"nearest"``.
        margin (float, optional): tree edges are kept within ``R - margin R``. Defaults to
            ``1e-3``.

    Returns:
        the repaired moves ``[..., N, 2]``, each at most ``step`` long.

    Examples:
        >>> import torch
        >>> pos = torch.tensor([[0.0, 0.0], [1.9, 0.0]])
        >>> apart = torch.tensor([[-1.0, 0.0], [1.0, 0.0]])  # fly apart at full speed
        >>> leash_displacement(pos, apart, comm_range=2.0, step=1.0)  # agent 1 is dragged
        tensor([[-1.0000,  0.0000],
                [-0.9020,  0.0000]])
    """
    _check_root_and_margin(root, margin)
    *batch, n, _ = positions.shape
    desired = clamp_norm(desired, step)
    if n == 1:
        return desired
    x = positions.reshape(-1, n, 2)
    u = desired.reshape(-1, n, 2)
    b = x.shape[0]
    rows = torch.arange(b, device=x.device)
    together = connected(x, comm_range)
    if root == "nearest":
        lead = u.norm(dim=-1).argmin(-1)
    elif root == "farthest":
        lead = u.norm(dim=-1).argmax(-1)
    else:
        lead = torch.zeros(b, dtype=torch.long, device=x.device)
    # apart: everyone heads for the centre of the team's bounding box (non-expansive, so no
    # edge breaks while the components close in on each other)
    centre = (x.amin(-2, keepdim=True) + x.amax(-2, keepdim=True)) / 2
    u = torch.where(together[:, None, None], u, clamp_norm(centre - x, step))
    parent, order = spanning_tree(x, lead)
    new = x + u
    leash = comm_range * (1.0 - margin)
    for t in range(1, n):
        child = order[:, t]
        anchor = new[rows, parent[rows, child]]
        start = x[rows, child]
        new[rows, child] = project_onto_two_disks(new[rows, child], start, step, anchor, leash)
    return (new - x).view(*batch, n, 2)


class ConnectivityFilter(TensorDictModuleBase):
    """Repairs ``("agents", "action")`` so the range graph stays connected (module docstring).

    Reads the agents' positions and the action some policy wrote, writes the repaired action
    in its place. From a connected graph, the next graph is connected whatever the action.
    Runs without gradients: train a learned actor bare, and wrap it for collection and
    evaluation (with exploration noise before the filter, so the filter sees the noisy
    action).

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        root (str, optional): the leader where the graph is connected (see
            :func:`leash_displacement`). Defaults to ``"nearest"``.
        margin (float, optional): relative slack on the tree edges. Defaults to ``1e-3``.
        proposal_key (NestedKey, optional): if given, the policy's own action is also kept
            under this key (e.g. ``("agents", "proposed_action")``). Defaults to ``None``.

    Examples:
        >>> import math
        >>> import torch
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=16, seed=0, agent_init="connected")
        >>> def apart(td):  # every agent flies away from the centroid at full speed
        ...     x = td["agents", "position"]
        ...     dx, dy = (x - x.mean(-2, keepdim=True)).unbind(-1)
        ...     heading = torch.atan2(dy, dx) / math.pi
        ...     td["agents", "action"] = torch.stack([heading, torch.ones_like(heading)], -1)
        ...     return td
        >>> td = env.rollout(30, with_connectivity(apart, env.params))
        >>> bool(td["next", "connected"].all())
        True
    """

    def __init__(
        self,
        params: TaskParams | Mapping | None,
        *,
        root: str = "nearest",
        margin: float = 1e-3,
        proposal_key=None,
    ) -> None:
        super().__init__()
        _check_root_and_margin(root, margin)
        self.params = as_params(params)
        self.root = root
        self.margin = margin
        self.proposal_key = proposal_key
        self.in_keys = [AGENT_POSITION_KEY, ACTION_KEY]
        self.out_keys = [ACTION_KEY] + ([proposal_key] if proposal_key is not None else [])

    def repair(self, positions: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The repaired action ``[..., N, 2]`` for agents at ``positions`` ``[..., N, 2]``.

        Args:
            positions (torch.Tensor): the agents' positions.
            action (torch.Tensor): the policy's action (any ``action_mode`` of the task).

        Returns:
            the action to send to the env, of the same dtype as ``action``.
        """
        p = self.params
        moves = leash_displacement(
            positions,
            action_to_displacement(action, p),
            comm_range=p.comm_range,
            step=max_step(p),
            root=self.root,
            margin=self.margin,
        )
        repaired = displacement_to_action(moves, p)
        # safety check on the positions the env will compute (float32, its own arithmetic)
        predicted = positions + action_to_displacement(repaired, p)
        unsafe = connected(positions, p.comm_range) & ~connected(
            predicted, p.comm_range * (1.0 - CHECK_TOLERANCE)
        )
        hover = displacement_to_action(torch.zeros_like(moves), p)
        return torch.where(unsafe[..., None, None], hover, repaired).to(action.dtype)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        proposed = tensordict.get(ACTION_KEY)
        action = self.repair(tensordict.get(AGENT_POSITION_KEY), proposed)
        if self.proposal_key is not None:
            tensordict.set(self.proposal_key, proposed)
        tensordict.set(ACTION_KEY, action)
        return tensordict

    def extra_repr(self) -> str:
        return f"root={self.root!r}, margin={self.margin}"


class ConnectivityRepair(Transform):
    """The connectivity layer as part of the env: the env executes the repaired action, the
    rollout keeps the action the policy wrote.

    An inverse transform of a :class:`~torchrl.envs.TransformedEnv` (TorchRL's inverse
    transforms act on a copy, so the collected data hold the policy's own action). A learner
    collecting from such an env learns on the task "any action, repaired": an on-policy loss
    sees the log-probability of the action it sampled, an off-policy critic the action it
    proposed. Evaluate its policy with :func:`with_connectivity`, which makes the same moves.

    Args:
        params (TaskParams or mapping): the task (``env.params``).
        **kwargs: passed to :class:`ConnectivityFilter` (``root``, ``margin``).

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from effcov import EffectiveCoverageEnv
        >>> base = EffectiveCoverageEnv(n_envs=8, seed=0, agent_init="connected")
        >>> env = TransformedEnv(base, ConnectivityRepair(base.params))
        >>> def scatter(td):  # uniformly random actions
        ...     return td.set(("agents", "action"), torch.rand(8, 4, 2) * 2 - 1)
        >>> td = env.rollout(20, scatter)
        >>> bool(td["next", "connected"].all())
        True
    """

    def __init__(self, params: TaskParams | Mapping | None, **kwargs) -> None:
        super().__init__(in_keys_inv=[ACTION_KEY], out_keys_inv=[ACTION_KEY])
        self.filter = ConnectivityFilter(params, **kwargs)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        positions = tensordict.get(AGENT_POSITION_KEY)
        return tensordict.set(ACTION_KEY, self.filter.repair(positions, tensordict.get(ACTION_KEY)))


def with_connectivity(
    policy, params: TaskParams | Mapping | None, **kwargs
) -> TensorDictSequential:
    """``policy`` followed by a :class:`ConnectivityFilter`: a policy that stays connected.

    Args:
        policy: anything that writes ``("agents", "action")`` (a TensorDictModule, a learned
            actor, a controller of this package, or a plain callable on a tensordict).
        params (TaskParams or mapping): the task (``env.params``).
        **kwargs: passed to :class:`ConnectivityFilter` (``root``, ``margin``,
            ``proposal_key``).

    Returns:
        a :class:`~tensordict.nn.TensorDictSequential` (policy, filter).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> from effcov.controllers import GreedyController
        >>> env = EffectiveCoverageEnv(n_envs=8, seed=0, agent_init="connected")
        >>> policy = with_connectivity(GreedyController(env.params), env.params)
        >>> bool(env.rollout(120, policy)["next", "connected"].all())
        True
    """
    return TensorDictSequential(policy, ConnectivityFilter(params, **kwargs))

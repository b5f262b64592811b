"""A connectivity-aware team: a connected formation that tours the under-covered PoIs.

The fair model-based rival of a learned connectivity-constrained policy (CCA). It combines
the two classic ingredients of connected coverage, a team-level goal that travels (the
leader-follower / formation-tour schemes, e.g. Gusrialdi, Dirza & Hirche, "Information-driven
distributed coverage algorithms for mobile sensor networks", and the flocking variant of
Hussein & Stipanovic, ACC 2007) and a hard connectivity constraint
(:mod:`effcov.controllers.connectivity`). Each step, with ``U = {j : E_j < E*_j}``:

1. **Anchor.** The team's goal is the under-covered PoI nearest the team's centroid
   ``c = (1/N) sum_i x_i``: ``a = argmin_{j in U} ||p_j - c||`` (a nearest-neighbour tour of
   U, re-planned every step).
2. **Spread.** The PoIs of U within ``rho = spread R`` of the anchor are the formation's
   work list; agents are assigned to them by :func:`~effcov.planning.greedy_matching` on squared
   distance, PoI j taking up to ``ceil((E*_j - E_j) / (M_p dt))`` agents (the most that still
   help: an agent on a PoI adds at most ``M_p dt`` per step), so agents stack on a PoI
   with much coverage remaining and spread over a cluster of small ones. An agent left over goes to
   the anchor.
3. **Move and stay connected.** Each agent's desired move ``t_i - x_i`` (saturated at
   d_max) goes through the spanning-tree leash and safety check of
   :class:`~.connectivity.ConnectivityFilter`: from a connected start the graph is never
   disconnected; from a disconnected one the team first regathers.

Each agent covers what passes under it on the way. Once U is empty, the team hovers.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase

from effcov.actions import clamp_norm
from effcov.controllers.base import Controller
from effcov.controllers.connectivity import ConnectivityFilter
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY
from effcov.params import TaskParams, is_finite_number
from effcov.planning import DEFAULT_SPREAD, team_targets


class TeamController(Controller):
    """A connected formation touring the under-covered PoIs (module docstring).

    The connectivity layer is built in (adding :func:`~.connectivity.with_connectivity` on
    top changes nothing: the repaired moves already keep every tree edge).

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        spread (float, optional): the work list's radius around the anchor, in units of R.
            ``0`` flies the whole team onto the anchor. Defaults to ``1.5``.
        root (str, optional): the connectivity layer's leader rule
            (:func:`~.connectivity.leash_displacement`). Defaults to ``"nearest"``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=4, seed=0, agent_init="connected")
        >>> td = env.rollout(120, TeamController(env.params))
        >>> bool(td["next", "connected"].all()), td["next", "coverage_rate"][:, -1].min().item()
        (True, 1.0)
    """

    def __init__(
        self,
        params: TaskParams | Mapping | None,
        *,
        spread: float = DEFAULT_SPREAD,
        root: str = "nearest",
    ) -> None:
        super().__init__(params)
        if not (is_finite_number(spread) and spread >= 0):
            raise ValueError(f"spread={spread!r} must be a finite number >= 0.")
        self.spread = spread
        self.filter = ConnectivityFilter(self.params, root=root)

    def displacement(
        self, agents: torch.Tensor, pois: torch.Tensor, coverage: torch.Tensor
    ) -> torch.Tensor:
        p = self.params
        target = team_targets(
            agents,
            pois,
            self.remaining(coverage),
            radius=self.spread * p.comm_range,
            per_agent_coverage=p.peak_sensing * p.dt,
        )
        return clamp_norm(target - agents, self.max_step)

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict = super().forward(tensordict)
        action = self.filter.repair(tensordict.get(AGENT_POSITION_KEY), tensordict.get(ACTION_KEY))
        tensordict.set(ACTION_KEY, action)
        return tensordict

    def extra_repr(self) -> str:
        return f"spread={self.spread}, root={self.filter.root!r}, " + super().extra_repr()

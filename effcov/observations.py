"""Named observation features of an agent, and the critic's state.

An observation is the concatenation of the features listed in ``TaskParams.observation``
(see :data:`effcov.params.OBSERVATION_FEATURES`), each a pure function of the physical
state. Relative positions are ``other - own``; a PoI's deficit is ``max(E* - E, 0) / E*``
(1 for an untouched PoI, 0 for a covered one). A connected team can share its coverage map,
which is what makes deficits a fair decentralised input.

| feature | per agent | size |
|---|---|---|
| ``own_position`` | x_i (the paper's observation) | 2 |
| ``agents_all`` | x_k - x_i for every other agent k, in index order | 2 (N-1) |
| ``agents_in_range`` | the same, zeroed beyond R, plus a 0/1 in-range flag | 3 (N-1) |
| ``pois_all`` | p_j - x_i and deficit_j for every PoI | 3 M |
| ``pois_nearest`` | the K nearest PoIs, under-covered ones first, nearest first | 3 K |
| ``pois_in_radius`` | every PoI, zeroed beyond ``perception_radius``, plus a flag | 4 M |
| ``team_centroid`` | c - x_i, c = (1/N) sum_k x_k the team's centroid | 2 |
| ``team_pois_nearest`` | the K PoIs nearest c, under-covered first; covered ones zeros | 3 K |
| ``agent_id`` | one-hot of the agent's index i | N |
| ``team_target`` | t_i - x_i, the agent's target in the ``team`` controller's plan | 2 |

The ``team_*`` features are team-relative: every agent sees the same K PoIs (those nearest the
team's centroid), so a shared target is one input away; that is the structure of the scripted
``team`` controller. A connected team can share positions as it shares its coverage map; the
features assume that sharing whether or not the team is connected (a design beyond the paper).

``team_target`` hands each agent its role in the plan of the model-based ``team`` controller
(:func:`effcov.controllers.team.team_targets`, spread 1.5 R): the under-covered PoI it is
matched to near the team's goal, or the goal itself; zeros once every PoI is covered. It is
the plan only, without the controller's connectivity layer: keeping the team connected is
left to the learner. The matching takes N rounds of batched tensor ops (a loop over agents,
never over environments).
"""

from __future__ import annotations

import torch

from effcov.controllers.team import DEFAULT_SPREAD, team_targets
from effcov.params import TaskParams


def feature_size(name: str, params: TaskParams) -> int:
    """Width of feature ``name`` for the task ``params``."""
    n, m = params.n_agents, params.n_pois
    return {
        "own_position": 2,
        "agents_all": 2 * (n - 1),
        "agents_in_range": 3 * (n - 1),
        "pois_all": 3 * m,
        "pois_nearest": 3 * params.n_nearest_pois,
        "pois_in_radius": 4 * m,
        "team_centroid": 2,
        "team_pois_nearest": 3 * params.n_nearest_pois,
        "agent_id": n,
        "team_target": 2,
    }[name]


def observation_size(params: TaskParams) -> int:
    """Width of an agent's observation."""
    return sum(feature_size(f, params) for f in params.observation_features)


def state_size(params: TaskParams) -> int:
    """Width of the critic's state: 2N positions, M coverage levels, optionally 2M PoI positions."""
    size = 2 * params.n_agents + params.n_pois
    if params.state == "positions_coverage_pois":
        size += 2 * params.n_pois
    return size


def _others(n: int, device: torch.device) -> torch.Tensor:
    """Index [N, N-1] of the other agents of each agent, in index order."""
    idx = torch.arange(n, device=device)
    return idx.expand(n, n)[~torch.eye(n, dtype=torch.bool, device=device)].view(n, n - 1)


def _under_covered_nearest(dist: torch.Tensor, covered: torch.Tensor, k: int) -> torch.Tensor:
    """Indices [..., k] of the PoIs by distance ``dist`` [..., M], nearest first, with every
    covered PoI (``covered`` [..., M]) after every under-covered one (stable sorts)."""
    order = dist.argsort(dim=-1, stable=True)
    rank = covered.gather(-1, order).to(torch.uint8).argsort(dim=-1, stable=True)
    return order.gather(-1, rank)[..., :k]


def observe(
    params: TaskParams,
    agent_pos: torch.Tensor,
    poi_pos: torch.Tensor,
    deficit: torch.Tensor,
    remaining: torch.Tensor,
) -> torch.Tensor:
    """Observations [B, N, obs] from agent positions [B, N, 2], PoIs [B, M, 2], deficits
    ``max(E* - E, 0) / E*`` [B, M] and the remaining coverage ``max(E* - E, 0)`` [B, M] (the
    ``team`` plan's PoI capacities, computed as the controller does)."""
    features = params.observation_features
    if features == ("own_position",):
        return agent_pos
    b, n, _ = agent_pos.shape
    parts = []
    agent_rel = None
    poi_rel = None
    for name in features:
        if name == "own_position":
            parts.append(agent_pos)
        elif name == "team_centroid":
            parts.append(agent_pos.mean(1, keepdim=True) - agent_pos)
        elif name == "agent_id":
            eye = torch.eye(n, dtype=agent_pos.dtype, device=agent_pos.device)
            parts.append(eye.expand(b, n, n))
        elif name == "team_target":
            target = team_targets(
                agent_pos,
                poi_pos,
                remaining,
                radius=DEFAULT_SPREAD * params.comm_range,
                per_agent_coverage=params.peak_sensing * params.dt,
            )
            parts.append(target - agent_pos)
        elif name == "team_pois_nearest":
            centroid = agent_pos.mean(1, keepdim=True)  # [B, 1, 2]
            order = _under_covered_nearest(
                (poi_pos - centroid).square().sum(-1), deficit <= 0, params.n_nearest_pois
            )  # [B, K]
            chosen = poi_pos.gather(1, order.unsqueeze(-1).expand(-1, -1, 2))  # [B, K, 2]
            dfc = deficit.gather(1, order)[:, None, :, None]  # [B, 1, K, 1]
            # a covered PoI's slot is all zeros: nothing left to do there
            rel = (chosen.unsqueeze(1) - agent_pos.unsqueeze(2)) * (dfc > 0)  # [B, N, K, 2]
            parts.append(torch.cat([rel, dfc.expand(b, n, -1, 1)], -1).reshape(b, n, -1))
        elif name in ("agents_all", "agents_in_range"):
            if agent_rel is None:
                others = agent_pos[:, _others(n, agent_pos.device)]  # [B, N, N-1, 2]
                agent_rel = others - agent_pos.unsqueeze(2)
            if name == "agents_all":
                parts.append(agent_rel.reshape(b, n, -1))
            else:
                near = (agent_rel.square().sum(-1, keepdim=True) <= params.comm_range**2).to(
                    agent_pos.dtype
                )
                parts.append(torch.cat([agent_rel * near, near], -1).reshape(b, n, -1))
        else:
            if poi_rel is None:
                poi_rel = poi_pos.unsqueeze(1) - agent_pos.unsqueeze(2)  # [B, N, M, 2]
                poi_def = deficit.unsqueeze(1).expand(b, n, -1).unsqueeze(-1)  # [B, N, M, 1]
            if name == "pois_all":
                parts.append(torch.cat([poi_rel, poi_def], -1).reshape(b, n, -1))
            elif name == "pois_in_radius":
                seen = (poi_rel.square().sum(-1, keepdim=True) <= params.perception_radius**2).to(
                    agent_pos.dtype
                )
                parts.append(
                    torch.cat([poi_rel * seen, poi_def * seen, seen], -1).reshape(b, n, -1)
                )
            else:  # pois_nearest
                order = _under_covered_nearest(
                    poi_rel.square().sum(-1), poi_def.squeeze(-1) <= 0, params.n_nearest_pois
                )
                rel = poi_rel.gather(2, order.unsqueeze(-1).expand(-1, -1, -1, 2))
                dfc = poi_def.gather(2, order.unsqueeze(-1))
                parts.append(torch.cat([rel, dfc], -1).reshape(b, n, -1))
    return torch.cat(parts, -1)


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
    if not o > 0:
        raise ValueError(f"offset_scale={offset_scale!r} must be a number > 0 (or None: W).")
    per_feature = {
        "own_position": [w, w],
        "agents_all": [o, o] * (params.n_agents - 1),
        "agents_in_range": [o, o, 1.0] * (params.n_agents - 1),
        "pois_all": [o, o, 1.0] * params.n_pois,
        "pois_nearest": [o, o, 1.0] * params.n_nearest_pois,
        "pois_in_radius": [o, o, 1.0, 1.0] * params.n_pois,
        "team_centroid": [o, o],
        "team_pois_nearest": [o, o, 1.0] * params.n_nearest_pois,
        "agent_id": [1.0] * params.n_agents,
        "team_target": [o, o],
    }
    return torch.tensor([v for f in params.observation_features for v in per_feature[f]])


def state_scale(params: TaskParams) -> torch.Tensor:
    """Typical magnitude of each critic-state entry [S]: positions by the workspace size,
    E_j by E*_j."""
    w = params.workspace_size
    parts = [w] * (2 * params.n_agents) + params.desired_coverage_list
    if params.state == "positions_coverage_pois":
        parts += [w] * (2 * params.n_pois)
    return torch.tensor(parts)

"""The effective-coverage gradient law of Hussein & Stipanovic, for discrete PoIs.

Source: I. I. Hussein and D. M. Stipanovic, "Effective coverage control for mobile sensor
networks with guaranteed collision avoidance", IEEE Trans. Control Systems Technology 15(4),
642-657, 2007 (the paper's reference [28] builds on it). There the coverage error is
``e(t) = int_D h(C* - Q(t, p)) phi(p) dp`` with ``h(z) = max(0, z)^3``, and agent i follows
``u_i = k_i int_D h'(C* - Q(t, p)) dS_i/dx_i phi(p) dp``, which makes ``e`` non-increasing;
when ``u_i`` vanishes before the error does (the agent sees only covered points), a
perturbation ``u_i = -k_i' (x_i - p~_i)`` sends it towards a point ``p~_i`` of nonzero error.

With M discrete PoIs the integral is a sum (``phi`` the PoIs' Dirac masses), ``S_i`` is the
sensing model of eq. (1), ``P = M_p / r^4 (l - r^2)^2`` for ``l = ||x_i - p_j||^2 <= r^2``,
and ``Q`` is the env's coverage E_j:

    u_i = k sum_j h'(E*_j - E_j) grad_{x_i} P(x_i, p_j),
    h'(z) = 3 max(0, z)^2,
    grad_{x_i} P(x_i, p_j) = 4 M_p / r^4 (r^2 - l_ij)_+ (p_j - x_i)   (towards p_j).

Choices the source leaves to a discrete-time, discrete-PoI implementation:

* Gain. Near an untouched PoI (remaining coverage E*, ``l -> 0``) the law is the linear feedback
  ``u_i ~ k 3 E*^2 4 M_p / r^2 (p_j - x_i)``; the default ``k = r^2 / (12 M_p E*^2)`` makes
  that one-step gain 1 (an agent next to a fresh PoI steps onto it, no overshoot at dt = 1).
  ``gain`` multiplies it.
* Escape (the perturbation). When ``||u_i|| < escape_threshold * d_max`` (no under-covered
  PoI in the sensing disk, or a near-stationary point of the sum), the agent heads straight
  for its nearest under-covered PoI ``p~_i``: ``u_i = p~_i - x_i`` (``k' = 1 / dt``). On top
  of a PoI still being covered that is a hover, as the nominal law would do, and it ends the
  slow crawl of the nominal law near the rim of the sensing disk, where its gradient is tiny.
* Saturation. ``u_i`` is scaled down to norm ``d_max`` (a step of the env).
* No collision avoidance: the env's agents are points that may overlap, so the source's
  avoidance terms are left out.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from effcov.actions import clamp_norm
from effcov.controllers.base import Controller
from effcov.params import TaskParams, is_finite_number
from effcov.planning import nearest_target


def coverage_gradient(
    agents: torch.Tensor,
    pois: torch.Tensor,
    remaining: torch.Tensor,
    sensing_radius: float,
    peak_sensing: float,
) -> torch.Tensor:
    """``sum_j h'(remaining_j) grad_{x_i} P(x_i, p_j)``, ``h(z) = max(0, z)^3``: ``[..., N, 2]``.

    Args:
        agents (torch.Tensor): positions ``[..., N, 2]``.
        pois (torch.Tensor): positions ``[..., M, 2]``.
        remaining (torch.Tensor): ``E*_j - E_j`` ``[..., M]`` (negative values count as 0).
        sensing_radius (float): r.
        peak_sensing (float): M_p.

    Returns:
        the unscaled control direction of each agent.

    Examples:
        >>> import torch
        >>> g = coverage_gradient(
        ...     torch.zeros(1, 2), torch.tensor([[0.4, 0.0]]), torch.tensor([1.0]), 0.8, 1.0
        ... )
        >>> g  # 3 * 1^2 * 4 / 0.8^4 * (0.64 - 0.16) * 0.4, along +x
        tensor([[5.6250, 0.0000]])
    """
    r2 = sensing_radius * sensing_radius
    diff = pois.unsqueeze(-3) - agents.unsqueeze(-2)  # p_j - x_i, [..., N, M, 2]
    sq = diff.square().sum(-1)  # l_ij
    weight = 3.0 * remaining.clamp_min(0.0).square().unsqueeze(-2)  # h'(E* - E), [..., 1, M]
    slope = (4.0 * peak_sensing / (r2 * r2)) * (r2 - sq).clamp_min(0.0)  # [..., N, M]
    return ((weight * slope).unsqueeze(-1) * diff).sum(-2)


class EffectiveCoverageController(Controller):
    """Hussein & Stipanovic's effective-coverage law with its escape rule (module docstring).

    ``u_i = k sum_j h'(E*_j - E_j) grad_{x_i} P(x_i, p_j)``, replaced by a straight move to
    the nearest under-covered PoI when ``||u_i|| < escape_threshold * d_max``, saturated at
    d_max. Deterministic; hovers once every PoI is covered.

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        gain (float, optional): multiplies the default gain ``k = r^2 / (12 M_p max(E*)^2)``.
            Defaults to ``1.0``.
        escape_threshold (float, optional): the escape rule fires below this fraction of
            d_max. ``0`` keeps the pure gradient law (an agent with no under-covered PoI in
            its sensing disk then stays put). Defaults to ``0.1``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=4, seed=0)
        >>> td = env.rollout(120, EffectiveCoverageController(env.params))
        >>> td["next", "coverage_rate"][:, -1].mean().item() > 0.9
        True
    """

    def __init__(
        self,
        params: TaskParams | Mapping | None,
        *,
        gain: float = 1.0,
        escape_threshold: float = 0.1,
    ) -> None:
        super().__init__(params)
        if not (is_finite_number(gain) and gain > 0):
            raise ValueError(f"gain={gain!r} must be a finite number > 0.")
        if not (is_finite_number(escape_threshold) and escape_threshold >= 0):
            raise ValueError(f"escape_threshold={escape_threshold!r} must be a finite number >= 0.")
        p = self.params
        e_max = max(p.desired_coverage_list)
        self.gain = gain * p.sensing_radius**2 / (12.0 * p.peak_sensing * e_max**2)
        self.escape_threshold = escape_threshold

    def displacement(
        self, agents: torch.Tensor, pois: torch.Tensor, coverage: torch.Tensor
    ) -> torch.Tensor:
        p = self.params
        remaining = self.remaining(coverage)
        u = self.gain * coverage_gradient(agents, pois, remaining, p.sensing_radius, p.peak_sensing)
        target, _ = nearest_target(agents, pois, remaining > 0)
        escape = u.norm(dim=-1, keepdim=True) < self.escape_threshold * p.max_distance
        u = torch.where(escape, target - agents, u)
        return clamp_norm(u, self.max_step)

    def extra_repr(self) -> str:
        return f"gain={self.gain:.4g}, escape_threshold={self.escape_threshold}, " + (
            super().extra_repr()
        )

"""World displacements <-> the env's actions, for every ``action_mode``.

Model-based controllers think in displacements ``dx`` [..., N, 2] (where each agent should
move this step); the env takes actions ``a`` in [-1, 1]^2 per agent. This module holds the
one conversion each way, with the env's conventions (docs/design.md, ``TaskParams``):

* ``polar`` (paper): ``th = pi a0``, ``d = d_max (a1 + 1) / 2``, ``dx = d (cos th, sin th)``;
  inverse ``a0 = atan2(dy, dx) / pi``, ``a1 = 2 |dx| / d_max - 1``.
* ``cartesian``: ``dx = d_max a`` scaled down to norm d_max if longer; inverse ``a = dx / d_max``.
* ``waypoint``: target ``x + W a`` (W = ``waypoint_range``) approached by at most d_max;
  inverse ``a = dx / W`` (the target is the displacement itself, reached in one step).

:func:`action_to_displacement` is the env's own forward map (``EffectiveCoverageEnv`` calls
it); :func:`displacement_to_action` is its right inverse on the disk of radius
:func:`max_step`, so ``action_to_displacement(displacement_to_action(dx))`` gives ``dx`` back
(to float rounding) whenever ``|dx| <= max_step``, and the longest move in the direction of
``dx`` otherwise.
"""

from __future__ import annotations

import math

import torch

from effcov.params import TaskParams


def max_step(params: TaskParams) -> float:
    """Radius of the disk of displacements every action mode can make in one step.

    ``d_max`` for ``polar`` and ``cartesian``; ``min(d_max, waypoint_range)`` for
    ``waypoint`` (a waypoint action moves at most ``waypoint_range |a|``, and ``|a| <= 1`` in
    every direction only on the unit disk).

    Args:
        params (TaskParams): the task.

    Returns:
        the radius, a float.

    Examples:
        >>> from effcov.params import TaskParams
        >>> max_step(TaskParams(max_distance=1.5))
        1.5
    """
    if params.action_mode == "waypoint":
        return min(params.max_distance, params.waypoint_range)
    return params.max_distance


def clamp_norm(vectors: torch.Tensor, max_norm: float | torch.Tensor) -> torch.Tensor:
    """Scale the vectors ``[..., 2]`` that are longer than ``max_norm`` down to that norm.

    Args:
        vectors (torch.Tensor): vectors along the last dimension.
        max_norm (float or torch.Tensor): the largest norm (broadcast against ``[...]``).

    Returns:
        a tensor like ``vectors``; shorter vectors are unchanged.

    Examples:
        >>> import torch
        >>> clamp_norm(torch.tensor([[3.0, 4.0], [0.3, 0.4]]), 1.0)
        tensor([[0.6000, 0.8000],
                [0.3000, 0.4000]])
    """
    norm = vectors.norm(dim=-1, keepdim=True)
    if isinstance(max_norm, torch.Tensor):
        max_norm = max_norm.unsqueeze(-1)
    scale = torch.where(norm > max_norm, max_norm / norm.clamp_min(1e-30), 1.0)
    return vectors * scale


def displacement_to_action(displacement: torch.Tensor, params: TaskParams) -> torch.Tensor:
    """The action ``[..., 2]`` in [-1, 1] that moves an agent by ``displacement`` ``[..., 2]``.

    A displacement longer than :func:`max_step` is first scaled down to it (same direction).
    A zero displacement gives the exact hover action (``(0, -1)`` in ``polar``, ``0``
    otherwise), which the env turns into a move of exactly zero.

    Args:
        displacement (torch.Tensor): world-frame moves, last dimension (dx, dy).
        params (TaskParams): the task (``action_mode``, ``max_distance``,
            ``waypoint_range``).

    Returns:
        actions of the same shape, in [-1, 1].

    Examples:
        >>> import torch
        >>> from effcov.params import TaskParams
        >>> displacement_to_action(torch.tensor([0.0, 0.5]), TaskParams())  # polar
        tensor([0.5000, 0.0000])
        >>> displacement_to_action(torch.tensor([0.0, 0.5]), TaskParams(action_mode="cartesian"))
        tensor([0.0000, 0.5000])
    """
    d = clamp_norm(displacement, max_step(params))
    if params.action_mode == "polar":
        heading = torch.atan2(d[..., 1], d[..., 0]) / math.pi
        dist = d.norm(dim=-1) * (2.0 / params.max_distance) - 1.0
        action = torch.stack([heading, dist], -1)
    elif params.action_mode == "cartesian":
        action = d / params.max_distance
    else:  # waypoint
        action = d / params.waypoint_range
    return action.clamp(-1.0, 1.0)


def action_to_displacement(action: torch.Tensor, params: TaskParams, dim: int = -1) -> torch.Tensor:
    """The displacement the env applies for ``action``: the env's own map.

    Actions are clipped to [-1, 1] first, as the env does. The two components lie along
    ``dim``: ``[..., 2]`` by default; the env calls it on its batch-last ``[2, N, B]`` layout
    with ``dim=0``.

    Args:
        action (torch.Tensor): actions, two components along ``dim``.
        params (TaskParams): the task (``action_mode``, ``max_distance``, ``waypoint_range``).
        dim (int, optional): the dimension of the two components. Defaults to ``-1``.

    Returns:
        world-frame displacements of the same shape.

    Examples:
        >>> import torch
        >>> from effcov.params import TaskParams
        >>> action_to_displacement(torch.tensor([0.5, 0.0]), TaskParams())  # polar: up, d_max/2
        tensor([-2.1856e-08,  5.0000e-01])
        >>> cartesian = TaskParams(action_mode="cartesian")
        >>> action_to_displacement(torch.tensor([[2.0], [0.0]]), cartesian, dim=0)
        tensor([[1.],
                [0.]])
    """
    a = action.clamp(-1.0, 1.0)
    a0, a1 = a.unbind(dim)
    if params.action_mode == "polar":
        heading = a0 * math.pi
        dist = (a1 + 1.0) * (params.max_distance / 2)
        return torch.stack([dist * heading.cos(), dist * heading.sin()], dim)
    norm = (a0.square() + a1.square()).sqrt().unsqueeze(dim)
    if params.action_mode == "cartesian":
        # d_max a, scaled down to norm d_max if longer
        return a * (params.max_distance / norm.clamp_min(1.0))
    # waypoint: target x + waypoint_range a, approached by at most d_max
    length = norm * params.waypoint_range
    return a * (
        params.waypoint_range * (params.max_distance / length.clamp_min(params.max_distance))
    )

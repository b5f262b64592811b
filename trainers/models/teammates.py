"""The teammates actor (``model=teammates``): each agent reads every teammate's observation, in
an order relative to itself."""

from __future__ import annotations

import torch
from torch import nn


class TeammateView(nn.Module):
    """Every agent's input made of the team's observations, its own first and then its
    teammates' in index order from its own (``[..., N, O] -> [..., N, N O]``, row i is
    ``o_i, o_{i+1}, ..., o_{i-1}``, indices mod N): what a team shares over its links, so
    that one shared actor can compute a joint plan and play its own part of it.

    Examples:
        >>> obs = torch.tensor([[[0.0], [1.0], [2.0]]])
        >>> TeammateView(3)(obs)
        tensor([[[0., 1., 2.],
                 [1., 2., 0.],
                 [2., 0., 1.]]])
    """

    def __init__(self, n_agents: int) -> None:
        super().__init__()
        order = (torch.arange(n_agents)[:, None] + torch.arange(n_agents)[None, :]) % n_agents
        self.register_buffer("order", order, persistent=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs[..., self.order, :].flatten(-2)

"""The graph actor (``model=gnn``): each agent encodes its own sensing, then ``rounds`` rounds of
message passing over the range graph of the step carry what its neighbours know, hop by hop.

Agent i reads its own observation (the ``sensing`` preset: its position and its K nearest
under-covered PoIs, as it knows them) and, each round, the mean of its neighbours' messages: a
message from j is an MLP of j's state and the link's offset ``(x_j - x_i) / R``, for every j
within R of i (no self-loop). So after k rounds i's action depends on the agents within k hops
of it and on no other, by construction; the weights are shared by the agents and the
aggregation is a mean, so the same network runs on any N (and, with a fixed K, any M), and
permuting the agents permutes the actions.

The message passing is dense masked aggregation over the batched [B, N, N] adjacency.

Examples:
    >>> import torch
    >>> net = GraphActorNet(obs_width=5, position=(0, 2), comm_range=2.0,
    ...                     inv_scale=torch.ones(5), hidden_units=8, depth=1, rounds=2,
    ...                     outputs=2)
    >>> net(torch.zeros(3, 4, 5)).shape  # any batch, any number of agents
    torch.Size([3, 4, 2])
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP


class GraphActorNet(nn.Module):
    """``[..., N, O]`` observations to ``[..., N, outputs]`` pre-activations through ``rounds``
    rounds of mean message passing on the range graph of the observations' own positions
    (columns ``position``, absolute, within ``comm_range`` of each other)."""

    def __init__(
        self,
        obs_width: int,
        position: tuple[int, int],
        comm_range: float,
        inv_scale: torch.Tensor,
        hidden_units: int,
        depth: int,
        rounds: int,
        outputs: int,
    ) -> None:
        super().__init__()
        if rounds < 1:
            raise ValueError(f"model.rounds={rounds}: message passing needs at least 1 round.")
        self.position = position
        self.comm_range = comm_range
        self.rounds = rounds
        self.register_buffer("inv_scale", inv_scale.float())
        mlp = {"num_cells": hidden_units, "depth": depth, "activation_class": nn.Tanh}
        self.encode = MLP(in_features=obs_width, out_features=hidden_units, **mlp)
        self.message = MLP(in_features=hidden_units + 2, out_features=hidden_units, **mlp)
        self.update = MLP(in_features=2 * hidden_units, out_features=hidden_units, **mlp)
        self.head = MLP(in_features=hidden_units, out_features=outputs, **mlp)
        with torch.no_grad():  # small first actions, as the MLP actors
            self.head[-1].weight.mul_(0.01)
            self.head[-1].bias.mul_(0.01)

    def links(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The range graph [..., N, N] (float 0/1, no self-loop) and each link's offset
        ``(x_j - x_i) / R`` [..., N, N, 2] of the observations' positions."""
        pos = obs[..., self.position[0] : self.position[1]]
        offset = (pos.unsqueeze(-3) - pos.unsqueeze(-2)) / self.comm_range  # [..., N(i), N(j), 2]
        n = obs.shape[-2]
        eye = torch.eye(n, dtype=torch.bool, device=obs.device)
        linked = (offset.square().sum(-1) <= 1.0) & ~eye
        return linked.to(obs.dtype), offset

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        linked, offset = self.links(obs)
        degree = linked.sum(-1, keepdim=True).clamp_min(1.0)  # [..., N, 1]
        h = self.encode(obs * self.inv_scale)  # [..., N, H]
        for _ in range(self.rounds):
            sender = h.unsqueeze(-3).expand(*offset.shape[:-1], h.shape[-1])  # h_j at [i, j]
            messages = self.message(torch.cat([sender, offset], -1))  # [..., N, N, H]
            heard = (messages * linked.unsqueeze(-1)).sum(-2) / degree  # mean over neighbours
            h = h + self.update(torch.cat([h, heard], -1))
        return self.head(h)

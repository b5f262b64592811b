"""The graph actor (``model=gnn``): each agent encodes its own sensing, then ``rounds`` rounds of
message passing over the range graph of the step carry what its neighbours know, hop by hop.

Agent i reads its own observation (any whose width does not depend on N, with ``own_position``;
``model=gnn`` sets ``team_sensing``: its position, its K nearest under-covered PoIs and the
team summary that reached it over links) and, each round, the mean and the element-wise maximum of
its neighbours' messages: a message from j is a layer on j's state, the link's offset
``(x_j - x_i) / R`` and its length, for every j within R of i (no self-loop); the maximum keeps
what the mean dilutes, such as the one link about to break. So after k rounds i's action
depends on the agents within k hops of it and on no other, by construction (a message travels
along a link only); the weights are shared by the agents and both reductions are over the
neighbours, whatever their number, so the same network runs on any N (and, with a fixed K, any
M), and permuting the agents permutes the actions.

Each part is one layer (encode, message, update) but the head, an MLP of ``depth`` - 1 hidden
layers: the path from observation to action is as deep as the MLP actor's plus a layer a round.
The message passing runs on an edge list: the batch's graphs as one graph of B N agents, each
link's message gathered from its sender and reduced at its receiver (``index_add_``,
``scatter_reduce_``, whose backward :func:`neighbour_max` takes for the messages alone): at
B = 512 and N = 4, 16 and 64 faster than dense masked aggregation over the [B, N, N] adjacency
and than torch_geometric's ``MessagePassing`` (``bench/graph_message_passing.py``,
docs/results.md).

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

from effcov import geometry
from trainers.models.common import Tanh, small_output_mlp


class GraphActorNet(nn.Module):
    """``[..., N, O]`` observations to ``[..., N, outputs]`` pre-activations through ``rounds``
    rounds of message passing (mean and maximum) on the range graph of the observations' own
    positions (columns ``position``, absolute, within ``comm_range`` of each other).

    Examples:
        >>> net = GraphActorNet(obs_width=2, position=(0, 2), comm_range=2.0,
        ...                     inv_scale=torch.ones(2), hidden_units=8, depth=1, rounds=1,
        ...                     outputs=2)
        >>> net(torch.zeros(1, 6, 2)).shape  # six agents on one spot: all linked
        torch.Size([1, 6, 2])
    """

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

        def layer(inputs: int) -> nn.Sequential:
            return nn.Sequential(nn.Linear(inputs, hidden_units), Tanh())

        self.encode = layer(obs_width)
        self.message = layer(hidden_units + 3)  # j's state, the offset to j, its length
        self.update = layer(3 * hidden_units)  # i's state, the mean and the maximum heard
        # small first actions, as the MLP actors
        self.head = small_output_mlp(hidden_units, hidden_units, depth - 1, outputs, Tanh)

    def edges(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The range graph of observations [G, N, O] as one graph of G N agents: each link's
        receiver and sender (flat indices, both directions) and its offset ``(x_j - x_i) / R``
        [E, 2] (receiver i, sender j)."""
        n = obs.shape[1]
        pos = obs[..., self.position[0] : self.position[1]]
        linked = geometry.adjacency(pos, self.comm_range)  # the env's own range test
        graph, i, j = linked.nonzero(as_tuple=True)
        offset = (pos[graph, j] - pos[graph, i]) / self.comm_range
        return graph * n + i, graph * n + j, offset

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        lead, (n, width) = obs.shape[:-2], obs.shape[-2:]
        if obs.numel() == 0:
            return obs.new_zeros(*lead, n, self.head[-1].out_features)
        obs = obs.reshape(-1, n, width)
        receiver, sender, offset = self.edges(obs)
        link = torch.cat([offset, offset.norm(dim=-1, keepdim=True)], -1)  # [E, 3]
        h = self.encode(obs * self.inv_scale).flatten(0, 1)  # [G N, H]
        ones = torch.ones_like(receiver, dtype=h.dtype)
        degree = torch.zeros(h.shape[0], device=h.device, dtype=h.dtype).index_add_(
            0, receiver, ones
        )
        degree = degree.clamp_min(1.0).unsqueeze(-1)
        slots = receiver.unsqueeze(-1).expand(-1, h.shape[-1])  # [E, H]: each message's row
        for _ in range(self.rounds):
            messages = self.message(torch.cat([h[sender], link], -1))  # [E, H]
            mean = torch.zeros_like(h).index_add_(0, receiver, messages) / degree
            # messages lie in (-1, 1): an agent without links hears zeros from both
            most = neighbour_max(messages, slots, h.shape[0])
            h = h + self.update(torch.cat([h, mean, most], -1))
        return self.head(h).view(*lead, n, -1)


def neighbour_max(messages: torch.Tensor, slots: torch.Tensor, rows: int) -> torch.Tensor:
    """Each receiver's element-wise maximum of its messages [E, H] (``slots``: each message's
    receiver row, expanded to [E, H]) into ``rows`` rows of zeros (a receiver without messages
    keeps its zeros), by ``scatter_reduce_(..., "amax", include_self=False)``.

    The backward is PyTorch's formula for that call (ties share the gradient; a maximum of
    exactly 0 counts the zero it replaced, as torch counts it) for the messages alone: torch's
    own also scatters a gradient for the zeros, which need none. The same gradients to the bit
    in a third of the time on a MAPPO minibatch of a team flying together
    (``bench/graph_message_passing.py``).

    Examples:
        >>> messages = torch.tensor([[0.5], [0.2], [-0.3]], requires_grad=True)
        >>> slots = torch.tensor([[0], [0], [1]])  # two messages to agent 0, one to agent 1
        >>> most = neighbour_max(messages, slots, 3)
        >>> most.sum().backward()
        >>> most.flatten().tolist(), messages.grad.flatten().tolist()
        ([0.5, -0.30000001192092896, 0.0], [1.0, 0.0, 1.0])
    """
    return _NeighbourMax.apply(messages, slots, rows)


class _NeighbourMax(torch.autograd.Function):
    """:func:`neighbour_max` with its messages-only backward."""

    @staticmethod
    def forward(ctx, messages: torch.Tensor, slots: torch.Tensor, rows: int) -> torch.Tensor:
        most = messages.new_zeros(rows, messages.shape[1]).scatter_reduce_(
            0, slots, messages, "amax", include_self=False
        )
        ctx.save_for_backward(messages, slots, most)
        return most

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, None, None]:
        messages, slots, most = ctx.saved_tensors
        is_max = (messages == most.gather(0, slots)).to(grad.dtype)  # one cast for both uses
        ties = (most == 0).to(grad.dtype).scatter_add(0, slots, is_max)
        return is_max * (grad / ties).gather(0, slots), None, None

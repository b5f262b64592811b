"""Message passing of ``model=gnn`` on the range graph: the actor's aggregation (each receiver's
mean and element-wise maximum of its neighbours' messages) by dense masked reductions over the
batched [B, N, N] adjacency against an edge list (the graphs of the batch as one graph of B N
nodes, edges i-j within R, messages gathered per edge): reduced by torch scatter
(``index_add_``, and ``scatter_reduce_`` with the messages-only backward of
:func:`trainers.models.graph.neighbour_max`: what :class:`~trainers.models.graph.GraphActorNet`
does), by the same with torch's own backward of ``scatter_reduce_``, by ``index_add_`` and
``segment_reduce`` over each receiver's run of the list (the maximum's
backward cheaper, its rounding another), by the actor's scatter with the message layer's term
on the sender's state taken once per agent (fewer rows where links outnumber agents; rounding
another) and, when it is installed, by torch_geometric's ``MessagePassing``.

Each row times the forward and backward of ``--rounds`` rounds (the same message and update
layers in every variant) on B graphs of N agents laid out uniformly in a square sized for a
mean degree of about 3, so the edge count grows with N as in a spread-out team (``--spread``
shrinks the square: 0.3 links nearly every pair, as a trained team flying together). The edge
list is built from the positions in every call, as a policy would on each step.

Usage::

    python bench/graph_message_passing.py                    # B = 512, N in 4, 16, 64
    python bench/graph_message_passing.py --n 4 16 --batch 64 --threads 1
    python bench/graph_message_passing.py --n 4 --batch 2048 --spread 0.3   # a MAPPO minibatch
"""

from __future__ import annotations

import argparse
import functools
import math
import time

import torch
from machine import machine_line
from torch import nn

from trainers.models.graph import neighbour_max

R = 2.0


def layout(batch: int, n: int, gen: torch.Generator, spread: float = 1.0) -> torch.Tensor:
    """Positions [B, N, 2], uniform in a square holding about 3 neighbours per agent (its side
    times ``spread``)."""
    side = spread * math.sqrt(n * math.pi * R * R / 3.0)
    return torch.rand(batch, n, 2, generator=gen) * side


class Layers(nn.Module):
    """The message and update layers every variant shares (the graph actor's: one layer each)."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.message = nn.Sequential(nn.Linear(hidden + 3, hidden), nn.Tanh())  # + the link
        self.update = nn.Sequential(nn.Linear(3 * hidden, hidden), nn.Tanh())


def dense(layers: Layers, h: torch.Tensor, pos: torch.Tensor, rounds: int) -> torch.Tensor:
    offset = (pos.unsqueeze(-3) - pos.unsqueeze(-2)) / R  # [b, i, j]: x_j - x_i
    link = torch.cat([offset, offset.norm(dim=-1, keepdim=True)], -1)  # the offset, its length
    eye = torch.eye(pos.shape[-2], dtype=torch.bool)
    linked = (offset.square().sum(-1) <= 1.0) & ~eye
    degree = linked.sum(-1, keepdim=True).clamp_min(1).to(h.dtype)
    mask, isolated = linked.unsqueeze(-1), ~linked.any(-1, keepdim=True)
    for _ in range(rounds):
        sender = h.unsqueeze(-3).expand(*offset.shape[:-1], h.shape[-1])
        messages = layers.message(torch.cat([sender, link], -1))
        mean = (messages * mask).sum(-2) / degree
        most = messages.masked_fill(~mask, -math.inf).amax(-2).masked_fill(isolated, 0.0)
        h = h + layers.update(torch.cat([h, mean, most], -1))
    return h


def edge_list(pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(receivers, ascending; senders) of the B graphs as one of B N nodes, and each edge's
    link: its offset / R and that offset's length."""
    b, n, _ = pos.shape
    d2 = (pos.unsqueeze(-3) - pos.unsqueeze(-2)).square().sum(-1)
    linked = (d2 <= R * R) & ~torch.eye(n, dtype=torch.bool)
    env, i, j = linked.nonzero(as_tuple=True)
    receiver, sender = env * n + i, env * n + j
    flat = pos.reshape(-1, 2)
    offset = (flat[sender] - flat[receiver]) / R
    return receiver, sender, torch.cat([offset, offset.norm(dim=-1, keepdim=True)], -1)


def torch_max(messages: torch.Tensor, slots: torch.Tensor, rows: int) -> torch.Tensor:
    """:func:`neighbour_max` with torch's own backward (a gradient for the zeros too)."""
    zeros = messages.new_zeros(rows, messages.shape[1])
    return zeros.scatter_reduce_(0, slots, messages, "amax", include_self=False)


def scatter(
    layers: Layers,
    h: torch.Tensor,
    pos: torch.Tensor,
    rounds: int,
    per_agent: bool = False,
    maximum=neighbour_max,
) -> torch.Tensor:
    """The actor's aggregation; with ``per_agent`` the message layer's term on the sender's
    state is taken once per agent (the layer on ``[h_j, link]`` is ``W_h h_j + W_l link + b``),
    not once per edge; ``maximum``: the receivers' maximum (:func:`torch_max`: torch's own
    backward)."""
    b, n, width = h.shape
    receiver, sender, link = edge_list(pos)
    degree = torch.zeros(b * n).index_add_(0, receiver, torch.ones_like(receiver, dtype=h.dtype))
    degree = degree.clamp_min(1.0).unsqueeze(-1)
    slots = receiver.unsqueeze(-1).expand(-1, width)
    linear, activation = layers.message
    on_state, on_link = linear.weight.split([width, link.shape[-1]], dim=1)
    link_term = nn.functional.linear(link, on_link, linear.bias) if per_agent else None
    h = h.reshape(b * n, width)
    for _ in range(rounds):
        if per_agent:
            messages = activation(link_term + nn.functional.linear(h, on_state)[sender])
        else:
            messages = layers.message(torch.cat([h[sender], link], -1))
        mean = torch.zeros_like(h).index_add_(0, receiver, messages) / degree
        most = maximum(messages, slots, h.shape[0])
        h = h + layers.update(torch.cat([h, mean, most], -1))
    return h.view(b, n, width)


def segment(layers: Layers, h: torch.Tensor, pos: torch.Tensor, rounds: int) -> torch.Tensor:
    b, n, width = h.shape
    receiver, sender, link = edge_list(pos)
    heard = torch.bincount(receiver, minlength=b * n)
    degree = heard.clamp_min(1).to(h.dtype).unsqueeze(-1)
    deaf = (heard == 0).to(h.dtype).unsqueeze(-1)
    h = h.reshape(b * n, width)
    for _ in range(rounds):
        messages = layers.message(torch.cat([h[sender], link], -1))  # in (-1, 1)
        mean = torch.zeros_like(h).index_add_(0, receiver, messages) / degree
        most = torch.segment_reduce(messages, "max", lengths=heard, unsafe=True, initial=-1.0)
        h = h + layers.update(torch.cat([h, mean, most + deaf], -1))
    return h.view(b, n, width)


def geometric(layers: Layers, h: torch.Tensor, pos: torch.Tensor, rounds: int) -> torch.Tensor:
    b, n, width = h.shape
    receiver, sender, link = edge_list(pos)
    edge_index = torch.stack([sender, receiver])  # torch_geometric: source to target
    conv = _geometric_conv(layers)
    h = h.reshape(b * n, width)
    for _ in range(rounds):
        h = h + layers.update(torch.cat([h, conv(h, edge_index, link)], -1))
    return h.view(b, n, width)


def _geometric_conv(layers: Layers):
    from torch_geometric.nn import MessagePassing

    class Conv(MessagePassing):
        def __init__(self) -> None:
            super().__init__(aggr=["mean", "max"])  # concatenated, as the other variants

        def forward(self, x, edge_index, edge_attr):
            return self.propagate(edge_index, x=x, edge_attr=edge_attr)

        def message(self, x_j, edge_attr):
            return layers.message(torch.cat([x_j, edge_attr], -1))

    return Conv()


def measure(
    variant, layers, batch: int, n: int, rounds: int, seconds: float, spread: float
) -> float:
    """Milliseconds per forward and backward of ``variant``."""
    gen = torch.Generator().manual_seed(n)
    pos = layout(batch, n, gen, spread)
    h0 = torch.randn(batch, n, layers.update[0].out_features, generator=gen)

    def call() -> None:
        h = h0.clone().requires_grad_(True)
        variant(layers, h, pos, rounds).square().mean().backward()

    call()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or calls < 3:
        call()
        calls += 1
    return 1e3 * (time.perf_counter() - start) / calls


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=512, help="graphs per call (envs)")
    parser.add_argument("--n", type=int, nargs="+", default=[4, 16, 64], help="agents N")
    parser.add_argument("--hidden", type=int, default=64, help="hidden units")
    parser.add_argument("--rounds", type=int, default=1, help="rounds (the actor's default 1)")
    parser.add_argument("--seconds", type=float, default=2.0, help="timed seconds per cell")
    parser.add_argument("--spread", type=float, default=1.0, help="layout square's side factor")
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    args = parser.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    variants = {
        "dense [B, N, N]": dense,
        "edge list, torch scatter (the actor's)": scatter,
        "edge list, torch scatter, torch's backward of the maximum": functools.partial(
            scatter, maximum=torch_max
        ),
        "edge list, torch index_add_ and segment_reduce": segment,
        "edge list, torch scatter, the state term once per agent": functools.partial(
            scatter, per_agent=True
        ),
    }
    try:
        import torch_geometric  # noqa: F401

        variants["edge list, torch_geometric"] = geometric
    except ImportError:
        pass
    torch.manual_seed(0)
    layers = Layers(args.hidden)
    print(machine_line())
    print(f"B = {args.batch}, {args.rounds} rounds, {args.hidden} hidden units; ms per forward")
    print("and backward (torch_geometric: a column only where it is installed)")
    print()
    print("| variant | " + " | ".join(f"N = {n}" for n in args.n) + " | max diff from dense |")
    print("|---|" + "---:|" * (len(args.n) + 1))
    gen = torch.Generator().manual_seed(1)
    pos = layout(8, max(args.n), gen, args.spread)
    h = torch.randn(8, max(args.n), args.hidden, generator=gen)
    with torch.no_grad():
        reference = dense(layers, h, pos, args.rounds)
    for name, variant in variants.items():
        cells = [
            measure(variant, layers, args.batch, n, args.rounds, args.seconds, args.spread)
            for n in args.n
        ]
        with torch.no_grad():
            diff = float((variant(layers, h, pos, args.rounds) - reference).abs().max())
        row = " | ".join(f"{c:.2f}" for c in cells)
        print(f"| {name} | {row} | {diff:.1e} |", flush=True)


if __name__ == "__main__":
    main()

"""The networks' hidden tanh: ``torch.tanh`` against :class:`trainers.models.common.Tanh`
(``2 sigmoid(2x) - 1``) at the sizes the trainers run, forward alone (collection, evaluation)
and forward plus backward (a gradient step), and their largest difference.

Usage::

    python bench/activation.py --threads 1
"""

from __future__ import annotations

import argparse

import torch
from machine import machine_line, milliseconds

from trainers.models.common import Tanh

SIZES = [
    ("MADDPG step: 256 x 4 agents, 64 units", 1024, 64),
    ("MADDPG collection: 512 envs x 4 agents, 64 units", 2048, 64),
    ("MAPPO collection: 512 envs x 4 agents, 128 units", 2048, 128),
    ("MAPPO minibatch: 4096 x 4 agents, 128 units", 16384, 128),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--repeats", type=int, default=50, help="calls timed per cell")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(machine_line())
    print("| size | torch.tanh fwd ms | Tanh fwd ms | torch.tanh fwd+bwd ms | Tanh fwd+bwd ms |")
    print("|---|---|---|---|---|")
    ours = Tanh()
    for label, rows, units in SIZES:
        x = torch.randn(rows, units, requires_grad=True)
        grad = torch.randn(rows, units)
        cells = []
        for backward in (False, True):
            for fn in (torch.tanh, ours):
                if backward:

                    def step(fn=fn, x=x, g=grad) -> None:
                        fn(x).backward(g)

                    cells.append(milliseconds(step, args.repeats))
                else:
                    with torch.no_grad():
                        cells.append(milliseconds(lambda fn=fn, x=x: fn(x), args.repeats))
        print(f"| {label} | " + " | ".join(f"{c:.3f}" for c in cells) + " |")
    x = torch.linspace(-20, 20, 400_001, dtype=torch.float64)
    error = (ours(x.float()).double() - torch.tanh(x)).abs().max()
    print(f"largest |Tanh(x) - tanh(x)| on [-20, 20] (float64 reference): {float(error):.1e}")


if __name__ == "__main__":
    main()

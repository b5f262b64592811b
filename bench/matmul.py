"""The networks' float32 matrix products at each ``matmul_precision`` (torch's
``set_float32_matmul_precision``) on the shapes the trainers multiply: milliseconds per product,
forward and the backward's two, and the largest difference from a float64 product.

On CPU ``highest`` runs MKL's sgemm; ``medium`` lets torch hand the product to oneDNN on CPUs
with bf16 instructions, which rounds the inputs to bf16 only where the chip has bf16 matrix
units (the difference column shows whether it did: float32 rounding is about 1e-5 here) and
runs its own float32 kernels where it does not; ``high`` asks for TF32, which a CPU without it
multiplies as ``highest``.

Usage::

    python bench/matmul.py --threads 1
"""

from __future__ import annotations

import argparse

import torch
from machine import machine_line, milliseconds

from trainers.config import MATMUL_PRECISIONS

SHAPES = [
    ("MADDPG step: 256 x 4 agents, 45 inputs to 64 units", 1024, 45, 64),
    ("MADDPG step: 256 x 4 agents, 64 to 64 units", 1024, 64, 64),
    ("MADDPG joint critic term: 256, 180 inputs to 64 units", 256, 180, 64),
    ("MAPPO minibatch: 2048 x 4 agents, 128 to 128 units", 8192, 128, 128),
    ("MAPPO graph actor update: 2048 x 4 agents, 384 to 128 units", 8192, 384, 128),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--repeats", type=int, default=50, help="products timed per cell")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(machine_line())
    head = " | ".join(f"{p} ms | {p} diff" for p in MATMUL_PRECISIONS)
    print(f"| product (rows x inputs x units) | {head} |")
    print("|---|" + "---:|---:|" * len(MATMUL_PRECISIONS))
    gen = torch.Generator().manual_seed(0)
    before = torch.get_float32_matmul_precision()
    try:
        for label, rows, inputs, units in SHAPES:
            x = torch.randn(rows, inputs, generator=gen)
            w = torch.randn(units, inputs, generator=gen)
            grad = torch.randn(rows, units, generator=gen)
            exact = x.double() @ w.double().T
            cells = []
            for precision in MATMUL_PRECISIONS:
                torch.set_float32_matmul_precision(precision)

                def step(x=x, w=w, grad=grad):
                    x @ w.T  # forward
                    grad @ w  # the input's gradient
                    grad.T @ x  # the weight's gradient

                diff = float((x @ w.T).double().sub(exact).abs().max())
                cells.append(f"{milliseconds(step, args.repeats):.3f} | {diff:.1e}")
            print(f"| {label} | " + " | ".join(cells) + " |")
    finally:
        torch.set_float32_matmul_precision(before)


if __name__ == "__main__":
    main()

"""The K nearest under-covered PoIs of every view: microseconds per pick by each way.

Times :func:`effcov.observations._under_covered_nearest` (the picks of ``pois_nearest`` and
the ``team_*`` features) by each of its ways, ``argmin`` rounds of int64 keys, ``float64``
rounds of minimums and one ``topk``, on fresh random distances and coverage flags (``--inputs``
tensors cycled: a repeated input lets the CPU's branch predictor learn it), M = 20 PoIs, in the
two layouts the env hands over: the agents' own views [B, N, M] batch-last in memory (the
distances of ``pois_nearest``) and the team's one view [B, 1, M] (``team_pois_nearest`` of a
connected team). The function takes ``float64`` from ``FLOAT64_ROWS_MIN`` rows (envs x views),
``argmin`` below, ``topk`` above ``ROUNDS_MAX`` picks.

Usage::

    python bench/nearest_pois.py --threads 1
"""

from __future__ import annotations

import argparse
import time

import torch
from machine import machine_line

from effcov.observations import FLOAT64_ROWS_MIN, NEAREST_WAYS, ROUNDS_MAX, _under_covered_nearest

N_POIS = 20


def inputs(envs: int, views: int, count: int, batch_last: bool, gen: torch.Generator) -> list:
    """``count`` (distances, covered) pairs of [envs, views, M]."""
    pairs = []
    for _ in range(count):
        if batch_last:  # [B, N, M] over memory laid out [N, M, B], as the env's sensing is
            dist = torch.rand(views, N_POIS, envs, generator=gen).permute(2, 0, 1) * 100
        else:
            dist = torch.rand(envs, views, N_POIS, generator=gen) * 100
        pairs.append((dist, torch.rand(envs, views, N_POIS, generator=gen) < 0.4))
    return pairs


def microseconds(pairs: list, k: int, way: str | None, repeats: int) -> float:
    """The fastest of ``repeats`` passes over ``pairs``, per pick."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for dist, covered in pairs:
            _under_covered_nearest(dist, covered, k, way)
        best = min(best, (time.perf_counter() - start) / len(pairs))
    return 1e6 * best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--envs", type=int, nargs="+", default=[128, 512, 2048], help="B")
    parser.add_argument("--k", type=int, default=5, help="PoIs picked (n_nearest_pois)")
    parser.add_argument("--inputs", type=int, default=100, help="fresh input tensors cycled")
    parser.add_argument("--repeats", type=int, default=5, help="passes; the fastest counts")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(machine_line())
    print(
        f"K = {args.k}, M = {N_POIS}; float64 from {FLOAT64_ROWS_MIN} rows, "
        f"topk above K = {ROUNDS_MAX}"
    )
    print("| views | envs | rows | " + " | ".join(f"{w} us" for w in NEAREST_WAYS) + " |")
    print("|---|---:|---:|" + "---:|" * len(NEAREST_WAYS))
    gen = torch.Generator().manual_seed(0)
    for label, views, batch_last in (("agents, batch-last", 4, True), ("team", 1, False)):
        for envs in args.envs:
            pairs = inputs(envs, views, args.inputs, batch_last, gen)
            dist, covered = pairs[0]
            expected = _under_covered_nearest(dist, covered, args.k, "topk")
            for way in NEAREST_WAYS:  # every way picks the same
                assert torch.equal(_under_covered_nearest(dist, covered, args.k, way), expected)
            times = " | ".join(
                f"{microseconds(pairs, args.k, way, args.repeats):.1f}" for way in NEAREST_WAYS
            )
            print(f"| {label} | {envs} | {envs * views} | {times} |")


if __name__ == "__main__":
    main()

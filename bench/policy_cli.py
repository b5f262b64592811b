"""The command line shared by the scripts that run policies on the trainers' test episodes.

``policies`` are ``policy.pt`` files (optionally ``+connectivity``) or controller names; every
policy runs on the task of the first policy file, on ``--episodes`` layouts seeded by
``--seed`` (the trainers' ``eval.seed``).

Examples:
    >>> parser = policies_parser("demo")
    >>> parser.parse_args(["team", "--episodes", "4"]).episodes
    4
"""

from __future__ import annotations

import argparse

import torch

from trainers.models import policy_env_params


def policies_parser(description: str) -> argparse.ArgumentParser:
    """A parser with ``policies``, ``--episodes``, ``--seed`` and ``--threads``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("policies", nargs="+", help="policy.pt files or controller names")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=12345, help="the layouts (eval.seed)")
    parser.add_argument("--threads", type=int, default=1)
    return parser


def policies_task(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict:
    """Set ``--threads`` and return the env parameters of the first policy file's task."""
    torch.set_num_threads(args.threads)
    files = [p.partition("+")[0] for p in args.policies if p.partition("+")[0].endswith(".pt")]
    if not files:
        parser.error("give at least one policy.pt: its task is the one every policy runs on")
    return policy_env_params(files[0])

"""``python -m effcov.render --out episode.gif``: a random-policy episode as a GIF."""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Sequence

import numpy as np

from effcov.controllers.random_policy import RandomController
from effcov.params import ACTION_MODES, AGENT_INITS, TaskParams, is_seed
from effcov.render.episode import render_rollout, save_gif, save_png
from effcov.render.frame import DEFAULT_SIZE_PX

logger = logging.getLogger("effcov.render")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m effcov.render",
        description="Render a random-policy episode of one env as a GIF (like the paper's Fig. 1).",
    )
    parser.add_argument("--out", required=True, help="GIF to write, e.g. episode.gif")
    parser.add_argument("--png", default=None, help="also write the last frame as this PNG")
    parser.add_argument(
        "--steps",
        type=int,
        default=TaskParams.max_steps,
        help="episode length (the env's max_steps)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the env and the policy")
    parser.add_argument("--fps", type=float, default=10.0, help="GIF frames per second")
    parser.add_argument("--every", type=int, default=1, help="draw every k-th step")
    parser.add_argument("--size", type=int, default=DEFAULT_SIZE_PX, help="frame side, pixels")
    env = parser.add_argument_group("env parameters (default: the paper's)")
    env.add_argument("--n-agents", type=int)
    env.add_argument("--n-pois", type=int)
    env.add_argument("--workspace-size", type=float)
    env.add_argument("--boundary-size", type=float)
    env.add_argument("--sensing-radius", type=float)
    env.add_argument("--comm-range", type=float)
    env.add_argument("--desired-coverage", type=float)
    env.add_argument("--max-distance", type=float)
    env.add_argument("--action-mode", choices=ACTION_MODES)
    env.add_argument("--agent-init", choices=AGENT_INITS)
    return parser


_ENV_ARGS = (
    "n_agents",
    "n_pois",
    "workspace_size",
    "boundary_size",
    "sensing_radius",
    "comm_range",
    "desired_coverage",
    "max_distance",
    "action_mode",
    "agent_init",
)


def main(argv: Sequence[str] | None = None) -> list[np.ndarray]:
    """Command line: run a random-policy episode on one env and write it as a GIF.

    Args:
        argv (sequence of str, optional): the arguments (default: ``sys.argv[1:]``);
            ``--help`` lists them.

    Returns:
        the frames written.

    Examples:
        >>> main(["--out", "/tmp/episode.gif", "--steps", "3", "--size", "160"])  # doctest: +SKIP
    """
    from effcov.env import EffectiveCoverageEnv

    args = _parser().parse_args(argv)
    if args.steps < 1 or args.every < 1:
        raise SystemExit(f"--steps {args.steps} and --every {args.every} must be >= 1.")
    if not is_seed(args.seed):
        raise SystemExit(f"--seed {args.seed} must be an integer in [0, 2^63).")
    if not (args.fps > 0 and args.size >= 32):
        raise SystemExit(f"--fps {args.fps} must be > 0 and --size {args.size} at least 32.")
    params = {k: getattr(args, k) for k in _ENV_ARGS if getattr(args, k) is not None}
    env = EffectiveCoverageEnv(1, seed=args.seed, max_steps=args.steps, **params)
    start = time.perf_counter()
    rollout = env.rollout(args.steps, policy=RandomController(env.params, seed=args.seed))
    simulated = time.perf_counter()
    frames = render_rollout(rollout, env.params, every=args.every, size_px=args.size)
    drawn = time.perf_counter()
    save_gif(frames, args.out, fps=args.fps)
    if args.png:
        save_png(frames[-1], args.png)
    logger.info(
        "wrote %s (%d frames, %d steps; simulate %.2f s, draw %.2f s, encode %.2f s)%s",
        args.out,
        len(frames),
        rollout.shape[-1],
        simulated - start,
        drawn - simulated,
        time.perf_counter() - drawn,
        f" and {args.png}" if args.png else "",
    )
    return frames


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    main()

"""Env throughput: env-steps per second through ``env.step`` + ``step_mdp`` (the collectors' path).

Each row builds one :class:`effcov.EffectiveCoverageEnv`, resets it, runs warm-up steps (with
``--compile`` the first of them compiles and is not timed), then times enough steps for about
``--seconds`` seconds. A step sets a fixed random action at ``("agents", "action")``, calls
``env.step(td)`` and ``torchrl.envs.utils.step_mdp(td)``. Two fixed actions alternate, one the
reverse of the other (the opposite move in the env's action mode), so the agents shuttle back
and forth around their uniform start: the range graph and the coverage stay typical of an
episode, where one fixed action would drive every agent off to infinity. Episodes are not
reset (the env keeps stepping past T), so the rows time the step alone.

Rows: the paper preset at 1 to 16384 envs, then 1024 envs with more PoIs M and with more
agents N (N > 6 leaves the exact lambda2 lookup table: the connected flag then comes from a
batched graph search, and the ``+lambda2`` rows add ``eigvalsh`` for ``report_lambda2``), then
the observation presets under each ``information`` (``component`` adds the knowledge exchange
of :mod:`effcov.information` and per-agent team features; ``memory`` the last-heard
positions), and ``team_local`` again with a team that is connected throughout (``together``:
started within R of each other, every agent given the same action), where the exchange takes
its closed form.
Columns: env-steps/s (n_envs x steps / s), microseconds per ``step`` call, and nanoseconds per
env-step per N*M agent-PoI pair (the sensing work's unit).

Usage::

    python bench/env_throughput.py                 # the full table (minutes: use a quiet machine)
    python bench/env_throughput.py --quick         # two rows, a smoke test
    python bench/env_throughput.py --only obs      # the rows whose config starts with "obs"
    python bench/env_throughput.py --compile --threads 8
    python bench/env_throughput.py --only "agents N=" --threads 1 --seconds 0.4 --repeats 8
"""

from __future__ import annotations

import argparse
import math
import time

import torch
from machine import machine_line
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp

from effcov import EffectiveCoverageEnv
from effcov.actions import action_to_displacement, displacement_to_action
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY

# (config name, n_envs, env parameters)
ROWS = [
    *[("paper", b, {}) for b in (1, 64, 1024, 4096, 16384)],
    *[(f"pois M={m}", 1024, {"n_pois": m}) for m in (20, 200, 2000)],
    *[(f"agents N={n}", 1024, {"n_agents": n}) for n in (4, 6, 8, 16, 32, 64)],
    *[(f"agents N={n} +lambda2", 1024, {"n_agents": n, "report_lambda2": True}) for n in (16, 64)],
    *[
        (f"obs {o} {i}", 1024, {"observation": o, "information": i})
        for o in ("local", "team", "team_local")
        for i in ("global", "component", "memory")
    ],
    *[
        (f"obs team_local {i} together", 1024, {"observation": "team_local", "information": i})
        for i in ("global", "component", "memory")
    ],
    ("obs position", 1024, {"observation": "position"}),
    ("obs team_plan global", 1024, {"observation": "team_plan", "information": "global"}),
]
QUICK_ROWS = [ROWS[1], ROWS[2]]  # paper at 64 and 1024 envs

WARMUP_STEPS = 5
PROBE_SECONDS = 0.1  # how long the step-time estimate that sizes the timed run takes


def reversed_action(action: torch.Tensor, params) -> torch.Tensor:
    """The action of the opposite move in the env's ``action_mode`` (polar: heading + pi, the
    same distance)."""
    return displacement_to_action(-action_to_displacement(action, params), params)


def run_steps(env, td, actions, n_steps: int):
    """``n_steps`` of action, ``env.step``, ``step_mdp``; returns the last tensordict."""
    for t in range(n_steps):
        td.set(ACTION_KEY, actions[t % 2])
        td = step_mdp(env.step(td))
    return td


def starting_state(env: EffectiveCoverageEnv, together: bool = False) -> tuple:
    """The reset tensordict of ``env`` and the two fixed actions that alternate (seed 0): one
    random action per agent from uniform starts, or, ``together``, one action for the whole
    team from starts within R of each other (a team connected throughout)."""
    n_envs, gen = env.n_envs, torch.Generator().manual_seed(0)
    action = torch.rand(n_envs, env.n_agents, 2, generator=gen) * 2 - 1
    if together:
        action = action[:, :1].expand_as(action).contiguous()
        spread = env.params.comm_range / 4
        corner = torch.rand(n_envs, 1, 2, generator=gen) * (env.params.workspace_size - spread)
        corner = corner + torch.rand(n_envs, env.n_agents, 2, generator=gen) * spread
        td = env.reset(TensorDict({AGENT_POSITION_KEY: corner}, [n_envs]))
    else:
        td = env.reset()
    return td, (action, reversed_action(action, env.params))


def measure(
    n_envs: int,
    params: dict,
    seconds: float,
    compile_dynamics: bool,
    together=False,
    repeats: int = 1,
) -> dict:
    """Time one row: returns n_envs, N, M, the steps of a timed window and the seconds the
    fastest of ``repeats`` windows took (``together``: a team connected throughout)."""
    if compile_dynamics:
        torch._dynamo.reset()  # each row compiles afresh instead of exhausting the recompile limit
    env = EffectiveCoverageEnv(n_envs, seed=0, compile_dynamics=compile_dynamics, **params)
    td, actions = starting_state(env, together)
    td = run_steps(env, td, actions, WARMUP_STEPS)  # with --compile, the first one compiles

    probe_steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < PROBE_SECONDS or probe_steps < 2:
        td = run_steps(env, td, actions, 2)  # keep the action parity
        probe_steps += 2
    per_step = (time.perf_counter() - start) / probe_steps
    n_steps = max(2 * math.ceil(seconds / per_step / 2), 4)

    elapsed = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        td = run_steps(env, td, actions, n_steps)
        elapsed = min(elapsed, time.perf_counter() - start)
    return {
        "n_envs": n_envs,
        "N": env.n_agents,
        "M": env.n_pois,
        "steps": n_steps,
        "seconds": elapsed,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="only a couple of rows")
    parser.add_argument(
        "--compile", action="store_true", help="compile_dynamics=True (torch.compile)"
    )
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    parser.add_argument("--seconds", type=float, default=1.5, help="timed seconds per row")
    parser.add_argument("--only", default="", help="only the rows whose config starts with this")
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="timed windows of --seconds per row; the fastest is reported (robust to other load)",
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats}: at least 1")
    if args.threads is not None:
        torch.set_num_threads(args.threads)

    print(
        f"# Env throughput (env.step + step_mdp){' with compile_dynamics' if args.compile else ''}"
    )
    print()
    print(machine_line())
    print()
    print("| config | n_envs | N | M | env-steps/s | us per step call | ns per env-step per N*M |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    rows = [row for row in (QUICK_ROWS if args.quick else ROWS) if row[0].startswith(args.only)]
    if not rows:
        parser.error(f"--only {args.only!r} matches no row; configs: {[r[0] for r in ROWS]}")
    for config, n_envs, params in rows:
        together = config.endswith("together")
        r = measure(n_envs, params, args.seconds, args.compile, together, args.repeats)
        per_call = r["seconds"] / r["steps"]
        per_pair = per_call / (r["n_envs"] * r["N"] * r["M"])
        print(
            f"| {config} | {r['n_envs']} | {r['N']} | {r['M']} "
            f"| {r['n_envs'] / per_call:,.0f} | {per_call * 1e6:,.1f} | {per_pair * 1e9:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()

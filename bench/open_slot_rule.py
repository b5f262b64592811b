"""A policy of the observation alone behind the connectivity layer, beside learned ones.

The rule ``open_slot`` reads two features of an agent's own observation,
``team_pois_own_order`` and ``team_pois_open`` (the team's work list in its own order, and
whether one more agent still helps each of those PoIs), and heads at full speed for the
first slot that is open, else for its nearest PoI of the list; the connectivity layer
repairs every move. It shows what the inputs of a learned actor allow: no plan and no
teammate's answer, only the agent's own observation. With ``--outer A`` > 0 it also reads
``team_pois_outer`` and takes, among the open slots, the one whose distance from the agent less
A times its distance from the under-covered PoIs' centroid is least (outlying PoIs first);
``--outer 0`` is the first open slot; ``--outlying-agents M`` gives the outlying choice to the
first M agents alone (the others keep the first open slot): how the team's pace grows with the
number of agents that clear outlying PoIs first.

Every policy (``open_slot`` or a ``policy.pt`` trained behind the layer) runs behind the
layer on the test episodes of the first policy file's task (``--radius`` sets the rule's
``env.team_pois_radius``; 0 keeps the file's), with ``N(0, sigma^2)`` added to its action
before the layer for each ``--sigmas``, as in training. Columns: connection rate /
min-steps / return at each sigma.

Usage::

    python bench/open_slot_rule.py <run>/policy.pt open_slot --sigmas 0 0.1
    python bench/open_slot_rule.py <run>/policy.pt open_slot --sigmas 0 --outer 0 0.25 0.5
    python bench/open_slot_rule.py <run>/policy.pt open_slot --sigmas 0 --outer 0.5 \
        --outlying-agents 0 1 2 3 4

(The ``team`` controller has the layer built in: ``python -m trainers.evaluate`` measures it.)
"""

from __future__ import annotations

import torch
from action_noise import NoisyActions
from policy_cli import policies_parser, policies_task
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from effcov.actions import clamp_norm, displacement_to_action, max_step
from effcov.controllers import with_connectivity
from effcov.evaluation import evaluate_policy
from effcov.keys import ACTION_KEY, OBS_KEY
from effcov.observations import feature_start
from effcov.params import TaskParams, make_params
from trainers.evaluate import build_policy

RULE_FEATURES = ["team_pois_own_order", "team_pois_open"]


def first_open_slot(obs: torch.Tensor, params: TaskParams) -> torch.Tensor:
    """The rule's slot per agent ``[...]``: the first slot ``team_pois_open`` marks, else 0."""
    start, k = feature_start("team_pois_open", params), params.n_nearest_pois
    is_open = obs[..., start : start + k] > 0
    return torch.where(is_open.any(-1), is_open.to(torch.uint8).argmax(-1), 0)


def outlying_open_slot(obs: torch.Tensor, params: TaskParams, outer: float) -> torch.Tensor:
    """The open slot per agent ``[...]`` least in distance less ``outer`` times its
    ``team_pois_outer`` (else slot 0)."""
    k = params.n_nearest_pois
    start = feature_start("team_pois_own_order", params)
    opened = feature_start("team_pois_open", params)
    far = feature_start("team_pois_outer", params)
    distance = obs[..., start : start + 3 * k].unflatten(-1, (k, 3))[..., :2].norm(dim=-1)
    is_open = obs[..., opened : opened + k] > 0
    score = (distance - outer * obs[..., far : far + k]).masked_fill(~is_open, float("inf"))
    return torch.where(is_open.any(-1), score.argmin(-1), 0)


def rule_slot(
    obs: torch.Tensor, params: TaskParams, outer: float = 0.0, outlying_agents: int | None = None
) -> torch.Tensor:
    """The rule's slot per agent ``[..., N]``: the first open slot, or with ``outer`` > 0 the
    outlying one (for the first ``outlying_agents`` agents alone if given)."""
    if outer <= 0:
        return first_open_slot(obs, params)
    outlying = outlying_open_slot(obs, params, outer)
    if outlying_agents is None:
        return outlying
    takes = torch.arange(obs.shape[-2], device=obs.device) < outlying_agents
    return torch.where(takes, outlying, first_open_slot(obs, params))


class OpenSlotRule(TensorDictModuleBase):
    """Each agent heads for the first open slot of its own order (else its first slot) at
    full speed, from its observation ``[team_pois_own_order, team_pois_open]`` alone; with
    ``outer`` > 0 for the open slot :func:`outlying_open_slot` takes (observation
    ``[team_pois_own_order, team_pois_open, team_pois_outer]``; for the first
    ``outlying_agents`` agents alone if given)."""

    def __init__(
        self, params: TaskParams, outer: float = 0.0, outlying_agents: int | None = None
    ) -> None:
        super().__init__()
        self.params, self.k, self.outer = params, params.n_nearest_pois, outer
        self.outlying_agents = outlying_agents
        self.slots = feature_start("team_pois_own_order", params)
        self.in_keys, self.out_keys = [OBS_KEY], [ACTION_KEY]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get(OBS_KEY)
        k = self.k
        slots = obs[..., self.slots : self.slots + 3 * k].unflatten(-1, (k, 3))  # offset, deficit
        first = rule_slot(obs, self.params, self.outer, self.outlying_agents)
        offset = slots[..., :2].gather(-2, first[..., None, None].expand(*first.shape, 1, 2))
        move = clamp_norm(offset.squeeze(-2), max_step(self.params))
        return tensordict.set(ACTION_KEY, displacement_to_action(move, self.params))


def main() -> None:
    parser = policies_parser(__doc__.splitlines()[0])
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.0, 0.1])
    parser.add_argument("--radius", type=float, default=0.0)
    parser.add_argument("--outer", type=float, nargs="+", default=[0.0])
    parser.add_argument("--outlying-agents", type=int, nargs="*", default=[])
    args = parser.parse_args()
    if min(args.outer) < 0:
        parser.error(f"--outer {args.outer}: weights must be >= 0")
    env_params = policies_task(parser, args)
    n_agents = env_params["n_agents"]
    if any(not 0 <= m <= n_agents for m in args.outlying_agents):
        parser.error(f"--outlying-agents {args.outlying_agents}: allowed 0..{n_agents}")
    header = [f"sigma {s}: connection / min-steps / return" for s in args.sigmas]
    print("| policy | " + " | ".join(header) + " |")
    print("|---" * (len(header) + 1) + "|")
    rows = [
        (spec, outer, agents)
        for spec in args.policies
        for outer in (args.outer if spec == "open_slot" else [0.0])
        for agents in ((args.outlying_agents or [None]) if outer > 0 else [None])
    ]
    for spec, outer, agents in rows:
        if spec == "open_slot":
            features = RULE_FEATURES + (["team_pois_outer"] if outer > 0 else [])
            rule_params = {**env_params, "observation": features}
            if args.radius > 0:
                rule_params["team_pois_radius"] = args.radius
            task = make_params(**rule_params)
            policy, params = OpenSlotRule(task, outer, agents), rule_params
        elif spec.partition("+")[0].endswith(".pt"):
            policy, params = build_policy(spec.partition("+")[0], env_params, safety=False)
            task = make_params(**params)
        else:
            parser.error(f"policy {spec!r}: allowed are open_slot and policy.pt files")
        cells = []
        for sigma in args.sigmas:
            noisy = with_connectivity(NoisyActions(policy, sigma, seed=0), task)
            metrics, _ = evaluate_policy(noisy, params, episodes=args.episodes, seed=args.seed)
            cells.append(
                f"{float(metrics['connection_rate'].mean()):.3f} / "
                f"{float(metrics['min_steps'].mean()):.2f} / {float(metrics['return'].mean()):.1f}"
            )
        label = f"{spec} outer={outer}" if outer > 0 else spec
        if agents is not None:
            label += f" agents={agents}"
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

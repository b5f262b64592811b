"""Where a learned choice actor departs from the open-slot rule, and what that costs its team.

For a ``model=pointer_choice`` policy with ``team_pois_open`` in its observation, run behind
the connectivity layer on the trainers' test episodes:

- the agreement table: over the agent-steps with a PoI in view, the share whose likeliest slot
  is the rule's (:func:`open_slot_rule.first_open_slot`: the first open slot, else the
  first), and of the others, the share where the learned slot is closed (enough teammates are
  nearer to it) while an open one is in view, or a later open slot;
- the deviation table: the team with the agents of each ``--deviate`` set switched to the
  rule's slot (the others keep the learned choice; the waypoint around the slot stays the
  learned one), its connection rate, min-steps and return with deterministic actions, and
  its return with sampled actions (as in training: the learner's objective, before shaping),
  the mean of ``--samples`` seeded runs, and where the run's ``.hydra/config.yaml`` lies
  beside the policy file, the learner's own discounted return of those sampled runs (its
  reward, :func:`trainers.reward.learner_reward`, at the end of training);
- the line table: every agent's logit of the rule's slot raised by each ``--bonus``, the
  same columns: the return along the line from the learned choice to the rule's.

If a single agent's switch improves the team, the learned joint choice is not a local optimum
of the return: the objective would reward the rule, and the learner has not found it.
``--outer A`` > 0 takes the rule that clears outlying PoIs first
(:func:`open_slot_rule.outlying_open_slot`, for a policy with ``team_pois_outer`` in view)
instead of the first open slot.

Usage::

    python bench/choice_vs_rule.py <run>/policy.pt --deviate none 0 0,1 all --bonus 0.5 1 2 4
    python bench/choice_vs_rule.py <run>/policy.pt --deviate none --bonus 1 2 4 --outer 0.5
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from omegaconf import OmegaConf
from open_slot_rule import rule_slot
from policy_cli import policies_parser, policies_task

from effcov.evaluation import evaluate_policy
from effcov.keys import OBS_KEY
from effcov.observations import feature_start
from effcov.params import make_params
from trainers.evaluate import build_policy
from trainers.models import PointerActorNet
from trainers.reward import learner_reward


class RuleSwitch:
    """A forward hook on the choice actor's :class:`PointerActorNet`: the agents in
    ``self.agents`` (indices along the agent dimension; empty: none) get ``self.bonus`` added
    to the logit of the rule's slot (:func:`open_slot_rule.rule_slot`; ``inf``: they take it)."""

    def __init__(self, params, outer: float = 0.0) -> None:
        self.params, self.agents, self.bonus, self.outer = params, [], math.inf, outer

    def __call__(self, module, inputs, output):
        if not self.agents:
            return output
        pre, logits = output
        rule = torch.nn.functional.one_hot(
            rule_slot(inputs[0], self.params, self.outer), logits.shape[-1]
        )
        if math.isinf(self.bonus):
            pushed = torch.where(rule.bool(), 0.0, -torch.inf).to(logits)
        else:
            pushed = logits + self.bonus * rule
        switched = torch.zeros(logits.shape[-2], dtype=torch.bool)
        switched[self.agents] = True
        return pre, torch.where(switched[:, None], pushed, logits)


def agreement(
    net: PointerActorNet, obs: torch.Tensor, params, outer: float = 0.0
) -> dict[str, float]:
    """Shares of the agent-steps with a PoI in view where the learned likeliest slot is the
    rule's, a closed slot while an open one is in view, or a later open slot."""
    k = params.n_nearest_pois
    with torch.no_grad():
        learned = net(obs)[1].argmax(-1)
    slots = feature_start("team_pois_own_order", params)
    in_view = obs[..., slots : slots + 3 * k].abs().sum(-1) > 0
    flags = feature_start("team_pois_open", params)
    is_open = obs[..., flags : flags + k] > 0
    learned_open = is_open.gather(-1, learned[..., None]).squeeze(-1)
    differs = learned != rule_slot(obs, params, outer)
    shares = {
        "agree": ~differs,
        "closed while one is open": differs & is_open.any(-1) & ~learned_open,
        "a later open slot": differs & learned_open,
    }
    return {name: float(mask[in_view].float().mean()) for name, mask in shares.items()}


def learner_return(rollout, params, algo) -> float:
    """The mean over episodes of the learner's discounted return (its reward at the end of
    training, the agents' mean)."""
    reward = learner_reward(rollout, params, algo, frames=int(algo.total_frames))
    reward = reward.squeeze(-1).mean(-1)  # [B, T]
    discount = algo.gamma ** torch.arange(reward.shape[-1], dtype=reward.dtype)
    return float((reward * discount).sum(-1).mean())


def parse_agents(spec: str, n_agents: int) -> list[int]:
    """``none`` | ``all`` | comma-separated agent indices."""
    if spec == "none":
        return []
    if spec == "all":
        return list(range(n_agents))
    agents = [int(i) for i in spec.split(",") if i.isdigit()]
    if len(agents) != len(spec.split(",")) or any(i >= n_agents for i in agents):
        raise ValueError(f"--deviate {spec!r}: allowed are none, all or agents 0..{n_agents - 1}")
    return agents


def main() -> None:
    parser = policies_parser(__doc__.splitlines()[0])
    parser.add_argument("--deviate", nargs="+", default=["none", "0", "all"])
    parser.add_argument("--bonus", type=float, nargs="*", default=[0.5, 1, 2, 4])
    parser.add_argument("--samples", type=int, default=3, help="sampled runs per row")
    parser.add_argument("--outer", type=float, default=0.0, help="the outlying rule's weight")
    args = parser.parse_args()
    env_params = policies_task(parser, args)
    policy, params = build_policy(args.policies[0], env_params, safety=True)
    task = make_params(**params)
    net = next((m for m in policy.modules() if isinstance(m, PointerActorNet)), None)
    if net is None or not net.choice or "team_pois_open" not in task.observation_features:
        parser.error("the policy needs model=pointer_choice and team_pois_open")
    if args.outer < 0 or (args.outer > 0 and "team_pois_outer" not in task.observation_features):
        parser.error(f"--outer {args.outer}: >= 0, and > 0 needs team_pois_outer in view")
    switch = RuleSwitch(task, args.outer)
    net.register_forward_hook(switch)
    try:
        deviations = [parse_agents(spec, task.n_agents) for spec in args.deviate]
    except ValueError as error:
        parser.error(str(error))
    run = dict(episodes=args.episodes, seed=args.seed)
    config = Path(args.policies[0].partition("+")[0]).parent / ".hydra" / "config.yaml"
    algo = OmegaConf.load(config).algo if config.exists() else None

    _, rollout = evaluate_policy(policy, params, **run)
    shares = agreement(net, rollout.get(OBS_KEY), task, args.outer)
    print("| " + " | ".join(shares) + " |")
    print("|---" * len(shares) + "|")
    print("| " + " | ".join(f"{v:.3f}" for v in shares.values()) + " |")
    print()

    def row(label: str) -> str:
        metrics, _ = evaluate_policy(policy, params, **run)
        sampled, learner = [], []
        for sample in range(args.samples):
            torch.manual_seed(sample)
            noisy, rollout = evaluate_policy(policy, params, deterministic=False, **run)
            sampled.append(float(noisy["return"].mean()))
            if algo is not None:
                learner.append(learner_return(rollout, task, algo))
        extra = f" {sum(learner) / len(learner):.3f} |" if learner else ""
        return (
            f"| {label} | {float(metrics['connection_rate'].mean()):.3f} | "
            f"{float(metrics['min_steps'].mean()):.2f} | {float(metrics['return'].mean()):.2f} | "
            f"{sum(sampled) / len(sampled):.2f} |" + extra
        )

    columns = "| connection | min-steps | return | sampled return |"
    if algo is not None:
        columns += " learner's sampled return |"
    width = columns.count("|")
    print("| agents on the rule " + columns)
    print("|---" * width + "|")
    for spec, agents in zip(args.deviate, deviations, strict=True):
        switch.agents = agents
        print(row(spec))
    print()
    print("| every agent, bonus on the rule's logit " + columns)
    print("|---" * width + "|")
    switch.agents = list(range(task.n_agents))
    for bonus in args.bonus:
        switch.bonus = bonus
        print(row(f"{bonus:g}"))


if __name__ == "__main__":
    main()

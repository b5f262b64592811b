"""How policies hold up when Gaussian noise is added to their actions: one row per policy.

Runs each policy (a ``policy.pt``, optionally ``+connectivity``, or a controller name such as
``team``) deterministically on the trainers' test episodes (``--episodes`` seeded layouts,
``--seed`` as ``eval.seed``) of the task the first policy file was trained on, with
``N(0, sigma^2)`` added to every action entry after the policy (and after its connectivity
layer, if any) and clipped to [-1, 1], for each ``--sigmas``. With ``--correlation rho``
the agents' noises are correlated: ``sqrt(rho) z + sqrt(1 - rho) e_i``, one ``z`` per env
and action dimension shared by the team (rho = 1 moves the whole team together). Columns:
connection rate and min-steps at each sigma. A policy trained with exploration noise of
about sigma is optimised for its behaviour under that noise, not for the noise-free test.

Usage::

    python bench/action_noise.py <run>/policy.pt team --sigmas 0 0.02 0.05 0.1
    python bench/action_noise.py <run>/policy.pt team --sigmas 0.1 --correlation 0.9
"""

from __future__ import annotations

import torch
from policy_cli import policies_parser, policies_task
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from effcov.evaluation import evaluate_policy
from effcov.keys import ACTION_KEY
from trainers.evaluate import build_policy


class NoisyActions(TensorDictModuleBase):
    """``policy``'s action plus seeded ``N(0, sigma^2)`` noise, correlated ``correlation``
    between the agents of an env, clipped to the action box."""

    def __init__(self, policy, sigma: float, seed: int, correlation: float = 0.0) -> None:
        super().__init__()
        self.policy, self.sigma, self.correlation = policy, sigma, correlation
        self.in_keys, self.out_keys = list(getattr(policy, "in_keys", [])), [ACTION_KEY]
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = self.policy(tensordict).get(ACTION_KEY)
        own = torch.randn(action.shape, generator=self.generator)
        shared = torch.randn(*action.shape[:-2], 1, action.shape[-1], generator=self.generator)
        rho = self.correlation
        noise = (rho**0.5 * shared + (1.0 - rho) ** 0.5 * own) * self.sigma
        return tensordict.set(ACTION_KEY, (action + noise).clamp(-1.0, 1.0))


def main() -> None:
    parser = policies_parser(__doc__.splitlines()[0])
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.0, 0.02, 0.05, 0.1])
    parser.add_argument("--correlation", type=float, default=0.0)
    args = parser.parse_args()
    if not 0.0 <= args.correlation <= 1.0:
        parser.error(f"--correlation={args.correlation}; allowed: 0 <= rho <= 1")
    env_params = policies_task(parser, args)
    header = [f"sigma {s}: connection / min-steps" for s in args.sigmas]
    print("| policy | " + " | ".join(header) + " |")
    print("|---" * (len(header) + 1) + "|")
    for spec in args.policies:
        policy, params = build_policy(spec, env_params, safety=False)
        cells = []
        for sigma in args.sigmas:
            noisy = NoisyActions(policy, sigma, seed=0, correlation=args.correlation)
            metrics, _ = evaluate_policy(noisy, params, episodes=args.episodes, seed=args.seed)
            connection = float(metrics["connection_rate"].mean())
            cells.append(f"{connection:.3f} / {float(metrics['min_steps'].mean()):.2f}")
        print(f"| {spec} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

"""MAPPO started from the open-slot rule: does PPO keep a better policy once it has it?

Trains ``python -m trainers.mappo`` with the given overrides, except that the choice actor
(``model=pointer_choice``, depth 2, a shared actor, ``team_pois_open`` in the observation)
starts from weights set by hand so that its likeliest slot is the rule of
``bench/open_slot_rule.py``: the first open slot, else the first (:func:`open_slot_weights`;
the hidden units it does not use keep their initialisation). With
``algo.actor_warmup_frames`` the value learns first. The run is written to ``--run-dir``
like any run (its tests, ``summary.json``, ``policy.pt``); ``algo.total_frames=0`` measures
the starting policy. A diagnostic, not a learned result: the actor starts at the answer.

Usage::

    OBS=[own_position,agents_in_range,team_centroid,team_pois_own_order,team_pois_open]
    python bench/ppo_from_open_slot.py --run-dir /tmp/from_rule +experiment=cca_safe \\
        "env.observation=$OBS" env.team_pois_radius=3 model=pointer_choice \\
        algo.actor_warmup_frames=614400
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

import trainers.mappo as mappo
from effcov.observations import feature_start
from trainers.models import PointerActorNet

CONF = Path(__file__).resolve().parents[1] / "conf"


@torch.no_grad()
def open_slot_weights(actor: torch.nn.Module, params, margin: float = 36.0) -> torch.nn.Module:
    """Set ``actor``'s MLP so that slot k's logit is about ``margin / 2 - k / 2`` where
    ``team_pois_open`` marks slot k and ``-margin / 2 - k / 2`` where it does not (hidden unit
    k reads that flag through both tanh layers), and the free correction is 0."""
    net = next(m for m in actor.modules() if isinstance(m, PointerActorNet))
    if not net.choice or "team_pois_open" not in params.observation_features:
        raise ValueError("open_slot_weights needs model=pointer_choice and team_pois_open.")
    k, start = net.n_slots, feature_start("team_pois_open", params)
    layers = dict(net.mlp.named_parameters())
    w1, b1 = layers["params.0.weight"], layers["params.0.bias"]
    w2, b2 = layers["params.2.weight"], layers["params.2.bias"]
    w3, b3 = layers["params.4.weight"], layers["params.4.bias"]
    if w1.dim() != 2 or "params.6.weight" in layers:
        raise ValueError("open_slot_weights needs a shared actor of depth 2 (algo.depth=2).")
    gain = margin / (2.0 * math.tanh(2.0 * math.tanh(1.0)))
    for slot in range(k):
        w1[slot].zero_()
        w1[slot, start + slot], b1[slot] = 2.0, -1.0  # tanh(+-1): open or not
        w2[slot].zero_()
        w2[slot, slot], b2[slot] = 2.0, 0.0
        w3[slot, :k].zero_()
        w3[slot, slot], b3[slot] = gain, -0.5 * slot  # the first open slot wins
    w3[k:].zero_()
    b3[k:].zero_()
    return actor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run-dir", type=Path, required=True)
    parser.add_argument(
        "--margin",
        type=float,
        default=36.0,
        help="logit of an open slot less a closed one's (36: P(closed) ~ 1e-16; 4: ~ 0.02)",
    )
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/mappo.yaml")
    args = parser.parse_args()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("mappo", overrides=args.overrides)
    build = mappo.make_stochastic_actor
    mappo.make_stochastic_actor = lambda env, **kw: open_slot_weights(
        build(env, **kw), env.params, args.margin
    )
    summary = mappo.train(cfg, args.run_dir)
    keys = ("coverage_rate", "connection_rate", "min_steps")
    print("| run | frames | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 2) + "|")
    cells = " | ".join(f"{summary[k]['mean']:.3f}" for k in keys)
    print(f"| {args.run_dir} | {summary['frames']} | {cells} |")


if __name__ == "__main__":
    main()

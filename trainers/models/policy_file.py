"""Policy files: a trained actor with what rebuilds it (``policy.pt``), read as tensors and plain
data only (``torch.load(weights_only=True)``: no code runs)."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict.nn import TensorDictSequential
from torch import nn

from effcov.files import atomic_path
from trainers.models.actors import make_actor, make_stochastic_actor
from trainers.models.slot_choice import make_slot_choice


def save_policy(path: str | Path, actor: nn.Module, env_params: dict, model: dict) -> None:
    """Write a trained actor that :func:`load_policy` rebuilds (atomically)."""
    with atomic_path(path) as tmp:
        torch.save({"env": env_params, "model": model, "state_dict": actor.state_dict()}, tmp)


def load_policy(path: str | Path, env) -> TensorDictSequential:
    """Rebuild the actor saved by :func:`save_policy` for ``env`` (the same observation; the
    same N and M for MLP actors, any for set actors)."""
    payload = torch.load(path, map_location=env.device, weights_only=True)
    model = dict(payload["model"])
    builders = {
        "maddpg": make_actor,
        "mappo": make_stochastic_actor,
        "masac": make_stochastic_actor,
        "rollout_choice": make_slot_choice,
    }
    build = builders[model.pop("family", "maddpg")]
    actor = build(env, **model)
    # the action box's bounds are the env's (rebuilt above for its N), not learned weights
    weights = {k: v for k, v in payload["state_dict"].items() if not k.endswith(_BOUNDS)}
    missing, unexpected = actor.load_state_dict(weights, strict=False)
    if unexpected or any(not k.endswith(_BOUNDS) for k in missing):
        raise ValueError(f"policy {path}: weights do not fit ({missing=}, {unexpected=}).")
    return actor


_BOUNDS = ("action_low", "action_high")


def policy_env_params(path: str | Path) -> dict:
    """The env parameters a saved policy was trained on."""
    return torch.load(path, map_location="cpu", weights_only=True)["env"]

"""A trained policy for a robot: ``python -m trainers.export policy=<run>/policy.pt format=onnx``.

Writes one agent's actor (the agents share its weights, ``algo.share_actor``) as an ONNX graph,
``<policy>.onnx``: input ``observation`` [batch, O] (float32, the agent's own observation, the
features in the order ``<policy>.onnx.json`` lists), output ``action`` [batch, 2] (float32, in
the action box; its meaning, ``action_mode``, is in the JSON too). The JSON holds what a robot
needs to build the observation: the features with their slices, the scales the network divides
by (applied inside the graph) and the task's parameters.

What exports: the flat MLP actors (``model=mlp``) of every algorithm, deterministic (MADDPG,
MATD3) or the deterministic action of a stochastic one (MAPPO, MASAC: ``tanh`` of the mean).
What does not: the connectivity layer (it reads every agent's position and plans for the team,
so a robot team running it needs that exchange), and every actor but the flat MLP ones (set,
teammates, gnn, pointer, pointer_choice, rollout_choice).
Each robot computes its own observation from what reaches it over its links
(``env.information``), then runs the graph.

Examples:
    >>> # python -m trainers.export policy=outputs/runs/<date>/<time>_cca/policy.pt format=onnx
"""

from __future__ import annotations

import copy
import json
import logging
import sys
import warnings
from pathlib import Path

import torch
from torch import nn
from torchrl.modules import MultiAgentMLP

from effcov import EffectiveCoverageEnv
from effcov.files import atomic_path, write_text
from effcov.keys import ACTION_KEY, OBS_KEY
from effcov.observations import feature_size
from trainers.models import load_policy
from trainers.models.common import InputScale
from trainers.models.policy_file import read_policy_file

log = logging.getLogger(__name__)

FORMATS = ("onnx",)
"""The formats :func:`export` writes."""


class AgentActor(nn.Module):
    """One agent's deterministic action from its own observation: [B, O] -> [B, 2].

    Examples:
        >>> low, high = torch.tensor([0.0, 0.0]), torch.tensor([2.0, 2.0])
        >>> actor = AgentActor(torch.ones(2), nn.Identity(), low, high)
        >>> actor(torch.zeros(1, 2)).tolist()  # tanh(0): the middle of the box
        [[1.0, 1.0]]
    """

    def __init__(self, scale: torch.Tensor, mlp: nn.Module, low, high) -> None:
        super().__init__()
        self.register_buffer("inv_scale", 1.0 / scale.float())
        self.mlp = mlp
        self.register_buffer("center", (high + low) / 2)
        self.register_buffer("radius", (high - low) / 2)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        pre = self.mlp(observation * self.inv_scale)[..., :2]
        return self.center + self.radius * torch.tanh(pre)


def agent_actor(path: Path) -> tuple[AgentActor, EffectiveCoverageEnv, dict]:
    """The :class:`AgentActor` of agent 0 of the policy file ``path``, its env and the file's
    payload; a ValueError says what does not export.

    Examples:
        >>> import tempfile
        >>> from trainers.models import make_actor, save_policy
        >>> env, path = EffectiveCoverageEnv(n_envs=1, seed=0), Path(tempfile.mkdtemp()) / "p.pt"
        >>> save_policy(path, make_actor(env, 8, 1, True), vars(env.params), {"hidden_units": 8,
        ...             "depth": 1, "share_params": True})
        >>> agent_actor(path)[0](torch.zeros(3, 2)).shape  # agent 0's actor: [B, O] -> [B, 2]
        torch.Size([3, 2])
    """
    payload = read_policy_file(path)
    model = payload["model"]
    if model.get("architecture", "mlp") != "mlp" or model.get("family") == "rollout_choice":
        raise ValueError(
            f"{path}: a {model.get('architecture', model.get('family'))} policy does not export; "
            "the flat MLP actors (model=mlp) of every algorithm do."
        )
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **payload["env"])
    policy = load_policy(path, env)
    net = next(
        m for m in policy.modules() if isinstance(m, nn.Sequential) and isinstance(m[0], InputScale)
    )
    scale_module, shared = net[0], net[1]
    if isinstance(shared, MultiAgentMLP):
        raise ValueError(f"{path}: one actor per agent (share_actor=false) does not export.")
    mlp = copy.deepcopy(shared).to("cpu")  # the MLP every agent shares
    box = env.full_action_spec_unbatched[ACTION_KEY].space
    actor = AgentActor(1.0 / scale_module.inv_scale, mlp, box.low[0], box.high[0])
    return actor.eval(), env, payload


def observation_layout(env: EffectiveCoverageEnv) -> list[dict]:
    """The observation's features in order, each with its slice of the vector.

    Examples:
        >>> features = ["own_position", "team_centroid"]
        >>> env = EffectiveCoverageEnv(n_envs=1, seed=0, observation=features)
        >>> observation_layout(env)[1]
        {'feature': 'team_centroid', 'start': 2, 'stop': 4}
    """
    layout, start = [], 0
    for name in env.params.observation_features:
        size = feature_size(name, env.params)
        layout.append({"feature": name, "start": start, "stop": start + size})
        start += size
    return layout


def export(path: str | Path, fmt: str = "onnx") -> Path:
    """Write the policy file ``path``'s actor as ``.onnx`` beside it (``policy.pt`` gives
    ``policy.onnx``) and its interface as ``policy.onnx.json``; a policy trained behind a safety
    layer gets a warning: the graph is the actor alone.

    Examples:
        >>> # python -m trainers.export policy=<run>/policy.pt format=onnx
        >>> export("policy.pt", fmt="tflite")
        Traceback (most recent call last):
        ...
        ValueError: format='tflite' is not one of ('onnx',).
    """
    if fmt not in FORMATS:
        raise ValueError(f"format={fmt!r} is not one of {FORMATS}.")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy={str(path)!r}: no such file (a trainer's <run>/policy.pt).")
    actor, env, payload = agent_actor(path)
    layer = payload["model"].get("safety")
    if layer is not None:
        log.warning(
            "%s was trained and tested behind the %s layer; the exported graph is its actor "
            "alone: run the layer on the robot too (effcov.controllers.with_connectivity).",
            path, layer,
        )  # fmt: skip
    width = env.observation_spec[OBS_KEY].shape[-1]
    out = path.with_suffix(".onnx")
    with atomic_path(out) as tmp, warnings.catch_warnings():  # a failed export leaves no file
        # the TorchScript exporter: exact for these MLPs and needs no onnxscript, whose
        # torch.export-based successor prints a page of notes on every export
        warnings.filterwarnings(
            "ignore", "You are using the legacy TorchScript", DeprecationWarning
        )
        torch.onnx.export(
            actor,
            (torch.zeros(1, width),),
            str(tmp),
            input_names=["observation"],
            output_names=["action"],
            dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
            dynamo=False,
        )
    info = {
        "input": {"name": "observation", "width": width, "features": observation_layout(env)},
        "output": {"name": "action", "width": 2, "action_mode": env.params.action_mode},
        "scale": (1.0 / actor.inv_scale).tolist(),
        "model": payload["model"],
        "task": payload["env"],
    }
    write_text(out.with_name(out.name + ".json"), json.dumps(info, indent=1, default=str))
    return out


def main(argv: list[str]) -> None:
    """The command line: ``policy=<policy.pt> [format=onnx]``.

    Examples:
        >>> # python -m trainers.export policy=outputs/runs/<date>/<time>_cca/policy.pt
    """
    args = dict(arg.split("=", 1) for arg in argv if "=" in arg)
    unknown = set(args) - {"policy", "format"} or [a for a in argv if "=" not in a]
    if unknown or "policy" not in args:
        raise SystemExit(
            "usage: python -m trainers.export policy=<run>/policy.pt [format=onnx]"
            + (f" (unknown: {sorted(unknown)})" if unknown else "")
        )
    try:
        print(export(args["policy"], args.get("format", "onnx")))
    except ValueError as error:  # bad input: one line, not a traceback
        raise SystemExit(f"error: {error}") from None


if __name__ == "__main__":
    main(sys.argv[1:])

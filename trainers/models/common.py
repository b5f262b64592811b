"""What every model family shares: the architecture and critic names, the checks of a model
config, input scaling and small output layers."""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP

CHOICE_KEYS = ("correction", "mask_covered", "choice_logits")
"""The ``model`` keys that ``pointer_choice`` alone sets."""


def check_model(model) -> None:
    """Raise a ValueError naming the key where a ``model`` config sets a key of another
    architecture: the :data:`CHOICE_KEYS` are for ``pointer_choice`` alone, and it needs them.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> check_model(OmegaConf.create({"architecture": "mlp", "correction": None,
        ...     "mask_covered": True, "choice_logits": None}))
        Traceback (most recent call last):
        ...
        ValueError: model.mask_covered=True is for model=pointer_choice alone (got model=mlp).
    """
    for key in CHOICE_KEYS:
        if (model[key] is None) != (model.architecture != "pointer_choice"):
            raise ValueError(
                f"model.{key}={model[key]} is for model=pointer_choice alone "
                f"(got model={model.architecture})."
            )


CHOICE_LOGITS = ("flat", "per_slot")
"""How a choice actor's logits are made: ``model.choice_logits``."""


CRITICS = ("flat", "set")
"""``model.critic``: the critic or value used in training (``set``, with ``model=set`` only:
:class:`~trainers.models.set.SetSumQ` for MADDPG, :class:`~trainers.models.set.SetTeamValue`
for MAPPO)."""


def check_critic(critic: str, architecture: str) -> None:
    if critic not in CRITICS or (critic == "set" and architecture != "set"):
        raise ValueError(
            f"model.critic={critic!r}: allowed are {CRITICS}, and set only with model=set."
        )


class InputScale(nn.Module):
    """Divides its input by a fixed per-entry scale (a buffer, saved with the network)."""

    def __init__(self, scale: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("inv_scale", 1.0 / scale.float())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.inv_scale


def shrink_output_layer(mlp: MultiAgentMLP, factor: float = 0.01) -> None:
    """Scale the last layer's initial weights and biases by ``factor``."""
    params = dict(mlp.named_parameters())
    last = max({name.rsplit(".", 2)[-2] for name in params}, key=int)
    with torch.no_grad():
        for name, value in params.items():
            if name.rsplit(".", 2)[-2] == last:
                value.mul_(factor)


def small_output_mlp(in_features: int, hidden_units: int, depth: int) -> MLP:
    """A ReLU MLP to one output whose last layer starts 100x smaller (Q near 0 at first)."""
    mlp = MLP(
        in_features=in_features,
        out_features=1,
        depth=depth,
        num_cells=hidden_units,
        activation_class=nn.ReLU,
    )
    with torch.no_grad():
        mlp[-1].weight.mul_(0.01)
        mlp[-1].bias.mul_(0.01)
    return mlp

"""What every model family shares: the architecture and critic names, the checks of a model
config, input scaling and small output layers."""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP

CHOICE_KEYS = ("correction", "mask_covered", "choice_logits")
"""The ``model`` keys that ``pointer_choice`` alone sets."""

ACTOR_MODEL_KEYS = (*CHOICE_KEYS, "rounds")
"""The ``model`` keys an actor is built with where its architecture sets them (``rounds``:
``gnn`` alone)."""


def model_actor_settings(model) -> dict:
    """The :data:`ACTOR_MODEL_KEYS` that ``model`` sets (not None), for the actor builders.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> model_actor_settings(OmegaConf.create({"architecture": "gnn", "correction": None,
        ...     "mask_covered": None, "choice_logits": None, "rounds": 2}))
        {'rounds': 2}
    """
    return {key: model[key] for key in ACTOR_MODEL_KEYS if model[key] is not None}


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
    choice = model.architecture == "pointer_choice"
    for key in CHOICE_KEYS:
        if choice and model[key] is None:
            raise ValueError(
                f"model=pointer_choice needs model.{key} (conf/model/pointer_choice.yaml)."
            )
        if not choice and model[key] is not None:
            raise ValueError(
                f"model.{key}={model[key]} is for model=pointer_choice alone "
                f"(got model={model.architecture})."
            )
    rounds = model.get("rounds")
    if model.architecture == "gnn" and rounds is None:
        raise ValueError("model=gnn needs model.rounds, an integer >= 1 (rounds of messages).")
    if model.architecture != "gnn" and rounds is not None:
        raise ValueError(f"model.rounds={rounds} is for model=gnn alone.")
    whole = isinstance(rounds, int) and not isinstance(rounds, bool)
    if rounds is not None and not (whole and rounds >= 1):
        raise ValueError(f"model.rounds={rounds}: rounds of message passing, an integer >= 1.")


CHOICE_LOGITS = ("flat", "per_slot")
"""How a choice actor's logits are made: ``model.choice_logits``."""


CRITICS = ("flat", "set")
"""``model.critic``: the critic or value used in training (``set``, with ``model=set`` only:
:class:`~trainers.models.set.SetSumQ` for MADDPG, :class:`~trainers.models.set.SetTeamValue`
for MAPPO)."""


def check_critic(critic: str, architecture: str) -> None:
    """Raise a ValueError naming ``model.critic`` unless it is one of :data:`CRITICS` (``set``
    with ``architecture="set"`` alone).

    Examples:
        >>> check_critic("set", "mlp")
        Traceback (most recent call last):
        ...
        ValueError: model.critic='set': allowed are ('flat', 'set'), and set only with model=set.
    """
    if critic not in CRITICS or (critic == "set" and architecture != "set"):
        raise ValueError(
            f"model.critic={critic!r}: allowed are {CRITICS}, and set only with model=set."
        )


def _logistic_tanh(x: torch.Tensor) -> torch.Tensor:
    return torch.sigmoid(x * 2.0).mul_(2.0).sub_(1.0)


class _LogisticTanh(torch.autograd.Function):
    """tanh(x) = 2 sigmoid(2x) - 1, with tanh's own backward 1 - y^2 on the saved output.

    ``forward`` takes ``ctx`` itself: a function with a separate ``setup_context`` binds its
    arguments through ``inspect.signature`` at every call (tens of microseconds)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor) -> torch.Tensor:
        y = _logistic_tanh(x)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (y,) = ctx.saved_tensors
        return torch.ops.aten.tanh_backward(grad, y)


class _VmapLogisticTanh(torch.autograd.Function):
    """:class:`_LogisticTanh` under ``vmap`` (MultiAgentMLP's unshared networks), which needs
    ``setup_context`` for its generated batching rule."""

    generate_vmap_rule = True

    @staticmethod
    def forward(x: torch.Tensor) -> torch.Tensor:
        return _logistic_tanh(x)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        ctx.save_for_backward(output)

    backward = staticmethod(_LogisticTanh.backward)


class Tanh(nn.Module):
    """The hidden layers' tanh, computed as ``2 sigmoid(2x) - 1``: PyTorch's CPU sigmoid
    kernel runs about twice as fast as its tanh (``bench/activation.py``); the two agree to
    2e-7. The actions' squash stays ``torch.tanh``.

    Examples:
        >>> x = torch.linspace(-5, 5, 11)
        >>> bool((Tanh()(x) - torch.tanh(x)).abs().max() < 1e-6)
        True
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # under vmap x is a wrapper that may track gradients unseen
        if torch._C._functorch.is_functorch_wrapped_tensor(x):
            return _VmapLogisticTanh.apply(x) if torch.is_grad_enabled() else _logistic_tanh(x)
        if x.requires_grad:
            return _LogisticTanh.apply(x)
        return _logistic_tanh(x)


class InputScale(nn.Module):
    """Divides its input by a fixed per-entry scale (a buffer, saved with the network).

    Examples:
        >>> InputScale(torch.tensor([2.0, 4.0]))(torch.ones(2)).tolist()
        [0.5, 0.25]
    """

    def __init__(self, scale: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("inv_scale", 1.0 / scale.float())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.inv_scale


def shrink_output_layer(mlp: MLP | MultiAgentMLP, factor: float = 0.01) -> None:
    """Scale the last layer's initial weights and biases (every agent's) by ``factor``.

    Examples:
        >>> mlp = MLP(in_features=3, out_features=1, depth=1, num_cells=4)
        >>> first, last = mlp[0].weight.clone(), mlp[-1].weight.clone()
        >>> shrink_output_layer(mlp, factor=0.5)
        >>> torch.equal(mlp[0].weight, first), torch.allclose(mlp[-1].weight, 0.5 * last)
        (True, True)
    """
    params = dict(mlp.named_parameters())
    last = max({name.rsplit(".", 2)[-2] for name in params}, key=int)
    with torch.no_grad():
        for name, value in params.items():
            if name.rsplit(".", 2)[-2] == last:
                value.mul_(factor)


def small_output_mlp(
    in_features: int,
    hidden_units: int,
    depth: int,
    out_features: int = 1,
    activation_class: type[nn.Module] = nn.ReLU,
) -> MLP:
    """An MLP (ReLU by default, to one output) whose last layer starts 100x smaller: outputs
    near 0 at first (Q values, or an actor's first actions).

    Examples:
        >>> mlp = small_output_mlp(3, 8, 1)
        >>> bool(mlp(torch.ones(3)).abs() < 0.1)
        True
    """
    mlp = MLP(
        in_features=in_features,
        out_features=out_features,
        depth=depth,
        num_cells=hidden_units,
        activation_class=activation_class,
    )
    shrink_output_layer(mlp)
    return mlp

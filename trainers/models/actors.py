"""Decentralised actors of every family: deterministic (MADDPG, MATD3) and stochastic (MAPPO,
MASAC).

* Actor ``mu_i(o_i)``: an MLP on each agent's own ``("agents", "observation")`` (one
  :class:`~torchrl.modules.MLP` that every agent shares, or a
  :class:`~torchrl.modules.MultiAgentMLP` of one network per agent) (divided by
  :func:`effcov.observations.observation_scale`), giving pre-activations ``("agents", "param")``
  that a :class:`~torchrl.modules.TanhModule` squashes into the action box. Agent i's action
  depends on o_i only. The output layers start 100x smaller than PyTorch's default, so a fresh
  actor outputs actions near 0 (a short step; a hover in the cartesian modes) instead of a
  saturated drift towards the boundary.
* :func:`make_stochastic_actor`: the same network giving the location of a
  :class:`~torchrl.modules.TanhNormal`, with a learned state-independent spread that has a
  floor (MAPPO), or a spread that depends on the observation (MASAC).

The network of an architecture comes from :data:`ACTOR_NETS` (``mlp``, ``teammates``, ``set``,
``gnn``) or, for the pointer families, from :mod:`trainers.models.pointer`.
"""

from __future__ import annotations

import dataclasses
import math

from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP, ProbabilisticActor, TanhModule, TanhNormal

from effcov.keys import (
    ACTION_KEY,
    CHOICE_LOGITS_KEY,
    LOC_KEY,
    LOG_PROB_KEY,
    OBS_KEY,
    PARAM_KEY,
    SCALE_KEY,
)
from effcov.observations import (
    feature_size,
    feature_start,
    observation_scale,
)
from trainers.models.common import CHOICE_LOGITS, InputScale, Tanh, shrink_output_layer
from trainers.models.graph import GraphActorNet
from trainers.models.pointer import (
    ChoiceSpread,
    PointerActorNet,
    PointerChoice,
    SlotScorer,
    action_reach,
    pointer_slots,
    slot_inputs,
)
from trainers.models.set import SetActorNet, set_network
from trainers.models.teammates import TeammateView


def make_actor(
    env,
    hidden_units: int,
    depth: int,
    share_params: bool,
    offset_scale: float | None = None,
    architecture: str = "mlp",
    rounds: int = 1,
) -> TensorDictSequential:
    """Decentralised deterministic actor writing ``("agents", "action")`` in [-1, 1]^2;
    ``offset_scale`` divides the observation's relative positions (default: the workspace
    size, :func:`effcov.observations.observation_scale`).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> actor = make_actor(env, 64, 2, share_params=False)
        >>> actor(env.reset())["agents", "action"].shape
        torch.Size([2, 4, 2])
    """
    if architecture == "pointer_choice":
        raise ValueError(
            "model=pointer_choice is a stochastic choice among the PoIs: MAPPO only "
            "(a deterministic actor points with model=pointer)."
        )
    return TensorDictSequential(
        TensorDictModule(
            _actor_net(
                env, hidden_units, depth, share_params, offset_scale, architecture, rounds=rounds
            ),
            in_keys=[OBS_KEY],
            out_keys=[PARAM_KEY],
        ),
        TanhModule(
            in_keys=[PARAM_KEY],
            out_keys=[ACTION_KEY],
            spec=env.full_action_spec_unbatched[ACTION_KEY],
        ),
    )


def _actor_net(
    env,
    hidden_units: int,
    depth: int,
    share_params: bool,
    offset_scale: float | None = None,
    architecture: str = "mlp",
    outputs: int = 2,
    correction: bool = True,
    mask_covered: bool = False,
    choice_logits: str = "flat",
    rounds: int = 1,
) -> nn.Module:
    """Scaled own observation -> per-agent pre-activations (``outputs``, 2: the action's),
    small at initialisation (a set or graph network, one for every agent, with
    ``architecture="set"`` or ``"gnn"``); ``correction=False``: a choice actor's MLP gives only the
    logits; ``mask_covered``: a choice actor's covered slots are masked; ``choice_logits``:
    the MLP gives the K logits (``flat``) or a context that :class:`SlotScorer` reads with
    each slot (``per_slot``) (:class:`PointerActorNet`)."""
    check_architecture(architecture)
    if choice_logits not in CHOICE_LOGITS:
        raise ValueError(f"model.choice_logits={choice_logits!r}; allowed: {CHOICE_LOGITS}.")
    if choice_logits != "flat" and architecture != "pointer_choice":
        raise ValueError(
            f"model.choice_logits={choice_logits} is for model=pointer_choice "
            f"(got model={architecture})."
        )
    settings = {}  # the architecture's own settings (conf/model/<name>.yaml)
    if architecture.startswith("pointer"):
        settings = dict(
            architecture=architecture,
            correction=correction,
            mask_covered=mask_covered,
            choice_logits=choice_logits,
        )
    elif architecture == "gnn":
        settings = {"rounds": rounds}
    args = (env, hidden_units, depth, share_params, offset_scale, outputs)
    return ACTOR_NETS[architecture](*args, **settings)


def agent_mlp(env, in_features: int, outputs: int, hidden_units: int, depth: int, share_params):
    """A decentralised MLP on the last dimension, its output layer small: one
    :class:`~torchrl.modules.MLP` for every agent (``share_params``: an agent's output depends
    on its own input row only), else a :class:`~torchrl.modules.MultiAgentMLP` of one network
    per agent.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=3, seed=0)  # N = 4 agents observe [3, 4, 2]
        >>> mlp = agent_mlp(env, 2, 2, hidden_units=8, depth=1, share_params=False)
        >>> type(mlp).__name__, mlp(env.reset()["agents", "observation"]).shape
        ('MultiAgentMLP', torch.Size([3, 4, 2]))
    """
    layers = {"depth": depth, "num_cells": hidden_units, "activation_class": Tanh}
    if share_params:  # the same weights as a shared MultiAgentMLP, without its parameter swap
        mlp = MLP(in_features=in_features, out_features=outputs, device=env.device, **layers)
    else:
        mlp = MultiAgentMLP(
            n_agent_inputs=in_features,
            n_agent_outputs=outputs,
            n_agents=env.params.n_agents,
            centralized=False,
            share_params=False,
            device=env.device,
            **layers,
        )
    shrink_output_layer(mlp)
    return mlp


def mlp_net(env, hidden_units, depth, share_params, offset_scale, outputs) -> nn.Module:
    """``model=mlp``: the scaled own observation through a decentralised MLP.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> mlp_net(env, 8, 1, True, None, outputs=2)(env.reset()["agents", "observation"]).shape
        torch.Size([2, 4, 2])
    """
    width = env.observation_spec[OBS_KEY].shape[-1]
    mlp = agent_mlp(env, width, outputs, hidden_units, depth, share_params)
    scale = observation_scale(env.params, offset_scale)
    return nn.Sequential(InputScale(scale), mlp).to(env.device)


def teammates_net(env, hidden_units, depth, share_params, offset_scale, outputs) -> nn.Module:
    """``model=teammates``: every teammate's scaled observation, from the agent's own on
    (:class:`~trainers.models.teammates.TeammateView`), through a decentralised MLP.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> net = teammates_net(env, 8, 1, True, None, outputs=2)
        >>> net(env.reset()["agents", "observation"]).shape
        torch.Size([2, 4, 2])
    """
    n_agents = env.params.n_agents
    width = env.observation_spec[OBS_KEY].shape[-1]
    mlp = agent_mlp(env, width * n_agents, outputs, hidden_units, depth, share_params)
    scale = observation_scale(env.params, offset_scale)
    return nn.Sequential(InputScale(scale), TeammateView(n_agents), mlp).to(env.device)


def gnn_net(env, hidden_units, depth, share_params, offset_scale, outputs, rounds=1):
    """``model=gnn``: ``rounds`` rounds of message passing on the range graph
    (:class:`~trainers.models.graph.GraphActorNet`), one network for every agent
    (``share_params`` must be true); it reads an observation with ``own_position`` and no
    feature whose width depends on N (``sensing``: its neighbours come over the links).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="sensing")
        >>> net = gnn_net(env, 8, 1, True, None, outputs=2, rounds=2)
        >>> net(env.reset()["agents", "observation"]).shape
        torch.Size([2, 4, 2])
    """
    _shared_only("gnn", share_params)
    params = env.params
    features = params.observation_features
    more = dataclasses.replace(params, n_agents=params.n_agents + 1)
    sized = [f for f in features if feature_size(f, params) != feature_size(f, more)]
    if "own_position" not in features or sized:
        raise ValueError(
            f"model=gnn reads an observation with own_position and no feature sized by N (its "
            f"neighbours come over the links: env.observation=sensing); got {features}"
            + (f", whose {sized} grow with N." if sized else ".")
        )
    start = feature_start("own_position", params)
    net = GraphActorNet(
        env.observation_spec[OBS_KEY].shape[-1],
        (start, start + 2),
        params.comm_range,
        1.0 / observation_scale(params, offset_scale),
        hidden_units,
        depth,
        rounds,
        outputs,
    )
    return net.to(env.device)


def set_net(env, hidden_units, depth, share_params, offset_scale, outputs) -> nn.Module:
    """``model=set``: an entity network (:class:`~trainers.models.set.SetActorNet`), one for
    every agent (``share_params`` must be true).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="entities")
        >>> set_net(env, 8, 1, True, None, outputs=2)(env.reset()["agents", "observation"]).shape
        torch.Size([2, 4, 2])
    """
    _shared_only("set", share_params)
    return set_network(env, SetActorNet, hidden_units, depth, offset_scale, outputs=outputs)


def _shared_only(architecture: str, share_params: bool) -> None:
    """A network that runs on any N is one network for every agent: no per-agent copies."""
    if not share_params:
        raise ValueError(
            f"algo.share_actor=false with model={architecture}: its actor is one network for "
            "every agent (it runs on any N); set algo.share_actor=true."
        )


def pointer_net(
    env,
    hidden_units,
    depth,
    share_params,
    offset_scale,
    outputs,
    architecture: str,
    correction: bool,
    mask_covered: bool,
    choice_logits: str,
) -> nn.Module:
    """``model=pointer`` and ``pointer_choice``: a decentralised MLP whose heads point into a
    PoI list of the observation (:class:`~trainers.models.pointer.PointerActorNet`).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="team", action_mode="waypoint")
        >>> net = pointer_net(env, 8, 1, True, None, 2, "pointer", True, False, "flat")
        >>> net(env.reset()["agents", "observation"]).shape
        torch.Size([2, 4, 2])
    """
    width = env.observation_spec[OBS_KEY].shape[-1]
    slots = pointer_slots(env.params)
    if not correction:
        outputs = 0
    scorer = None
    if choice_logits == "per_slot":
        scorer = SlotScorer(slot_inputs(env.params), slots[1]).to(env.device)
    heads = scorer.context_width if scorer is not None else slots[1]
    mlp = agent_mlp(env, width, outputs + heads, hidden_units, depth, share_params)
    net = PointerActorNet(
        mlp,
        observation_scale(env.params, offset_scale),
        *slots,
        action_reach(env.params),
        choice=architecture == "pointer_choice",
        correction=correction,
        mask_covered=mask_covered,
        scorer=scorer,
    )
    return net.to(env.device)


ACTOR_NETS = {
    "mlp": mlp_net,
    "set": set_net,
    "teammates": teammates_net,
    "gnn": gnn_net,
    "pointer": pointer_net,
    "pointer_choice": pointer_net,
}
"""The actor network of each ``model.architecture``: ``(env, hidden_units, depth, share_params,
offset_scale, outputs) -> nn.Module`` from the agent's own observation ``[..., N, O]`` to
``outputs`` pre-activations per agent ``[..., N, outputs]``; ``gnn`` also takes its ``rounds``,
the pointer families their choice settings, as keywords. A new architecture is an entry here
and a ``conf/model/<name>.yaml``."""


def check_architecture(architecture: str) -> None:
    """Raise a ValueError naming ``model.architecture`` unless :data:`ACTOR_NETS` has it.

    Examples:
        >>> check_architecture("cnn")
        Traceback (most recent call last):
        ...
        ValueError: model.architecture='cnn' is not one of ('mlp', 'set', ..., 'pointer_choice').
    """
    if architecture not in ACTOR_NETS:
        raise ValueError(f"model.architecture={architecture!r} is not one of {tuple(ACTOR_NETS)}.")


def make_stochastic_actor(
    env,
    hidden_units: int,
    depth: int,
    share_params: bool,
    init_scale: float = 0.15,
    min_scale: float = 0.03,
    architecture: str = "mlp",
    offset_scale: float | None = None,
    state_dependent_scale: bool = False,
    correction: bool = True,
    mask_covered: bool = False,
    choice_logits: str = "flat",
    rounds: int = 1,
) -> ProbabilisticActor:
    """Decentralised stochastic actor: ``TanhNormal(loc_i(o_i), sigma)`` in [-1, 1]^2.

    ``sigma`` (one per action dimension, shared by the agents) is learned, starts at
    ``init_scale`` and never goes below ``min_scale`` (a floor that keeps exploring); with
    ``state_dependent_scale`` it is ``sigma_i(o_i)``, a second output of the same network
    (a softplus that gives ``init_scale`` at first and stays above ``min_scale < init_scale``).
    ``offset_scale`` divides the observation's relative positions as in :func:`make_actor`.
    ``correction=False`` (``architecture="pointer_choice"`` only) heads for
    the chosen PoI itself, without the MLP's correction; ``mask_covered=True`` (the same) never
    chooses a covered slot while a slot holds an under-covered PoI; ``choice_logits="per_slot"``
    (the same) scores each slot with one shared :class:`SlotScorer`. It writes
    ``("agents", "action")`` and ``("agents", "action_log_prob")`` [B, N] (one per agent); in
    deterministic mode the action is ``tanh(loc)``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> actor = make_stochastic_actor(env, 64, 2, share_params=True)
        >>> td = actor(env.reset())
        >>> td["agents", "action"].shape, td["agents", "action_log_prob"].shape
        (torch.Size([2, 4, 2]), torch.Size([2, 4]))
    """
    if not 0 < min_scale <= init_scale < math.inf or (
        state_dependent_scale and min_scale == init_scale
    ):
        below = "<" if state_dependent_scale else "<="
        raise ValueError(
            f"min_scale={min_scale} and init_scale={init_scale} must satisfy "
            f"0 < min_scale {below} init_scale, both finite."
        )
    choice = architecture == "pointer_choice"
    if not (correction or choice):
        raise ValueError(
            f"model.correction=false is for model=pointer_choice (got model={architecture})."
        )
    if mask_covered and not choice:
        raise ValueError(
            f"model.mask_covered=true is for model=pointer_choice (got model={architecture})."
        )
    if choice and state_dependent_scale:
        raise ValueError("model=pointer_choice needs a state-independent spread (algo=mappo).")
    shared = (env, hidden_units, depth, share_params, offset_scale, architecture)
    if state_dependent_scale:
        net = nn.Sequential(
            _actor_net(*shared, 4, rounds=rounds),
            NormalParamExtractor(f"biased_softplus_{init_scale}_{min_scale}", min_scale),
        )
    else:
        net = nn.Sequential(
            _actor_net(*shared, 2, correction, mask_covered, choice_logits, rounds),
            AddStateIndependentNormalScale(
                2, scale_lb=min_scale, init_value=math.log(init_scale), device=env.device
            ),
        )
    spec = env.full_action_spec_unbatched[ACTION_KEY]
    bounds = {"low": spec.space.low, "high": spec.space.high}
    params = {"loc": LOC_KEY, "scale": SCALE_KEY}
    if choice:
        net[-1] = ChoiceSpread(net[-1])
        params["logits"] = CHOICE_LOGITS_KEY
        distribution, kwargs = PointerChoice, bounds
    else:
        distribution, kwargs = TanhNormal, bounds
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=[OBS_KEY], out_keys=list(params.values())),
        in_keys=params,
        out_keys=[ACTION_KEY],
        spec=spec,
        distribution_class=distribution,
        distribution_kwargs=kwargs,
        return_log_prob=True,
        log_prob_key=LOG_PROB_KEY,
    )

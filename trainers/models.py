"""The trainers' networks from TorchRL parts: decentralised actors, centralised critics.

* Actor ``mu_i(o_i)``: a :class:`~torchrl.modules.MultiAgentMLP` (``centralized=False``) on
  each agent's own ``("agents", "observation")`` (divided by
  :func:`effcov.observations.observation_scale`), giving pre-activations
  ``("agents", "param")`` that a :class:`~torchrl.modules.TanhModule` squashes into the action
  box. Agent i's action depends on o_i only.
* Critic ``Q_i(S, a_1, ..., a_N)``: each agent's critic reads the global ``state`` and every
  agent's action (eq. 7-8), ``("agents", "state_action_value")`` [B, N, 1].

Inputs are divided by their typical magnitude (the workspace size for positions, E* for
coverage) and the output layers start 100x smaller than PyTorch's default, so a fresh actor
outputs actions near 0 (a hover in ``cartesian``/``waypoint`` mode) instead of a saturated,
constant drift towards the boundary. ``share_params`` of either network makes one network for
all agents.

MAPPO (``trainers.mappo``) uses :func:`make_stochastic_actor` (the same network giving the
location of a :class:`~torchrl.modules.TanhNormal`, with a learned state-independent spread
that has a floor) and :func:`make_team_value` (one value ``V(S)`` of the team's shared
reward, read by every agent); MASAC (``trainers.masac``) the same actor with a spread that
depends on the observation (``state_dependent_scale``) and MADDPG's critics.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import torch
import torch.distributions as D
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP, ProbabilisticActor, TanhModule, TanhNormal

from effcov.files import atomic_path
from effcov.keys import (
    ACTION_KEY,
    CHOICE_LOGITS_KEY,
    LOC_KEY,
    LOG_PROB_KEY,
    OBS_KEY,
    PARAM_KEY,
    SCALE_KEY,
    STATE_VALUE_KEY,
    VALUE_KEY,
)
from effcov.observations import feature_start, observation_scale, state_scale
from trainers.set_models import (
    SetActorNet,
    SetSumQ,
    SetTeamValue,
    agent_columns,
    check_entities,
)
from trainers.slot_choice import make_slot_choice

ARCHITECTURES = ("mlp", "set", "teammates", "pointer", "pointer_choice")
"""``model.architecture``: flat MLPs on the whole observation, entity (set) networks
(:mod:`trainers.set_models`) whose weights run on any N and M, flat MLP actors that read
every teammate's observation too (:class:`TeammateView`), flat MLP actors that point at the
PoIs in view (:class:`PointerActorNet`), or, for MAPPO, stochastic actors that choose one of
them (:class:`PointerChoice`)."""

CHOICE_KEYS = ("correction", "mask_covered", "choice_logits")
"""The ``model`` keys that ``pointer_choice`` alone sets."""

CHOICE_LOGITS = ("flat", "per_slot")
"""How a choice actor's logits are made: ``model.choice_logits``."""


CRITICS = ("flat", "set")
"""``model.critic``: the critic or value used in training (``set``, with ``model=set`` only:
:class:`~trainers.set_models.SetSumQ` for MADDPG, :class:`~trainers.set_models.SetTeamValue`
for MAPPO)."""


def _check_critic(critic: str, architecture: str) -> None:
    if critic not in CRITICS or (critic == "set" and architecture != "set"):
        raise ValueError(
            f"model.critic={critic!r}: allowed are {CRITICS}, and set only with model=set."
        )


def _check_architecture(architecture: str) -> None:
    if architecture not in ARCHITECTURES:
        raise ValueError(f"model.architecture={architecture!r} is not one of {ARCHITECTURES}.")


_SET_CRITIC_INPUTS = {
    SetSumQ: ("agent_sum", "agent_sum_joint"),
    SetTeamValue: ("observations",),
}


def _check_set_critic_input(cls, critic_input) -> None:
    allowed = _SET_CRITIC_INPUTS.get(cls)
    if allowed is not None and critic_input not in allowed:
        raise ValueError(
            f"model=set needs algo.critic_input={' or '.join(allowed)} (got {critic_input!r}): "
            "its critic reads every agent's entities observation."
        )


def _set_network(
    env, cls, hidden_units: int, depth: int, offset_scale, critic_input=None, **kwargs
):
    """A set network of class ``cls`` for ``env`` (which must observe ``entities``); a critic
    or value also needs the ``critic_input`` it is built on; ``kwargs`` go to ``cls``."""
    _check_set_critic_input(cls, critic_input)
    check_entities(env.params)
    w = env.params.workspace_size
    offset = w if offset_scale is None else offset_scale
    net = cls(hidden_units, depth, w, offset, n_nearest=env.params.n_nearest_pois, **kwargs)
    return net.to(env.device)


def make_actor(
    env,
    hidden_units: int,
    depth: int,
    share_params: bool,
    offset_scale: float | None = None,
    architecture: str = "mlp",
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
            _actor_net(env, hidden_units, depth, share_params, offset_scale, architecture),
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
) -> nn.Module:
    """Scaled own observation -> per-agent pre-activations (``outputs``, 2: the action's),
    small at initialisation (a set network, shared by the agents whatever ``share_params``,
    with ``architecture="set"``); ``correction=False``: a choice actor's MLP gives only the
    logits; ``mask_covered``: a choice actor's covered slots are masked; ``choice_logits``:
    the MLP gives the K logits (``flat``) or a context that :class:`SlotScorer` reads with
    each slot (``per_slot``) (:class:`PointerActorNet`)."""
    _check_architecture(architecture)
    if choice_logits not in CHOICE_LOGITS:
        raise ValueError(f"model.choice_logits={choice_logits!r}; allowed: {CHOICE_LOGITS}.")
    if choice_logits != "flat" and architecture != "pointer_choice":
        raise ValueError(
            f"model.choice_logits={choice_logits} is for model=pointer_choice "
            f"(got model={architecture})."
        )
    if architecture == "set":
        return _set_network(env, SetActorNet, hidden_units, depth, offset_scale, outputs=outputs)
    n_agents = env.params.n_agents
    width = env.observation_spec[OBS_KEY].shape[-1]
    view = [TeammateView(n_agents)] if architecture == "teammates" else []
    slots = pointer_slots(env.params) if architecture.startswith("pointer") else None
    if not correction:
        outputs = 0
    scorer = None
    if choice_logits == "per_slot":
        scorer = SlotScorer(slot_inputs(env.params), slots[1]).to(env.device)
    heads = scorer.context_width if scorer is not None else slots[1] if slots else 0
    mlp = MultiAgentMLP(
        n_agent_inputs=width * (n_agents if view else 1),
        n_agent_outputs=outputs + heads,
        n_agents=n_agents,
        centralized=False,
        share_params=share_params,
        depth=depth,
        num_cells=hidden_units,
        activation_class=nn.Tanh,
        device=env.device,
    )
    _shrink_output_layer(mlp)
    scale = observation_scale(env.params, offset_scale)
    if slots:
        choice = architecture == "pointer_choice"
        reach = action_reach(env.params)
        net = PointerActorNet(
            mlp,
            scale,
            *slots,
            reach,
            choice=choice,
            correction=correction,
            mask_covered=mask_covered,
            scorer=scorer,
        )
        return net.to(env.device)
    return nn.Sequential(InputScale(scale), *view, mlp).to(env.device)


POINTER_FEATURES = ("team_pois_own_order", "team_pois_nearest", "pois_nearest")
"""The PoI lists a pointer actor can point into, in order of preference."""


def pointer_list(params) -> str:
    """The PoI list :class:`PointerActorNet` points into: the first feature of
    :data:`POINTER_FEATURES` in the observation."""
    features = params.observation_features
    for name in POINTER_FEATURES:
        if name in features:
            return name
    raise ValueError(
        f"model=pointer needs one of {POINTER_FEATURES} in env.observation (got {features})."
    )


def pointer_slots(params) -> tuple[int, int]:
    """The first column and the number K of the PoI slots (``p_j - x_i``, deficit) of
    :func:`pointer_list`."""
    return feature_start(pointer_list(params), params), params.n_nearest_pois


def action_reach(params) -> float:
    """How far an action of 1 reaches along an axis: ``waypoint_range`` (a waypoint) or
    ``max_distance`` (a cartesian step); a ``polar`` action has no such reach."""
    reach = {"waypoint": params.waypoint_range, "cartesian": params.max_distance}
    if params.action_mode not in reach:
        raise ValueError(
            f"model=pointer needs env.action_mode in {tuple(reach)} (got {params.action_mode!r})."
        )
    return reach[params.action_mode]


SLOT_FLAGS = {"team_pois_own_order": ("team_pois_open", "team_pois_outer")}
"""Per pointer list, the observation's features of one value per slot in the list's order."""


def slot_inputs(params) -> list[int]:
    """The columns of the observation that :class:`SlotScorer` reads per slot ``[K, F]``
    (flattened, slot-major): each slot's ``p_j - x_i`` and deficit, then the features of
    :data:`SLOT_FLAGS` aligned with it that the observation has.

    Examples:
        >>> from effcov.params import make_params
        >>> p = make_params(observation=["team_pois_own_order", "team_pois_open"], n_nearest_pois=2)
        >>> slot_inputs(p)
        [0, 1, 2, 6, 3, 4, 5, 7]
    """
    start, k = pointer_slots(params)
    features = params.observation_features
    aligned = SLOT_FLAGS.get(pointer_list(params), ())
    flags = [feature_start(name, params) for name in aligned if name in features]
    slots = [[*range(start + 3 * j, start + 3 * j + 3), *(f + j for f in flags)] for j in range(k)]
    return [column for slot in slots for column in slot]


class SlotScorer(nn.Module):
    """A choice's K logits from one scorer shared by the slots (a pointer network's additive
    attention): slot k's logit is ``v^T tanh(A [s_k, e_k] + B c)``, ``s_k`` the slot's columns
    of the scaled observation (:func:`slot_inputs`), ``e_k`` the one-hot of its rank in the
    list and ``c`` a context the actor's MLP computes from the whole observation. A rule of
    the slot's own features and rank (the first slot a flag marks, say) is a few weights of it,
    and every slot learns from every other's samples; the output starts small (near-uniform).
    ``hidden_units`` is the width of ``c`` and of the attention's hidden layer (K times as many
    activations as the MLP's: 32 keeps it cheap).

    Examples:
        >>> scorer = SlotScorer(columns=[0, 1, 2, 3, 4, 5], n_slots=2, hidden_units=8)
        >>> scorer(torch.zeros(5, 8), torch.zeros(5, scorer.context_width)).shape
        torch.Size([5, 2])
    """

    def __init__(self, columns: list[int], n_slots: int, hidden_units: int = 32) -> None:
        super().__init__()
        self.register_buffer("columns", torch.tensor(columns), persistent=False)
        self.register_buffer("rank", torch.eye(n_slots), persistent=False)
        self.n_slots, self.context_width = n_slots, hidden_units
        self.slot = nn.Linear(len(columns) // n_slots + n_slots, hidden_units)
        self.context = nn.Linear(hidden_units, hidden_units, bias=False)
        self.out = nn.Linear(hidden_units, 1)
        with torch.no_grad():
            self.out.weight.mul_(0.01)
            self.out.bias.zero_()

    def forward(self, scaled_obs: torch.Tensor, context: torch.Tensor) -> torch.Tensor:
        slots = scaled_obs[..., self.columns].unflatten(-1, (self.n_slots, -1))
        rank = self.rank.expand(*slots.shape[:-1], self.n_slots)
        hidden = self.slot(torch.cat([slots, rank], -1)) + self.context(context).unsqueeze(-2)
        return self.out(torch.tanh(hidden)).squeeze(-1)


class PointerActorNet(nn.Module):
    """An actor that points at the PoIs in view: its MLP gives K logits and the usual
    pre-activations; the pre-activation of the action is ``atanh(sum_k w_k d_k / reach)`` plus
    those, with ``w = softmax(logits)`` and ``d_k = p_k - x_i`` the offsets of the K PoI slots
    (a covered slot is zeros: pointing at it hovers), ``reach`` what an action of 1 moves
    (:func:`action_reach`). Reaching a PoI and dwelling on it is one choice among K, the same
    for every PoI, instead of a map from the slot's offset the MLP has to learn; what to point
    at is learned. Outputs beyond the action's 2 (a spread) pass through. With ``choice`` it
    returns each slot's pre-activation ``atanh(d_k / reach)`` plus the MLP's ``[..., K, 2]``
    and the logits ``[..., K]`` instead, for :class:`PointerChoice` to pick one slot; without
    ``correction`` each slot's pre-activation is ``atanh(d_k / reach)`` alone (the waypoint is
    the PoI, and the MLP gives only the logits); with ``mask_covered`` a covered slot's logit is
    :attr:`MASKED` while any slot of the agent holds an under-covered PoI (it hovers only when
    every slot is covered); with a ``scorer`` (:class:`SlotScorer`) the MLP's first outputs are
    the scorer's context instead of the logits, and the scorer gives the logits.

    Examples:
        >>> mlp = nn.Linear(7, 2 + 2)  # K = 2 logits, then the 2 pre-activations
        >>> with torch.no_grad():
        ...     _ = mlp.weight.zero_(), mlp.bias.copy_(torch.tensor([9.0, -9.0, 0.0, 0.0]))
        >>> net = PointerActorNet(mlp, torch.ones(7), start=1, n_slots=2, reach=3.0)
        >>> obs = torch.tensor([[0.0, 1.5, 0.0, 1.0, -1.5, 0.0, 0.5]])  # two slots
        >>> (torch.tanh(net(obs)) * 3.0).detach()  # the waypoint offset: at the first slot
        tensor([[1.5000, 0.0000]])
        >>> net.choice = True
        >>> pre, logits = net(obs)
        >>> (torch.tanh(pre) * 3.0).detach(), logits.detach()  # each slot's waypoint
        (tensor([[[ 1.5000,  0.0000],
                 [-1.5000,  0.0000]]]), tensor([[ 9., -9.]]))
    """

    LIMIT = 0.97
    """The largest |offset| / reach pointed at (atanh stays finite)."""
    MASKED = -1e4
    """A masked slot's logit: probability 0, and a finite entropy term."""

    def __init__(
        self,
        mlp: nn.Module,
        scale: torch.Tensor,
        start: int,
        n_slots: int,
        reach: float,
        choice: bool = False,
        correction: bool = True,
        mask_covered: bool = False,
        scorer: SlotScorer | None = None,
    ) -> None:
        super().__init__()
        self.scale, self.mlp, self.scorer = InputScale(scale), mlp, scorer
        self.start, self.n_slots, self.reach, self.choice = start, n_slots, float(reach), choice
        self.correction, self.mask_covered = correction, mask_covered

    def forward(self, obs: torch.Tensor) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        scaled = self.scale(obs)
        out = self.mlp(scaled)
        if self.scorer is None:
            logits, pre = out[..., : self.n_slots], out[..., self.n_slots :]
        else:
            width = self.scorer.context_width
            logits, pre = self.scorer(scaled, out[..., :width]), out[..., width:]
        end = self.start + 3 * self.n_slots
        slots = obs[..., self.start : end].unflatten(-1, (self.n_slots, 3))
        offsets = slots[..., :2]
        if self.choice:
            if self.mask_covered:
                covered = slots[..., 2] <= 0
                logits = logits.masked_fill(covered & ~covered.all(-1, keepdim=True), self.MASKED)
            pointed = torch.atanh((offsets / self.reach).clamp(-self.LIMIT, self.LIMIT))
            return (pre[..., None, :2] + pointed if self.correction else pointed), logits
        offset = (logits.softmax(-1).unsqueeze(-1) * offsets).sum(-2)
        pointed = torch.atanh((offset / self.reach).clamp(-self.LIMIT, self.LIMIT))
        return torch.cat([pre[..., :2] + pointed, pre[..., 2:]], -1)


class _SquashedInBox(D.Distribution):
    """What the squashed distributions share: ``tanh`` outputs mapped to ``[low, high]``."""

    arg_constraints: dict = {}
    _EDGE = 1.0 - 1e-6  # tanh outputs stay inside the box, so atanh stays finite

    def _set_box(self, low, high, like: torch.Tensor) -> None:
        self.mid = torch.as_tensor((high + low) / 2, device=like.device, dtype=like.dtype)
        self.half = torch.as_tensor((high - low) / 2, device=like.device, dtype=like.dtype)

    def _pre_tanh(self, value: torch.Tensor) -> torch.Tensor:
        """The pre-activation of an action ``value`` in the box."""
        return torch.atanh(((value - self.mid) / self.half).clamp(-self._EDGE, self._EDGE))

    def _log_squash(self, pre: torch.Tensor) -> torch.Tensor:
        """log |d action / d pre| per action dimension."""
        return 2.0 * (math.log(2.0) - pre - nn.functional.softplus(-2.0 * pre)) + self.half.log()


class PointerChoice(_SquashedInBox):
    """A choice among K PoI slots, then a squashed Gaussian around it: the slot ``k ~
    Categorical(logits)``, the action ``tanh(loc_k + scale e)`` mapped to ``[low, high]``
    (``loc`` ``[..., K, 2]``, ``e ~ N(0, I)``), so exploring tries other PoIs, not only jitter
    around one. ``log_prob`` is the mixture's (``logsumexp_k log w_k + log N_k``, with the
    squash's Jacobian) ``[...]``; the deterministic action is the likeliest slot's
    ``tanh(loc_k)`` (a hard choice, as a matching makes); ``entropy`` is the choice's entropy
    plus the Gaussian's, the mixture's upper bound before the squash.

    Examples:
        >>> loc = torch.tensor([[[0.5, 0.0], [-0.5, 0.0]]])  # one agent, two slots
        >>> dist = PointerChoice(loc, torch.full_like(loc, 0.1), torch.tensor([[2.0, 0.0]]))
        >>> dist.deterministic_sample
        tensor([[0.4621, 0.0000]])
        >>> dist.sample().shape, dist.log_prob(dist.sample()).shape
        (torch.Size([1, 2]), torch.Size([1]))
    """

    has_rsample = False

    def __init__(
        self,
        loc: torch.Tensor,
        scale: torch.Tensor,
        logits: torch.Tensor,
        low: torch.Tensor | float = -1.0,
        high: torch.Tensor | float = 1.0,
    ) -> None:
        self.loc, self.scale = loc, scale.expand_as(loc)
        self.logits = logits.log_softmax(-1)
        self._set_box(low, high, loc)
        super().__init__(loc.shape[:-2], loc.shape[-1:], validate_args=False)

    def _slot(self, x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """``x`` ``[..., K, 2]`` at slot ``k`` ``[...]``: ``[..., 2]``."""
        index = k[..., None, None].expand(*k.shape, 1, x.shape[-1])
        return x.gather(-2, index).squeeze(-2)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        pre = self._slot(self.loc, self.logits.argmax(-1))
        return self.mid + self.half * torch.tanh(pre)

    mode = deterministic_sample

    @torch.no_grad()
    def sample(self, sample_shape=()) -> torch.Tensor:
        shape = torch.Size(sample_shape)
        k = D.Categorical(logits=self.logits).sample(shape)
        loc = self._slot(self.loc.expand(*shape, *self.loc.shape), k)
        scale = self._slot(self.scale.expand(*shape, *self.scale.shape), k)
        pre = loc + scale * torch.randn_like(loc)
        return self.mid + self.half * torch.tanh(pre).clamp(-self._EDGE, self._EDGE)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        pre = self._pre_tanh(value)
        z = (pre.unsqueeze(-2) - self.loc) / self.scale  # [..., K, 2]
        gauss = (-0.5 * z.pow(2) - self.scale.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
        return torch.logsumexp(self.logits + gauss, -1) - self._log_squash(pre).sum(-1)

    def entropy(self) -> torch.Tensor:
        choice = -(self.logits.exp() * self.logits).sum(-1)
        gauss = (0.5 * math.log(2 * math.pi * math.e) + self.scale[..., 0, :].log()).sum(-1)
        return choice + gauss


class _Spread(nn.Module):
    """``(loc, logits) -> (loc, scale, logits)`` with the scale of ``spread``
    (an :class:`~tensordict.nn.distributions.AddStateIndependentNormalScale`)."""

    def __init__(self, spread: AddStateIndependentNormalScale) -> None:
        super().__init__()
        self.spread = spread

    def forward(self, inputs: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, ...]:
        return self.spread(*inputs)


class TeammateView(nn.Module):
    """Every agent's input made of the team's observations, its own first and then its
    teammates' in index order from its own (``[..., N, O] -> [..., N, N O]``, row i is
    ``o_i, o_{i+1}, ..., o_{i-1}``, indices mod N): what a team shares over its links, so
    that one shared actor can compute a joint plan and play its own part of it.

    Examples:
        >>> obs = torch.tensor([[[0.0], [1.0], [2.0]]])
        >>> TeammateView(3)(obs)
        tensor([[[0., 1., 2.],
                 [1., 2., 0.],
                 [2., 0., 1.]]])
    """

    def __init__(self, n_agents: int) -> None:
        super().__init__()
        order = (torch.arange(n_agents)[:, None] + torch.arange(n_agents)[None, :]) % n_agents
        self.register_buffer("order", order, persistent=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs[..., self.order, :].flatten(-2)


@functools.lru_cache(maxsize=8)
def _correlation_factor(n: int, rho: float, device, dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """The Cholesky factor of ``(1 - rho) I + rho 11^T`` (N x N) and its inverse, computed once
    per team size and correlation (every step's distribution reuses them)."""
    eye = torch.eye(n, device=device, dtype=dtype)
    chol = torch.linalg.cholesky((1.0 - rho) * eye + rho)
    return chol, torch.linalg.inv(chol)


class TeamTanhNormal(_SquashedInBox):
    """A team's actions ``tanh(loc + scale * (L e))`` mapped to ``[low, high]``, with ``L`` the
    Cholesky factor of the N x N correlation ``(1 - rho) I + rho 11^T`` between the agents
    (the second-last dimension of ``loc``), ``e ~ N(0, I)``, each action dimension alone.

    ``log_prob`` is an agent's share of the team's joint log-density (the joint divided by N,
    the same for every agent: ``[..., N]``), so a PPO ratio built from it is the N-th root of
    the team's joint ratio, whose clip bounds the team's mean change per agent; ``entropy`` is
    an agent's share of the team's entropy (a one-sample estimate). With ``rho = 0`` both are
    the means over the team of :class:`~torchrl.modules.TanhNormal`'s per-agent values.

    Examples:
        >>> loc = torch.zeros(3, 4, 2)
        >>> dist = TeamTanhNormal(loc, torch.full_like(loc, 0.1), correlation=0.9)
        >>> action = dist.sample()
        >>> action.shape, dist.log_prob(action).shape
        (torch.Size([3, 4, 2]), torch.Size([3, 4]))
        >>> dist.deterministic_sample.abs().max().item()
        0.0
    """

    has_rsample = True

    def __init__(
        self,
        loc: torch.Tensor,
        scale: torch.Tensor,
        low: torch.Tensor | float = -1.0,
        high: torch.Tensor | float = 1.0,
        correlation: float = 0.5,
    ) -> None:
        n = loc.shape[-2]
        self.loc, self.scale = loc, scale.expand_as(loc)
        self._set_box(low, high, loc)
        self.chol, self.chol_inv = _correlation_factor(n, correlation, loc.device, loc.dtype)
        super().__init__(loc.shape[:-1], loc.shape[-1:], validate_args=False)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.mid + self.half * torch.tanh(self.loc)

    mode = deterministic_sample

    def _team_log_prob(self, pre: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """An agent's share (1/N) of the joint log-density of the actions whose pre-tanh values
        are ``pre`` (whitened ``noise``), the same for every agent: ``[..., N]``."""
        n, d = self.loc.shape[-2:]
        gauss = -0.5 * noise.pow(2) - self.scale.log() - 0.5 * math.log(2 * math.pi)
        team = (gauss - self._log_squash(pre)).sum((-2, -1))
        team = team - d * self.chol.diagonal().log().sum()
        return (team / n).unsqueeze(-1).expand(*team.shape, n)

    def rsample_and_log_prob(self, sample_shape=()) -> tuple:
        noise = torch.randn(
            torch.Size(sample_shape) + self.loc.shape, device=self.loc.device, dtype=self.loc.dtype
        )
        pre = self.loc + self.scale * (self.chol @ noise)
        action = self.mid + self.half * torch.tanh(pre).clamp(-self._EDGE, self._EDGE)
        return action, self._team_log_prob(pre, noise)

    def sample_and_log_prob(self, sample_shape=()) -> tuple:
        with torch.no_grad():
            return self.rsample_and_log_prob(sample_shape)

    def rsample(self, sample_shape=()) -> torch.Tensor:
        return self.rsample_and_log_prob(sample_shape)[0]

    def sample(self, sample_shape=()) -> torch.Tensor:
        return self.sample_and_log_prob(sample_shape)[0]

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        pre = self._pre_tanh(value)
        return self._team_log_prob(pre, self.chol_inv @ ((pre - self.loc) / self.scale))

    def entropy(self) -> torch.Tensor:
        return -self.rsample_and_log_prob()[1]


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
    team_log_prob: bool = False,
    noise_correlation: float = 0.0,
    correction: bool = True,
    mask_covered: bool = False,
    choice_logits: str = "flat",
) -> ProbabilisticActor:
    """Decentralised stochastic actor: ``TanhNormal(loc_i(o_i), sigma)`` in [-1, 1]^2.

    ``sigma`` (one per action dimension, shared by the agents) is learned, starts at
    ``init_scale`` and never goes below ``min_scale`` (a floor that keeps exploring); with
    ``state_dependent_scale`` it is ``sigma_i(o_i)``, a second output of the same network
    (a softplus that gives ``init_scale`` at first and stays above ``min_scale < init_scale``).
    ``offset_scale`` divides the observation's relative positions as in :func:`make_actor`.
    ``team_log_prob`` gives each agent its share of the team's joint log-probability
    (:class:`TeamTanhNormal`), under which ``noise_correlation`` rho > 0 correlates the agents'
    exploration noise within each env; the deterministic action, ``tanh(loc_i(o_i))``, stays
    each agent's own. ``correction=False`` (``architecture="pointer_choice"`` only) heads for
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
    if not 0 < min_scale <= init_scale or (state_dependent_scale and min_scale == init_scale):
        below = "<" if state_dependent_scale else "<="
        raise ValueError(
            f"min_scale={min_scale} and init_scale={init_scale} must satisfy "
            f"0 < min_scale {below} init_scale."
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
    if choice and (state_dependent_scale or team_log_prob):
        raise ValueError(
            "model=pointer_choice needs a state-independent spread and each agent's own "
            "log-probability (MAPPO with algo.ratio=agent)."
        )
    if state_dependent_scale:
        net = nn.Sequential(
            _actor_net(env, hidden_units, depth, share_params, offset_scale, architecture, 4),
            NormalParamExtractor(f"biased_softplus_{init_scale}_{min_scale}", min_scale),
        )
    else:
        net = nn.Sequential(
            _actor_net(
                env,
                hidden_units,
                depth,
                share_params,
                offset_scale,
                architecture,
                2,
                correction,
                mask_covered,
                choice_logits,
            ),
            AddStateIndependentNormalScale(
                2, scale_lb=min_scale, init_value=math.log(init_scale), device=env.device
            ),
        )
    if not 0.0 <= noise_correlation < 1.0 or (noise_correlation > 0 and not team_log_prob):
        raise ValueError(
            f"noise_correlation={noise_correlation}; allowed: 0 <= rho < 1, and rho > 0 only "
            "with team_log_prob (correlated agents have one joint density)."
        )
    spec = env.full_action_spec_unbatched[ACTION_KEY]
    bounds = {"low": spec.space.low, "high": spec.space.high}
    params = {"loc": LOC_KEY, "scale": SCALE_KEY}
    if choice:
        net[-1] = _Spread(net[-1])
        params["logits"] = CHOICE_LOGITS_KEY
        distribution, kwargs = PointerChoice, bounds
    elif team_log_prob:
        distribution, kwargs = TeamTanhNormal, {**bounds, "correlation": noise_correlation}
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


class TeamValue(nn.Module):
    """One value of the team copied to every agent: [..., X] (or [..., N, obs], flattened)
    -> [..., N, 1]."""

    def __init__(
        self, n_agents: int, scale: torch.Tensor, width: int, hidden_units: int, depth: int
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.register_buffer("inv_scale", 1.0 / scale.float())
        self.flatten = width != scale.numel()
        self.mlp = MLP(
            in_features=width,
            out_features=1,
            depth=depth,
            num_cells=hidden_units,
            activation_class=nn.Tanh,
        )

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        inputs = inputs * self.inv_scale
        value = self.mlp(inputs.flatten(-2) if self.flatten else inputs)
        return value.unsqueeze(-2).expand(*value.shape[:-1], self.n_agents, 1)


class AgentValue(nn.Module):
    """One value per agent from the state and the agent's own observation:
    ([..., X], [..., N, O]) -> [..., N, 1] (``V_i(S, o_i)``, one MLP shared by the agents)."""

    def __init__(
        self,
        state_scale: torch.Tensor,
        obs_scale: torch.Tensor,
        hidden_units: int,
        depth: int,
    ) -> None:
        super().__init__()
        self.register_buffer("inv_scale", 1.0 / torch.cat([state_scale, obs_scale]).float())
        self.mlp = MLP(
            in_features=state_scale.numel() + obs_scale.numel(),
            out_features=1,
            depth=depth,
            num_cells=hidden_units,
            activation_class=nn.Tanh,
        )

    def forward(self, state: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
        state = state.unsqueeze(-2).expand(*observation.shape[:-1], state.shape[-1])
        return self.mlp(torch.cat([state, observation], -1) * self.inv_scale)


VALUES = ("team", "agent")


def make_team_value(
    env,
    hidden_units: int,
    depth: int,
    critic_input: str = "state",
    architecture: str = "mlp",
    critic: str = "flat",
    value: str = "team",
) -> TensorDictModule:
    """Centralised value ``V(x)`` writing ``("agents", "state_value")`` [B, N, 1], ``x`` the
    ``state`` or every agent's observation (``critic_input``): the agents share one reward,
    so they share one value. ``critic="set"`` (with ``architecture="set"``) makes it a set
    network on the observations (any N and M); ``flat`` is an MLP whatever the actor.
    ``value="agent"`` gives each agent its own value ``V_i(S, o_i)`` (:class:`AgentValue`,
    with ``critic_input="state"`` and a flat critic): a learner reward that differs between
    the agents (``algo.unreachable_penalty``) is then credited to each agent's own value.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="entities")
        >>> value = make_team_value(env, 32, 2, architecture="set")  # a flat value on the state
        >>> value(env.reset())[STATE_VALUE_KEY].shape
        torch.Size([2, 4, 1])
    """
    _check_architecture(architecture)
    _check_critic(critic, architecture)
    if value not in VALUES:
        raise ValueError(f"algo.value={value!r} is not one of {VALUES}.")
    if value == "agent":
        if critic_input != "state" or critic != "flat":
            raise ValueError(
                "algo.value=agent reads the state and the agent's observation: it needs "
                "algo.critic_input=state and model.critic=flat (got "
                f"{critic_input!r}, {critic!r})."
            )
        net = AgentValue(
            state_scale(env.params), observation_scale(env.params), hidden_units, depth
        )
        return TensorDictModule(
            net.to(env.device), in_keys=["state", OBS_KEY], out_keys=[STATE_VALUE_KEY]
        )
    if critic == "set":
        net = _set_network(env, SetTeamValue, hidden_units, depth, None, critic_input)
        return TensorDictModule(net, in_keys=[OBS_KEY], out_keys=[STATE_VALUE_KEY])
    key, scale, width = _critic_source(env, critic_input)
    net = TeamValue(env.params.n_agents, scale, width, hidden_units, depth)
    return TensorDictModule(net.to(env.device), in_keys=[key], out_keys=[STATE_VALUE_KEY])


class InputScale(nn.Module):
    """Divides its input by a fixed per-entry scale (a buffer, saved with the network)."""

    def __init__(self, scale: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("inv_scale", 1.0 / scale.float())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.inv_scale


def _shrink_output_layer(mlp: MultiAgentMLP, factor: float = 0.01) -> None:
    """Scale the last layer's initial weights and biases by ``factor``."""
    params = dict(mlp.named_parameters())
    last = max({name.rsplit(".", 2)[-2] for name in params}, key=int)
    with torch.no_grad():
        for name, value in params.items():
            if name.rsplit(".", 2)[-2] == last:
                value.mul_(factor)


CRITIC_INPUTS = ("state", "observations", "agent_sum", "agent_sum_joint")


class CentralCriticInput(nn.Module):
    """Builds the critics' joint input ``[x / scale, a_1, ..., a_N]``: [B, X + 2N], or
    [B, N, X + 2N] with ``per_agent`` (one copy for each agent's own critic).

    ``x`` is the global state [B, S] or, with ``observations=True``, every agent's
    observation [B, N, obs] flattened to [B, N obs] (MADDPG's original critic input).
    """

    def __init__(
        self,
        n_agents: int,
        scale: torch.Tensor,
        observations: bool = False,
        per_agent: bool = True,
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.observations = observations
        self.per_agent = per_agent
        self.register_buffer("inv_scale", 1.0 / scale.float())

    def forward(self, inputs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        inputs = inputs * self.inv_scale
        if self.observations:
            inputs = inputs.flatten(-2)
        joint = torch.cat([inputs, action.flatten(-2)], -1)
        if not self.per_agent:
            return joint
        return joint.unsqueeze(-2).expand(*joint.shape[:-1], self.n_agents, joint.shape[-1])


class TeamQ(nn.Module):
    """One critic shared by the agents, evaluated once on the joint input [B, X + 2N] and
    copied to every agent: [B, N, 1] (the agents share one reward, so one Q serves all)."""

    def __init__(self, n_agents: int, in_dim: int, hidden_units: int, depth: int) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.mlp = _small_output_mlp(in_dim, hidden_units, depth)

    def forward(self, joint: torch.Tensor) -> torch.Tensor:
        q = self.mlp(joint)
        return q.unsqueeze(-2).expand(*q.shape[:-1], self.n_agents, 1)


class AgentSumQ(nn.Module):
    """A team critic summed over the agents: ``Q = sum_i f(o_i, a_i)``, one network ``f`` on
    each agent's own (scaled) observation and action, copied to every agent: [B, N, 1]; with
    ``joint``, plus one term on all of them (``Q = sum_i f(o_i, a_i) + g(o, a)``). With
    ``columns``, each observation's first that many entries alone (``scale`` has that size).

    Each term reads one agent, so ``dQ/da_i`` is agent i's own effect (the agents' credit is
    assigned by the sum), and the sum is invariant to the agents' order.

    Examples:
        >>> q = AgentSumQ(n_agents=3, scale=torch.ones(5), hidden_units=8, depth=1)
        >>> q(torch.zeros(2, 3, 5), torch.zeros(2, 3, 2)).shape
        torch.Size([2, 3, 1])
    """

    def __init__(
        self,
        n_agents: int,
        scale: torch.Tensor,
        hidden_units: int,
        depth: int,
        joint: bool = False,
        columns: int | None = None,
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.columns = columns
        self.register_buffer("inv_scale", 1.0 / scale.float())
        self.mlp = _small_output_mlp(scale.numel() + 2, hidden_units, depth)
        # with ``joint``, one more term on every agent's observation and action (interactions)
        width = n_agents * (scale.numel() + 2)
        self.joint = _small_output_mlp(width, hidden_units, depth) if joint else None

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        own = torch.cat([obs[..., : self.columns] * self.inv_scale, action], -1)  # [B, N, D + 2]
        q = self.mlp(own).sum(-2)  # [B, 1]
        if self.joint is not None:
            q = q + self.joint(own.flatten(-2))
        return q.unsqueeze(-2).expand(*q.shape[:-1], self.n_agents, 1)


def _small_output_mlp(in_features: int, hidden_units: int, depth: int) -> MLP:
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


def _critic_source(env, critic_input: str, offset_scale: float | None = None) -> tuple:
    """(input key, scale, width) of the centralised input ``critic_input``."""
    if critic_input == "state":
        return "state", state_scale(env.params), env.observation_spec["state"].shape[-1]
    if critic_input == "observations":
        scale = observation_scale(env.params, offset_scale)
        return OBS_KEY, scale, scale.numel() * env.params.n_agents
    raise ValueError(f"critic_input={critic_input!r} is not one of {CRITIC_INPUTS}.")


def make_critic(
    env,
    hidden_units: int,
    depth: int,
    share_params: bool,
    critic_input: str = "state",
    offset_scale: float | None = None,
    architecture: str = "mlp",
    critic: str = "flat",
) -> TensorDictSequential:
    """Centralised critics ``Q_i(x, a_1..a_N)`` writing ``("agents", "state_action_value")``
    [B, N, 1]; ``x`` is the ``state`` (paper) or every agent's observation (``critic_input``,
    its relative positions divided by ``offset_scale`` as the actor's).

    ``share_params=False`` gives each agent its own critic (the paper); ``True`` one team
    critic (:class:`TeamQ`), evaluated once per sample since every agent's input is the same.
    With ``architecture="set"`` the ``flat`` critic is the agent sum on the ``entities``
    observations' columns before their PoI slots (own part and neighbours: the training N),
    and ``critic="set"`` is :class:`~trainers.set_models.SetSumQ` (any N and M).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> critic = make_critic(env, 32, 2, share_params=True)
        >>> td = env.reset().set(ACTION_KEY, torch.zeros(2, 4, 2))
        >>> critic(td)[VALUE_KEY].shape
        torch.Size([2, 4, 1])
    """
    n_agents = env.params.n_agents
    _check_architecture(architecture)
    _check_critic(critic, architecture)
    joint = critic_input == "agent_sum_joint"
    if critic == "set":
        net = _set_network(
            env, SetSumQ, hidden_units, depth, offset_scale, critic_input, joint=joint
        )
        return TensorDictModule(net, in_keys=[OBS_KEY, ACTION_KEY], out_keys=[VALUE_KEY])
    columns = None
    if architecture == "set":
        _check_set_critic_input(SetSumQ, critic_input)
        check_entities(env.params)
        columns = agent_columns(n_agents, env.params.n_nearest_pois)
    if critic_input in ("agent_sum", "agent_sum_joint"):
        scale = observation_scale(env.params, offset_scale)[:columns]
        net = AgentSumQ(n_agents, scale, hidden_units, depth, joint, columns).to(env.device)
        return TensorDictModule(net, in_keys=[OBS_KEY, ACTION_KEY], out_keys=[VALUE_KEY])
    key, scale, width = _critic_source(env, critic_input, offset_scale)
    in_dim = width + 2 * n_agents
    if share_params:
        net = TeamQ(n_agents, in_dim, hidden_units, depth)
    else:
        net = MultiAgentMLP(
            n_agent_inputs=in_dim,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralized=False,  # the input is already global
            share_params=False,
            depth=depth,
            num_cells=hidden_units,
            activation_class=nn.ReLU,
            device=env.device,
        )
        _shrink_output_layer(net)
    joint = CentralCriticInput(
        n_agents, scale, critic_input == "observations", per_agent=not share_params
    )
    joint_key = "critic_input" if share_params else ("agents", "critic_input")
    return TensorDictSequential(
        TensorDictModule(joint.to(env.device), in_keys=[key, ACTION_KEY], out_keys=[joint_key]),
        TensorDictModule(net.to(env.device), in_keys=[joint_key], out_keys=[VALUE_KEY]),
    )


def save_policy(path: str | Path, actor: nn.Module, env_params: dict, model: dict) -> None:
    """Write a trained actor that :func:`load_policy` rebuilds (atomically)."""
    with atomic_path(path) as tmp:
        torch.save({"env": env_params, "model": model, "state_dict": actor.state_dict()}, tmp)


def load_policy(path: str | Path, env) -> TensorDictSequential:
    """Rebuild the actor saved by :func:`save_policy` for ``env`` (the same observation; the
    same N and M for MLP actors, any for set actors)."""
    payload = torch.load(path, map_location=env.device, weights_only=False)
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
    return torch.load(path, map_location="cpu", weights_only=False)["env"]

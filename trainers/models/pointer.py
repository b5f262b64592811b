"""Pointer actors (``model=pointer``, ``model=pointer_choice``): an actor that points at a PoI
of a list in its observation and heads for it, or samples one."""

from __future__ import annotations

import math

import torch
import torch.distributions as D
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torch import nn

from effcov.observations import feature_start
from trainers.models.common import InputScale

POINTER_FEATURES = ("team_pois_own_order", "team_pois_nearest", "pois_nearest")
"""The PoI lists a pointer actor can point into, in order of preference."""


def pointer_list(params) -> str:
    """The PoI list :class:`PointerActorNet` points into: the first feature of
    :data:`POINTER_FEATURES` in the observation.

    Examples:
        >>> from effcov.params import make_params
        >>> pointer_list(make_params(observation=["own_position", "pois_nearest"]))
        'pois_nearest'
    """
    features = params.observation_features
    for name in POINTER_FEATURES:
        if name in features:
            return name
    raise ValueError(
        f"model=pointer needs one of {POINTER_FEATURES} in env.observation (got {features})."
    )


def pointer_slots(params) -> tuple[int, int]:
    """The first column and the number K of the PoI slots (``p_j - x_i``, deficit) of
    :func:`pointer_list`.

    Examples:
        >>> from effcov.params import make_params
        >>> params = make_params(observation=["own_position", "pois_nearest"], n_nearest_pois=3)
        >>> pointer_slots(params)  # after own_position's 2 columns, K = 3 slots
        (2, 3)
    """
    return feature_start(pointer_list(params), params), params.n_nearest_pois


def action_reach(params) -> float:
    """How far an action of 1 reaches along an axis: ``waypoint_range`` (a waypoint) or
    ``max_distance`` (a cartesian step); a ``polar`` action has no such reach.

    Examples:
        >>> from effcov.params import make_params
        >>> action_reach(make_params(action_mode="waypoint", waypoint_range=3.0))
        3.0
    """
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
    those, with ``w = softmax(logits)`` and ``d_k = p_k - x_i`` the offsets of the K PoI slots (in
    the ``team_pois_*`` lists a covered slot is zeros: pointing at it hovers), ``reach`` what an
    action of 1 moves (:func:`action_reach`). Reaching a PoI and dwelling on it is one choice among
    K, the same for every PoI, instead of a map from the slot's offset the MLP has to learn; what to
    point at is learned. Outputs beyond the action's 2 (a spread) pass through. With ``choice`` it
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


class ChoiceSpread(nn.Module):
    """``(loc, logits) -> (loc, scale, logits)`` with the scale of ``spread``
    (an :class:`~tensordict.nn.distributions.AddStateIndependentNormalScale`).

    Examples:
        >>> spread = ChoiceSpread(AddStateIndependentNormalScale(2, scale_lb=0.01))
        >>> loc, scale, logits = spread((torch.zeros(1, 3, 2), torch.zeros(1, 3)))  # K = 3
        >>> loc.shape, scale.shape, logits.shape
        (torch.Size([1, 3, 2]), torch.Size([1, 3, 2]), torch.Size([1, 3]))
    """

    def __init__(self, spread: AddStateIndependentNormalScale) -> None:
        super().__init__()
        self.spread = spread

    def forward(self, inputs: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, ...]:
        return self.spread(*inputs)

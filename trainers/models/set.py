"""Entity (set) networks: one set of weights for teams and PoI fields of any size (``model=set``).

They read the ``entities`` observation (:data:`ENTITY_FEATURES`): agent i's own part (its
position, the team centroid's offset ``c - x_i``, the K under-covered PoIs nearest the centroid
and the K nearest the agent: a fixed width whatever N and M), then its N - 1 neighbours
(``x_k - x_i`` zeroed beyond R and an in-range flag: the mask), then all M PoIs (``p_j - x_i``
and the deficit: a covered PoI, deficit 0, is masked). N is the observation's agent dimension
and M follows from its width, so nothing in the weights depends on N or M. Each set goes
through its own one-layer network per element and is pooled by a masked mean and a masked max
(DeepSets), so the output is the same under any permutation of the neighbours or of the PoIs
and ignores the masked slots; the own part goes to the head as it is.

* :class:`SetActorNet`: ``o_i -> `` the 2-D action pre-activation (MADDPG, MAPPO);
* :class:`SetSumQ`: MADDPG's additive critic ``Q = sum_i f(enc(o_i), a_i)`` (with
  ``algo.critic_input=agent_sum_joint``, plus a pooled team term);
* :class:`SetTeamValue`: MAPPO's team value ``V = mean_i g(enc(o_i))``.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP

from effcov.observations import OBSERVATION_PRESETS
from trainers.models.common import Tanh, small_output_mlp

ENTITY_FEATURES = OBSERVATION_PRESETS["entities"]
"""The features of the ``entities`` observation preset, in order."""


def own_width(n_nearest: int) -> int:
    """Width of the ``entities`` observation's own part: position, centroid offset and the two
    lists of K nearest PoIs (3 entries each).

    Examples:
        >>> own_width(2)
        16
    """
    return 4 + 6 * n_nearest


def agent_columns(n_agents: int, n_nearest: int) -> int:
    """Width of an ``entities`` observation before its PoI slots: the own part and the
    N - 1 neighbour slots (what MADDPG's ``flat`` critic reads under ``model=set``).

    Examples:
        >>> agent_columns(n_agents=4, n_nearest=2)  # 16 + 3 x 3
        25
    """
    return own_width(n_nearest) + 3 * (n_agents - 1)


def check_entities(params) -> None:
    """Raise ``ValueError`` unless ``params.observation`` is the ``entities`` layout.

    Examples:
        >>> from effcov.params import make_params
        >>> check_entities(make_params(observation="entities"))
        >>> check_entities(make_params(observation="team"))
        Traceback (most recent call last):
        ...
        ValueError: model=set reads padded sets: ... not env.observation='team'.
    """
    if params.observation_features != ENTITY_FEATURES:
        raise ValueError(
            f"model=set reads padded sets: it needs env.observation=entities (the features "
            f"{list(ENTITY_FEATURES)}), not env.observation={params.observation!r}."
        )


def split_entities(
    obs: torch.Tensor, n_nearest: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """An ``entities`` observation [..., N, D] with K = ``n_nearest`` -> (own [..., N, 4 + 6K],
    neighbours [..., N, N-1, 3], PoIs [..., N, M, 3]); N is the agent dimension, M follows
    from the width.

    Examples:
        >>> own, near, pois = split_entities(torch.zeros(5, 4, 4 + 6 * 2 + 3 * 3 + 3 * 20), 2)
        >>> own.shape, near.shape, pois.shape
        (torch.Size([5, 4, 16]), torch.Size([5, 4, 3, 3]), torch.Size([5, 4, 20, 3]))
    """
    n, width = obs.shape[-2], obs.shape[-1]
    own = own_width(n_nearest)
    split = agent_columns(n, n_nearest)
    m, rest = divmod(width - split, 3)
    if rest or m < 1:
        raise ValueError(
            f"an entities observation of {n} agents and n_nearest_pois={n_nearest} has width "
            f"4 + 6 K + 3 (N - 1) + 3 M = {split} + 3 M; got {width}."
        )
    return (
        obs[..., :own],
        obs[..., own:split].unflatten(-1, (n - 1, 3)),
        obs[..., split:].unflatten(-1, (m, 3)),
    )


def _pool(h: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Masked mean and max over the set dimension: h [..., K, H] (in [-1, 1]), float 0/1
    mask [..., K, 1] -> [..., 2H]; an empty or wholly masked set pools to zeros."""
    if h.shape[-2] == 0:
        return h.new_zeros(*h.shape[:-2], 2 * h.shape[-1])
    count = mask.sum(-2)
    mean = (h * mask).sum(-2) / count.clamp_min(1.0)
    top = (h + (mask - 1.0) * _MASKED).amax(-2) * (count > 0)  # masked: far below -1
    return torch.cat([mean, top], -1)


_MASKED = 4.0
"""Subtracted from masked elements before the max (the encodings lie in [-1, 1])."""


def _element_net(in_features: int, units: int) -> nn.Sequential:
    """Each set element's encoding: one linear layer and a tanh (bounded, so an agent far
    outside the field reads no larger features; one layer keeps the [..., K, units] tensors
    few)."""
    return nn.Sequential(nn.Linear(in_features, units), Tanh())


class EntityEncoder(nn.Module):
    """An ``entities`` observation [..., N, D] -> one feature vector per agent [..., N, F].

    Each neighbour is read as its offset and in-range flag; each PoI as its offset from the
    agent, its deficit and its offset from the team centroid (what the team shares).

    Args:
        hidden_units (int): width of each set element's encoding.
        position_scale (float): divides the own position (the workspace size W).
        offset_scale (float): divides relative positions.
        n_nearest (int): K, the length of each list of nearest PoIs in the own part.

    Examples:
        >>> enc = EntityEncoder(8, position_scale=10.0, offset_scale=1.0, n_nearest=2)
        >>> enc(torch.zeros(5, 4, 16 + 3 * 3 + 3 * 20)).shape  # N = 4, M = 20
        torch.Size([5, 4, 48])
        >>> enc(torch.zeros(5, 6, 16 + 3 * 5 + 3 * 40)).shape  # N = 6, M = 40: same weights
        torch.Size([5, 6, 48])
    """

    def __init__(
        self, hidden_units: int, position_scale: float, offset_scale: float, n_nearest: int
    ) -> None:
        super().__init__()
        self.position_scale = float(position_scale)
        self.offset_scale = float(offset_scale)
        self.n_nearest = int(n_nearest)
        self.neighbour = _element_net(3, hidden_units)
        self.poi = _element_net(5, hidden_units)
        self.out_features = own_width(self.n_nearest) + 4 * hidden_units
        # the own part's entries are divided by W (position), the offset scale or 1 (deficits)
        k_scale = [self.offset_scale, self.offset_scale, 1.0] * (2 * self.n_nearest)
        scale = [self.position_scale] * 2 + [self.offset_scale] * 2 + k_scale
        self.register_buffer("own_scale", torch.tensor(scale), persistent=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        own, neighbours, pois = split_entities(obs, self.n_nearest)
        own_in = own / self.own_scale
        centroid = own_in[..., 2:4]  # c - x_i
        near = neighbours[..., 2:3].gt(0).to(obs.dtype)
        open_ = pois[..., 2:3].gt(0).to(obs.dtype)
        poi_offset = pois[..., :2] / self.offset_scale
        poi_in = torch.cat(
            [poi_offset, pois[..., 2:3], poi_offset - centroid.unsqueeze(-2)], -1
        )  # p_j - x_i, deficit, p_j - c
        h_near = self.neighbour(
            torch.cat([neighbours[..., :2] / self.offset_scale, neighbours[..., 2:3]], -1)
        )
        h_pois = self.poi(poi_in)
        return torch.cat([own_in, _pool(h_near, near), _pool(h_pois, open_)], -1)


class SetActorNet(nn.Module):
    """Each agent's action pre-activation [..., N, 2] (``outputs`` of them) from its own
    ``entities`` observation.

    Examples:
        >>> net = SetActorNet(16, 2, position_scale=10.0, offset_scale=1.0, n_nearest=1)
        >>> net(torch.zeros(3, 4, 10 + 9 + 60)).shape, net(torch.zeros(3, 8, 10 + 21 + 240)).shape
        (torch.Size([3, 4, 2]), torch.Size([3, 8, 2]))
    """

    def __init__(
        self,
        hidden_units: int,
        depth: int,
        position_scale: float,
        offset_scale: float,
        n_nearest: int,
        outputs: int = 2,
    ):
        super().__init__()
        self.encoder = EntityEncoder(hidden_units, position_scale, offset_scale, n_nearest)
        self.head = small_output_mlp(self.encoder.out_features, hidden_units, depth, outputs, Tanh)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(obs))


class SetSumQ(nn.Module):
    """MADDPG's additive critic on entity encodings: ``Q = sum_i f(enc(o_i), a_i)``, copied
    to every agent [..., N, 1]; with ``joint``, plus a term on the team's pooled encodings and
    actions, ``g(pool_i h(enc(o_i), a_i))`` (mean and max over the agents: still any N).

    Examples:
        >>> q = SetSumQ(8, 1, position_scale=10.0, offset_scale=1.0, n_nearest=1, joint=True)
        >>> obs, action = torch.zeros(5, 4, 10 + 3 * 3 + 3 * 20), torch.zeros(5, 4, 2)
        >>> q(obs, action).shape
        torch.Size([5, 4, 1])
    """

    def __init__(
        self,
        hidden_units: int,
        depth: int,
        position_scale: float,
        offset_scale: float,
        n_nearest: int,
        joint: bool = False,
    ):
        super().__init__()
        self.encoder = EntityEncoder(hidden_units, position_scale, offset_scale, n_nearest)
        width = self.encoder.out_features + 2
        self.head = small_output_mlp(width, hidden_units, depth)
        self.joint_agent = self.joint = None
        if joint:
            self.joint_agent = MLP(
                in_features=width,
                out_features=hidden_units,
                depth=1,
                num_cells=hidden_units,
                activation_class=nn.ReLU,
            )
            self.joint = small_output_mlp(2 * hidden_units, hidden_units, depth)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        own = torch.cat([self.encoder(obs), action], -1)  # [..., N, F + 2]
        q = self.head(own).sum(-2)  # [..., 1]
        if self.joint is not None:
            h = self.joint_agent(own)
            q = q + self.joint(torch.cat([h.mean(-2), h.amax(-2)], -1))
        return q.unsqueeze(-2).expand(*action.shape[:-1], 1)


class SetTeamValue(nn.Module):
    """MAPPO's team value on entity encodings: ``V = mean_i g(enc(o_i))``, copied to every
    agent [..., N, 1].

    Examples:
        >>> value = SetTeamValue(8, 1, position_scale=10.0, offset_scale=1.0, n_nearest=1)
        >>> value(torch.zeros(5, 4, 10 + 3 * 3 + 3 * 20)).shape  # N = 4, M = 20
        torch.Size([5, 4, 1])
    """

    def __init__(
        self,
        hidden_units: int,
        depth: int,
        position_scale: float,
        offset_scale: float,
        n_nearest: int,
    ):
        super().__init__()
        self.encoder = EntityEncoder(hidden_units, position_scale, offset_scale, n_nearest)
        self.head = MLP(
            in_features=self.encoder.out_features,
            out_features=1,
            depth=depth,
            num_cells=hidden_units,
            activation_class=Tanh,
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        v = self.head(self.encoder(obs)).mean(-2)  # [..., 1]
        return v.unsqueeze(-2).expand(*obs.shape[:-1], 1)


_SET_CRITIC_INPUTS = {
    SetSumQ: ("agent_sum", "agent_sum_joint"),
    SetTeamValue: ("observations",),
}


def check_set_critic_input(cls, critic_input) -> None:
    """Raise a ValueError naming ``algo.critic_input`` unless the set critic or value ``cls``
    can be built on it.

    Examples:
        >>> check_set_critic_input(SetSumQ, "agent_sum")
        >>> check_set_critic_input(SetTeamValue, "state")
        Traceback (most recent call last):
        ...
        ValueError: model=set needs algo.critic_input=observations (got 'state'): ...
    """
    allowed = _SET_CRITIC_INPUTS.get(cls)
    if allowed is not None and critic_input not in allowed:
        raise ValueError(
            f"model=set needs algo.critic_input={' or '.join(allowed)} (got {critic_input!r}): "
            "its critic reads every agent's entities observation."
        )


def set_network(env, cls, hidden_units: int, depth: int, offset_scale, critic_input=None, **kwargs):
    """A set network of class ``cls`` for ``env`` (which must observe ``entities``); a critic
    or value also needs the ``critic_input`` it is built on; ``kwargs`` go to ``cls``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="entities")
        >>> net = set_network(env, SetActorNet, hidden_units=8, depth=1, offset_scale=None)
        >>> net(env.reset()["agents", "observation"]).shape
        torch.Size([2, 4, 2])
    """
    check_set_critic_input(cls, critic_input)
    check_entities(env.params)
    w = env.params.workspace_size
    offset = w if offset_scale is None else offset_scale
    net = cls(hidden_units, depth, w, offset, n_nearest=env.params.n_nearest_pois, **kwargs)
    return net.to(env.device)

"""A linear slot scorer: which PoI of its work list each agent heads for, behind the layer.

The policy :mod:`trainers.rollout_choice` learns. Each agent scores the slots of its own order of
the team's work list (``team_pois_own_order``) by ``w . [team_pois_outer, distance, deficit]``
and heads at full speed for the best open slot (``team_pois_open``), else for the best
under-covered one, else hovers; ``w = 0`` takes the first open slot (its nearest open PoI).
It runs behind the connectivity layer (``<run>/policy.pt+connectivity``), which keeps the team
connected.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from effcov.actions import displacement_to_action
from effcov.keys import ACTION_KEY, OBS_KEY
from effcov.observations import feature_start
from effcov.params import TaskParams

SLOT_FEATURES = ("team_pois_outer", "distance", "deficit")
"""What the scorer reads per slot, in the order of its weights: the slot's distance from the
under-covered PoIs' centroid, its distance from the agent, and the coverage it still needs."""
NEEDED_FEATURES = ("team_pois_own_order", "team_pois_open", "team_pois_outer")
"""The observation features the scorer reads."""


def check_observation(params: TaskParams) -> None:
    """A clear error unless ``params`` observes every feature of :data:`NEEDED_FEATURES`.

    Examples:
        >>> from effcov.params import make_params
        >>> check_observation(make_params(observation="team"))
        Traceback (most recent call last):
        ...
        ValueError: env.observation=[...] lacks [...]: the slot scorer reads [...].
    """
    missing = [name for name in NEEDED_FEATURES if name not in params.observation_features]
    if missing:
        raise ValueError(
            f"env.observation={list(params.observation_features)} lacks {missing}: the slot "
            f"scorer reads {list(NEEDED_FEATURES)}."
        )


class LinearSlotChoice(TensorDictModuleBase):
    """Each agent heads at full speed for the open slot of its list whose ``weights .
    features`` is largest (else the largest under-covered slot; slot 0 if none).

    Args:
        params (TaskParams): the task; its observation has :data:`NEEDED_FEATURES`.
        weights (torch.Tensor, optional): one per :data:`SLOT_FEATURES`; zeros by default.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> from effcov.params import make_params
        >>> task = {"observation": list(NEEDED_FEATURES), "n_nearest_pois": 3}
        >>> policy = LinearSlotChoice(make_params(**task))
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, **task)
        >>> policy(env.reset())["agents", "action"].shape
        torch.Size([2, 4, 2])
    """

    def __init__(self, params: TaskParams, weights: torch.Tensor | None = None) -> None:
        super().__init__()
        check_observation(params)
        self.params, self.k = params, params.n_nearest_pois
        self.slots = feature_start("team_pois_own_order", params)
        self.opened = feature_start("team_pois_open", params)
        self.outer = feature_start("team_pois_outer", params)
        self.register_buffer(
            "weights", torch.zeros(len(SLOT_FEATURES)) if weights is None else weights.clone()
        )
        self.in_keys, self.out_keys = [OBS_KEY], [ACTION_KEY]

    def slot_view(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per slot of ``obs`` ``[..., O]``: the offsets ``p_j - x_i`` ``[..., K, 2]``, the
        features ``[..., K, 3]`` and the level ``[..., K]``: 2 open, 1 under-covered, 0 covered."""
        k = self.k
        slots = obs[..., self.slots : self.slots + 3 * k].unflatten(-1, (k, 3))
        offset, deficit = slots[..., :2], slots[..., 2]
        outer = obs[..., self.outer : self.outer + k]
        features = torch.stack([outer, offset.norm(dim=-1), deficit], -1)
        level = (deficit > 0).to(torch.uint8) + (obs[..., self.opened : self.opened + k] > 0)
        return offset, features, level

    def best(self, features: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
        """The slot per agent ``[...]`` of :meth:`slot_view`'s ``features`` and ``level``: the
        best-scored slot of the highest level."""
        score = features @ self.weights
        return score.masked_fill(level < level.amax(-1, keepdim=True), -torch.inf).argmax(-1)

    def choose(self, obs: torch.Tensor) -> torch.Tensor:
        """The slot per agent ``[...]`` of ``obs``."""
        return self.best(*self.slot_view(obs)[1:])

    def heading(self, offset: torch.Tensor, slot: torch.Tensor) -> torch.Tensor:
        """The action ``[..., 2]`` that heads at full speed for ``slot`` ``[...]`` of the slots
        at ``offset`` ``[..., K, 2]``."""
        move = offset.gather(-2, slot[..., None, None].expand(*slot.shape, 1, 2)).squeeze(-2)
        return displacement_to_action(move, self.params)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        offset, features, level = self.slot_view(tensordict.get(OBS_KEY))
        return tensordict.set(ACTION_KEY, self.heading(offset, self.best(features, level)))


def make_slot_choice(env, **_) -> LinearSlotChoice:
    """The scorer for ``env`` (weights zero until a policy file's are loaded).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=1, seed=0, observation=list(NEEDED_FEATURES))
        >>> make_slot_choice(env).weights.tolist()
        [0.0, 0.0, 0.0]
    """
    return LinearSlotChoice(env.params).to(env.device)

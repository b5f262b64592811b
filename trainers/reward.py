"""The learner's reward: eq. (6) plus what an algorithm adds to learn from it.

The env's reward (eq. 6) is what every run logs and reports. A learner sees it with
(``algo`` settings, conf/algo/shared.yaml):

* potential-based shaping ``F(s, s') = gamma Phi(s') - Phi(s)``, which keeps the optimal
  policies of the task (Ng, Harada & Russell, ICML 1999). The potential is a weighted sum of
  two negative costs of a state: ``coverage``, the total deficit
  sum_j max(E*_j - E_j, 0) / E*_j in PoIs, and ``distance``, the agents' mean distance to
  their nearest under-covered PoI in units of the workspace size (0 when every PoI is
  covered). A terminal state (an exit through the virtual boundary) keeps its potential, so
  leaving is not paid the remaining cost as a bonus;
* ``boundary_penalty`` at a step that leaves the virtual boundary (not eq. 6): leaving costs
  what it says, the same under CCA and NCA;
* ``connectivity_ramp``: the learner's p* grows linearly from 0 to the env's over that share
  of ``total_frames`` (a curriculum: cover first, then stay connected);
* ``reward_scale``, a factor on the whole.

Examples:
    >>> import torch
    >>> from effcov.params import TaskParams
    >>> agents = torch.tensor([[[0.0, 0.0]]])  # one agent 3 from the one PoI (W = 10)
    >>> pois, coverage = torch.tensor([[[3.0, 0.0]]]), torch.tensor([[0.0]])
    >>> params = TaskParams(n_agents=1, n_pois=1)
    >>> potential(agents, pois, coverage, params, ShapingWeights(coverage=2.0, distance=5.0))
    tensor([-3.5000])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase

from effcov.geometry import pairwise_sq_distances
from effcov.keys import AGENT_POSITION_KEY, COVERAGE_KEY, POI_POSITION_KEY, REWARD_KEY
from effcov.params import TaskParams


@dataclass
class ShapingWeights:
    """Weights of the potential's two terms (both zero means no shaping).

    Examples:
        >>> ShapingWeights().any(), ShapingWeights(distance=1.0).any()
        (False, True)
    """

    coverage: float = 0.0
    distance: float = 0.0

    def any(self) -> bool:
        return self.coverage != 0.0 or self.distance != 0.0


def potential(
    agents: torch.Tensor,
    pois: torch.Tensor,
    coverage: torch.Tensor,
    params: TaskParams,
    weights: ShapingWeights,
) -> torch.Tensor:
    """Phi of states: agents [..., N, 2], PoIs [..., M, 2], coverage [..., M] -> [...].

    Examples:
        >>> params = TaskParams(n_agents=1, n_pois=1)  # E* = 4: coverage 2 leaves half the deficit
        >>> agents, pois, coverage = torch.zeros(1, 2), torch.ones(1, 2), torch.tensor([2.0])
        >>> potential(agents, pois, coverage, params, ShapingWeights(coverage=1.0)).item()
        -0.5
    """
    phi = agents.new_zeros(agents.shape[:-2])
    desired = torch.tensor(params.desired_coverage_list, device=agents.device)
    deficit = (1.0 - coverage / desired).clamp_min(0.0)
    if weights.coverage:
        phi = phi - weights.coverage * deficit.sum(-1)
    if weights.distance:
        sq_dist = pairwise_sq_distances(agents, pois)  # [..., N, M]
        open_ = (deficit > 0).unsqueeze(-2)
        # the root of the least squared distance (>= 0): the least distance (roots are monotone)
        nearest = sq_dist.masked_fill_(~open_, torch.inf).amin(-1).sqrt()  # [..., N]
        nearest = torch.where(open_.any(-1), nearest, torch.zeros_like(nearest))
        phi = phi - weights.distance * nearest.mean(-1) / params.workspace_size
    return phi


def shaping_term(
    batch: TensorDictBase, params: TaskParams, weights: ShapingWeights, gamma: float
) -> torch.Tensor:
    """F = gamma Phi(s') - Phi(s) of every transition of ``batch``: [*B, 1].

    Examples:
        >>> from tensordict import TensorDict
        >>> z, c, params = torch.zeros(1, 1, 2), torch.zeros(1, 1), TaskParams(n_agents=1, n_pois=1)
        >>> state = lambda c: {"agents": {"position": z}, "pois": {"position": z, "coverage": c}}
        >>> batch = TensorDict({**state(c), "next": state(c + 4)}, [1])  # the PoI becomes covered
        >>> shaping_term(batch, params, ShapingWeights(coverage=1.0), gamma=0.9).tolist()
        [[1.0]]
    """

    def phi(td: TensorDictBase) -> torch.Tensor:
        return potential(
            td.get(AGENT_POSITION_KEY),
            td.get(POI_POSITION_KEY),
            td.get(COVERAGE_KEY),
            params,
            weights,
        )

    return (gamma * phi(batch.get("next")) - phi(batch)).unsqueeze(-1)


def connectivity_ramp(algo: DictConfig, frames: int | None) -> float:
    """The share of p* that the learner is charged for a batch collected after ``frames``
    frames: linear from 0 to 1 over ``algo.connectivity_ramp`` x ``total_frames`` frames, 1
    from there on (and with a ramp of 0 or ``frames`` None).

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algo = OmegaConf.create({"connectivity_ramp": 0.5, "total_frames": 1000})
        >>> [connectivity_ramp(algo, f) for f in (0, 250, 500, 900, None)]
        [0.0, 0.5, 1.0, 1.0, 1.0]
    """
    ramp_frames = algo.connectivity_ramp * algo.total_frames
    if ramp_frames <= 0 or frames is None:
        return 1.0
    return min(frames / ramp_frames, 1.0)


def learner_reward(
    batch: TensorDictBase, params: TaskParams, algo: DictConfig, frames: int | None = None
) -> torch.Tensor:
    """The reward the learner sees [*B, N, 1] for a batch collected after ``frames`` frames:
    eq. (6) plus ``algo.shaping``'s term, ``algo.boundary_penalty`` at an exit and the ramp's
    share of p* taken off (:func:`connectivity_ramp`), times ``algo.reward_scale``. The logged
    and reported reward stays eq. (6).

    Examples:
        >>> from tensordict import TensorDict
        >>> algo = OmegaConf.create(dict(shaping=dict(coverage=0.0, distance=0.0), gamma=0.99,
        ...     boundary_penalty=0.0, connectivity_ramp=0.0, total_frames=10, reward_scale=2.0))
        >>> batch = TensorDict({"next": {"agents": {"reward": torch.ones(1, 2, 1)}}}, [1])
        >>> learner_reward(batch, TaskParams(n_agents=2, n_pois=1), algo).tolist()  # x reward_scale
        [[[2.0], [2.0]]]
    """
    reward = batch.get(("next", *REWARD_KEY))
    weights = ShapingWeights(**OmegaConf.to_container(algo.shaping))
    if weights.any():
        reward = reward + shaping_term(batch, params, weights, algo.gamma).unsqueeze(-2)
    if algo.boundary_penalty:
        hit = batch.get(("next", "boundary_hit")).to(reward.dtype).unsqueeze(-2)  # [*B, 1, 1]
        reward = reward + float(algo.boundary_penalty) * hit
    offset = (connectivity_ramp(algo, frames) - 1.0) * params.connectivity_penalty
    if offset:
        apart = ~batch.get(("next", "connected"))  # [*B, 1]
        reward = reward + offset * apart.to(reward.dtype).unsqueeze(-2)
    return algo.reward_scale * reward

"""The learner's reward: eq. (6) plus what the algorithm adds to learn from it.

The env's reward (eq. 6) is what every run logs and reports. A learner may see more
(``algo`` settings, conf/algo/shared.yaml): potential-based shaping (:mod:`effcov.shaping`,
which leaves the optimal policy unchanged), a penalty at an exit through the virtual boundary,
a penalty per step with a PoI still under-covered, a penalty on the connectivity layer's
repairs (a learner behind the layer), a penalty on each agent cut off from teammates, a
penalty on the coverage a PoI receives beyond its E*, a credit to each agent for the coverage
only it gave, and a scale.
"""

from __future__ import annotations

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase

from effcov.actions import action_to_displacement
from effcov.controllers import ConnectivityFilter
from effcov.geometry import adjacency, component_sizes, pairwise_sq_distances, sensing_quality
from effcov.keys import (
    ACTION_KEY,
    AGENT_POSITION_KEY,
    COVERAGE_KEY,
    POI_POSITION_KEY,
    REWARD_KEY,
)
from effcov.params import TaskParams
from effcov.shaping import ShapingWeights, shaping_term
from trainers.curriculum import schedule_progress


def connectivity_ramp(algo: DictConfig, frames: int | None) -> float:
    """The share of the learner's connectivity terms (p*, ``shaping.connectivity`` and
    ``unreachable_penalty``) that a batch collected after ``frames`` frames is charged: with
    ``algo.connectivity_ramp`` > 0 it grows linearly from 0 to 1 over that share of
    ``total_frames`` (a curriculum: the team first learns to cover, then to stay connected);
    1 from there on, with a ramp of 0 and with ``frames`` None.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algo = OmegaConf.create({"connectivity_ramp": 0.5, "total_frames": 1000})
        >>> [connectivity_ramp(algo, f) for f in (0, 250, 500, 900, None)]
        [0.0, 0.5, 1.0, 1.0, 1.0]
    """
    return schedule_progress(algo.connectivity_ramp, algo.total_frames, frames)


def incomplete_share(algo: DictConfig, frames: int | None) -> float:
    """1 where a batch collected after ``frames`` frames is charged ``algo.incomplete_penalty``,
    0 before ``algo.incomplete_penalty_start`` x ``total_frames`` frames (the team first learns
    to cover and choose, then to hurry the last PoI); 1 with ``frames`` None.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algo = OmegaConf.create({"incomplete_penalty_start": 0.5, "total_frames": 1000})
        >>> [incomplete_share(algo, f) for f in (0, 499, 500, 900, None)]
        [0.0, 0.0, 1.0, 1.0, 1.0]
    """
    if frames is None:
        return 1.0
    return float(frames >= algo.incomplete_penalty_start * algo.total_frames)


def learner_reward(
    batch: TensorDictBase, params: TaskParams, algo: DictConfig, frames: int | None = None
) -> torch.Tensor:
    """The reward the learner sees [*B, N, 1], by ``algo``'s ``shaping``, ``boundary_penalty``,
    ``incomplete_penalty`` (from ``incomplete_penalty_start``: :func:`incomplete_share`),
    ``repair_penalty``, ``unreachable_penalty``, ``connectivity_ramp`` (for a batch collected
    after ``frames`` frames: :func:`connectivity_ramp`) and
    ``coverage_credit`` and ``reward_scale`` (:func:`shaped_reward`). The logged and reported
    reward stays eq. (6)."""
    share = connectivity_ramp(algo, frames)
    weights = OmegaConf.to_container(algo.shaping)
    weights["connectivity"] *= share
    reward = shaped_reward(
        batch,
        params,
        weights,
        algo.gamma,
        boundary_penalty=float(algo.boundary_penalty),
        incomplete_penalty=incomplete_share(algo, frames) * algo.incomplete_penalty,
        overshoot_penalty=algo.overshoot_penalty,
        repair_penalty=algo.repair_penalty,
        unreachable_penalty=share * algo.unreachable_penalty,
        connectivity_offset=(share - 1.0) * params.connectivity_penalty,
        coverage_credit=algo.coverage_credit,
        credit_zero_sum=algo.coverage_credit_zero_sum,
    )
    return algo.reward_scale * reward


def shaped_reward(
    batch: TensorDictBase,
    params: TaskParams,
    weights: dict,
    gamma: float,
    boundary_penalty: float = 0.0,
    incomplete_penalty: float = 0.0,
    overshoot_penalty: float = 0.0,
    repair_penalty: float = 0.0,
    unreachable_penalty: float = 0.0,
    connectivity_offset: float = 0.0,
    coverage_credit: float = 0.0,
    credit_zero_sum: bool = True,
) -> torch.Tensor:
    """Eq. (6) [*B, N, 1], plus the potential-based shaping term of ``weights``
    (:mod:`effcov.shaping`), plus ``boundary_penalty`` at a step that leaves the virtual
    boundary, plus ``incomplete_penalty`` at every step that ends with a PoI under-covered.

    Neither penalty is potential-based: each changes the learner's task on purpose.
    ``boundary_penalty`` makes leaving cost what it says, the same under CCA and NCA (the
    defaults' ``-1 / (1 - gamma)``: one unit of penalty for ever);
    ``incomplete_penalty`` makes every step before the last PoI is covered cost the same, so
    the learner hurries to complete (eq. 6 pays the last PoI only 1/M of the coverage reward,
    min-steps counts it whole). ``overshoot_penalty`` times :func:`overshoot` is added at every
    step: sensing that completes a PoI with more than it needed is wasted (a team that covers
    each PoI with all its agents at once wastes the most). ``repair_penalty`` times
    :func:`repair_distance` is added at every step: for a learner behind the connectivity
    layer, the cost of leaning on it.
    ``unreachable_penalty`` times :func:`unreachable_share` is added to each agent's reward at
    every step: the agents that part from the team are charged, not the whole team.
    ``coverage_credit`` times :func:`marginal_coverage_credit` is added to each agent's reward:
    with ``credit_zero_sum`` the team's sum is unchanged and each agent's share follows the
    coverage only it gave; without, the team also earns more for sensing no teammate repeats.
    ``connectivity_offset`` is added at every step that ends disconnected (a learner's p* other
    than the env's: :func:`connectivity_ramp`)."""
    reward = batch.get(("next", *REWARD_KEY))
    weights = ShapingWeights(**weights)
    if weights.any():
        reward = reward + shaping_term(batch, params, weights, gamma).unsqueeze(-2)
    if boundary_penalty:
        hit = batch.get(("next", "boundary_hit")).to(reward.dtype).unsqueeze(-2)  # [*B, 1, 1]
        reward = reward + boundary_penalty * hit
    if incomplete_penalty:
        open_ = batch.get(("next", "coverage_rate")) < 1.0  # [*B, 1]
        reward = reward + incomplete_penalty * open_.to(reward.dtype).unsqueeze(-2)
    if overshoot_penalty:
        reward = reward + overshoot_penalty * overshoot(batch, params)
    if repair_penalty:
        reward = reward + repair_penalty * repair_distance(batch, params)
    if unreachable_penalty:
        reward = reward + unreachable_penalty * unreachable_share(batch, params)
    if coverage_credit:
        credit = marginal_coverage_credit(batch, params, credit_zero_sum)
        reward = reward + coverage_credit * credit
    if connectivity_offset:
        apart = ~batch.get(("next", "connected"))  # [*B, 1]
        reward = reward + connectivity_offset * apart.to(reward.dtype).unsqueeze(-2)
    return reward


def marginal_coverage_credit(
    batch: TensorDictBase, params: TaskParams, zero_sum: bool = True
) -> torch.Tensor:
    """Each agent's marginal useful coverage in the step, minus the team's mean [*B, N, 1].

    Agent i's marginal coverage is what the team's useful coverage (each PoI's increment,
    capped at what it still needed, in units of its E*) loses without agent i's sensing in
    the step (eq. 1 at the env's substeps): 0 for an agent on a PoI its teammates complete
    anyway, its whole increment on a PoI only it covers (a difference reward). Minus the mean
    over the team (``zero_sum``), the credits sum to 0: they move the reward between agents,
    not its total; without it each agent gets its marginal coverage itself.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from effcov.params import TaskParams
        >>> params = TaskParams(n_agents=3, n_pois=2)  # E* = 4, M_p dt = 1 on a PoI
        >>> # agents 0 and 1 sit on PoI 0, which needs 1 more; agent 2 on PoI 1, which needs 4
        >>> xy = torch.tensor([[[1.0, 1.0], [1.0, 1.0], [5.0, 5.0]]])
        >>> pois = {"position": torch.tensor([[[1.0, 1.0], [5.0, 5.0]]]),
        ...         "coverage": torch.tensor([[3.0, 0.0]])}
        >>> batch = TensorDict({"agents": {"position": xy}, "pois": pois,
        ...     "next": {"agents": {"position": xy}, "pois": pois}}, batch_size=[1])
        >>> # marginal coverage 0, 0 and 1/4 of a PoI; the mean 1/12 taken off each
        >>> [round(v, 4) for v in marginal_coverage_credit(batch, params).flatten().tolist()]
        [-0.0833, -0.0833, 0.1667]
        >>> marginal_coverage_credit(batch, params, zero_sum=False).flatten().tolist()
        [0.0, 0.0, 0.25]
    """
    before = batch.get(AGENT_POSITION_KEY)  # [*B, N, 2]
    after = batch.get(("next", *AGENT_POSITION_KEY))
    pois = batch.get(("next", *POI_POSITION_KEY))  # where the agents sense them
    k = params.coverage_substeps
    fractions = torch.arange(1, k + 1, dtype=before.dtype, device=before.device) / k
    path = before.unsqueeze(-2) + fractions.unsqueeze(-1) * (after - before).unsqueeze(-2)
    sq = pairwise_sq_distances(path.flatten(-3, -2), pois)  # [*B, N K, M]
    sensed = sensing_quality(sq, params.sensing_radius, params.peak_sensing)
    sensed = sensed.unflatten(-2, (before.shape[-2], k)).sum(-2) * (params.dt / k)  # [*B, N, M]
    desired = torch.tensor(params.desired_coverage_list, dtype=sensed.dtype, device=sensed.device)
    needed = (desired - batch.get(COVERAGE_KEY)).clamp_min(0.0).unsqueeze(-2)  # [*B, 1, M]
    total = sensed.sum(-2, keepdim=True)
    lost = total.minimum(needed) - (total - sensed).minimum(needed)  # [*B, N, M]
    marginal = (lost / desired).sum(-1)  # [*B, N], in PoIs
    if zero_sum:
        marginal = marginal - marginal.mean(-1, keepdim=True)
    return marginal.unsqueeze(-1)


def overshoot(batch: TensorDictBase, params: TaskParams) -> torch.Tensor:
    """The coverage the PoIs completed in the step received beyond their E*, in PoIs (each
    PoI's excess over its E*) [*B, 1, 1]: 0 when every completed PoI got just what it needed.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from effcov.params import TaskParams
        >>> params = TaskParams(n_agents=2, n_pois=3)  # E* = 4
        >>> before = torch.tensor([[3.0, 2.0, 5.0]])  # PoI 2 was complete already
        >>> after = torch.tensor([[5.0, 3.0, 6.0]])  # PoI 0 completes with 1 to spare
        >>> batch = TensorDict({"pois": {"coverage": before},
        ...     "next": {"pois": {"coverage": after}}}, batch_size=[1])
        >>> overshoot(batch, params).flatten().tolist()
        [0.25]
    """
    excess = excess_coverage(batch, params)
    desired = torch.tensor(params.desired_coverage_list, dtype=excess.dtype, device=excess.device)
    return (excess / desired).sum(-1, keepdim=True).unsqueeze(-1)


def excess_coverage(batch: TensorDictBase, params: TaskParams) -> torch.Tensor:
    """What each PoI completed in the step received beyond its E* [*B, M] (0 for the others);
    :func:`overshoot` is its sum in PoIs."""
    before = batch.get(COVERAGE_KEY)  # [*B, M]
    after = batch.get(("next", *COVERAGE_KEY))
    desired = torch.tensor(params.desired_coverage_list, dtype=after.dtype, device=after.device)
    return (after - desired).clamp_min(0.0) * (before < desired)


def unreachable_share(batch: TensorDictBase, params: TaskParams) -> torch.Tensor:
    """The share of each agent's teammates outside its connected component of the range graph
    after the step [*B, N, 1]: 0 in a connected team, 1 for an agent with no path to any.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from effcov.params import TaskParams
        >>> params = TaskParams(n_agents=3)  # R = 2
        >>> xy = torch.tensor([[[0.0, 0.0], [1.5, 0.0], [5.0, 0.0]]])  # 0-1 linked, 2 alone
        >>> batch = TensorDict({"next": {"agents": {"position": xy}}}, batch_size=[1])
        >>> unreachable_share(batch, params).flatten().tolist()
        [0.5, 0.5, 1.0]
    """
    position = batch.get(("next", *AGENT_POSITION_KEY))
    n = position.shape[-2]
    if n == 1:
        return position.new_zeros(*position.shape[:-1], 1)
    sizes = component_sizes(adjacency(position, params.comm_range))
    return ((n - sizes) / (n - 1)).to(position.dtype).unsqueeze(-1)


def repair_distance(batch: TensorDictBase, params: TaskParams) -> torch.Tensor:
    """How far the connectivity layer moves the agents' proposed moves [*B, 1, 1]: the mean over
    agents of ``||d(repaired action) - d(action)|| / d_max`` (``d`` the env's displacement).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from effcov.params import TaskParams
        >>> params = TaskParams(n_agents=2, action_mode="cartesian")
        >>> batch = TensorDict({"agents": {"position": torch.tensor([[[0.0, 0.0], [1.0, 0.0]]]),
        ...     "action": torch.tensor([[[-1.0, 0.0], [1.0, 0.0]]])}}, batch_size=[1])
        >>> # apart to 3 > R = 2: the root makes its move, the follower stops at R (1 - 1e-3)
        >>> # from it, 1.002 short of its own: the mean over the two agents is 0.501
        >>> round(float(repair_distance(batch, params)), 3)
        0.501
    """
    position, action = batch.get(AGENT_POSITION_KEY), batch.get(ACTION_KEY)
    with torch.no_grad():
        repaired = ConnectivityFilter(params).repair(position, action)
    moved = action_to_displacement(repaired, params) - action_to_displacement(action, params)
    return (moved.norm(dim=-1).mean(-1, keepdim=True) / params.max_distance).unsqueeze(-1)

"""Per-episode metrics of the paper (Sec. IV) from a rollout, as docs/design.md defines them.

Each row of a rollout tensordict [B, T] is read from its first step: its first episode is
the one measured (a rollout started by ``reset``, or a collector batch with
``reset_at_each_iter``). Steps after the episode's end (a boundary termination) count as not
connected; the episode's coverage is the one at its last step.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from effcov import geometry
from effcov.keys import AGENT_POSITION_KEY, REWARD_KEY

METRICS = (
    "coverage_rate",
    "connection_rate",
    "join_steps",
    "split_steps",
    "min_steps",
    "components",
    "completed",
    "return",
    "boundary_hit",
)


def episode_metrics(rollout: TensorDictBase, max_steps: int, comm_range: float) -> TensorDict:
    """Metrics of the first episode of each row of ``rollout`` [B, T].

    Args:
        rollout (TensorDictBase): a rollout of :class:`effcov.EffectiveCoverageEnv` with the
            ``("next", ...)`` entries ``coverage_rate``, ``connected``, ``boundary_hit``,
            ``done``, ``("agents", "reward")`` and ``("agents", "position")``.
        max_steps (int): T of the task (the connection rate is T_c / T).
        comm_range (float): R of the range graph (for ``components``).

    Returns:
        a :class:`~tensordict.TensorDict` [B] with float entries ``coverage_rate`` (M*/M at
        the last step), ``connection_rate`` (T_c / T), ``join_steps`` (the steps before the
        range graph is first connected: T if never) and ``split_steps`` (the disconnected
        steps after that; the T steps an episode ends short of, at a boundary exit or with the
        rollout, count as split once the team has joined and as join before:
        ``connection_rate`` is 1 - (``join_steps`` + ``split_steps``) / T), ``min_steps``
        (first step with every PoI covered, T if none), ``components`` (the mean number of
        connected components of the range graph after each of the episode's steps; 1:
        connected), ``completed`` (1 if that step exists), ``return`` (sum of the eq. (6)
        reward) and ``boundary_hit`` (1 if the episode ended at the boundary).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=3, seed=0, max_steps=10)
        >>> metrics = episode_metrics(env.rollout(10, break_when_any_done=False), 10, 2.0)
        >>> metrics["connection_rate"].shape
        torch.Size([3])
    """
    nxt = rollout.get("next")
    done = nxt.get("done").squeeze(-1)  # [B, T]
    # in_episode[t]: step t belongs to the first episode (no done strictly before t)
    in_episode = first_episode_mask(rollout)
    t = done.shape[-1]
    ended = done.any(-1)
    last = torch.where(
        ended, done.float().argmax(-1), torch.full_like(ended, t - 1, dtype=torch.long)
    )
    gather = lambda x: x.gather(-1, last.unsqueeze(-1)).squeeze(-1)  # noqa: E731
    coverage = nxt.get("coverage_rate").squeeze(-1)
    connected = nxt.get("connected").squeeze(-1) & in_episode
    full = (coverage >= 1.0) & in_episode
    steps = torch.arange(1, t + 1, device=done.device).expand_as(full)
    first_full = torch.where(full, steps, torch.full_like(steps, max_steps)).amin(-1)
    joined = torch.where(connected, steps - 1, torch.full_like(steps, max_steps)).amin(-1)
    apart = max_steps - connected.sum(-1)
    reward = nxt.get(REWARD_KEY)[..., 0, 0]
    members = geometry.reachability(geometry.adjacency(nxt.get(AGENT_POSITION_KEY), comm_range))
    agents = torch.arange(members.shape[-1], device=members.device)
    count = (members.to(torch.uint8).argmax(-1) == agents).sum(-1)  # one first member each
    steps_in = in_episode.sum(-1).clamp_min(1)
    return TensorDict(
        coverage_rate=gather(coverage),
        connection_rate=connected.sum(-1).float() / max_steps,
        join_steps=joined.float(),
        split_steps=(apart - joined).float(),
        min_steps=first_full.float(),
        components=(count * in_episode).sum(-1).float() / steps_in,
        completed=full.any(-1).float(),
        **{"return": (reward * in_episode).sum(-1)},
        boundary_hit=gather(nxt.get("boundary_hit").squeeze(-1)).float(),
        batch_size=done.shape[:1],
    )


def first_episode_mask(rollout: TensorDictBase) -> torch.Tensor:
    """Bool [B, T]: the steps of each row's first episode.

    Examples:
        >>> done = torch.tensor([[False, True, False, True]]).unsqueeze(-1)  # ends at step 1
        >>> first_episode_mask(TensorDict({"next": {"done": done}}, batch_size=[1, 4])).tolist()
        [[True, True, False, False]]
    """
    done = rollout.get(("next", "done")).squeeze(-1).long()
    return (torch.cumsum(done, -1) - done) == 0


def completed_inside_mask(rollout: TensorDictBase) -> torch.Tensor:
    """Bool [B, T]: the steps of each row's first episode if that episode ended inside the
    rollout other than at the virtual boundary: the transitions the paper trains on.

    Examples:
        >>> done = torch.tensor([[False, True, False], [True, False, False]]).unsqueeze(-1)
        >>> hit = torch.tensor([[False] * 3, [True, False, False]]).unsqueeze(-1)  # row 1: out
        >>> rollout = TensorDict({"next": {"done": done, "boundary_hit": hit}}, batch_size=[2, 3])
        >>> completed_inside_mask(rollout).tolist()
        [[True, True, False], [False, False, False]]
    """
    nxt = rollout.get("next")
    first = first_episode_mask(rollout)
    end = nxt.get("done").squeeze(-1) & first
    clean_end = end & ~nxt.get("boundary_hit").squeeze(-1)
    return first & clean_end.any(-1, keepdim=True)

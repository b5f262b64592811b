"""The per-episode metrics on hand-made rollouts: connection, when the team first joins, how
long it is split after, min-steps, components."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from effcov.keys import AGENT_POSITION_KEY, REWARD_KEY
from effcov.metrics import METRICS, episode_metrics

T = 6
R = 2.0


def _rollout(
    connected: list[list[bool]], done_at: list[int | None], full_at: int = T - 1
) -> TensorDict:
    """Two agents per row: 1 apart where ``connected`` says so, 5 apart otherwise; the row's
    episode ends at the boundary at step ``done_at`` (0-based), or runs on; every PoI is
    covered from step ``full_at`` (0-based) on."""
    b, t = len(connected), len(connected[0])
    linked = torch.tensor(connected)
    gap = torch.where(linked, 1.0, 5.0)  # [B, t]
    pos = torch.zeros(b, t, 2, 2)
    pos[..., 1, 0] = gap
    done = torch.zeros(b, t, dtype=torch.bool)
    boundary = torch.zeros(b, t, dtype=torch.bool)
    for row, step in enumerate(done_at):
        if step is not None:
            done[row, step] = boundary[row, step] = True
    done[:, -1] = True
    coverage = torch.full((b, t), 0.5)
    coverage[:, full_at:] = 1.0
    nxt = TensorDict(
        {
            "done": done.unsqueeze(-1),
            "connected": linked.unsqueeze(-1),
            "boundary_hit": boundary.unsqueeze(-1),
            "coverage_rate": coverage.unsqueeze(-1),
            AGENT_POSITION_KEY: pos,
            REWARD_KEY: torch.ones(b, t, 2, 1),
        },
        batch_size=[b, t],
    )
    return TensorDict({"next": nxt}, batch_size=[b, t])


@pytest.mark.parametrize(
    "connected,done_at,join,split",
    [
        ([False, False, True, True, False, True], None, 2, 1),  # joins after 2, splits once
        ([False] * T, None, T, 0),  # never joins: every step is joining
        ([True] * T, None, 0, 0),
        # ends at the boundary at step 3: the 2 steps after it count as split
        ([True, False, True, True, True, True], 3, 0, 3),
        # ends at the boundary at step 1 before it ever joined: every step counts as join
        ([False, False, True, True, True, True], 1, T, 0),
        # a rollout 2 steps short of T: the missing steps count as split
        ([True, True, False, True], None, 0, 3),
    ],
)
def test_join_and_split_steps_add_up_to_the_disconnected_steps(connected, done_at, join, split):
    m = episode_metrics(_rollout([connected], [done_at]), T, R)
    assert m["join_steps"].item() == join and m["split_steps"].item() == split
    assert m["connection_rate"].item() == pytest.approx(1 - (join + split) / T)


def test_min_steps_and_components_by_hand():
    m = episode_metrics(_rollout([[False, False, True, True, True, True]], [None], 3), T, R)
    assert m["min_steps"].item() == 4 and m["completed"].item() == 1  # every PoI at step 4
    never = episode_metrics(_rollout([[True] * T], [None], T), T, R)  # never all covered
    assert never["min_steps"].item() == T and never["completed"].item() == 0
    assert m["components"].item() == pytest.approx((2 + 2 + 1 + 1 + 1 + 1) / T)
    assert set(METRICS) == set(m.keys())

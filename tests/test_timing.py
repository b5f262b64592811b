"""Where a run's time goes (``time_split_s``) and when it first tested well
(``time_to_quality``), in ``summary.json``."""

from __future__ import annotations

import pytest

from tests.tiny_runs import MADDPG_TINY, MAPPO_TINY, compose_cfg
from trainers.timing import PARTS, split


@pytest.mark.parametrize("app", ["maddpg", "mappo"])
def test_the_time_split_adds_up_to_the_wall_time_with_every_part_timed(app, tmp_path):
    from trainers.maddpg import train as train_maddpg
    from trainers.mappo import train as train_mappo

    tiny = MADDPG_TINY if app == "maddpg" else MAPPO_TINY
    train = train_maddpg if app == "maddpg" else train_mappo
    summary = train(compose_cfg(app, "+experiment=cca", *tiny), tmp_path)
    parts, wall = summary["time_split_s"], summary["wall_time_s"]
    assert list(parts) == list(PARTS)
    assert all(seconds >= 0 for seconds in parts.values()), parts  # no part counted twice
    assert parts["other"] < 0.05 * wall  # the timed parts add up to the wall time within 5%
    timed = ("env_physics", "env_exchange", "env_observation", "policy", "loss_forward")
    for part in (*timed, "loss_backward"):  # the default env exchanges over links (memory)
        assert parts[part] > 0, part
    assert summary["final_test_s"] > 0


def test_the_split_of_hand_made_totals():
    totals = {
        "collect": 10.0,
        "env/step": 6.0,
        "env/exchange": 1.5,
        "env/observation": 2.5,
        "policy": 3.0,
        "update": 8.0,
        "update/sample": 1.0,
        "update/loss": 2.0,
        "update/backward": 2.5,
        "update/optimiser": 0.5,
        "update/target": 0.25,
        "evaluation": 1.5,
        "logging_checkpoints": 0.5,
    }
    parts = split(totals, wall_s=21.0)
    assert parts["env_physics"] == 2.0 and parts["collector"] == 1.0
    assert parts["update_other"] == 1.75 and parts["other"] == 1.0
    assert sum(parts.values()) == 21.0


def test_time_to_quality_is_the_first_test_meeting_it_and_null_when_none_does(
    tmp_path, monkeypatch
):
    """Tests faked to 0.5 then 0.99 coverage (connection 0.99): time-to-quality is the second
    test's frames, as the eval curve shows; a run whose tests never meet it writes null."""
    import trainers.loop
    from trainers.maddpg import train

    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    assert train(cfg, tmp_path / "real")["time_to_quality"] is None  # 2 tiny batches
    coverage = iter([0.5, 0.99])

    def evaluate(*args, **kwargs):
        out = original(*args, **kwargs)
        out.update({"eval/coverage_rate": next(coverage), "eval/connection_rate": 0.99})
        return out

    original = trainers.loop.evaluate_run
    monkeypatch.setattr(trainers.loop, "evaluate_run", evaluate)
    summary = train(cfg, tmp_path / "faked")
    curve = (tmp_path / "faked" / "cca" / "scalars" / "eval" / "coverage_rate.csv").read_text()
    first = next(int(r.split(",")[0]) for r in curve.split() if float(r.split(",")[1]) >= 0.97)
    assert summary["time_to_quality"]["frames"] == first == 80
    assert 0 < summary["time_to_quality"]["seconds"] <= summary["wall_time_s"]

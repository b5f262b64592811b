"""Runs that survive a cluster: a stop signal at any point of a batch, then ``resume=auto``, gives
the numbers of a run never stopped; a damaged or crafted checkpoint is passed over or refused,
naming the file."""

from __future__ import annotations

import os
import pickle
import signal
from pathlib import Path

import pytest
import torch
from omegaconf import open_dict

from tests.tiny_runs import MADDPG_TINY, compose_cfg
from trainers.algorithms import ALGORITHMS
from trainers.checkpoint_files import check_checkpoint
from trainers.config import TrainConfig
from trainers.loop import run
from trainers.maddpg import train
from trainers.resume import resumed_config

KEYS = ("coverage_rate", "connection_rate", "min_steps", "return")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The tiny MADDPG run (two batches of 40 frames, a checkpoint after each), never stopped."""
    run_dir = tmp_path_factory.mktemp("full")
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    return train(cfg, run_dir), run_dir


def _terminate():
    os.kill(os.getpid(), signal.SIGTERM)  # what a scheduler sends before its deadline


def _stopping_learner(phase: str, monkeypatch):
    """The MADDPG learner, with SIGTERM sent once during ``phase`` of the first batch."""
    import trainers.loop

    def build(cfg, env):
        learner = ALGORITHMS["maddpg"].learner(cfg, env)
        if phase == "collection":  # the 3rd of the first batch's 10 steps
            calls = []

            def hook(module, args, out):
                calls.append(1)
                if len(calls) == 3:
                    _terminate()

            learner.explore.register_forward_hook(hook)
        elif phase == "update":
            original = learner.update

            def update(*args, **kwargs):
                _terminate()
                return original(*args, **kwargs)

            learner.update = update
        return learner

    if phase == "test":
        original = trainers.loop.evaluate_run

        def evaluate(*args, **kwargs):
            _terminate()
            return original(*args, **kwargs)

        monkeypatch.setattr(trainers.loop, "evaluate_run", evaluate)
    return build


@pytest.mark.parametrize("phase", ["collection", "update", "test"])
def test_a_signal_anywhere_in_a_batch_checkpoints_it_and_resume_auto_ends_as_unstopped(
    phase, uninterrupted, tmp_path, monkeypatch
):
    """SIGTERM while the first batch is collected, updated on or tested: the run ends after
    that batch with its checkpoint and exit status 143; the same command with resume=auto
    continues to the numbers of the run never stopped."""
    full, _ = uninterrupted
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)
    with pytest.raises(SystemExit) as stopped:
        run(cfg, tmp_path, _stopping_learner(phase, monkeypatch))
    assert stopped.value.code == 143
    monkeypatch.undo()
    saved = sorted((tmp_path / "checkpoints").glob("checkpoint-*"))
    assert [p.name for p in saved] == ["checkpoint-000000000040"]  # the first batch's
    assert not (tmp_path / "summary.json").exists()
    with open_dict(cfg):
        cfg.resume = "auto"
    resumed = train(resumed_config(cfg, TrainConfig, tmp_path), tmp_path)
    assert {k: resumed[k] for k in KEYS} == {k: full[k] for k in KEYS}


def test_resume_auto_starts_afresh_where_there_is_no_checkpoint(tmp_path):
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, "resume=auto")
    assert resumed_config(cfg, TrainConfig, tmp_path).resume is None


def test_the_stop_signal_is_passed_on_to_the_handler_before_the_run(tmp_path, monkeypatch):
    """A scheduler's wrapper (submitit requeues on SIGUSR2) gets the signal once the
    checkpoint is on disk."""
    seen = []

    def scheduler(number, frame):
        seen.append((number, sorted(p.name for p in (tmp_path / "checkpoints").iterdir())))

    previous = signal.signal(signal.SIGUSR2, scheduler)
    try:
        cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY)

        def build(cfg, env):
            learner = ALGORITHMS["maddpg"].learner(cfg, env)
            original = learner.update

            def update(*args, **kwargs):
                os.kill(os.getpid(), signal.SIGUSR2)
                return original(*args, **kwargs)

            learner.update = update
            return learner

        with pytest.raises(SystemExit):
            run(cfg, tmp_path, build)
    finally:
        signal.signal(signal.SIGUSR2, previous)
    assert seen == [(signal.SIGUSR2, ["checkpoint-000000000040"])]


def _copy_run(source: Path, dest: Path) -> Path:
    import shutil

    shutil.copytree(source / "checkpoints", dest / "checkpoints")
    return dest


def _first_memmap(checkpoint: Path) -> Path:
    return sorted(checkpoint.rglob("*.memmap"))[0]


def test_a_truncated_newest_checkpoint_falls_back_to_the_previous_one(
    uninterrupted, tmp_path, caplog
):
    """The newest checkpoint cut short: resume=auto says so, continues from the one before it
    and ends with the uninterrupted run's numbers."""
    full, full_dir = uninterrupted
    run_dir = _copy_run(full_dir, tmp_path)
    newest = run_dir / "checkpoints" / "checkpoint-000000000080"
    cut = _first_memmap(newest)
    cut.write_bytes(cut.read_bytes()[:-4])
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, "resume=auto")
    with caplog.at_level("WARNING"):
        resumed_cfg = resumed_config(cfg, TrainConfig, run_dir)
    assert resumed_cfg.resume.endswith("checkpoint-000000000040")
    assert "checkpoint-000000000080 is incomplete" in caplog.text and cut.name in caplog.text
    assert (run_dir / "checkpoints" / "damaged-checkpoint-000000000080").is_dir()  # set aside
    resumed = train(resumed_cfg, run_dir)
    assert {k: resumed[k] for k in KEYS} == {k: full[k] for k in KEYS}
    check_checkpoint(newest)  # the run wrote its step again, whole


@pytest.mark.parametrize("given", ["checkpoints", "run", "home"])
def test_resume_from_a_run_or_its_checkpoints_folder_takes_its_newest(
    given, uninterrupted, tmp_path, monkeypatch
):
    run_dir = _copy_run(uninterrupted[1], tmp_path / "run")
    path = {"checkpoints": run_dir / "checkpoints", "run": run_dir, "home": "~/run"}[given]
    monkeypatch.setenv("HOME", str(tmp_path))
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, f"resume='{path}'")
    resumed = resumed_config(cfg, TrainConfig)
    assert resumed.resume == str(run_dir / "checkpoints" / "checkpoint-000000000080")


def _resume_error(path) -> str:
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, f"resume={path}")
    with pytest.raises(ValueError) as error:
        resumed_config(cfg, TrainConfig)
    return str(error.value)


def test_a_file_that_is_not_a_checkpoint_fails_naming_it(tmp_path):
    junk = tmp_path / "notes.txt"
    junk.write_text("not a checkpoint")
    message = _resume_error(junk)
    assert message.startswith(f"resume={junk}: {junk} is not a checkpoint this version reads")
    assert "does not exist" in _resume_error(tmp_path / "missing")


def test_a_checkpoint_of_another_format_version_fails_naming_it(uninterrupted, tmp_path):
    import json

    run_dir = _copy_run(uninterrupted[1], tmp_path)
    checkpoint = run_dir / "checkpoints" / "checkpoint-000000000040"
    manifest = json.loads((checkpoint / "manifest.json").read_text())
    manifest["format_version"] = 99
    (checkpoint / "manifest.json").write_text(json.dumps(manifest))
    message = _resume_error(checkpoint)
    assert f"{checkpoint} is not a checkpoint this version reads" in message
    assert "format version 99" in message


def test_a_checkpoint_with_a_missing_file_fails_naming_it(uninterrupted, tmp_path):
    run_dir = _copy_run(uninterrupted[1], tmp_path)
    checkpoint = run_dir / "checkpoints" / "checkpoint-000000000040"
    gone = _first_memmap(checkpoint)
    gone.unlink()
    assert f"{checkpoint} is incomplete: {gone} is missing" in _resume_error(checkpoint)


@pytest.mark.parametrize("damaged", ["value.json", "state.json"], ids=["config", "state"])
def test_a_checkpoint_with_a_json_file_cut_short_fails_naming_it(damaged, uninterrupted, tmp_path):
    run_dir = _copy_run(uninterrupted[1], tmp_path)
    checkpoint = run_dir / "checkpoints" / "checkpoint-000000000040"
    cut = sorted(checkpoint.rglob(damaged))[0]
    cut.write_text(cut.read_text()[:10])
    assert f"{checkpoint} is incomplete: {cut} is not JSON" in _resume_error(checkpoint)


def test_a_checkpoint_of_another_trainer_fails_naming_it(uninterrupted, tmp_path):
    checkpoint = _copy_run(uninterrupted[1], tmp_path) / "checkpoints" / "checkpoint-000000000040"
    cfg = compose_cfg("mappo", "+experiment=cca", f"resume={checkpoint}")
    with pytest.raises(ValueError) as error:
        resumed_config(cfg, TrainConfig)
    assert str(error.value).startswith(
        f"resume={checkpoint}: the checkpoint's config (algo=maddpg) does not fit this trainer's"
    )


def test_a_resume_that_resizes_a_network_fails_naming_the_checkpoint(uninterrupted, tmp_path):
    checkpoint = _copy_run(uninterrupted[1], tmp_path) / "checkpoints" / "checkpoint-000000000040"
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, f"resume={checkpoint}")
    resumed = resumed_config(cfg, TrainConfig)
    resumed.algo.hidden_units = 8  # the saved networks have 16
    with pytest.raises(ValueError, match=f"resume={checkpoint}: the checkpoint does not fit"):
        train(resumed, tmp_path / "run")
    assert not list((tmp_path / "run").glob("*.*"))  # no policy.pt, no summary.json


class _RunsCode:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_crafted_pickle_in_a_checkpoint_is_refused_without_running_it(uninterrupted, tmp_path):
    """The replay buffer's prefetch queue is a pickle: one that would call code (here: create a
    file) is refused before TorchRL would unpickle it."""
    run_dir = _copy_run(uninterrupted[1], tmp_path)
    checkpoint = run_dir / "checkpoints" / "checkpoint-000000000080"
    (pickled,) = checkpoint.rglob("*.pkl")
    marker = tmp_path / "code_ran"
    pickled.write_bytes(pickle.dumps({"version": 1, "queue": (_RunsCode(marker),)}))
    message = _resume_error(checkpoint)
    assert f"{pickled} is a pickle that is not plain data" in message
    assert "refused without being loaded" in message
    assert not marker.exists()
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, "resume=auto")
    assert resumed_config(cfg, TrainConfig, run_dir).resume.endswith("checkpoint-000000000040")
    assert not marker.exists()


def test_resume_auto_on_the_command_line_keeps_its_group_choices(tmp_path):
    # under Hydra, +experiment=... and model=... choose config groups: the resumed run must not
    # try to set them as keys of the saved config (it failed naming 'experiment')
    import json
    import shutil
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, "-m", "trainers.maddpg", "+experiment=nca", "model=gnn"]
    cmd += [
        "budget=smoke",
        "logger=none",
        "eval.gif_episodes=0",
        "progress=false",
        f"hydra.run.dir={tmp_path}",
    ]
    first = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    uninterrupted = json.loads((tmp_path / "summary.json").read_text())
    newest = max((tmp_path / "checkpoints").glob("checkpoint-*"))
    shutil.rmtree(newest)  # as if stopped before the last batch's checkpoint
    again = subprocess.run(
        cmd + ["resume=auto"], cwd=root, capture_output=True, text=True, timeout=300
    )
    assert again.returncode == 0, again.stderr[-2000:]
    resumed = json.loads((tmp_path / "summary.json").read_text())
    for key in ("coverage_rate", "connection_rate", "min_steps", "frames", "updates"):
        assert resumed[key] == uninterrupted[key], key


def test_resuming_on_another_device_than_the_checkpoints_fails_naming_both(
    uninterrupted, monkeypatch
):
    import trainers.resume

    _, run_dir = uninterrupted
    monkeypatch.setattr(trainers.resume, "value_overrides", lambda: ["device=cuda"])
    cfg = compose_cfg("maddpg", "+experiment=cca", *MADDPG_TINY, f"resume={run_dir}")
    with pytest.raises(ValueError, match="device='cuda' is not on this machine"):
        resumed_config(cfg, TrainConfig, run_dir)  # no GPU here: the device's own error
    monkeypatch.setattr(trainers.resume, "check_device", torch.device)  # as if a GPU were here
    with pytest.raises(ValueError, match="written with device=cpu and this run asks for device="):
        resumed_config(cfg, TrainConfig, run_dir)
    monkeypatch.setattr(trainers.resume, "value_overrides", lambda: ["device=cpu"])
    assert resumed_config(cfg, TrainConfig, run_dir).device == "cpu"

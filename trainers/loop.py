"""The training loop the gradient trainers share: collect, update, log, evaluate, checkpoint,
finish (its test and its final files also end the rollout trainer's runs).

A trainer supplies an :class:`~trainers.algorithms.base.Algorithm` (its networks, losses and
update rule); this module owns everything else, so every algorithm's runs write the same files
(``summary.json``, ``policy.pt``, CSV/wandb scalars, eval GIFs, ``checkpoints/``) and log the
same metrics. What serves one option hooks in as a :class:`~trainers.callbacks.Callback`.

Each batch is one episode of every env (a TorchRL :class:`~torchrl.collectors.Collector` with
``reset_at_each_iter``): batches are whole episodes, so a run checkpointed between batches
resumes bit for bit, and the episode metrics of every batch are exact.
"""

from __future__ import annotations

import json
import logging
import signal
import time
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl import timeit
from torchrl.checkpoint import (
    GlobalRNGState,
    StopOnSignal,
)
from torchrl.collectors import Collector
from torchrl.envs import Compose, DoneTransform, TransformedEnv

from effcov import EffectiveCoverageEnv
from effcov.controllers import ConnectivityRepair, with_connectivity
from effcov.evaluation import SUMMARY_METRICS, evaluate_policy, summarize
from effcov.files import write_json
from effcov.keys import REWARD_KEY
from effcov.metrics import episode_metrics
from trainers import timing
from trainers.algorithms.base import Algorithm
from trainers.callbacks import Callback, callbacks_for
from trainers.config import check_run
from trainers.models import check_model, save_policy
from trainers.run_io import (
    GeneratorState,
    RunState,
    make_logger,
    progress_bar,
    restored_checkpointer,
    write_eval_gif,
)
from trainers.timing import CollectionClock, split

log = logging.getLogger(__name__)


STOP_SIGNALS = (signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2, signal.SIGINT)
"""The signals that end a run after its batch, with a checkpoint (SIGUSR2: submitit's warning
ahead of a time limit or a preemption, ``hydra/launcher=slurm``)."""

DIAGNOSTIC_ENVS = 64
"""The learners' diagnostics at each test read the episodes of the latest batch's first that
many envs (7,680 transitions at T = 120): estimates of means, whatever ``algo.n_envs``."""

STOPPED_EXIT_CODE = 143
"""The exit status of a run stopped by one of :data:`STOP_SIGNALS` after its checkpoint
(128 + SIGTERM, as a scheduler expects of a job it terminated)."""


def collection_env(base_env: EffectiveCoverageEnv, safety: bool = False) -> TransformedEnv:
    """The env a learner collects from: ``base_env`` with the root done and reward keys its
    losses read (:class:`~torchrl.envs.DoneTransform`); with ``safety`` the connectivity layer
    repairs every action before the env executes it
    (:class:`~effcov.controllers.ConnectivityRepair`; the data keep the policy's action).

    Examples:
        >>> env = collection_env(EffectiveCoverageEnv(n_envs=2, seed=0))
        >>> env.reset()["done"].shape
        torch.Size([2, 1])
    """
    done = DoneTransform(reward_key=REWARD_KEY, done_keys=base_env.done_keys)
    transforms = [done]
    if safety:
        transforms.append(ConnectivityRepair(base_env.params))
    return TransformedEnv(base_env, Compose(*transforms))


def set_torch(cfg: DictConfig) -> None:
    """Apply the run's torch settings: ``threads`` (0: torch's default) and
    ``matmul_precision``.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> set_torch(OmegaConf.create({"threads": 0, "matmul_precision": "highest"}))
        >>> torch.get_float32_matmul_precision()
        'highest'
    """
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.set_float32_matmul_precision(cfg.matmul_precision)


def run(
    cfg: DictConfig,
    run_dir: Path,
    build_learner: Callable[[DictConfig, EffectiveCoverageEnv], Algorithm],
    callbacks: list[Callback] | None = None,
) -> dict:
    """Train the learner of ``build_learner(cfg, env)`` as ``cfg`` says, with ``callbacks``
    (by default those ``cfg`` asks for: :func:`~trainers.callbacks.callbacks_for`), writing
    everything under ``run_dir``; returns the summary (also written to
    ``run_dir/summary.json``).

    Examples:
        >>> # python -m trainers.maddpg +experiment=cca budget=smoke (trainers.entry calls run)
    """
    algo = cfg.algo
    check_run(cfg)
    check_model(cfg.model)
    batch_frames = algo.n_envs * cfg.env.max_steps
    if algo.total_frames < batch_frames:
        raise ValueError(
            f"algo.total_frames={algo.total_frames} is less than one batch: it must be at least "
            f"algo.n_envs x env.max_steps = {batch_frames}."
        )
    callbacks = callbacks_for(cfg) if callbacks is None else callbacks
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    set_torch(cfg)
    torch.manual_seed(cfg.seed)
    env_params = OmegaConf.to_container(cfg.env, resolve=True)
    T = env_params["max_steps"]
    base_env = EffectiveCoverageEnv(
        n_envs=algo.n_envs, seed=cfg.seed, device=cfg.device, **env_params
    )
    env = collection_env(base_env, safety=cfg.safety is not None)
    learner = build_learner(cfg, base_env)
    setup_log, setup_start = {}, time.perf_counter()
    if cfg.resume is None:  # a resumed run was set up before its checkpoint
        for callback in callbacks:
            setup_log.update(callback.on_setup(learner, base_env, cfg))
    pretrain_time_s = time.perf_counter() - setup_start if setup_log else 0.0
    # Built before the restore: its construction draws from the RNGs, and the restore then
    # puts them back where the checkpointed run was.
    collector = Collector(
        env,
        learner.explore,
        frames_per_batch=algo.n_envs * T,
        total_frames=-1,
        reset_at_each_iter=True,
        device=base_env.device,
        auto_register_policy_transforms=False,
        # each batch is consumed (stored, or turned into minibatches) before the next one is
        # collected into the same buffers: no copy of the batch, its coverage maps included
        return_same_td=True,
    )
    state = RunState(pretrain_time_s=pretrain_time_s)  # a resume restores the saved one
    checkpointer = restored_checkpointer(
        cfg,
        run_dir,
        **learner.checkpoint_parts(),
        env_rng=GeneratorState(base_env.generator),
        run_state=state,
        rng=GlobalRNGState(),
    )

    logger = make_logger(cfg, run_dir)
    if logger is not None:
        for key, value in setup_log.items():
            logger.log_scalar(key, value, step=0)
    # any of STOP_SIGNALS (SLURM's or submitit's advance warning, Ctrl-C): finish the batch,
    # checkpoint, exit
    stop = StopOnSignal(STOP_SIGNALS)
    clock = CollectionClock(learner.explore)
    timing.reset()
    if state.frames < algo.total_frames:
        with stop:
            bar = progress_bar(cfg, algo.total_frames, state.frames)
            start = time.perf_counter() - state.wall_time_s
            next_eval = (state.frames // cfg.eval.every_frames + 1) * cfg.eval.every_frames
            batches = iter(collector)
            while True:
                tick = time.perf_counter()
                with clock.collecting():
                    batch = next(batches)
                state.collect_time_s += time.perf_counter() - tick
                episodes = episode_metrics(batch, T, base_env.params.comm_range)
                state.frames += batch.numel()
                state.episodes += batch.shape[0]
                train_log = _episode_log(episodes)
                t_update = time.perf_counter()
                with timeit("update"):
                    losses = learner.update(batch, state.frames)
                state.update_time_s += time.perf_counter() - t_update
                state.updates += int(losses.pop("updates", 0))
                train_log.update(losses)
                train_log.update(learner.after_batch(state.frames))
                collector.update_policy_weights_()
                train_log.update(
                    {
                        "train/episodes": state.episodes,
                        "train/updates": state.updates,
                        "time/wall_s": time.perf_counter() - start,
                    }
                )
                if state.frames >= next_eval or state.frames >= algo.total_frames:
                    next_eval += cfg.eval.every_frames
                    state.add_times(timing.take())
                    with timeit("evaluation"):
                        tested = _tested_policy(learner, cfg, env_params)
                        tests = evaluate_run(tested, env_params, cfg, run_dir, logger, state.frames)
                        train_log.update(tests)
                        train_log.update(learner.diagnostics(batch[:DIAGNOSTIC_ENVS]))
                    # the test's own steps
                    timing.discard("env/step", "env/exchange", "env/observation")
                    state.reached(tests, time.perf_counter() - start)
                with timeit("logging_checkpoints"):
                    state.wall_time_s = time.perf_counter() - start
                    state.add_times(timing.take())
                    train_log.update(_time_log(state))
                    bar.set_postfix(_postfix(train_log))
                    if logger is not None:
                        for key, value in train_log.items():
                            logger.log_scalar(key, value, step=state.frames)
                    bar.update(batch.numel())
                    checkpointer.save(state.frames, force=stop.requested)
                state.add_times(timing.take())
                state.wall_time_s = time.perf_counter() - start
                if state.frames >= algo.total_frames or stop.requested:
                    break
            bar.close()
        checkpointer.save(state.frames, force=True)
    collector.shutdown()
    if stop.requested:
        log.info(
            "%s: stopped at %d frames; resume=auto continues the run",
            stop.signal_name,
            state.frames,
        )
        pass_on(stop.signal_name)
        raise SystemExit(STOPPED_EXIT_CODE)
    safety = None if cfg.safety is None else cfg.safety.name
    tested = _tested_policy(learner, cfg, env_params)
    return finish_run(
        learner.actor, learner.model, tested, env_params, cfg, run_dir, state, logger, safety
    )


def pass_on(signal_name: str) -> None:
    """Hand a stop signal, once the run's checkpoint is written, to the handler that was there
    before the run, if that is Python code (submitit's: it requeues the job on SIGUSR2, and logs
    SIGTERM); the interpreter's own handlers are not called.

    Examples:
        >>> before = signal.signal(signal.SIGUSR2, lambda n, frame: print(signal.Signals(n).name))
        >>> pass_on("SIGUSR2")  # the handler that was there before the run
        SIGUSR2
        >>> _ = signal.signal(signal.SIGUSR2, before)
    """
    number = signal.Signals[signal_name]
    handler = signal.getsignal(number)
    if callable(handler) and handler is not signal.default_int_handler:
        handler(number, None)


def _time_log(state: RunState) -> dict:
    """The ``time/<part>`` seconds of the run so far (:func:`trainers.timing.split`)."""
    return {f"time/{k}": v for k, v in split(state.time_totals, state.wall_time_s).items()}


def _episode_log(episodes) -> dict:
    """The ``train/`` means of a batch's episode metrics."""
    log = {
        f"train/{k}": float(episodes[k].float().mean())
        for k in ("return", "coverage_rate", "connection_rate", "min_steps")
    }
    log["train/boundary_hit_rate"] = float(episodes["boundary_hit"].float().mean())
    return log


PROGRESS = {
    "cov": "train/coverage_rate",
    "conn": "train/connection_rate",
    "ret": "train/return",
    "eval_cov": "eval/coverage_rate",
    "eval_conn": "eval/connection_rate",
}
"""What the progress bar shows of a batch's log, by its short name."""


def _postfix(log: dict) -> dict:
    return {name: f"{log[key]:.2f}" for name, key in PROGRESS.items() if key in log}


def _tested_policy(learner: Algorithm, cfg: DictConfig, env_params: dict):
    """The learner's deterministic actor, behind the connectivity layer if it trained behind
    it (``cfg.safety``)."""
    if cfg.safety is None:
        return learner.actor
    return with_connectivity(learner.actor, env_params).to(cfg.device)


def evaluate_run(tested, env_params, cfg, run_dir, logger, frames) -> dict:
    """The test during training: ``tested`` on ``cfg.eval``'s episodes, its ``eval/`` means
    (and GIFs of its first ``eval.gif_episodes`` episodes under ``<run>/videos``, sent to a
    wandb or TensorBoard logger too).

    Examples:
        >>> cfg = OmegaConf.create({"eval": {"episodes": 2, "seed": 0, "gif_episodes": 0},
        ...                         "seed": 0, "device": "cpu"})
        >>> tests = evaluate_run(None, {"max_steps": 3}, cfg, Path("."), None, frames=0)
        >>> sorted(tests)[:3]  # None: random actions
        ['eval/boundary_hit_rate', 'eval/components', 'eval/connection_rate']
    """
    metrics, rollout = evaluate_policy(
        tested,
        env_params,
        episodes=cfg.eval.episodes,
        seed=cfg.eval.seed,
        device=cfg.device,
    )
    summary = summarize(metrics, seed=cfg.seed)
    out = {f"eval/{k}": summary[k]["mean"] for k in SUMMARY_METRICS}
    out["eval/boundary_hit_rate"] = summary["boundary_hit_rate"]
    for episode in range(cfg.eval.gif_episodes):
        gif = run_dir / "videos" / f"eval_{frames:09d}_ep{episode}.gif"
        write_eval_gif(rollout, env_params, gif, logger, step=frames, episode=episode)
    return out


def finish_run(actor, model, tested, env_params, cfg, run_dir, state, logger, safety) -> dict:
    """Save ``actor`` (with its ``model`` description) as ``policy.pt``, run the final test of
    ``tested`` (the actor as tested, behind the layer named ``safety`` if any) and write
    ``summary.json``.

    Examples:
        >>> # the end of each run of python -m trainers.maddpg, trainers.mappo and rollout_choice
    """
    trained = model if safety is None else {**model, "safety": safety}  # its layer
    save_policy(run_dir / "policy.pt", actor, env_params, trained)
    final_start = time.perf_counter()
    metrics, _ = evaluate_policy(
        tested,
        env_params,
        episodes=cfg.eval.final_episodes,
        seed=cfg.eval.seed,
        device=cfg.device,
    )
    summary = summarize(metrics, seed=cfg.seed)
    summary.update(
        frames=state.frames,
        updates=state.updates,
        wall_time_s=state.wall_time_s,
        time_split_s=split(state.time_totals, state.wall_time_s) if state.time_totals else None,
        final_test_s=time.perf_counter() - final_start,
        time_to_quality=state.time_to_quality(),
        collect_time_s=state.collect_time_s,
        update_time_s=state.update_time_s,
        pretrain_time_s=state.pretrain_time_s,
        frames_per_s=state.frames / max(state.collect_time_s, 1e-9),
        updates_per_s=state.updates / max(state.update_time_s, 1e-9),
        experiment=cfg.experiment_name,
        algorithm=OmegaConf.select(cfg, "algo.name", default=model["family"]),
        safety=safety,
        seed=cfg.seed,
    )
    write_json(run_dir / "summary.json", summary)
    if logger is not None:
        for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
            logger.log_scalar(f"final/{key}", summary[key]["mean"], step=state.frames)
        experiment = getattr(logger, "experiment", None)
        for close in ("finish", "flush"):  # wandb's run ends; TensorBoard's events reach disk
            if hasattr(experiment, close):
                getattr(experiment, close)()
                break
    log.info("summary: %s", json.dumps(summary))
    return summary

"""MADDPG on the effective-coverage task: ``python -m trainers.maddpg +experiment=cca|nca``.

The paper's Algorithm 1 from TorchRL parts: a :class:`~torchrl.collectors.Collector` over the
batched env (one episode of every env per batch, ``reset_at_each_iter``), a
:class:`~torchrl.data.TensorDictReplayBuffer`, :class:`~torchrl.objectives.DDPGLoss` with a
TD(0) target on centralised critics (``trainers.models``), :class:`~torchrl.objectives.SoftUpdate`
(tau = 0.01), annealed :class:`~torchrl.modules.AdditiveGaussianModule` exploration,
TorchRL loggers and :class:`~torchrl.checkpoint.RunCheckpointer` checkpoints.

The actor objective is DDPGLoss's: every agent's critic on the joint action of the current
actors, ``-mean_i Q_i(S, mu_1(o_1), ..., mu_N(o_N))``. Eq. (7) keeps the other agents'
replayed actions; with the paper's shared reward both ascend the same team value.

Virtual boundary (paper Sec. III-B): with ``algo.drop_boundary_episodes`` (default) the
transitions of an episode that ended outside the boundary never reach the replay buffer;
set it to false to store them as terminal transitions.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictSequential
from torchrl.checkpoint import (
    Checkpoint,
    GlobalRNGState,
    RunCheckpointer,
    resolve_checkpoint_path,
    resume_config,
)
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer
from torchrl.envs import DoneTransform, TransformedEnv
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from effcov import EffectiveCoverageEnv
from effcov.evaluation import evaluate_policy, summarize
from effcov.metrics import completed_inside_mask, episode_metrics
from effcov.shaping import ShapingWeights, shaping_term
from trainers.config import TrainConfig, register_configs
from trainers.models import (
    ACTION_KEY,
    OBS_KEY,
    PARAM_KEY,
    VALUE_KEY,
    make_actor,
    make_critic,
    save_policy,
)
from trainers.run_io import (
    GeneratorState,
    RunState,
    make_logger,
    progress_bar,
    write_eval_gif,
    write_json,
)

log = logging.getLogger(__name__)

REPLAY_KEYS = (
    OBS_KEY,
    ACTION_KEY,
    "state",
    ("next", OBS_KEY),
    ("next", "state"),
    ("next", "agents", "reward"),
    ("next", "agents", "done"),
    ("next", "agents", "terminated"),
)

register_configs()


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train MADDPG as ``cfg`` says, writing everything under ``run_dir``; returns the summary."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    algo = cfg.algo
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    env_params = OmegaConf.to_container(cfg.env, resolve=True)
    T = env_params["max_steps"]
    frames_per_batch = algo.n_envs * T

    base_env = EffectiveCoverageEnv(
        n_envs=algo.n_envs, seed=cfg.seed, device=cfg.device, **env_params
    )
    env = TransformedEnv(
        base_env, DoneTransform(reward_key=("agents", "reward"), done_keys=base_env.done_keys)
    )
    model = {
        "hidden_units": algo.hidden_units,
        "depth": algo.depth,
        "share_params": algo.share_actor,
    }
    actor = make_actor(base_env, **model)
    critic = make_critic(base_env, algo.hidden_units, algo.depth, algo.share_critic)
    noise = AdditiveGaussianModule(
        spec=base_env.full_action_spec_unbatched[ACTION_KEY],
        sigma_init=algo.noise_sigma_init,
        sigma_end=algo.noise_sigma_end,
        annealing_num_steps=algo.noise_annealing_frames,
        action_key=ACTION_KEY,
        device=base_env.device,
    )
    explore = TensorDictSequential(actor, noise)

    loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True, loss_function="l2")
    loss.set_keys(
        state_action_value=VALUE_KEY,
        reward=("agents", "reward"),
        done=("agents", "done"),
        terminated=("agents", "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=algo.gamma)
    target_update = SoftUpdate(loss, tau=algo.tau)
    actor_params = list(actor.parameters())
    critic_params = list(critic.parameters())
    opt_actor = torch.optim.Adam(actor_params, lr=algo.lr_actor)
    opt_critic = torch.optim.Adam(critic_params, lr=algo.lr_critic)
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(algo.buffer_size, device=base_env.device),
        sampler=RandomSampler(),
        batch_size=algo.batch_size,
    )

    # Built before the restore: its construction draws from the RNGs, and the restore then
    # puts them back where the checkpointed run was.
    collector = Collector(
        env,
        explore,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        reset_at_each_iter=True,
        device=base_env.device,
        auto_register_policy_transforms=False,
    )
    state = RunState()
    checkpoint = Checkpoint(
        config=OmegaConf.to_container(cfg, resolve=False),
        loss=loss,
        noise=noise,
        opt_actor=opt_actor,
        opt_critic=opt_critic,
        replay_buffer=buffer,
        env_rng=GeneratorState(base_env.generator),
        run_state=state,
        rng=GlobalRNGState(),
    )
    checkpointer = RunCheckpointer(
        checkpoint,
        directory=run_dir / "checkpoints",
        interval=cfg.checkpoint.every_frames,
        keep_last=cfg.checkpoint.keep_last,
        optional=(),
        resume_path=cfg.resume,
    )
    checkpointer.restore()

    logger = make_logger(cfg, run_dir)
    summary_path = run_dir / "summary.json"
    if state.frames < algo.total_frames:
        bar = progress_bar(cfg, algo.total_frames, state.frames)
        start = time.perf_counter() - state.wall_time_s
        tick = time.perf_counter()
        next_eval = (state.frames // cfg.eval.every_frames + 1) * cfg.eval.every_frames
        for batch in collector:
            state.collect_time_s += time.perf_counter() - tick
            ep = episode_metrics(batch, T)
            keep = (
                completed_inside_mask(batch)
                if algo.drop_boundary_episodes
                else torch.ones(batch.shape, dtype=torch.bool, device=batch.device)
            )
            if keep.any():  # a batch whose every episode hit the boundary stores nothing
                buffer.extend(_replay_data(batch, base_env.params, algo)[keep])
            state.frames += batch.numel()
            state.episodes += batch.shape[0]
            train_log = {
                f"train/{k}": float(ep[k].float().mean())
                for k in ("return", "coverage_rate", "connection_rate", "min_steps")
            }
            train_log["train/boundary_hit_rate"] = float(ep["boundary_hit"].mean())
            train_log["train/stored_fraction"] = float(keep.float().mean())
            if len(buffer) >= algo.batch_size:
                t_update = time.perf_counter()
                losses = _update(
                    loss, buffer, actor, opt_actor, opt_critic, actor_params, critic_params,
                    target_update, algo,
                )  # fmt: skip
                state.updates += algo.updates_per_batch
                state.update_time_s += time.perf_counter() - t_update
                train_log.update(losses)
            noise.step(batch.numel())
            collector.update_policy_weights_()
            state.wall_time_s = time.perf_counter() - start
            train_log.update(
                {
                    "train/episodes": state.episodes,
                    "train/updates": state.updates,
                    "train/sigma": float(noise.sigma),
                    "time/wall_s": state.wall_time_s,
                }
            )
            if state.frames >= next_eval or state.frames >= algo.total_frames:
                next_eval += cfg.eval.every_frames
                eval_log = _evaluate(actor, env_params, cfg, run_dir, logger, state.frames)
                train_log.update(eval_log)
                bar.set_postfix(
                    cov=f"{train_log['train/coverage_rate']:.2f}",
                    conn=f"{train_log['train/connection_rate']:.2f}",
                    eval_cov=f"{eval_log['eval/coverage_rate']:.2f}",
                    eval_conn=f"{eval_log['eval/connection_rate']:.2f}",
                )
            else:
                bar.set_postfix(
                    cov=f"{train_log['train/coverage_rate']:.2f}",
                    conn=f"{train_log['train/connection_rate']:.2f}",
                    ret=f"{train_log['train/return']:.1f}",
                )
            if logger is not None:
                for key, value in train_log.items():
                    logger.log_scalar(key, value, step=state.frames)
            bar.update(batch.numel())
            checkpointer.save(state.frames)
            tick = time.perf_counter()
            if state.frames >= algo.total_frames:
                break
        bar.close()
        checkpointer.save(state.frames, force=True)
    collector.shutdown()

    save_policy(run_dir / "policy.pt", actor, env_params, model)
    metrics, _ = evaluate_policy(
        actor,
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
        collect_time_s=state.collect_time_s,
        update_time_s=state.update_time_s,
        frames_per_s=state.frames / max(state.collect_time_s, 1e-9),
        updates_per_s=state.updates / max(state.update_time_s, 1e-9),
        experiment=cfg.experiment_name,
        seed=cfg.seed,
    )
    write_json(summary_path, summary)
    if logger is not None:
        for key in ("coverage_rate", "connection_rate", "min_steps", "return"):
            logger.log_scalar(f"final/{key}", summary[key]["mean"], step=state.frames)
        if hasattr(logger, "experiment") and hasattr(logger.experiment, "finish"):
            logger.experiment.finish()
    log.info("summary: %s", json.dumps(summary))
    return summary


def _replay_data(batch, params, algo):
    """The keys the loss needs; the reward shaped by ``algo.shaping`` if any (the logged and
    reported rewards stay eq. 6)."""
    data = batch.select(*REPLAY_KEYS)
    weights = ShapingWeights(**algo.shaping)
    if weights.any():
        bonus = shaping_term(batch, params, weights, algo.gamma).unsqueeze(-2)  # [B, T, 1, 1]
        data.set(("next", "agents", "reward"), data.get(("next", "agents", "reward")) + bonus)
    return data


def _update(
    loss, buffer, actor, opt_actor, opt_critic, actor_params, critic_params, target_update, algo
) -> dict:
    """``algo.updates_per_batch`` gradient steps on replayed minibatches (eq. 7-8)."""
    totals = torch.zeros(3)
    for _ in range(algo.updates_per_batch):
        sample = buffer.sample()
        out = loss(sample)
        penalty = actor[0](sample.select(OBS_KEY)).get(PARAM_KEY).square().mean()
        total = out["loss_value"] + out["loss_actor"] + algo.preactivation_penalty * penalty
        opt_actor.zero_grad(set_to_none=True)
        opt_critic.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(actor_params, algo.max_grad_norm)
        torch.nn.utils.clip_grad_norm_(critic_params, algo.max_grad_norm)
        opt_actor.step()
        opt_critic.step()
        target_update.step()
        totals += torch.stack(
            [out["loss_value"].detach(), out["loss_actor"].detach(), penalty.detach()]
        )
    totals /= algo.updates_per_batch
    return {
        "loss/critic": float(totals[0]),
        "loss/actor": float(totals[1]),
        "loss/preactivation": float(totals[2]),
    }


def _evaluate(actor, env_params, cfg, run_dir, logger, frames) -> dict:
    metrics, rollout = evaluate_policy(
        actor, env_params, episodes=cfg.eval.episodes, seed=cfg.eval.seed, device=cfg.device
    )
    summary = summarize(metrics, seed=cfg.seed)
    out = {f"eval/{k}": summary[k]["mean"] for k in ("coverage_rate", "connection_rate")}
    out["eval/min_steps"] = summary["min_steps"]["mean"]
    out["eval/return"] = summary["return"]["mean"]
    out["eval/boundary_hit_rate"] = summary["boundary_hit_rate"]
    if cfg.logger.video and cfg.eval.gif_episodes > 0:
        write_eval_gif(rollout, env_params, run_dir / "videos" / f"eval_{frames:09d}.gif", logger)
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="maddpg")
def main(cfg: DictConfig) -> dict:
    """Hydra entry point; ``resume=<checkpoint>`` continues a run with its saved config."""
    if cfg.resume:
        saved = resume_config(cfg, resolve_checkpoint_path(cfg.resume))
        # onto the schema: keys added since the checkpoint get their defaults, types are checked
        cfg = OmegaConf.merge(OmegaConf.structured(TrainConfig), saved)
    return train(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()

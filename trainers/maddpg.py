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

from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from effcov import EffectiveCoverageEnv
from effcov.metrics import completed_inside_mask
from trainers.config import TrainConfig, register_configs
from trainers.loop import TRANSITION_KEYS, learner_reward, resumed_config, run
from trainers.models import ACTION_KEY, OBS_KEY, PARAM_KEY, VALUE_KEY, make_actor, make_critic

REPLAY_KEYS = TRANSITION_KEYS

register_configs()


class MADDPGLearner:
    """Actors, critics, DDPGLoss, replay buffer and exploration noise of one MADDPG run
    (a :class:`trainers.loop.Learner`)."""

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        algo = self.algo = cfg.algo
        self.params = env.params
        self.model = {
            "family": "maddpg",
            "hidden_units": algo.hidden_units,
            "depth": algo.depth,
            "share_params": algo.share_actor,
        }
        self.actor = make_actor(env, algo.hidden_units, algo.depth, algo.share_actor)
        critic = make_critic(
            env, algo.hidden_units, algo.depth, algo.share_critic, algo.critic_input
        )
        self.noise = AdditiveGaussianModule(
            spec=env.full_action_spec_unbatched[ACTION_KEY],
            sigma_init=algo.noise_sigma_init,
            sigma_end=algo.noise_sigma_end,
            annealing_num_steps=algo.noise_annealing_frames,
            action_key=ACTION_KEY,
            device=env.device,
        )
        self.explore = TensorDictSequential(self.actor, self.noise)
        self.loss = DDPGLoss(
            self.actor, critic, delay_actor=True, delay_value=True, loss_function="l2"
        )
        self.loss.set_keys(
            state_action_value=VALUE_KEY,
            reward=("agents", "reward"),
            done=("agents", "done"),
            terminated=("agents", "terminated"),
        )
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=algo.gamma)
        self.target_update = SoftUpdate(self.loss, tau=algo.tau)
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(critic.parameters())
        self.opt_actor = torch.optim.Adam(self.actor_params, lr=algo.lr_actor)
        self.opt_critic = torch.optim.Adam(self.critic_params, lr=algo.lr_critic)
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(algo.buffer_size, device=env.device),
            sampler=RandomSampler(),
            batch_size=algo.batch_size,
        )

    def checkpoint_parts(self) -> dict:
        return {
            "loss": self.loss,
            "noise": self.noise,
            "opt_actor": self.opt_actor,
            "opt_critic": self.opt_critic,
            "replay_buffer": self.buffer,
        }

    def update(self, batch: TensorDictBase, episodes: TensorDictBase, frames: int) -> dict:
        """Store the batch (without its boundary episodes if ``drop_boundary_episodes``), then
        ``updates_per_batch`` gradient steps on replayed minibatches (eq. 7-8); the actor
        stays fixed until ``actor_warmup_frames`` frames were collected (critics first)."""
        algo = self.algo
        keep = (
            completed_inside_mask(batch)
            if algo.drop_boundary_episodes
            else torch.ones(batch.shape, dtype=torch.bool, device=batch.device)
        )
        out = {"train/stored_fraction": float(keep.float().mean())}
        data = batch.select(*REPLAY_KEYS)
        data.set(("next", "agents", "reward"), learner_reward(batch, self.params, algo))
        if keep.any():  # a batch whose every episode hit the boundary stores nothing
            self.buffer.extend(data[keep])
        elif not self.buffer.storage.initialized:
            # a checkpoint needs an initialised storage: shape it on this batch, keep nothing
            self.buffer.extend(data[0])
            self.buffer.empty()
        if len(self.buffer) < algo.batch_size:
            return out
        totals = torch.zeros(3)
        for _ in range(algo.updates_per_batch):
            sample = self.buffer.sample()
            losses = self.loss(sample)
            penalty = self.actor[0](sample.select(OBS_KEY)).get(PARAM_KEY).square().mean()
            total = (
                losses["loss_value"] + losses["loss_actor"] + algo.preactivation_penalty * penalty
            )
            self.opt_actor.zero_grad(set_to_none=True)
            self.opt_critic.zero_grad(set_to_none=True)
            total.backward()
            torch.nn.utils.clip_grad_norm_(self.actor_params, algo.max_grad_norm)
            torch.nn.utils.clip_grad_norm_(self.critic_params, algo.max_grad_norm)
            if frames > algo.actor_warmup_frames:
                self.opt_actor.step()
            self.opt_critic.step()
            self.target_update.step()
            totals += torch.stack(
                [losses["loss_value"].detach(), losses["loss_actor"].detach(), penalty.detach()]
            )
        totals /= algo.updates_per_batch
        out.update(
            {
                "updates": algo.updates_per_batch,
                "loss/critic": float(totals[0]),
                "loss/actor": float(totals[1]),
                "loss/preactivation": float(totals[2]),
            }
        )
        return out

    def after_pretrain(self) -> None:
        # the target actor was copied at construction: copy the warm-started actor again
        self.loss.target_actor_network_params.update_(self.loss.actor_network_params)

    def after_batch(self, frames: int) -> dict:
        self.noise.step(frames)
        return {"train/sigma": float(self.noise.sigma)}


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train MADDPG as ``cfg`` says, writing everything under ``run_dir``; returns the summary."""
    return run(cfg, run_dir, MADDPGLearner)


@hydra.main(version_base="1.3", config_path="../conf", config_name="maddpg")
def main(cfg: DictConfig) -> dict:
    """Hydra entry point; ``resume=<checkpoint>`` continues a run with its saved config."""
    return train(resumed_config(cfg, TrainConfig), Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()

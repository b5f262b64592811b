"""MAPPO on the effective-coverage task: ``python -m trainers.mappo +experiment=cca|nca``.

Beyond the paper (which uses MADDPG, ``trainers.maddpg``): on-policy clipped PPO
(:class:`~torchrl.objectives.ClipPPOLoss`) with decentralised stochastic actors
``pi(a_i | o_i)`` (a :class:`~torchrl.modules.TanhNormal` whose spread has a floor) and one
centralised team value ``V(S)`` (the agents share the reward), advantages by
:class:`~torchrl.objectives.value.GAE`. Same env, ``conf/`` groups, collector (one episode of
every env per batch), evaluation, checkpoints and ``summary.json`` as MADDPG
(:mod:`trainers.loop`).

Both experiments learn from scratch; ``+experiment=cca_warm`` starts the actor from a
behaviour clone of the ``team`` controller (``algo.pretrain``, :mod:`trainers.pretrain`) and
observes ``team_plan`` (README "Learning").

Each batch: GAE on the whole batch, then ``epochs`` passes of minibatches drawn without
replacement (a :class:`~torchrl.data.ReplayBuffer` with
:class:`~torchrl.data.SamplerWithoutReplacement`), at Adam's ``lr`` (or, with
``lr_schedule: linear``, at ``lr`` times the share of the frames still to come; the entropy
bonus likewise with ``entropy_schedule: linear``). The actor's
spread sigma is learned (floored at ``min_scale``) or, with ``scale_schedule: linear`` or
``exponential``, not learned: it goes from ``init_scale`` to ``min_scale`` at ``total_frames``
as a function of the frames alone, set after each update for the next batch. With
``ratio: team`` every agent's PPO ratio is the N-th root of the team's joint ratio, and
``noise_correlation`` correlates the agents' exploration noise within a team
(:class:`~trainers.models.TeamTanhNormal`). With ``self_imitation.weight`` > 0 the
actor also imitates its own past transitions whose return beats the value (:meth:`imitate`,
docs/design.md "Self-imitation"). Episodes
ending at the virtual boundary are kept as terminal transitions (on-policy data cannot be
dropped without biasing the gradient).
"""

from __future__ import annotations

import math
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torchrl.data import LazyTensorStorage, RandomSampler, ReplayBuffer, SamplerWithoutReplacement
from torchrl.objectives import ClipPPOLoss, ValueEstimators
from torchrl.objectives.value import GAE

from effcov import EffectiveCoverageEnv
from effcov.keys import (
    ACTION_KEY,
    DONE_KEY,
    LOG_PROB_KEY,
    OBS_KEY,
    REWARD_KEY,
    STATE_KEY,
    STATE_VALUE_KEY,
    TERMINATED_KEY,
)
from trainers.algorithm import Algorithm, actor_kwargs
from trainers.config import MAPPOTrainConfig, register_configs
from trainers.loop import TRANSITION_KEYS, resumed_config, run
from trainers.models import CHOICE_KEYS, make_stochastic_actor, make_team_value
from trainers.reward import learner_reward

BATCH_KEYS = (*TRANSITION_KEYS, LOG_PROB_KEY)
SCHEDULES = ("constant", "linear")  # of the learning rate and the entropy bonus
SCALE_SCHEDULES = ("learned", "linear", "exponential")
RATIOS = ("agent", "team")
RETURN_KEY = ("agents", "return")  # self-imitation's R: the lambda = 1 return of the learner

register_configs()


class MAPPOLearner(Algorithm):
    """Actor, team value, ClipPPOLoss with GAE and the optimiser of one MAPPO run
    (an :class:`~trainers.algorithm.Algorithm`)."""

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        super().__init__(cfg, env)
        algo = self.algo
        architecture = cfg.model.architecture
        actor_args = actor_kwargs(
            algo, architecture, "init_scale", "min_scale", "noise_correlation"
        )
        actor_args["team_log_prob"] = algo.ratio == "team"
        for key in CHOICE_KEYS:
            if cfg.model[key] is not None:
                actor_args[key] = cfg.model[key]
        self.model = {"family": "mappo", **actor_args}
        self.actor = make_stochastic_actor(env, **actor_args)
        self.explore = self.actor  # samples in the collector, tanh(loc) in evaluation
        self.spread = next(
            m for m in self.actor.modules() if isinstance(m, AddStateIndependentNormalScale)
        )
        value = make_team_value(
            env,
            algo.critic_hidden_units,
            algo.depth,
            algo.critic_input,
            architecture,
            cfg.model.critic,
            algo.value,
        )
        self.loss = ClipPPOLoss(
            self.actor,
            value,
            clip_epsilon=algo.clip_epsilon,
            entropy_coeff=algo.entropy_coeff,
            critic_coeff=algo.critic_coeff,
            normalize_advantage=algo.normalize_advantage,
            normalize_advantage_exclude_dims=(-2,),  # per agent (all equal: shared value)
            loss_critic_type=algo.critic_loss,
        )
        self.loss.set_keys(
            action=ACTION_KEY,
            sample_log_prob=LOG_PROB_KEY,
            value=STATE_VALUE_KEY,
            reward=REWARD_KEY,
            done=DONE_KEY,
            terminated=TERMINATED_KEY,
        )
        self.loss.make_value_estimator(ValueEstimators.GAE, gamma=algo.gamma, lmbda=algo.gae_lambda)
        if not (isinstance(algo.actor_warmup_frames, int) and algo.actor_warmup_frames >= 0):
            raise ValueError(
                f"algo.actor_warmup_frames={algo.actor_warmup_frames!r} must be an integer >= 0."
            )
        if algo.scale_schedule not in SCALE_SCHEDULES:
            raise ValueError(
                f"algo.scale_schedule={algo.scale_schedule!r}; allowed: "
                f"{', '.join(SCALE_SCHEDULES)}."
            )
        self.spread.state_independent_scale.requires_grad_(algo.scale_schedule == "learned")
        self.actor_params = list(self.actor.parameters())
        self.value_params = list(value.parameters())
        self.optimizer = torch.optim.Adam(self.actor_params + self.value_params, lr=algo.lr)
        for key in ("lr_schedule", "entropy_schedule"):
            if algo[key] not in SCHEDULES:
                raise ValueError(f"algo.{key}={algo[key]!r}; allowed: {', '.join(SCHEDULES)}.")
        frames = algo.n_envs * env.params.max_steps
        self.data = ReplayBuffer(
            storage=LazyTensorStorage(frames, device=env.device),
            sampler=SamplerWithoutReplacement(),
            batch_size=min(algo.minibatch_size, frames),
        )
        self.steps_per_epoch = max(frames // self.data.batch_size, 1)
        self.value = value
        self.imitated, self.returns = self._self_imitation_parts(algo, env)

    def _self_imitation_parts(
        self, algo: DictConfig, env
    ) -> tuple[ReplayBuffer | None, GAE | None]:
        """The buffer of past transitions to imitate and the lambda = 1 estimator of their
        returns (bootstrapped where an episode is cut); ``(None, None)`` with
        ``self_imitation.weight`` 0."""
        sil = algo.self_imitation
        for key, low in (("weight", 0), ("value_weight", 0), ("buffer_size", 1), ("steps", 0)):
            if sil[key] < low:
                raise ValueError(f"algo.self_imitation.{key}={sil[key]}; allowed: >= {low}.")
        if sil.weight == 0:
            return None, None
        returns = GAE(gamma=algo.gamma, lmbda=1.0, value_network=self.value)
        returns.set_keys(
            advantage=("agents", "return_advantage"),
            value_target=RETURN_KEY,
            value=STATE_VALUE_KEY,
            reward=REWARD_KEY,
            done=DONE_KEY,
            terminated=TERMINATED_KEY,
        )
        buffer = ReplayBuffer(
            storage=LazyTensorStorage(sil.buffer_size, device=env.device),
            sampler=RandomSampler(),
            batch_size=min(algo.minibatch_size, sil.buffer_size),
        )
        return buffer, returns

    def checkpoint_parts(self) -> dict:
        parts = {"loss": self.loss, "optimizer": self.optimizer}
        if self.imitated is not None:
            parts["self_imitation_buffer"] = self.imitated
        return parts

    def parameter_groups(self) -> dict:
        return {"actor": self.actor_params, "value": self.value_params}

    def process_batch(self, batch: TensorDictBase, frames: int | None = None) -> TensorDictBase:
        """The batch's transitions with the learner's reward and GAE advantages."""
        data = batch.select(*BATCH_KEYS)
        data.set(("next", *REWARD_KEY), learner_reward(batch, self.params, self.algo, frames))
        with torch.no_grad():
            self.loss.value_estimator(
                data,
                params=self.loss.critic_network_params,
                target_params=self.loss.target_critic_network_params,
            )
        return data

    def _scheduled(self, value: float, schedule: str, frames: int) -> float:
        """``value`` for a batch collected after ``frames`` frames: itself under ``constant``,
        decayed linearly to 0 at ``total_frames`` under ``linear`` (a function of the frames
        alone, so a resumed run continues the same schedule)."""
        if schedule == "constant":
            return value
        return value * max(1.0 - frames / self.algo.total_frames, 0.0)

    def learning_rate(self, frames: int) -> float:
        """The learning rate of a batch collected after ``frames`` frames: ``algo.lr``, or with
        ``lr_schedule: linear`` decayed linearly from it to 0 at ``total_frames``."""
        return self._scheduled(self.algo.lr, self.algo.lr_schedule, frames)

    def entropy_coefficient(self, frames: int) -> float:
        """The entropy bonus's weight for a batch collected after ``frames`` frames:
        ``algo.entropy_coeff``, or with ``entropy_schedule: linear`` decayed linearly from it to
        0 at ``total_frames``."""
        return self._scheduled(self.algo.entropy_coeff, self.algo.entropy_schedule, frames)

    def exploration_scale(self, frames: int) -> float:
        """The actor's sigma for a batch collected after ``frames`` frames under
        ``scale_schedule: linear`` or ``exponential``: ``init_scale`` at 0, ``min_scale`` from
        ``total_frames`` on (linearly, or linearly in log sigma)."""
        algo = self.algo
        done = min(frames / algo.total_frames, 1.0)
        if algo.scale_schedule == "linear":
            return algo.init_scale + (algo.min_scale - algo.init_scale) * done
        return algo.init_scale * (algo.min_scale / algo.init_scale) ** done

    def update(self, batch: TensorDictBase, episodes: TensorDictBase, frames: int) -> dict:
        """GAE on the batch, then ``epochs`` passes of clipped-PPO minibatch steps; until
        ``actor_warmup_frames`` frames were collected only the value learns (the actor's
        PPO and self-imitation losses are left out)."""
        algo = self.algo
        actor_learns = frames > algo.actor_warmup_frames
        lr = self.learning_rate(frames - batch.numel())
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        self.loss.entropy_coeff.fill_(self.entropy_coefficient(frames - batch.numel()))
        data = self.process_batch(batch, frames - batch.numel())
        self.data.empty()
        self.data.extend(data.reshape(-1))
        keys = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx")
        totals = torch.zeros(len(keys))
        steps = 0
        for _ in range(algo.epochs):
            for _ in range(self.steps_per_epoch):
                out = self.loss(self.data.sample())
                total = out["loss_critic"]
                if actor_learns:
                    total = total + out["loss_objective"] + out["loss_entropy"]
                self.optimiser_step(total, [self.optimizer])
                totals += torch.stack([out[k].detach() for k in keys])
                steps += 1
        totals /= steps
        logs = {
            f"loss/{k.removeprefix('loss_')}": float(v) for k, v in zip(keys, totals, strict=True)
        }
        if self.imitated is not None and actor_learns:
            logs.update(self.imitate(data))
            steps += algo.self_imitation.steps
        if algo.scale_schedule != "learned":
            log_scale = math.log(self.exploration_scale(frames))
            self.spread.state_independent_scale.data.fill_(log_scale)
        scale = self.spread.state_independent_scale.detach().exp().clamp_min(algo.min_scale)
        logs["train/sigma"] = float(scale.mean())
        logs["updates"] = steps
        logs["train/lr"] = lr
        return logs

    def imitate(self, data: TensorDictBase) -> dict:
        """Self-imitation after the PPO epochs: the batch's transitions and their returns join
        the buffer, then ``self_imitation.steps`` minibatch steps on ``weight * (-log pi(a|o)
        (R - V)_+ + value_weight * 0.5 (R - V)_+^2)`` over it, with the current V (so only the
        transitions whose return still beats the value count)."""
        sil = self.algo.self_imitation
        with torch.no_grad():
            estimated = self.returns(data.select(*TRANSITION_KEYS))
        self.imitated.extend(
            estimated.select(OBS_KEY, ACTION_KEY, STATE_KEY, RETURN_KEY).reshape(-1)
        )
        loss_sum, active = 0.0, 0.0
        for _ in range(sil.steps):
            sample = self.imitated.sample()
            gap = (sample[RETURN_KEY] - self.value(sample)[STATE_VALUE_KEY]).clamp_min(0)
            log_prob = self.actor.get_dist(sample).log_prob(sample[ACTION_KEY])  # [B, N]
            policy = -(log_prob * gap.detach().squeeze(-1)).mean()
            loss = sil.weight * (policy + sil.value_weight * 0.5 * gap.square().mean())
            self.optimiser_step(loss, [self.optimizer])
            loss_sum += float(loss.detach())
            active += float((gap > 0).float().mean())
        steps = max(sil.steps, 1)
        return {
            "loss/self_imitation": loss_sum / steps,
            "train/self_imitation_active": active / steps,
        }


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Train MAPPO as ``cfg`` says, writing everything under ``run_dir``; returns the summary."""
    algo = cfg.algo
    if algo.ratio not in RATIOS:
        raise ValueError(f"algo.ratio={algo.ratio!r}; allowed: {', '.join(RATIOS)}.")
    rho = algo.noise_correlation
    if not 0.0 <= rho < 1.0 or (rho > 0 and algo.ratio != "team"):
        raise ValueError(
            f"algo.noise_correlation={rho}; allowed: 0 <= rho < 1 (the correlation of the "
            "agents' exploration noise within a team), and rho > 0 only with algo.ratio=team."
        )
    return run(cfg, run_dir, MAPPOLearner)


@hydra.main(version_base="1.3", config_path="../conf", config_name="mappo")
def main(cfg: DictConfig) -> dict:
    """Hydra entry point; ``resume=<checkpoint>`` continues a run with its saved config."""
    config = resumed_config(cfg, MAPPOTrainConfig)
    return train(config, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()

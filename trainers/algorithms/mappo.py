"""MAPPO: ``python -m trainers.mappo +experiment=cca|nca`` (``algo=mappo``).

Beyond the paper (which uses MADDPG): on-policy clipped PPO
(:class:`~torchrl.objectives.ClipPPOLoss`) with decentralised stochastic actors
``pi(a_i | o_i)`` (a :class:`~torchrl.modules.TanhNormal` whose learned spread has a floor)
and one centralised team value ``V(S)`` (the agents share the reward), advantages by GAE.

Each batch: GAE on the whole batch, then ``epochs`` passes of minibatches drawn without
replacement (a :class:`~torchrl.data.ReplayBuffer` with
:class:`~torchrl.data.SamplerWithoutReplacement`) at Adam's ``lr``, advantages normalised per
minibatch. Episodes ending at the virtual boundary are kept as terminal transitions (on-policy
data cannot be dropped without biasing the gradient).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from omegaconf import MISSING, DictConfig
from tensordict import TensorDict, TensorDictBase
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torchrl import timeit
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.objectives import ClipPPOLoss, ValueEstimators
from torchrl.objectives.value import GAE

from effcov import EffectiveCoverageEnv
from effcov.keys import (
    ACTION_KEY,
    DONE_KEY,
    LOG_PROB_KEY,
    REWARD_KEY,
    STATE_VALUE_KEY,
    TERMINATED_KEY,
)
from trainers.algorithms.base import (
    NON_NEGATIVE,
    POSITIVE,
    SHARE,
    TRANSITION_KEYS,
    AlgoConfig,
    Algorithm,
    Rule,
    actor_kwargs,
    integer_at_least,
)
from trainers.models import VALUE_INPUTS, make_stochastic_actor, make_team_value
from trainers.reward import learner_reward

BATCH_KEYS = (*TRANSITION_KEYS, LOG_PROB_KEY)


@dataclass
class MAPPOConfig(AlgoConfig):
    """MAPPO's settings; conf/algo/mappo.yaml documents each.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.merge(OmegaConf.structured(MAPPOConfig), {"clip_epsilon": 0.2})
        >>> cfg.clip_epsilon, MAPPOConfig.SMOKE["minibatch_size"]
        (0.2, 480)
    """

    SMOKE: ClassVar[dict] = {"n_envs": 8, "total_frames": 1920, "minibatch_size": 480}
    """``budget=smoke``: two batches of 8 episodes, two minibatches an epoch."""

    RULES: ClassVar[dict[str, Rule]] = {
        **AlgoConfig.RULES,
        "gae_lambda": SHARE,
        "critic_hidden_units": integer_at_least(1),
        "lr": POSITIVE,
        "epochs": integer_at_least(1),
        "minibatch_size": integer_at_least(1),
        "clip_epsilon": POSITIVE,
        "entropy_coeff": NON_NEGATIVE,
        "critic_coeff": POSITIVE,
        "actor_warmup_frames": integer_at_least(0),
        "critic_input": (lambda v: v in VALUE_INPUTS, f"one of {VALUE_INPUTS}"),
        "init_scale": POSITIVE,
        "min_scale": POSITIVE,
    }

    AT_MOST: ClassVar[dict[str, str]] = {"min_scale": "init_scale"}  # the floor of the spread

    gae_lambda: float = MISSING
    critic_hidden_units: int = MISSING
    lr: float = MISSING
    epochs: int = MISSING
    minibatch_size: int = MISSING
    clip_epsilon: float = MISSING
    entropy_coeff: float = MISSING
    critic_coeff: float = MISSING
    init_scale: float = MISSING
    min_scale: float = MISSING
    actor_warmup_frames: int = MISSING


class MAPPOLearner(Algorithm):
    """Actor, team value, ClipPPOLoss with GAE and the optimiser of one MAPPO run
    (an :class:`~trainers.algorithms.base.Algorithm`).

    Examples:
        >>> # python -m trainers.mappo +experiment=cca threads=1
        >>> issubclass(MAPPOLearner, Algorithm), MAPPOLearner.CONFIG.__name__
        (True, 'MAPPOConfig')
    """

    CONFIG = MAPPOConfig

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        super().__init__(cfg, env)
        algo = self.algo
        architecture = cfg.model.architecture
        actor_args = actor_kwargs(algo, architecture, "init_scale", "min_scale")
        actor_args.update(self.model_settings)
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
        )
        self.loss = ClipPPOLoss(
            self.actor,
            value,
            clip_epsilon=algo.clip_epsilon,
            entropy_coeff=algo.entropy_coeff,
            critic_coeff=algo.critic_coeff,
            normalize_advantage=True,
            normalize_advantage_exclude_dims=(-2,),  # per agent (all equal: shared value)
            loss_critic_type="l2",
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
        # the same GAE on values computed beforehand (:meth:`values_in_one_call`)
        self.gae = GAE(gamma=algo.gamma, lmbda=algo.gae_lambda, value_network=None)
        self.gae.set_keys(
            value=STATE_VALUE_KEY, reward=REWARD_KEY, done=DONE_KEY, terminated=TERMINATED_KEY
        )
        self.actor_params = list(self.actor.parameters())
        self.value_params = list(value.parameters())
        self.optimizer = torch.optim.Adam(
            self.actor_params + self.value_params, lr=algo.lr, foreach=True
        )
        frames = algo.n_envs * env.params.max_steps
        if algo.minibatch_size > frames:
            raise ValueError(
                f"algo.minibatch_size={algo.minibatch_size} is not allowed: it must be at most a "
                f"batch, algo.n_envs x env.max_steps = {algo.n_envs} x {env.params.max_steps} "
                f"= {frames}."
            )
        self.data = ReplayBuffer(
            storage=LazyTensorStorage(frames, device=env.device),
            sampler=SamplerWithoutReplacement(),
            batch_size=algo.minibatch_size,
        )
        self.steps_per_epoch = max(frames // self.data.batch_size, 1)
        self.value = value
        keys = self.loss.tensor_keys
        self.minibatch_keys = tuple(
            dict.fromkeys(
                [*self.actor.in_keys, *value.in_keys, ACTION_KEY, LOG_PROB_KEY]
                + [keys.advantage, keys.value_target]
            )
        )
        """What a minibatch holds: the networks' inputs, the action and its log-probability,
        the advantage and the value target (after GAE the next step's entries are not read)."""

    def checkpoint_parts(self) -> dict:
        return {"loss": self.loss, "optimizer": self.optimizer}

    def parameter_groups(self) -> dict:
        return {"actor": self.actor_params, "value": self.value_params}

    def process_batch(self, batch: TensorDictBase, frames: int | None = None) -> TensorDictBase:
        """The batch's transitions with the learner's reward and GAE advantages: what the
        clipped loss reads of them (:attr:`minibatch_keys`)."""
        data = batch.select(*BATCH_KEYS)
        data.set(("next", *REWARD_KEY), learner_reward(batch, self.params, self.algo, frames))
        with torch.no_grad():
            if self.values_in_one_call(data):
                self.gae(data)
            else:
                self.loss.value_estimator(
                    data,
                    params=self.loss.critic_network_params,
                    target_params=self.loss.target_critic_network_params,
                )
        return data.select(*self.minibatch_keys)

    def values_in_one_call(self, data: TensorDictBase) -> bool:
        """Set ``V(s_t)`` and ``V(s_t+1)`` of a batch [B, T] from one call of the value on
        its T + 1 states, where that is exact, and say whether it was.

        Within a row the next state of step t is the state of step t + 1, except after an
        episode's end: where it terminated, GAE does not read the next value; a truncation
        (an episode cut by ``max_steps``) before the row's last step would need its own next
        state, and then nothing is set (False: the loss's estimator calls the value on both).
        Half the value's work of the two calls, and the same advantages.
        """
        done = data.get(("next", *DONE_KEY))[:, :-1]
        terminated = data.get(("next", *TERMINATED_KEY))[:, :-1]
        if (done & ~terminated).any():
            return False
        (key,) = self.value.in_keys
        states = torch.cat([data.get(key), data.get(("next", key))[:, -1:]], 1)
        values = self.value(TensorDict({key: states}, states.shape[:2])).get(STATE_VALUE_KEY)
        data.set(STATE_VALUE_KEY, values[:, :-1])
        data.set(("next", *STATE_VALUE_KEY), values[:, 1:])
        return True

    def update(self, batch: TensorDictBase, frames: int) -> dict:
        """GAE on the batch, then ``epochs`` passes of clipped-PPO minibatch steps; until
        ``actor_warmup_frames`` frames were collected only the value learns (the actor's
        PPO loss is left out)."""
        algo = self.algo
        actor_learns = frames > algo.actor_warmup_frames
        data = self.process_batch(batch, frames - batch.numel())
        self.data.empty()
        self.data.extend(data.reshape(-1))
        keys = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx")
        totals = None
        steps = 0
        for _ in range(algo.epochs):
            for _ in range(self.steps_per_epoch):
                with timeit("update/sample"):
                    sample = self.data.sample()
                with timeit("update/loss"):
                    out = self.loss(sample)
                total = out["loss_critic"]
                if actor_learns:
                    total = total + out["loss_objective"] + out["loss_entropy"]
                self.optimiser_step(total, [self.optimizer])
                step_values = torch.stack([out[k].detach() for k in keys])
                totals = step_values if totals is None else totals + step_values
                steps += 1
        totals /= steps
        logs = {
            f"loss/{k.removeprefix('loss_')}": float(v) for k, v in zip(keys, totals, strict=True)
        }
        scale = self.spread.state_independent_scale.detach().exp().clamp_min(algo.min_scale)
        logs["train/sigma"] = float(scale.mean())
        logs["updates"] = steps
        return logs

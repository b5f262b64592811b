"""MADDPG (paper Sec. III-B, Algorithm 1): ``algo=maddpg`` (the default of ``trainers.maddpg``).

Decentralised deterministic actors ``mu_i(o_i)`` and centralised critics (``trainers.models``)
trained by :class:`~torchrl.objectives.DDPGLoss` with a TD(0) target (n-step with
``n_steps`` > 1, TorchRL's :class:`~torchrl.data.postprocs.MultiStep`), a
:class:`~torchrl.data.TensorDictReplayBuffer`, :class:`~torchrl.objectives.SoftUpdate`
(tau = 0.01, all parameters in one fused step: :class:`FusedSoftUpdate`) and annealed
:class:`~torchrl.modules.AdditiveGaussianModule` exploration after ``random_frames`` of uniform
actions.

The actor objective is DDPGLoss's: every agent's critic on the joint action of the current
actors, ``-mean_i Q_i(S, mu_1(o_1), ..., mu_N(o_N))``. Eq. (7) keeps the other agents'
replayed actions; with the paper's shared reward both ascend the same team value.

Virtual boundary (paper Sec. III-B): with ``drop_boundary_episodes`` the transitions of an
episode that ended outside the boundary never reach the replay buffer; without, they are
stored as terminal transitions.

:mod:`trainers.algorithms.matd3` and :mod:`trainers.algorithms.masac` are subclasses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
from omegaconf import MISSING, DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl import timeit
from torchrl.data import LazyTensorStorage, RandomSampler, TensorDictReplayBuffer
from torchrl.data.postprocs import MultiStep
from torchrl.modules import AdditiveGaussianModule
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from effcov import EffectiveCoverageEnv
from effcov.keys import (
    ACTION_KEY,
    AGENT_POSITION_KEY,
    COVERAGE_KEY,
    DONE_KEY,
    OBS_KEY,
    PARAM_KEY,
    POI_POSITION_KEY,
    REWARD_KEY,
    STATE_KEY,
    STEPS_KEY,
    TERMINATED_KEY,
    VALUE_KEY,
)
from effcov.metrics import completed_inside_mask
from trainers.algorithms.base import (
    NON_NEGATIVE,
    POSITIVE,
    TRANSITION_KEYS,
    AlgoConfig,
    Algorithm,
    Rule,
    actor_kwargs,
    integer_at_least,
)
from trainers.models import CRITIC_INPUTS, make_actor, make_critic
from trainers.reward import learner_reward


@dataclass
class OffPolicyConfig(AlgoConfig):
    """The settings MADDPG, MATD3 and MASAC share (conf/algo/off_policy.yaml documents each):
    the critics, the replay, the targets and the warm-ups.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.structured(OffPolicyConfig)  # conf/algo/off_policy.yaml fills it
        >>> OmegaConf.merge(cfg, {"n_steps": 3}).n_steps, OffPolicyConfig.SMOKE["n_envs"]
        (3, 8)
    """

    SMOKE: ClassVar[dict] = {
        "n_envs": 8,
        "total_frames": 1920,  # 2 batches of 8 episodes
        "updates_per_batch": 16,
        "random_frames": 960,
        "actor_warmup_frames": 960,
        "buffer_size": 1920,  # every transition of the run (a checkpoint stores the capacity)
    }
    """``budget=smoke``: two batches, the actor learning in the second."""

    RULES: ClassVar[dict[str, Rule]] = {
        **AlgoConfig.RULES,
        "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
        "lr_actor": POSITIVE,
        "lr_critic": POSITIVE,
        "batch_size": integer_at_least(1),
        "updates_per_batch": integer_at_least(1),
        "buffer_size": integer_at_least(1),
        "actor_warmup_frames": integer_at_least(0),
        "random_frames": integer_at_least(0),
        "n_steps": integer_at_least(1),
        "offset_scale": (lambda v: v is None or POSITIVE[0](v), "null (W) or > 0 and finite"),
    }

    AT_MOST: ClassVar[dict[str, str]] = {"batch_size": "buffer_size"}  # updates need a batch

    share_critic: bool = MISSING
    offset_scale: float | None = MISSING
    tau: float = MISSING
    lr_actor: float = MISSING
    lr_critic: float = MISSING
    batch_size: int = MISSING
    updates_per_batch: int = MISSING
    buffer_size: int = MISSING
    actor_warmup_frames: int = MISSING
    random_frames: int = MISSING
    n_steps: int = MISSING
    drop_boundary_episodes: bool = MISSING


@dataclass
class MADDPGConfig(OffPolicyConfig):
    """MADDPG's settings (and MATD3's): the shared off-policy ones and the deterministic
    actors' exploration noise and pre-activation penalty; conf/algo/maddpg.yaml documents them.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.merge(OmegaConf.structured(MADDPGConfig), {"noise_sigma_init": 0.8})
        >>> cfg.noise_sigma_init, OmegaConf.is_missing(cfg, "tau")
        (0.8, True)
    """

    SMOKE: ClassVar[dict] = {**OffPolicyConfig.SMOKE, "noise_annealing_frames": 1920}

    RULES: ClassVar[dict[str, Rule]] = {
        **OffPolicyConfig.RULES,
        "preactivation_penalty": NON_NEGATIVE,
        "noise_sigma_init": NON_NEGATIVE,
        "noise_sigma_end": NON_NEGATIVE,
        "noise_annealing_frames": integer_at_least(1),
    }

    AT_MOST: ClassVar[dict[str, str]] = {
        **OffPolicyConfig.AT_MOST,
        "noise_sigma_end": "noise_sigma_init",  # the noise anneals down
    }

    preactivation_penalty: float = MISSING
    noise_sigma_init: float = MISSING
    noise_sigma_end: float = MISSING
    noise_annealing_frames: int = MISSING


class RandomActions(TensorDictModuleBase):
    """Replaces the action by a uniform draw from the action box while ``active`` (the first
    ``algo.random_frames`` frames: exploration before the actor means anything); ``active``
    is checkpointed.

    Examples:
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> warmup = RandomActions(Bounded(-1.0, 1.0, (4, 2)), active=True)
        >>> td = TensorDict({ACTION_KEY: torch.zeros(3, 4, 2)}, [3])
        >>> bool(warmup(td)[ACTION_KEY].abs().sum() > 0)
        True
    """

    def __init__(self, spec, active: bool) -> None:
        super().__init__()
        self.in_keys = [ACTION_KEY]
        self.out_keys = [ACTION_KEY]
        self.register_buffer("low", spec.space.low.clone())
        self.register_buffer("high", spec.space.high.clone())
        self.active = active

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.active:
            action = tensordict.get(ACTION_KEY)
            u = torch.rand(action.shape, device=action.device)
            tensordict.set(ACTION_KEY, self.low + (self.high - self.low) * u)
        return tensordict

    def state_dict(self, *args, **kwargs) -> dict:
        return {"active": self.active}

    def load_state_dict(self, state: dict, *args, **kwargs) -> None:
        self.active = bool(state["active"])


class LatestPreactivation:
    """A forward hook on the actor's network keeping the pre-activations ``("agents",
    "param")`` of its latest forward that carries gradients: the actor loss's, on the
    replayed observations (target actors run on detached parameters), so the pre-activation
    penalty reads them instead of running the actor again.

    Examples:
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> net = TensorDictModule(torch.nn.Linear(3, 2), in_keys=["x"], out_keys=[PARAM_KEY])
        >>> latest = LatestPreactivation()
        >>> _ = net.register_forward_hook(latest)
        >>> _ = net(TensorDict({"x": torch.ones(5, 3)}, [5]))
        >>> latest.value.shape
        torch.Size([5, 2])
    """

    def __init__(self) -> None:
        self.value: torch.Tensor | None = None

    def __call__(self, module, args, output: TensorDictBase) -> None:
        param = output.get(PARAM_KEY, None)
        if param is not None and param.requires_grad:
            self.value = param

    def take(self) -> torch.Tensor:
        """The kept pre-activations, forgotten here (a ValueError if none were kept)."""
        value, self.value = self.value, None
        if value is None:
            raise ValueError("the loss ran no actor forward with gradients to penalise")
        return value


class FusedSoftUpdate(SoftUpdate):
    """TorchRL's :class:`~torchrl.objectives.SoftUpdate` whose step moves every target
    parameter in one ``torch._foreach_lerp_`` (the same values as its per-parameter
    ``lerp_``, without a Python call per tensor).

    Examples:
        >>> from tensordict.nn import TensorDictModule
        >>> actor = TensorDictModule(torch.nn.Linear(3, 2), in_keys=["obs"], out_keys=["action"])
        >>> critic = TensorDictModule(torch.nn.Linear(5, 1), in_keys=["obs", "action"],
        ...                           out_keys=["state_action_value"])
        >>> loss = DDPGLoss(actor, critic, delay_actor=True, delay_value=True)
        >>> update = FusedSoftUpdate(loss, tau=0.5)
        >>> with torch.no_grad():
        ...     _ = loss.actor_network_params.apply(lambda p: p.add_(1.0))
        >>> update.step()  # the targets move half-way
        >>> source = loss.actor_network_params["module", "bias"]
        >>> target = loss.target_actor_network_params["module", "bias"]
        >>> bool(torch.allclose(source - target, torch.full((2,), 0.5)))
        True
    """

    def step(self) -> None:
        if not self.initialized:
            raise RuntimeError(f"{type(self).__name__} must be initialized before step().")
        sources, targets = [], []
        for key, source in self._sources.items():
            target = self._targets.get(f"target_{key}")
            for name in source.keys(True, True):
                sources.append(source.get(name).data)
                targets.append(target.get(name).data)
        torch._foreach_lerp_(targets, sources, 1.0 - self.eps)


class MADDPGLearner(Algorithm):
    """Actors, critics, DDPGLoss, replay buffer and exploration noise of one MADDPG run (an
    :class:`~trainers.algorithms.base.Algorithm`).

    Its hooks :meth:`build_actor`, :meth:`build_noise`, :meth:`build_loss`,
    :meth:`step_losses` and :meth:`diagnostics` are what MATD3 and MASAC replace; the critics,
    n-step targets, target updates, replay buffer, learner's reward and update loop are
    shared.

    Examples:
        >>> # python -m trainers.maddpg +experiment=cca threads=1
        >>> MADDPGLearner.CONFIG.__name__, MADDPGLearner.policy_delay
        ('MADDPGConfig', 1)
    """

    CONFIG = MADDPGConfig
    policy_delay = 1
    """The actor steps every that many critic steps."""

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        super().__init__(cfg, env)
        algo = self.algo
        architecture = cfg.model.architecture
        critic_input = algo.critic_input
        if critic_input not in CRITIC_INPUTS:
            raise ValueError(f"algo.critic_input={critic_input!r} is not one of {CRITIC_INPUTS}.")
        self.check_critic_input(critic_input)
        self.actor = self.build_actor(env, architecture)
        self.preactivation = LatestPreactivation()
        self.actor[0].register_forward_hook(self.preactivation)
        critic = make_critic(
            env,
            algo.hidden_units,
            algo.depth,
            algo.share_critic,
            critic_input,
            algo.offset_scale,
            architecture,
            cfg.model.critic,
        )
        self.explore = self.build_explore(env)
        keys = {
            "state_action_value": VALUE_KEY,
            "reward": REWARD_KEY,
            "done": DONE_KEY,
            "terminated": TERMINATED_KEY,
        }
        self.loss, self.critic_params = self.build_loss(env, critic, keys)
        self.critic = critic
        self.loss.set_keys(**keys)
        self.loss.make_value_estimator(ValueEstimators.TD0, gamma=algo.gamma)
        self.multistep = None
        if algo.n_steps > 1:
            if algo.gamma == 0:
                raise ValueError(
                    f"algo.n_steps={algo.n_steps} needs algo.gamma > 0 (an n-step return "
                    "discounts the steps after the first); with algo.gamma=0 use algo.n_steps=1."
                )
            # Every batch holds whole episodes, so TorchRL's batch-wise MultiStep is exact here
            # (no window crosses a batch) and keeps no state between batches.
            self.multistep = MultiStep(gamma=algo.gamma, n_steps=algo.n_steps)
            self.multistep.reward_keys = (REWARD_KEY,)
            # only the root done splits trajectories; terminated is read at the window's end
            self.multistep.done_keys = ("done",)
            self.loss.value_estimator.set_keys(steps_to_next_obs=STEPS_KEY)
        self.target_update = FusedSoftUpdate(self.loss, tau=algo.tau)
        self.actor_params = list(self.actor.parameters())
        self.opt_actor = torch.optim.Adam(self.actor_params, lr=algo.lr_actor, foreach=True)
        self.opt_critic = torch.optim.Adam(self.critic_params, lr=algo.lr_critic, foreach=True)
        self.optimisers = [self.opt_actor, self.opt_critic]
        self.actor_optimisers = [self.opt_actor]  # held in the warm-up and the policy delay
        # the state (a quarter of a stored transition) only for a critic that reads it
        unread = () if STATE_KEY in self.loss.in_keys else (STATE_KEY, ("next", STATE_KEY))
        self.replay_keys = tuple(key for key in TRANSITION_KEYS if key not in unread)
        self.replay_keys += (STEPS_KEY,) if self.multistep is not None else ()
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(algo.buffer_size, device=env.device),
            sampler=RandomSampler(),
            batch_size=algo.batch_size,
        )

    def check_critic_input(self, critic_input: str) -> None:
        """Raise a ValueError where the loss cannot train a critic on ``critic_input``."""

    def build_actor(self, env: EffectiveCoverageEnv, architecture: str) -> TensorDictSequential:
        """The deterministic actors (:func:`trainers.models.make_actor`); sets :attr:`model`."""
        rounds = {k: v for k, v in self.model_settings.items() if k == "rounds"}  # model=gnn
        actor_args = {**actor_kwargs(self.algo, architecture, "offset_scale"), **rounds}
        self.model = {"family": "maddpg", **actor_args}
        return make_actor(env, **actor_args)

    def build_noise(self, env: EffectiveCoverageEnv) -> AdditiveGaussianModule | None:
        """The exploration noise added to the actor's action: white Gaussian, of standard
        deviation ``noise_sigma_init`` annealed linearly to ``noise_sigma_end``."""
        algo = self.algo
        spec = env.full_action_spec_unbatched[ACTION_KEY]
        # annealed once per batch (:meth:`after_batch`): the modules' step(frames) loops over
        # every frame in Python, seconds per batch of 61,440 frames
        batches = algo.noise_annealing_frames / (algo.n_envs * self.params.max_steps)
        return AdditiveGaussianModule(
            spec=spec,
            sigma_init=algo.noise_sigma_init,
            sigma_end=algo.noise_sigma_end,
            annealing_num_steps=batches,
            action_key=ACTION_KEY,
            device=env.device,
        )

    def build_explore(self, env: EffectiveCoverageEnv) -> TensorDictSequential:
        """The collection policy: the actor, its noise (:meth:`build_noise`, if any), then
        uniform actions for the first ``random_frames`` (:attr:`noise`, :attr:`warmup`)."""
        self.noise = self.build_noise(env)
        self.warmup = RandomActions(
            env.full_action_spec_unbatched[ACTION_KEY], active=self.algo.random_frames > 0
        )
        parts = (self.actor, self.noise, self.warmup)
        return TensorDictSequential(*(part for part in parts if part is not None))

    def build_loss(self, env: EffectiveCoverageEnv, critic, keys: dict) -> tuple:
        """The loss module on ``critic`` and the critic parameters it trains; adds the loss's
        own entries to ``keys`` (set on it afterwards)."""
        loss = DDPGLoss(self.actor, critic, delay_actor=True, delay_value=True, loss_function="l2")
        return loss, list(critic.parameters())

    def checkpoint_parts(self) -> dict:
        parts = {
            "loss": self.loss,
            "noise": self.noise,
            "opt_actor": self.opt_actor,
            "opt_critic": self.opt_critic,
            "replay_buffer": self.buffer,
            "warmup": self.warmup,
        }
        return {name: part for name, part in parts.items() if part is not None}

    def parameter_groups(self) -> dict:
        return {"actor": self.actor_params, "critic": self.critic_params}

    def kept(self, batch: TensorDictBase) -> torch.Tensor:
        """The mask [B, T] of the transitions stored: all, or without the boundary episodes
        if ``algo.drop_boundary_episodes``."""
        if self.algo.drop_boundary_episodes:
            return completed_inside_mask(batch)
        return torch.ones(batch.shape, dtype=torch.bool, device=batch.device)

    def process_batch(self, batch: TensorDictBase, frames: int | None = None) -> TensorDictBase:
        """What a collected batch [B, T] stores: its transitions with the learner's reward
        (n-step sums with ``algo.n_steps`` > 1, the next observation n steps on, and
        ``("agents", "steps_to_next_obs")``)."""
        algo = self.algo
        data = batch.select(*TRANSITION_KEYS, "done", ("next", "done"))
        data.set(("next", *REWARD_KEY), learner_reward(batch, self.params, algo, frames))
        if self.multistep is not None:
            data = self.multistep(data)
            steps = data.get("steps_to_next_obs")  # [B, T]
            data.set(
                STEPS_KEY, steps[..., None, None].expand(*steps.shape, self.params.n_agents, 1)
            )
        return data.select(*self.replay_keys)

    critic_loss_key = "loss_value"
    """The critic's entry in the loss module's output."""

    def step_losses(self, sample: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """The loss of one replayed minibatch to back-propagate, and its parts to log (by
        name): the critic's, the actor's and the pre-activation penalty."""
        algo = self.algo
        losses = self.loss(sample)
        value_key = self.critic_loss_key
        penalty = self.preactivation.take().square().mean()  # the actor loss's forward
        total = losses[value_key] + losses["loss_actor"] + algo.preactivation_penalty * penalty
        parts = {
            "loss/critic": losses[value_key],
            "loss/actor": losses["loss_actor"],
            "loss/preactivation": penalty,
        }
        return total, parts

    def update(self, batch: TensorDictBase, frames: int) -> dict:
        """Store the batch (without its boundary episodes if ``drop_boundary_episodes``), then
        ``updates_per_batch`` gradient steps on replayed minibatches (eq. 7-8); the actor
        stays fixed until ``actor_warmup_frames`` frames were collected (critics first)."""
        algo = self.algo
        data, keep = self.process_batch(batch, frames - batch.numel()), self.kept(batch)
        out = {"train/stored_fraction": float(keep.float().mean())}
        if keep.all():  # the batch as it is, its transitions in the mask's order
            self.buffer.extend(data.reshape(-1))
        elif keep.any():  # a batch whose every episode hit the boundary stores nothing
            self.buffer.extend(data[keep])
        elif not self.buffer.storage.initialized:
            # a checkpoint needs an initialised storage: shape it on this batch, keep nothing
            self.buffer.extend(data[0])
            self.buffer.empty()
        self.warmup.active = frames < algo.random_frames
        if len(self.buffer) < algo.batch_size:
            return out
        totals = names = None
        for step in range(algo.updates_per_batch):
            with timeit("update/sample"):
                sample = self.buffer.sample()
            with timeit("update/loss"):
                total, parts = self.step_losses(sample)
            actor_steps = frames > algo.actor_warmup_frames and step % self.policy_delay == 0
            held = () if actor_steps else self.actor_optimisers
            self.optimiser_step(total, self.optimisers, skip=held)
            with timeit("update/target"):
                self.target_update.step()
            if totals is None:
                names, totals = list(parts), torch.zeros(len(parts), device=total.device)
            totals += torch.stack([value.detach() for value in parts.values()])
        totals /= algo.updates_per_batch
        out["updates"] = algo.updates_per_batch
        out.update({name: float(value) for name, value in zip(names, totals, strict=True)})
        return out

    def diagnostics(self, batch: TensorDictBase) -> dict:
        """Why the critics lead the actor where they do, on a collected batch [B, T]
        (:func:`critic_diagnostics`)."""
        reward = learner_reward(batch, self.params, self.algo)
        return critic_diagnostics(
            self.actor, self.loss.value_network, batch, reward, self.algo.gamma, self.params
        )

    def after_pretrain(self) -> None:
        # the target actor was copied at construction: copy the warm-started actor again
        self.loss.target_actor_network_params.update_(self.loss.actor_network_params)

    def after_batch(self, frames: int) -> dict:
        self.noise.step(1)  # one batch (its annealing_num_steps counts batches)
        return {"train/sigma": float(self.noise.sigma)}


def critic_diagnostics(actor, critic, batch, reward, gamma: float, params) -> dict:
    """What the critic tells the actor, on a collected batch [B, T] (logged as ``diag/*``):

    * ``saturation``: fraction of action components with |a| > 0.99 (tanh saturated);
    * ``action_norm``: mean ||a_i|| of the deterministic actor;
    * ``aim_cosine``: mean cosine between agent i's move and the direction to its nearest
      under-covered PoI (agents farther than r from it): 1 when every agent heads for work;
    * ``grad_cosine``: mean cosine between the actor's ascent direction d(sum_k Q_k)/da_i and
      ``a*_i - a_i``, a*_i the action that moves agent i straight onto that PoI (waypoint and
      cartesian actions; NaN for polar): 1 when the critic pulls every action toward it;
    * ``q_bias``, ``q_abs_error``: Q_i(s_t, a_t) of the collected actions against the
      discounted Monte-Carlo return of ``reward`` (the learner's), over the first half of
      the episodes (where the truncation at T discounts to little).

    Examples:
        >>> # logged by the trainer at every evaluation: diag/grad_cosine, diag/saturation, ...
    """
    from torchrl.objectives.value.functional import reward2go

    data = batch.select(
        OBS_KEY,
        ACTION_KEY,
        STATE_KEY,
        AGENT_POSITION_KEY,
        POI_POSITION_KEY,
        COVERAGE_KEY,
    ).reshape(-1)
    with torch.no_grad():
        mine = actor(data.select(OBS_KEY).clone())
    action = mine.get(ACTION_KEY).detach().requires_grad_(True)
    probe = data.clone(False).set(ACTION_KEY, action)
    (grad,) = torch.autograd.grad(critic(probe).get(VALUE_KEY).sum(), action)  # [S, N, 2]
    agents = data.get(AGENT_POSITION_KEY)
    pois = data.get(POI_POSITION_KEY)
    desired = torch.tensor(params.desired_coverage_list, device=pois.device)
    open_ = data.get(COVERAGE_KEY) < desired  # [S, M]
    offset = pois.unsqueeze(1) - agents.unsqueeze(2)  # [S, N, M, 2]
    dist = offset.norm(dim=-1).masked_fill(~open_.unsqueeze(1), torch.inf)
    nearest, index = dist.min(-1)  # [S, N]
    to_poi = offset.gather(2, index[..., None, None].expand(-1, -1, 1, 2)).squeeze(2)
    far = torch.isfinite(nearest) & (nearest > params.sensing_radius)
    to_poi = torch.where(far.unsqueeze(-1), to_poi, torch.zeros_like(to_poi))
    a = mine.get(ACTION_KEY)
    cos = torch.nn.functional.cosine_similarity
    move = (
        a
        if params.action_mode != "polar"
        else torch.stack([torch.cos(torch.pi * a[..., 0]), torch.sin(torch.pi * a[..., 0])], -1)
    )
    aim = cos(move, to_poi, dim=-1, eps=1e-12)
    reach = {"waypoint": params.waypoint_range, "cartesian": params.max_distance}
    grad_cosine = float("nan")
    if params.action_mode in reach and far.any():
        best = to_poi / reach[params.action_mode]
        best = best / best.norm(dim=-1, keepdim=True).clamp_min(1.0)  # inside the unit disk
        grad_cosine = float(cos(grad, best - a, dim=-1, eps=1e-12)[far].mean())
    with torch.no_grad():
        q_taken = critic(data.clone(False)).get(VALUE_KEY).view(batch.shape + (-1,))
    done = batch.get(("next", "done")).unsqueeze(-2).expand(reward.shape)  # [B, T, N, 1]
    returns = reward2go(reward, done, gamma, time_dim=-3)
    half = batch.shape[1] // 2
    error = q_taken[:, :half] - returns[:, :half, :, 0]
    param = mine.get(ACTION_KEY).abs()
    return {
        "diag/saturation": float((param > 0.99).float().mean()),
        "diag/action_norm": float(mine.get(ACTION_KEY).norm(dim=-1).mean()),
        "diag/aim_cosine": float(aim[far].mean()) if far.any() else float("nan"),
        "diag/grad_cosine": grad_cosine,
        "diag/q_bias": float(error.mean()),
        "diag/q_abs_error": float(error.abs().mean()),
        "diag/mc_return": float(returns[:, :half].mean()),
    }

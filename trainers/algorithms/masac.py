"""MASAC: ``python -m trainers.maddpg algo=masac +experiment=cca``.

Multi-agent soft actor-critic, trained by the MADDPG trainer: :class:`MASACLearner`
is a :class:`~trainers.algorithms.maddpg.MADDPGLearner` with stochastic actors and
:class:`~torchrl.objectives.SACLoss` (no value network: twin critics whose target takes their
minimum, ``delay_qvalue``, the entropy coefficient alpha tuned to ``algo.target_entropy``), on
the same centralised critics (:func:`trainers.models.make_critic`, by default the additive team
Q), :class:`~torchrl.objectives.SoftUpdate` of the target critics, replay buffer, learner's
reward, n-step targets and update loop.

* Actors: decentralised, ``TanhNormal(loc_i(o_i), sigma_i(o_i))`` in [-1, 1]^2 with a
  state-dependent spread (:func:`trainers.models.make_stochastic_actor` with
  ``state_dependent_scale``: loc and sigma are two outputs of the agent's network, sigma
  starts at ``algo.init_scale`` and stays above ``algo.min_scale``), as in SAC. The collector
  samples them (after the uniform ``random_frames`` warm-up; no added noise); evaluation and
  ``policy.pt`` (family ``masac``) act with ``tanh(loc)``.
* Shapes: the critics write Q [B, N, 1] and the actor one log-prob per agent [B, N], so SACLoss
  pairs agent i's Q with agent i's ``log pi_i``: the actor loss is
  ``mean_{b,i} (alpha log pi_i(a_i | o_i) - Q_i(s, a))``, the critics' target
  ``r + gamma (min_k Q'_k(s', a') - alpha log pi_i(a'_i | o'_i))`` per agent. With the team Q
  (the same for every agent) this is the soft team value with the bonus ``alpha mean_i H(pi_i)``
  in both. Alpha is tuned on every agent's entropy: ``target_entropy: auto`` is minus the size
  of one agent's action (-2, read from the env's per-agent action spec, not -2N).
* One clipped optimiser step per minibatch over three groups (actor, critic, alpha: its own
  Adam at ``lr_alpha``); the actor and alpha are held together during ``actor_warmup_frames``
  and between ``policy_delay`` steps. It has no exploration noise and no pre-activation
  penalty (MADDPG's ``noise_*`` and ``preactivation_penalty`` settings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import torch
from omegaconf import MISSING, DictConfig
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, LOG_PROB_KEY, STATE_VALUE_KEY
from trainers.algorithms.base import NON_NEGATIVE, POSITIVE, Rule, actor_kwargs, integer_at_least
from trainers.algorithms.maddpg import MADDPGLearner, OffPolicyConfig
from trainers.algorithms.matd3 import twin_critic_diagnostics
from trainers.models import make_stochastic_actor


@dataclass
class MASACConfig(OffPolicyConfig):
    """MADDPG's off-policy settings and SAC's own; conf/algo/masac.yaml documents them.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.merge(OmegaConf.structured(MASACConfig), {"target_entropy": "auto"})
        >>> cfg.target_entropy, OmegaConf.is_missing(cfg, "alpha_init")  # conf/algo/masac.yaml
        ('auto', True)
    """

    RULES: ClassVar[dict[str, Rule]] = {
        **OffPolicyConfig.RULES,
        "alpha_init": POSITIVE,
        "lr_alpha": NON_NEGATIVE,
        "policy_delay": integer_at_least(1),
    }

    alpha_init: float = MISSING
    lr_alpha: float = MISSING
    target_entropy: float | int | str = MISSING  # "auto" or a number
    init_scale: float = MISSING
    min_scale: float = MISSING
    policy_delay: int = MISSING


def check_sac_config(algo: DictConfig) -> None:
    """Fail at start, naming the key, on settings SAC cannot use.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> keys = dict(alpha_init=0.1, lr_alpha=3e-4, init_scale=0.5, min_scale=0.01)
        >>> check_sac_config(OmegaConf.create(dict(target_entropy="auto", **keys)))
        >>> check_sac_config(OmegaConf.create(dict(target_entropy="x", **keys)))
        Traceback (most recent call last):
        ...
        ValueError: algo.target_entropy='x' must be auto or a number (nats per agent).
    """
    target = algo.target_entropy
    if (isinstance(target, str) and target != "auto") or (
        not isinstance(target, str) and not math.isfinite(target)
    ):
        raise ValueError(
            f"algo.target_entropy={target!r} must be auto or a number (nats per agent)."
        )
    if not 0 < algo.min_scale < algo.init_scale < math.inf:
        raise ValueError(
            f"algo.min_scale={algo.min_scale} and algo.init_scale={algo.init_scale} must satisfy "
            "0 < min_scale < init_scale, both finite."
        )


class MASACLearner(MADDPGLearner):
    """Stochastic actors, MADDPG's critics, SACLoss with a tuned entropy coefficient, replay
    buffer and random warm-up of one MASAC run (module docstring).

    Examples:
        >>> # python -m trainers.maddpg algo=masac +experiment=cca threads=1
        >>> issubclass(MASACLearner, MADDPGLearner)
        True
    """

    CONFIG = MASACConfig

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        check_sac_config(cfg.algo)
        super().__init__(cfg, env)
        self.policy_delay = cfg.algo.policy_delay
        self.opt_alpha = torch.optim.Adam([self.loss.log_alpha], lr=self.algo.lr_alpha)
        self.optimisers.append(self.opt_alpha)
        self.actor_optimisers.append(self.opt_alpha)  # alpha follows the actor it tunes

    def build_actor(self, env: EffectiveCoverageEnv, architecture: str):
        """Stochastic actors with a state-dependent spread; sets :attr:`model`."""
        keys = ("init_scale", "min_scale", "offset_scale")
        actor_args = {
            **actor_kwargs(self.algo, architecture, *keys),
            **self.model_settings,
            "state_dependent_scale": True,
        }
        self.model = {"family": "masac", **actor_args}
        return make_stochastic_actor(env, **actor_args)

    def build_noise(self, env: EffectiveCoverageEnv) -> None:
        """None: the stochastic actor explores by itself."""
        return None

    def build_loss(self, env: EffectiveCoverageEnv, critic, keys: dict) -> tuple:
        algo = self.algo
        target = algo.target_entropy
        loss = SACLoss(
            self.actor,
            critic,
            num_qvalue_nets=2,
            loss_function="l2",
            alpha_init=algo.alpha_init,
            # the per-agent spec (under "agents", shape [N]): auto is -2 per agent, not -2N
            action_spec=env.full_action_spec_unbatched,
            target_entropy=target if target == "auto" else float(target),
            delay_qvalue=True,
        )
        keys.update(action=ACTION_KEY, log_prob=LOG_PROB_KEY, value=STATE_VALUE_KEY)
        return loss, list(loss.qvalue_network_params.values(True, True))

    def parameter_groups(self) -> dict:
        return {**super().parameter_groups(), "alpha": [self.loss.log_alpha]}

    def checkpoint_parts(self) -> dict:
        return {**super().checkpoint_parts(), "opt_alpha": self.opt_alpha}

    def step_losses(self, sample: TensorDictBase) -> tuple[torch.Tensor, dict]:
        """SACLoss on one minibatch: the critics', the actor's and alpha's losses (each
        reaches only its own parameters), with the policy's mean entropy per agent."""
        losses = self.loss(sample)
        total = losses["loss_qvalue"] + losses["loss_actor"] + losses["loss_alpha"]
        parts = {
            "loss/critic": losses["loss_qvalue"],
            "loss/actor": losses["loss_actor"],
            "loss/alpha": losses["loss_alpha"],
            "train/entropy": losses["entropy"],
        }
        return total, parts

    def after_batch(self, frames: int) -> dict:
        return {"train/alpha": float(self.loss.log_alpha.detach().exp())}

    def after_pretrain(self) -> None:
        # no target actor (SAC's targets are the critics'): nothing to copy
        pass

    def diagnostics(self, batch: TensorDictBase) -> dict:
        """MADDPG's critic diagnostics with the deterministic actor, ``tanh(loc)``."""
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            return twin_critic_diagnostics(self, batch)

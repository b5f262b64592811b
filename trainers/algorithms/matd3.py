"""MATD3: ``python -m trainers.maddpg algo=matd3 +experiment=cca``.

MADDPG's actors, critics, replay buffer and exploration (:mod:`trainers.algorithms.maddpg`)
trained by :class:`~torchrl.objectives.TD3Loss`: twin critics whose target takes their minimum,
target policy smoothing (``policy_noise`` clipped to ``noise_clip``), and an actor that steps
every ``policy_delay`` critic steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from omegaconf import MISSING, DictConfig
from tensordict import TensorDictBase
from torchrl.objectives import TD3Loss

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY
from trainers.algorithms.base import NON_NEGATIVE, Rule, integer_at_least
from trainers.algorithms.maddpg import MADDPGConfig, MADDPGLearner, critic_diagnostics
from trainers.reward import learner_reward


@dataclass
class MATD3Config(MADDPGConfig):
    """MADDPG's settings and TD3's own; conf/algo/matd3.yaml documents them.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.merge(OmegaConf.structured(MATD3Config), {"policy_delay": "2"})
        >>> cfg.policy_delay  # typed: the string is read as the int it spells
        2
    """

    RULES: ClassVar[dict[str, Rule]] = {
        **MADDPGConfig.RULES,
        "policy_noise": NON_NEGATIVE,
        "noise_clip": NON_NEGATIVE,
        "policy_delay": integer_at_least(1),
    }

    policy_noise: float = MISSING
    noise_clip: float = MISSING
    policy_delay: int = MISSING


def twin_critic_diagnostics(learner: MADDPGLearner, batch: TensorDictBase) -> dict:
    """MADDPG's critic diagnostics (:func:`~trainers.algorithms.maddpg.critic_diagnostics`)
    with the first of a learner's twin critics.

    Examples:
        >>> # logged by trainers.maddpg algo=matd3 at every evaluation: diag/grad_cosine, ...
    """
    reward = learner_reward(batch, learner.params, learner.algo)
    with learner.loss.qvalue_network_params[0].to_module(learner.critic):
        return critic_diagnostics(
            learner.actor, learner.critic, batch, reward, learner.algo.gamma, learner.params
        )


class MATD3Learner(MADDPGLearner):
    """A :class:`~trainers.algorithms.maddpg.MADDPGLearner` with TD3Loss (module docstring).

    Examples:
        >>> # python -m trainers.maddpg algo=matd3 +experiment=cca threads=1
        >>> issubclass(MATD3Learner, MADDPGLearner), MATD3Learner.critic_loss_key
        (True, 'loss_qvalue')
    """

    CONFIG = MATD3Config
    critic_loss_key = "loss_qvalue"

    def __init__(self, cfg: DictConfig, env: EffectiveCoverageEnv) -> None:
        super().__init__(cfg, env)
        self.policy_delay = cfg.algo.policy_delay

    def check_critic_input(self, critic_input: str) -> None:
        if critic_input == "state":
            raise ValueError(
                "algo=matd3 needs a critic on the observations (algo.critic_input: "
                "agent_sum, agent_sum_joint or observations): TD3Loss's actor loss passes the "
                "critic only the actor's inputs and outputs, not the state."
            )

    def build_loss(self, env: EffectiveCoverageEnv, critic, keys: dict) -> tuple:
        algo = self.algo
        loss = TD3Loss(
            self.actor,
            critic,
            action_spec=env.full_action_spec_unbatched[ACTION_KEY],
            num_qvalue_nets=2,
            policy_noise=algo.policy_noise,
            noise_clip=algo.noise_clip,
            loss_function="l2",
        )
        keys["action"] = ACTION_KEY
        return loss, list(loss.qvalue_network_params.values(True, True))

    def diagnostics(self, batch: TensorDictBase) -> dict:
        return twin_critic_diagnostics(self, batch)

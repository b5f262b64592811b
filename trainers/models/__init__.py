"""The trainers' networks, one module per model family, from TorchRL parts.

* :mod:`~trainers.models.actors`: decentralised actors (deterministic and stochastic) and
  :data:`~trainers.models.actors.ACTOR_NETS`, the registry of actor networks by
  ``model.architecture``;
* :mod:`~trainers.models.critics`: centralised critics and the team value;
* :mod:`~trainers.models.set`, :mod:`~trainers.models.teammates`,
  :mod:`~trainers.models.pointer`, :mod:`~trainers.models.slot_choice`: the families beyond
  flat MLPs;
* :mod:`~trainers.models.policy_file`: ``policy.pt``, saved and rebuilt.

Examples:
    >>> from effcov import EffectiveCoverageEnv
    >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
    >>> make_actor(env, 16, 1, share_params=True)(env.reset())["agents", "action"].shape
    torch.Size([2, 4, 2])
"""

from trainers.models.actors import ACTOR_NETS, make_actor, make_stochastic_actor
from trainers.models.common import check_model, model_actor_settings
from trainers.models.critics import CRITIC_INPUTS, VALUE_INPUTS, make_critic, make_team_value
from trainers.models.policy_file import load_policy, policy_env_params, save_policy

__all__ = [
    "ACTOR_NETS",
    "model_actor_settings",
    "CRITIC_INPUTS",
    "VALUE_INPUTS",
    "check_model",
    "load_policy",
    "make_actor",
    "make_critic",
    "make_stochastic_actor",
    "make_team_value",
    "policy_env_params",
    "save_policy",
]

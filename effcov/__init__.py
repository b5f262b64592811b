"""effcov: multi-agent effective coverage control under connectivity constraints, on TorchRL.

The library part of the project (no Hydra here): the paper's task as a batched TorchRL env,
its geometry, metrics, baseline controllers and rendering.
"""

from effcov.env import EffectiveCoverageEnv
from effcov.params import TaskParams

__all__ = ["EffectiveCoverageEnv", "TaskParams", "parallel_env"]
__version__ = "0.1.0"


def parallel_env(**task_params):
    """The task as a PettingZoo ``ParallelEnv``, one episode at a time
    (:mod:`effcov.parallel`; needs ``pip install -e ".[pettingzoo]"``).

    Examples:
        >>> parallel_env(n_agents=2).possible_agents
        ['agent_0', 'agent_1']
    """
    from effcov.parallel import parallel_env as make

    return make(**task_params)

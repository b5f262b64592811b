"""effcov: multi-agent effective coverage control under connectivity constraints, on TorchRL.

The library part of the project (no Hydra here): the paper's task as a batched TorchRL env,
its geometry, metrics, baseline controllers and rendering.
"""

from effcov.env import EffectiveCoverageEnv
from effcov.params import TaskParams

__all__ = ["EffectiveCoverageEnv", "TaskParams"]
__version__ = "0.1.0"

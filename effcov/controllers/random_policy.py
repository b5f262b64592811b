"""The random baseline: actions i.i.d. uniform in [-1, 1]^2, from a seeded generator.

In the paper's ``polar`` mode that is a uniform heading and a uniform step length in
[0, d_max] (an untrained MADDPG actor with exploration noise behaves much like it).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from effcov.controllers.base import as_params
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY
from effcov.params import TaskParams, check_seed


class RandomController(TensorDictModuleBase):
    """Uniform random actions in [-1, 1]^2 per agent, reproducible from ``seed``.

    Reads ``("agents", "position")`` only for the batch shape and device.

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Keyword Args:
        seed (int, optional): seed of the controller's own ``torch.Generator`` (one per
            device, created on first use). Defaults to ``0``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> td = env.rollout(3, RandomController(env.params, seed=1))
        >>> bool(td["agents", "action"].abs().max() <= 1)
        True
    """

    def __init__(self, params: TaskParams | Mapping | None, *, seed: int = 0) -> None:
        super().__init__()
        check_seed("seed", seed)
        self.params = as_params(params)
        self.seed = seed
        self.in_keys = [AGENT_POSITION_KEY]
        self.out_keys = [ACTION_KEY]
        self._generators: dict[torch.device, torch.Generator] = {}

    def generator(self, device: torch.device | str = "cpu") -> torch.Generator:
        """The generator used for ``device`` (seeded with ``seed`` when first created)."""
        device = torch.device(device)
        if device not in self._generators:
            self._generators[device] = torch.Generator(device=device).manual_seed(self.seed)
        return self._generators[device]

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        pos = tensordict.get(AGENT_POSITION_KEY)
        u = torch.rand(pos.shape, generator=self.generator(pos.device), device=pos.device)
        tensordict.set(ACTION_KEY, (u * 2.0 - 1.0).to(pos.dtype))
        return tensordict

    def extra_repr(self) -> str:
        return f"seed={self.seed}"

"""The common shell of the model-based controllers: read the env's state, write an action.

A controller has the interface of a learned actor: a
:class:`~tensordict.nn.TensorDictModuleBase` reading :data:`STATE_KEYS` and writing
:data:`ACTION_KEY`, so it plugs into ``env.rollout``, collectors and evaluators unchanged.
Subclasses only compute a world-frame displacement per agent
(:meth:`Controller.displacement`); the shell converts it to the env's action for
``params.action_mode`` (:mod:`effcov.actions`). Everything broadcasts over any
leading batch dimensions: there is no Python loop over environments.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from effcov.actions import displacement_to_action, max_step
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY, COVERAGE_KEY, POI_POSITION_KEY, STATE_KEYS
from effcov.params import TaskParams, make_params


def as_params(params: TaskParams | Mapping | None) -> TaskParams:
    """A :class:`TaskParams` from a ``TaskParams``, a mapping of its fields, or ``None``.

    Examples:
        >>> as_params({"n_agents": 3}).n_agents
        3
    """
    if params is None:
        return TaskParams()
    if isinstance(params, TaskParams):
        return params
    return make_params(**dict(params))


class Controller(TensorDictModuleBase):
    """Base class: a batched state-feedback controller writing ``("agents", "action")``.

    Subclasses implement :meth:`displacement`. The forward pass runs without gradients.

    Args:
        params (TaskParams or mapping): the task (``env.params``).

    Examples:
        >>> import torch
        >>> from effcov import EffectiveCoverageEnv
        >>> class Hover(Controller):
        ...     def displacement(self, agents, pois, coverage):
        ...         return torch.zeros_like(agents)
        >>> env = EffectiveCoverageEnv(n_envs=3, seed=0)
        >>> td = env.rollout(4, Hover(env.params))
        >>> bool((td["next", "agents", "position"] == td["agents", "position"][:, :1]).all())
        True
    """

    def __init__(self, params: TaskParams | Mapping | None) -> None:
        super().__init__()
        self.params = as_params(params)
        self.in_keys = list(STATE_KEYS)
        self.out_keys = [ACTION_KEY]
        self.register_buffer(
            "desired_coverage",
            torch.tensor(self.params.desired_coverage_list, dtype=torch.float32),
            persistent=False,
        )

    @property
    def max_step(self) -> float:
        """The longest move the controller commands (:func:`~effcov.actions.max_step`)."""
        return max_step(self.params)

    def remaining(self, coverage: torch.Tensor) -> torch.Tensor:
        """Remaining coverage ``max(E*_j - E_j, 0)`` of each PoI, ``[..., M]``."""
        return (self.desired_coverage.to(coverage) - coverage).clamp_min(0.0)

    def displacement(
        self, agents: torch.Tensor, pois: torch.Tensor, coverage: torch.Tensor
    ) -> torch.Tensor:
        """Desired moves ``[..., N, 2]`` from agents ``[..., N, 2]``, PoIs ``[..., M, 2]`` and
        coverage ``[..., M]``."""
        raise NotImplementedError

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        disp = self.displacement(
            tensordict.get(AGENT_POSITION_KEY),
            tensordict.get(POI_POSITION_KEY),
            tensordict.get(COVERAGE_KEY),
        )
        tensordict.set(ACTION_KEY, displacement_to_action(disp, self.params))
        return tensordict

    def extra_repr(self) -> str:
        return f"action_mode={self.params.action_mode!r}"

"""The task's parameters (docs/design.md, preset ``paper``) and their validation.

:class:`TaskParams` is a plain dataclass: the env builds one from its keyword arguments, and
the Hydra schema of ``conf/env`` is this very class, so a name means the same thing everywhere.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any

from effcov.observations import (
    FEATURES,
    GLOBAL_FEATURES,
    INFORMATIONS,
    MAP_FREE_FEATURES,
    NEAREST_FEATURES,
    OBSERVATION_PRESETS,
    TEAM_POSITION_FEATURES,
)

ACTION_MODES = ("polar", "cartesian", "waypoint")
AGENT_INITS = ("uniform", "connected")
POI_LAYOUTS = ("random", "fixed")
STATE_MODES = ("positions_coverage", "positions_coverage_pois")
OBSERVATION_FEATURES = tuple(FEATURES)


@dataclass
class TaskParams:
    """Every parameter of :class:`effcov.EffectiveCoverageEnv`, with the paper's defaults.

    Task (paper Sec. II-IV): ``n_agents`` N, ``n_pois`` M, ``workspace_size`` W (the square
    [0, W]^2), ``boundary_size`` (virtual boundary, a square of that side centred on W),
    ``sensing_radius`` r, ``comm_range`` R, ``peak_sensing`` M_p, ``desired_coverage`` E*
    (scalar or one per PoI), ``coverage_reward`` c*, ``connectivity_penalty`` p* (<= 0; 0 is
    NCA), ``max_steps`` T, ``dt``, ``max_distance`` d_max.

    Options: ``action_mode`` (``polar``: the paper's heading/distance; ``cartesian``: a
    displacement; ``waypoint``: a target point ``x + waypoint_range * a`` approached at most
    d_max per step, so a zero action hovers), ``observation`` (a preset name of
    :data:`OBSERVATION_PRESETS` or a list of :data:`OBSERVATION_FEATURES`), ``information``
    (:data:`INFORMATIONS`: ``component`` computes agent i's team features over its connected
    component and its own coverage map, merged over its links; ``memory`` over the whole team
    at the positions last heard over links, and the same map; ``global`` over the whole team
    and the true coverage), ``n_nearest_pois``
    (K of ``pois_nearest``), ``perception_radius`` (of ``pois_in_radius``), ``team_pois_radius``
    (the ``team_pois_*`` features show a PoI as covered when it lies farther than this from the
    team's goal, the under-covered PoI nearest the centroid; 0: no limit), ``state``,
    ``agent_init``, ``poi_layout`` (``fixed``: one layout drawn from ``poi_seed``),
    ``coverage_substeps`` K, ``terminate_on_full_coverage``, ``report_lambda2`` (lambda2 in the
    output above 6 agents, by ``eigvalsh``: slow; ``connected`` is always exact), ``poi_speed``
    (moving PoIs: each moves at that speed in a direction drawn at reset, reflecting off W's
    edges, before the agents move and sense; 0 is the paper's static PoIs).

    Examples:
        >>> params = TaskParams(n_agents=2, n_pois=3)
        >>> params.desired_coverage_list, params.observation_features
        ([4.0, 4.0, 4.0], ('own_position',))
        >>> TaskParams(comm_range=0.0)
        Traceback (most recent call last):
        ...
        ValueError: comm_range=0.0 must be > 0.
    """

    n_agents: int = 4
    n_pois: int = 20
    workspace_size: float = 10.0
    boundary_size: float = 30.0
    sensing_radius: float = 0.8
    comm_range: float = 2.0
    peak_sensing: float = 1.0
    desired_coverage: Any = 4.0
    coverage_reward: float = 0.1
    connectivity_penalty: float = -1.0
    max_steps: int = 120
    dt: float = 1.0
    max_distance: float = 1.0
    action_mode: str = "polar"
    waypoint_range: float = 3.0
    observation: Any = "position"
    information: str = "memory"
    n_nearest_pois: int = 5
    perception_radius: float = 3.0
    team_pois_radius: float = 0.0
    state: str = "positions_coverage"
    agent_init: str = "uniform"
    poi_layout: str = "random"
    poi_seed: int = 0
    coverage_substeps: int = 1
    terminate_on_full_coverage: bool = False
    report_lambda2: bool = False
    poi_speed: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    @property
    def observation_features(self) -> tuple[str, ...]:
        """The observation as a tuple of feature names (a preset resolved)."""
        if isinstance(self.observation, str):
            return OBSERVATION_PRESETS[self.observation]
        return tuple(self.observation)

    @property
    def keeps_knowledge(self) -> bool:
        """Whether the env keeps each agent's knowledge of the coverage (``component`` or
        ``memory`` information with a feature that reads the coverage map)."""
        return self.information != "global" and any(
            f not in MAP_FREE_FEATURES for f in self.observation_features
        )

    @property
    def keeps_rendezvous(self) -> bool:
        """Whether the env keeps the team's rendezvous point (the ``team_rendezvous`` feature)."""
        return "team_rendezvous" in self.observation_features

    @property
    def remembers_positions(self) -> bool:
        """Whether the env keeps each agent's last-heard positions of the others (``memory``
        information with a feature that reads the team's positions)."""
        return self.information == "memory" and any(
            f in TEAM_POSITION_FEATURES for f in self.observation_features
        )

    @property
    def desired_coverage_list(self) -> list[float]:
        """E* as one float per PoI."""
        if isinstance(self.desired_coverage, (int, float)):
            return [float(self.desired_coverage)] * self.n_pois
        return [float(v) for v in self.desired_coverage]

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter that is out of its allowed range."""
        for name in ("n_agents", "n_pois", "max_steps", "coverage_substeps", "n_nearest_pois"):
            check_int(name, getattr(self, name), minimum=1)
        for name in (
            "workspace_size",
            "boundary_size",
            "sensing_radius",
            "comm_range",
            "peak_sensing",
            "dt",
            "max_distance",
            "waypoint_range",
            "perception_radius",
        ):
            _check_positive(name, getattr(self, name))
        if self.boundary_size < self.workspace_size:
            raise ValueError(
                f"boundary_size={self.boundary_size} is smaller than workspace_size="
                f"{self.workspace_size}: the virtual boundary must contain the workspace."
            )
        _check_real("team_pois_radius", self.team_pois_radius)
        if self.team_pois_radius < 0:
            raise ValueError(
                f"team_pois_radius={self.team_pois_radius} must be >= 0 (0: no limit)."
            )
        _check_real("coverage_reward", self.coverage_reward)
        if self.coverage_reward < 0:
            raise ValueError(
                f"coverage_reward={self.coverage_reward} must be >= 0 (a reward per covered PoI)."
            )
        _check_real("connectivity_penalty", self.connectivity_penalty)
        if self.connectivity_penalty > 0:
            raise ValueError(
                f"connectivity_penalty={self.connectivity_penalty} must be <= 0 "
                "(a penalty; 0 gives the NCA task)."
            )
        if isinstance(self.desired_coverage, (int, float)) and not isinstance(
            self.desired_coverage, bool
        ):
            _check_positive("desired_coverage", self.desired_coverage)
        else:
            values = list(self.desired_coverage) if _is_sequence(self.desired_coverage) else None
            if values is None or len(values) != self.n_pois:
                raise ValueError(
                    f"desired_coverage={self.desired_coverage!r} must be a positive number or a "
                    f"list of n_pois={self.n_pois} positive numbers."
                )
            for v in values:
                _check_positive("desired_coverage", v)
        _check_choice("action_mode", self.action_mode, ACTION_MODES)
        _check_choice("state", self.state, STATE_MODES)
        _check_choice("agent_init", self.agent_init, AGENT_INITS)
        _check_choice("poi_layout", self.poi_layout, POI_LAYOUTS)
        if isinstance(self.observation, str):
            _check_choice("observation", self.observation, tuple(OBSERVATION_PRESETS))
        elif _is_sequence(self.observation) and len(self.observation) > 0:
            for feature in self.observation:
                _check_choice("observation", feature, OBSERVATION_FEATURES)
            if len(set(self.observation)) != len(self.observation):
                raise ValueError(f"observation={list(self.observation)} repeats a feature.")
        else:
            raise ValueError(
                f"observation={self.observation!r} must be a preset name "
                f"{tuple(OBSERVATION_PRESETS)} or a non-empty list of features "
                f"{OBSERVATION_FEATURES}."
            )
        _check_choice("information", self.information, INFORMATIONS)
        needs_global = [f for f in self.observation_features if f in GLOBAL_FEATURES]
        if needs_global and self.information != "global":
            raise ValueError(
                f"observation feature {needs_global[0]!r} needs information='global' (got "
                f"information={self.information!r}): no agent can compute it from what reaches "
                "it over its links."
            )
        if self.keeps_rendezvous and self.information == "component":
            raise ValueError(
                "observation feature 'team_rendezvous' needs information='memory' or 'global' "
                "(got information='component'): under 'component' an agent knows no start "
                "position beyond its component, so it has no rendezvous before its team connects."
            )
        nearest = set(NEAREST_FEATURES) & set(self.observation_features)
        if nearest and self.n_nearest_pois > self.n_pois:
            raise ValueError(
                f"n_nearest_pois={self.n_nearest_pois} must be <= n_pois={self.n_pois} "
                f"for the {sorted(nearest)[0]} feature."
            )
        if not isinstance(self.terminate_on_full_coverage, bool):
            raise ValueError(
                f"terminate_on_full_coverage={self.terminate_on_full_coverage!r} must be a bool."
            )
        check_seed("poi_seed", self.poi_seed)
        _check_real("poi_speed", self.poi_speed)
        if not 0 <= self.poi_speed * self.dt < self.workspace_size:
            raise ValueError(
                f"poi_speed={self.poi_speed!r} must be >= 0 and move a PoI less than "
                f"workspace_size={self.workspace_size} per step (dt={self.dt})."
            )
        if not isinstance(self.report_lambda2, bool):
            raise ValueError(f"report_lambda2={self.report_lambda2!r} must be a bool.")


POLICY_INTERFACE = (
    "observation",
    "information",
    "n_nearest_pois",
    "perception_radius",
    "team_pois_radius",
    "action_mode",
    "waypoint_range",
    "state",
)
"""The parameters a trained policy is built for: what it observes, what its critic reads and
what its action means. A policy evaluated on another task keeps these from its training run."""


def policy_interface(params: dict) -> dict:
    """The :data:`POLICY_INTERFACE` entries of a mapping of task parameters.

    Examples:
        >>> policy_interface({"n_agents": 6, "observation": "team", "action_mode": "cartesian"})
        {'observation': 'team', 'action_mode': 'cartesian'}
    """
    return {k: params[k] for k in POLICY_INTERFACE if k in params}


def param_names() -> set[str]:
    """Names accepted by :class:`TaskParams`.

    Examples:
        >>> {"n_agents", "comm_range"} <= param_names(), "n_envs" in param_names()
        (True, False)
    """
    return {f.name for f in fields(TaskParams)}


def make_params(**kwargs: Any) -> TaskParams:
    """:class:`TaskParams` from keyword arguments; unknown names raise ``ValueError``.

    Examples:
        >>> make_params(n_agents=3).n_agents
        3
        >>> make_params(n_agent=3)
        Traceback (most recent call last):
        ...
        ValueError: unknown env parameter(s) ['n_agent']; allowed: [...]
    """
    unknown = set(kwargs) - param_names()
    if unknown:
        raise ValueError(
            f"unknown env parameter(s) {sorted(unknown)}; allowed: {sorted(param_names())}"
        )
    return TaskParams(**kwargs)


def _is_sequence(value: Any) -> bool:
    return hasattr(value, "__len__") and hasattr(value, "__iter__") and not isinstance(value, str)


def is_finite_number(value: Any) -> bool:
    """Whether ``value`` is an int or a float (not a bool) and finite.

    Examples:
        >>> is_finite_number(0.5), is_finite_number(True), is_finite_number(float("inf"))
        (True, False, False)
    """
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check_real(name: str, value: Any) -> None:
    if not is_finite_number(value):
        raise ValueError(f"{name}={value!r} must be a finite number.")


def _check_positive(name: str, value: Any) -> None:
    _check_real(name, value)
    if value <= 0:
        raise ValueError(f"{name}={value!r} must be > 0.")


def is_seed(value: Any) -> bool:
    """Whether ``value`` is a seed: an integer in [0, 2^63), what a torch generator takes.

    Examples:
        >>> is_seed(0), is_seed(2**63), is_seed(-1), is_seed(True)
        (True, False, False, False)
    """
    integer = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    return integer and 0 <= value < 2**63


def check_seed(name: str, value: Any) -> None:
    """A ValueError naming ``name`` unless ``value`` :func:`is_seed`.

    Examples:
        >>> check_seed("seed", -1)
        Traceback (most recent call last):
        ...
        ValueError: seed=-1 must be an integer in [0, 2^63).
    """
    if not is_seed(value):
        raise ValueError(f"{name}={value!r} must be an integer in [0, 2^63).")


def check_int(name: str, value: Any, minimum: int) -> None:
    """A ValueError naming ``name`` unless ``value`` is an integer (not a bool) >= ``minimum``.

    Examples:
        >>> check_int("episodes", True, 1)
        Traceback (most recent call last):
        ...
        ValueError: episodes=True must be an integer >= 1.
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name}={value!r} must be an integer >= {minimum}.")


def _check_choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not one of {allowed}.")

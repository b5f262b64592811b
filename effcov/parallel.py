"""The task as a PettingZoo ``ParallelEnv``: one episode at a time, numpy in and out.

For libraries that speak PettingZoo's parallel API (RLlib, MARLlib, CleanRL-style scripts).
It runs the batched :class:`~effcov.env.EffectiveCoverageEnv` with one env, so for the same
seed and actions it gives the same observations, rewards and coverage as that env: an episode
reset with ``seed=s`` is the episode ``EffectiveCoverageEnv(n_envs=1, seed=s).reset()`` starts.
Agents are ``agent_0`` ... ``agent_{N-1}``; each observes its own row of
``("agents", "observation")`` and acts in its own row of the action box. An episode ends for
every agent at once: ``terminations`` when an agent leaves the virtual boundary,
``truncations`` at ``max_steps``. ``infos`` carry the team's ``coverage_rate`` and
``connected`` flag. Needs the optional extra ``pip install -e ".[pettingzoo]"``.

Examples:
    >>> import numpy as np
    >>> env = parallel_env(observation="local", max_steps=5)
    >>> obs, infos = env.reset(seed=0)
    >>> sorted(obs) == env.possible_agents, obs["agent_0"].dtype
    (True, dtype('float32'))
    >>> actions = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    >>> obs, rewards, terminations, truncations, infos = env.step(actions)
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from effcov.actions import displacement_to_action
from effcov.env import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY, REWARD_KEY


class EffectiveCoverageParallelEnv(ParallelEnv):
    """PettingZoo's parallel API over a one-env :class:`~effcov.env.EffectiveCoverageEnv`
    (module docstring); ``task_params`` are the env's (:class:`~effcov.params.TaskParams`).

    Examples:
        >>> env = EffectiveCoverageParallelEnv(n_agents=2, max_steps=1)
        >>> _ = env.reset(seed=0)
        >>> *_, truncations, infos = env.step({})  # every agent hovers; the last step
        >>> truncations, env.agents
        ({'agent_0': True, 'agent_1': True}, [])
    """

    metadata = {"name": "effcov_v0", "render_modes": []}

    def __init__(self, **task_params) -> None:
        self._env = EffectiveCoverageEnv(n_envs=1, seed=0, **task_params)
        n = self._env.n_agents
        self.possible_agents = [f"agent_{i}" for i in range(n)]
        self.agents: list[str] = []
        width = self._env.observation_spec[OBS_KEY].shape[-1]
        box = self._env.full_action_spec_unbatched[ACTION_KEY].space
        low, high = box.low.cpu().numpy(), box.high.cpu().numpy()
        self._observation_spaces = {
            a: spaces.Box(-np.inf, np.inf, (width,), np.float32) for a in self.possible_agents
        }
        self._action_spaces = {
            a: spaces.Box(low[i], high[i], dtype=np.float32)
            for i, a in enumerate(self.possible_agents)
        }
        self._td = None
        # the exact hover action of the env's action mode, for an agent given none
        self._hover = displacement_to_action(torch.zeros(1, n, 2), self._env.params)

    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """A new episode (its layout drawn from ``seed`` if given, else from the env's stream);
        returns each agent's observation and info."""
        if seed is not None:
            self._env.set_seed(seed)
        self._td = self._env.reset()
        self.agents = list(self.possible_agents)
        return self._observations(self._td), self._infos(self._td)

    def step(self, actions: dict):
        """Every agent's action (an agent given none hovers), one step of the task; returns
        observations, rewards, terminations, truncations and infos by agent."""
        if not self.agents:
            raise RuntimeError("step() after the episode ended: call reset() first.")
        unknown = sorted(set(actions) - set(self.possible_agents))
        if unknown:
            raise ValueError(f"actions for unknown agents {unknown}; agents: {self.agents}.")
        action = self._hover.clone()
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                given = np.asarray(actions[agent], dtype=np.float32)
                if given.shape != (2,):
                    raise ValueError(f"action of {agent} has shape {given.shape}; it must be (2,).")
                action[0, i] = torch.as_tensor(given)
        self._td.set(ACTION_KEY, action)
        out = self._env.step(self._td)["next"]
        rewards = out.get(REWARD_KEY)[0, :, 0].tolist()
        terminated = bool(out.get("terminated").item())
        truncated = bool(out.get("truncated").item()) and not terminated
        observations, infos = self._observations(out), self._infos(out)
        agents = self.possible_agents
        self._td = out
        self.agents = [] if terminated or truncated else list(agents)
        return (
            observations,
            dict(zip(agents, rewards, strict=True)),
            {a: terminated for a in agents},
            {a: truncated for a in agents},
            infos,
        )

    def _observations(self, td) -> dict:
        obs = td.get(OBS_KEY)[0].cpu().numpy().astype(np.float32)
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def _infos(self, td) -> dict:
        info = {
            "coverage_rate": float(td.get("coverage_rate").item()),
            "connected": bool(td.get("connected").item()),
        }
        return {a: dict(info) for a in self.possible_agents}


def parallel_env(**task_params) -> EffectiveCoverageParallelEnv:
    """The task as a PettingZoo ``ParallelEnv`` (:class:`EffectiveCoverageParallelEnv`).

    Examples:
        >>> env = parallel_env(n_agents=2, observation="sensing", n_nearest_pois=1)
        >>> env.possible_agents, env.observation_space("agent_0").shape  # x_i, one PoI
        (['agent_0', 'agent_1'], (5,))
    """
    return EffectiveCoverageParallelEnv(**task_params)

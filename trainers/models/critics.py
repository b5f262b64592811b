"""Centralised critics (MADDPG, MATD3, MASAC) and the team value (MAPPO).

Critic ``Q_i(S, a_1, ..., a_N)``: each agent's critic reads the global ``state`` (or every
agent's observation) and every agent's action (eq. 7-8), ``("agents", "state_action_value")``
[B, N, 1]; inputs are divided by their typical magnitude (the workspace size for positions, E*
for coverage). The team value ``V(S)`` of the shared reward is read by every agent.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import MLP, MultiAgentMLP

from effcov.keys import (
    ACTION_KEY,
    OBS_KEY,
    STATE_KEY,
    STATE_VALUE_KEY,
    VALUE_KEY,
)
from effcov.observations import observation_scale, state_scale
from trainers.models.actors import check_architecture
from trainers.models.common import (
    Tanh,
    check_critic,
    shrink_output_layer,
    small_output_mlp,
)
from trainers.models.set import (
    SetSumQ,
    SetTeamValue,
    agent_columns,
    check_entities,
    check_set_critic_input,
    set_network,
)


class TeamValue(nn.Module):
    """One value of the team copied to every agent: [..., X] (or, ``flatten``, the agents'
    observations [..., N, obs] as one row) -> [..., N, 1].

    Examples:
        >>> value = TeamValue(n_agents=3, scale=torch.ones(5), width=5, hidden_units=8, depth=1)
        >>> value(torch.zeros(2, 5)).shape  # one state of width 5 per sample
        torch.Size([2, 3, 1])
        >>> alone = TeamValue(1, torch.ones(5), width=5, hidden_units=8, depth=1, flatten=True)
        >>> alone(torch.zeros(2, 1, 5)).shape  # one agent's observation per sample
        torch.Size([2, 1, 1])
    """

    def __init__(
        self,
        n_agents: int,
        scale: torch.Tensor,
        width: int,
        hidden_units: int,
        depth: int,
        flatten: bool = False,
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.register_buffer("inv_scale", 1.0 / scale.float())
        self.flatten = flatten
        self.mlp = MLP(
            in_features=width,
            out_features=1,
            depth=depth,
            num_cells=hidden_units,
            activation_class=Tanh,
        )

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        inputs = inputs * self.inv_scale
        value = self.mlp(inputs.flatten(-2) if self.flatten else inputs)
        return value.unsqueeze(-2).expand(*value.shape[:-1], self.n_agents, 1)


def make_team_value(
    env,
    hidden_units: int,
    depth: int,
    critic_input: str = "state",
    architecture: str = "mlp",
    critic: str = "flat",
) -> TensorDictModule:
    """Centralised value ``V(x)`` writing ``("agents", "state_value")`` [B, N, 1], ``x`` the
    ``state`` or every agent's observation (``critic_input``): the agents share one reward,
    so they share one value. ``critic="set"`` (with ``architecture="set"``) makes it a set
    network on the observations (any N and M); ``flat`` is an MLP whatever the actor.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, observation="entities")
        >>> value = make_team_value(env, 32, 2, architecture="set")  # a flat value on the state
        >>> value(env.reset())[STATE_VALUE_KEY].shape
        torch.Size([2, 4, 1])
    """
    check_architecture(architecture)
    check_critic(critic, architecture)
    if critic == "set":
        net = set_network(env, SetTeamValue, hidden_units, depth, None, critic_input)
        return TensorDictModule(net, in_keys=[OBS_KEY], out_keys=[STATE_VALUE_KEY])
    key, scale, width = _critic_source(env, critic_input)
    flatten = critic_input == "observations"
    net = TeamValue(env.params.n_agents, scale, width, hidden_units, depth, flatten)
    return TensorDictModule(net.to(env.device), in_keys=[key], out_keys=[STATE_VALUE_KEY])


VALUE_INPUTS = ("state", "observations")
"""What a centralised network can read: the ``state`` or every agent's ``observations`` (MAPPO's
value reads one of them)."""

CRITIC_INPUTS = (*VALUE_INPUTS, "agent_sum", "agent_sum_joint")
"""The off-policy critics' inputs: also the additive critic on each agent's observation and
action (``agent_sum``) and that plus a joint term (``agent_sum_joint``)."""


class CentralCriticInput(nn.Module):
    """Builds the critics' joint input ``[x / scale, a_1, ..., a_N]``: [B, X + 2N], or
    [B, N, X + 2N] with ``per_agent`` (one copy for each agent's own critic).

    ``x`` is the global state [B, S] or, with ``observations=True``, every agent's
    observation [B, N, obs] flattened to [B, N obs] (MADDPG's original critic input).

    Examples:
        >>> joint = CentralCriticInput(n_agents=2, scale=torch.ones(3))
        >>> state, action = torch.zeros(4, 3), torch.zeros(4, 2, 2)
        >>> joint(state, action).shape  # X + 2N = 7, one copy per agent
        torch.Size([4, 2, 7])
    """

    def __init__(
        self,
        n_agents: int,
        scale: torch.Tensor,
        observations: bool = False,
        per_agent: bool = True,
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.observations = observations
        self.per_agent = per_agent
        self.register_buffer("inv_scale", 1.0 / scale.float())

    def forward(self, inputs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        inputs = inputs * self.inv_scale
        if self.observations:
            inputs = inputs.flatten(-2)
        joint = torch.cat([inputs, action.flatten(-2)], -1)
        if not self.per_agent:
            return joint
        return joint.unsqueeze(-2).expand(*joint.shape[:-1], self.n_agents, joint.shape[-1])


class TeamQ(nn.Module):
    """One critic shared by the agents, evaluated once on the joint input [B, X + 2N] and
    copied to every agent: [B, N, 1] (the agents share one reward, so one Q serves all).

    Examples:
        >>> TeamQ(n_agents=3, in_dim=7, hidden_units=8, depth=1)(torch.zeros(2, 7)).shape
        torch.Size([2, 3, 1])
    """

    def __init__(self, n_agents: int, in_dim: int, hidden_units: int, depth: int) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.mlp = small_output_mlp(in_dim, hidden_units, depth)

    def forward(self, joint: torch.Tensor) -> torch.Tensor:
        q = self.mlp(joint)
        return q.unsqueeze(-2).expand(*q.shape[:-1], self.n_agents, 1)


class AgentSumQ(nn.Module):
    """A team critic summed over the agents: ``Q = sum_i f(o_i, a_i)``, one network ``f`` on
    each agent's own (scaled) observation and action, copied to every agent: [B, N, 1]; with
    ``joint``, plus one term on all of them (``Q = sum_i f(o_i, a_i) + g(o, a)``). With
    ``columns``, each observation's first that many entries alone (``scale`` has that size).

    Each term reads one agent, so ``dQ/da_i`` is agent i's own effect (the agents' credit is
    assigned by the sum), and the sum is invariant to the agents' order.

    Examples:
        >>> q = AgentSumQ(n_agents=3, scale=torch.ones(5), hidden_units=8, depth=1)
        >>> q(torch.zeros(2, 3, 5), torch.zeros(2, 3, 2)).shape
        torch.Size([2, 3, 1])
    """

    def __init__(
        self,
        n_agents: int,
        scale: torch.Tensor,
        hidden_units: int,
        depth: int,
        joint: bool = False,
        columns: int | None = None,
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.columns = columns
        self.register_buffer("inv_scale", 1.0 / scale.float())
        self.mlp = small_output_mlp(scale.numel() + 2, hidden_units, depth)
        # with ``joint``, one more term on every agent's observation and action (interactions)
        width = n_agents * (scale.numel() + 2)
        self.joint = small_output_mlp(width, hidden_units, depth) if joint else None

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        own = torch.cat([obs[..., : self.columns] * self.inv_scale, action], -1)  # [B, N, D + 2]
        q = self.mlp(own).sum(-2)  # [B, 1]
        if self.joint is not None:
            q = q + self.joint(own.flatten(-2))
        return q.unsqueeze(-2).expand(*q.shape[:-1], self.n_agents, 1)


def _critic_source(env, critic_input: str, offset_scale: float | None = None) -> tuple:
    """(input key, scale, width) of the centralised input ``critic_input``."""
    if critic_input == "state":
        return STATE_KEY, state_scale(env.params), env.observation_spec[STATE_KEY].shape[-1]
    if critic_input == "observations":
        scale = observation_scale(env.params, offset_scale)
        return OBS_KEY, scale, scale.numel() * env.params.n_agents
    raise ValueError(f"critic_input={critic_input!r} is not one of {VALUE_INPUTS}.")


def make_critic(
    env,
    hidden_units: int,
    depth: int,
    share_params: bool,
    critic_input: str = "state",
    offset_scale: float | None = None,
    architecture: str = "mlp",
    critic: str = "flat",
) -> TensorDictSequential:
    """Centralised critics ``Q_i(x, a_1..a_N)`` writing ``("agents", "state_action_value")``
    [B, N, 1]; ``x`` is the ``state`` (paper) or every agent's observation (``critic_input``,
    its relative positions divided by ``offset_scale`` as the actor's).

    ``share_params=False`` gives each agent its own critic (the paper); ``True`` one team
    critic (:class:`TeamQ`), evaluated once per sample since every agent's input is the same.
    With ``architecture="set"`` the ``flat`` critic is the agent sum on the ``entities``
    observations' columns before their PoI slots (own part and neighbours: the training N),
    and ``critic="set"`` is :class:`~trainers.models.set.SetSumQ` (any N and M).

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> critic = make_critic(env, 32, 2, share_params=True)
        >>> td = env.reset().set(ACTION_KEY, torch.zeros(2, 4, 2))
        >>> critic(td)[VALUE_KEY].shape
        torch.Size([2, 4, 1])
    """
    n_agents = env.params.n_agents
    check_architecture(architecture)
    check_critic(critic, architecture)
    joint = critic_input == "agent_sum_joint"
    if critic == "set":
        net = set_network(
            env, SetSumQ, hidden_units, depth, offset_scale, critic_input, joint=joint
        )
        return TensorDictModule(net, in_keys=[OBS_KEY, ACTION_KEY], out_keys=[VALUE_KEY])
    columns = None
    if architecture == "set":
        check_set_critic_input(SetSumQ, critic_input)
        check_entities(env.params)
        columns = agent_columns(n_agents, env.params.n_nearest_pois)
    if critic_input in ("agent_sum", "agent_sum_joint"):
        scale = observation_scale(env.params, offset_scale)[:columns]
        net = AgentSumQ(n_agents, scale, hidden_units, depth, joint, columns).to(env.device)
        return TensorDictModule(net, in_keys=[OBS_KEY, ACTION_KEY], out_keys=[VALUE_KEY])
    key, scale, width = _critic_source(env, critic_input, offset_scale)
    in_dim = width + 2 * n_agents
    if share_params:
        net = TeamQ(n_agents, in_dim, hidden_units, depth)
    else:
        net = MultiAgentMLP(
            n_agent_inputs=in_dim,
            n_agent_outputs=1,
            n_agents=n_agents,
            centralized=False,  # the input is already global
            share_params=False,
            depth=depth,
            num_cells=hidden_units,
            activation_class=nn.ReLU,
            device=env.device,
        )
        shrink_output_layer(net)
    joint = CentralCriticInput(
        n_agents, scale, critic_input == "observations", per_agent=not share_params
    )
    joint_key = "critic_input" if share_params else ("agents", "critic_input")
    return TensorDictSequential(
        TensorDictModule(joint.to(env.device), in_keys=[key, ACTION_KEY], out_keys=[joint_key]),
        TensorDictModule(net.to(env.device), in_keys=[joint_key], out_keys=[VALUE_KEY]),
    )

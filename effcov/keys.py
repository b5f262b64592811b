"""The TensorDict keys of the task, its controllers and its learners, in one place.

The env follows TorchRL's multi-agent layout (docs/design.md, "TensorDict interface"): per-agent
entries under ``"agents"`` ([B, N, ...]), per-PoI entries under ``"pois"`` ([B, M, ...]), the
centralised critic's input under ``"state"`` [B, D].

Examples:
    >>> from effcov import EffectiveCoverageEnv
    >>> td = EffectiveCoverageEnv(n_envs=2, seed=0).reset()
    >>> td[AGENT_POSITION_KEY].shape, td[COVERAGE_KEY].shape
    (torch.Size([2, 4, 2]), torch.Size([2, 20]))
"""

AGENT_POSITION_KEY = ("agents", "position")
"""Agent positions x_i [B, N, 2]."""
POI_POSITION_KEY = ("pois", "position")
"""PoI positions q_j [B, M, 2]."""
COVERAGE_KEY = ("pois", "coverage")
"""Accumulated coverage E_j [B, M]."""
KNOWLEDGE_KEY = ("agents", "knowledge")
"""Under ``information="component"`` and ``"memory"`` with a feature that reads coverage: what
agent i knows of agent j's cumulative contribution to PoI m [B, N, N, M]
(:mod:`effcov.information`)."""
HEARD_KEY = ("agents", "heard")
"""Under ``information="memory"`` with a feature that reads the team's positions: the last
position (x, y) agent i heard of agent j and the step it heard it at [B, N, N, 3]
(:mod:`effcov.information`)."""
RENDEZVOUS_KEY = "rendezvous"
"""With the ``team_rendezvous`` feature: the team's centroid at the last step its range graph
was connected, the start centroid before that [B, 2] (every agent holds the same point)."""
ACTION_KEY = ("agents", "action")
"""The agents' actions in [-1, 1]^2 [B, N, 2] (the env's ``action_mode`` maps them to moves)."""
OBS_KEY = ("agents", "observation")
"""Each agent's observation o_i [B, N, D]."""
STATE_KEY = "state"
"""The centralised critic's state S [B, D]."""
REWARD_KEY = ("agents", "reward")
"""The team reward of eq. (6), one copy per agent [B, N, 1]."""
DONE_KEY = ("agents", "done")
TERMINATED_KEY = ("agents", "terminated")

STATE_KEYS = (AGENT_POSITION_KEY, POI_POSITION_KEY, COVERAGE_KEY)
"""What every controller reads: agent positions, PoI positions and coverage E_j."""

PARAM_KEY = ("agents", "param")
"""A deterministic actor's pre-tanh output [B, N, 2]."""
LOC_KEY = ("agents", "loc")
SCALE_KEY = ("agents", "scale")
CHOICE_LOGITS_KEY = ("agents", "choice_logits")
LOG_PROB_KEY = ("agents", "action_log_prob")
"""A stochastic actor's log-probability of its action [B, N]."""
VALUE_KEY = ("agents", "state_action_value")
"""A critic's Q [B, N, 1]."""
STATE_VALUE_KEY = ("agents", "state_value")
"""A value function's V [B, N, 1]."""
STEPS_KEY = ("agents", "steps_to_next_obs")
"""Steps from a stored transition to its next observation (n-step returns) [B, N, 1]."""
TEACHER_ACTION_KEY = ("agents", "teacher_action")
"""A teacher controller's action, the behaviour-cloning label [B, N, 2]."""

# The trainers' task (env/team.yaml, the paper's every constant, reward and metrics) with a
# one-step action: the displacement is the action itself (d_max a, at most d_max long), so
# hovering, a short step and a full step are all distinct actions. MADDPG's default: a
# deterministic actor following dQ/da needs an action whose every change moves the agent.
defaults:
  - team
  - _self_
action_mode: cartesian         # displacement d_max a, scaled down to length d_max if longer

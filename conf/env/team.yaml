# The paper's task (env/paper.yaml, every number unchanged) with the interface the trainers
# learn best with (docs/design.md, "Trainer interface"): the reward, metrics and episodes are
# the paper's.
defaults:
  - paper
  - _self_
action_mode: waypoint          # target x + waypoint_range * a, approached at most d_max per step
observation: team_local        # own position, neighbours within R, team centroid, the K
                               # under-covered PoIs nearest it and the K nearest the agent
                               # (learns CCA and NCA alike; team, without the agent's own K,
                               # learns CCA only)
state: positions_coverage_pois # the critic also sees where the PoIs are (redrawn each episode)

# The paper's task (env/paper.yaml, every number unchanged) with the interface the trainers
# learn best with (README "Learning"): the reward, metrics and episodes are the paper's.
defaults:
  - paper
  - _self_
action_mode: waypoint          # target x + waypoint_range * a, approached at most d_max per step
observation: team              # own position, neighbours within R, team centroid and the K
                               # under-covered PoIs nearest the team's centroid (team_plan adds
                               # the agent's target in the team controller's plan)
state: positions_coverage_pois # the critic also sees where the PoIs are (they move per episode)

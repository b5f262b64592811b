# The paper's task and interface (Sec. III-IV), docs/design.md preset `paper`: heading/distance
# actions, o_i = x_i, critic state (positions, E_j). Names are effcov.TaskParams'.
# The trainers default to env=team (MAPPO) and env=team_cartesian (MADDPG): the same task with
# interfaces that learn.
defaults:
  - schema
n_agents: 4                    # N agents
n_pois: 20                     # M points of interest
workspace_size: 10.0           # W = [0, 10]^2
boundary_size: 30.0            # virtual boundary [-10, 20]^2, centred on W
sensing_radius: 0.8            # r, eq. (1)
comm_range: 2.0                # R: link iff ||x_i - x_k|| <= R
peak_sensing: 1.0              # M_p, eq. (1)
desired_coverage: 4.0          # E*, per PoI (a number or a list of n_pois numbers)
coverage_reward: 0.1           # c*, eq. (4)
connectivity_penalty: -1.0     # p*, eq. (5); 0 is NCA
max_steps: 120                 # T
dt: 1.0                        # step duration in eq. (3)
max_distance: 1.0              # d_max per step
action_mode: polar             # polar (paper) | cartesian | waypoint
waypoint_range: 3.0            # waypoint mode: target = x + waypoint_range * a
observation: position          # position (paper) | local | sensing | team_sensing | team |
                               #   team_local | entities | full | team_plan (the last two:
                               #   information=global) | a list of feature names
information: memory            # memory: team features over the whole team where each agent last
                               #   heard of it, deficits from its own coverage map (what reached
                               #   it over links) | component: over its connected component now,
                               #   the same map | global: the whole team and the true coverage
n_nearest_pois: 5              # K of pois_nearest and of every team_pois_* feature
perception_radius: 3.0         # radius of the pois_in_radius feature
team_pois_radius: 0.0          # team_pois_*: PoIs beyond this from the goal shown covered (0: off)
state: positions_coverage      # critic state: positions_coverage (paper) | positions_coverage_pois
agent_init: uniform            # uniform (paper) | connected
poi_layout: random             # random (paper, resampled each episode) | fixed
poi_seed: 0                    # seed of the fixed PoI layout
coverage_substeps: 1           # points along each move (its end included) where coverage accrues
terminate_on_full_coverage: false # end an episode once every PoI is covered (off: T steps)
poi_speed: 0.0                 # moving PoIs: speed in a random direction, reflected off W (0: none)
report_lambda2: false          # lambda2 in the output for N > 6 too (eigvalsh; N <= 6: always)

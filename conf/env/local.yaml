# The trainers' task and interface (env/team.yaml) with each agent's own view: neighbours
# within R and the K under-covered PoIs nearest the agent itself. The NCA default
# (experiment/nca.yaml): the team observation assumes the agents share positions over a
# connected graph, which a team that is not asked to stay connected cannot do; with the team
# observation an NCA learner stays stuck (README "Learning").
defaults:
  - team
  - _self_
observation: local

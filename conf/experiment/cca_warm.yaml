# @package _global_
# CCA, warm-started from the model-based `team` controller (a labelled preset, not learning
# from the task alone): each agent also observes its target in the controller's plan
# (team_plan = team + team_target), and the actor starts as a behaviour clone of the
# controller (+pretrain=team: conf/pretrain/team.yaml) before RL.
defaults:
  - cca
  - /pretrain: team
  - _self_
experiment_name: cca_warm      # names the run folder and the logger's run
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  observation: team_plan       # team + team_target: the agent's target in the team plan
  information: global          # team_target is the controller's plan of the whole team

# @package _global_
# Entity (set) networks (trainers/set_models.py): each agent's own part (position, centroid, the
# K nearest PoIs), its neighbours and the PoIs as masked sets pooled by DeepSets, so one
# policy.pt runs on any N and M. They read the entities observation; MADDPG's critic is
# agent_sum (plus the pooled joint term under CCA), MAPPO's value needs
# algo.critic_input=observations.
model:
  architecture: set            # mlp | set
env:
  observation: entities        # own position, neighbours within R (masked), every PoI (covered: masked)

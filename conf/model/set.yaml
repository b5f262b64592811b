# @package _global_
# Entity (set) networks (trainers/set_models.py): the actor reads each agent's own part
# (position, centroid, the K nearest PoIs), its neighbours and the PoIs as masked sets pooled
# by DeepSets, so one policy.pt runs on any N and M. They read the entities observation;
# MAPPO's value (a set network) needs algo.critic_input=observations.
model:
  architecture: set            # mlp | set
  critic: flat                 # MADDPG's critic, used in training only: flat (algo.critic_input's
                               #   sum on the agents' columns, no PoI slots: tied to the training
                               #   N) | set (DeepSets over neighbours and PoIs: any N and M)
env:
  observation: entities        # own part, neighbours within R (masked), every PoI (covered: masked)

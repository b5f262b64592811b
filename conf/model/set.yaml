# @package _global_
# Entity (set) networks (trainers/models/set.py): the actor reads each agent's own part
# (position, centroid, the K nearest PoIs), its neighbours and the PoIs as masked sets pooled
# by DeepSets, so one policy.pt runs on any N and M. They read the entities observation.
model:                   # model settings (conf/model/*.yaml)
  architecture: set            # mlp | set | teammates | pointer | pointer_choice | gnn
  critic: flat                 # the critic or value, used in training only: flat (tied to the
                               #   training N: MADDPG's algo.critic_input sum on the agents'
                               #   columns, no PoI slots; MAPPO's MLP on algo.critic_input) | set
                               #   (DeepSets over neighbours and PoIs: any N and M; MAPPO's needs
                               #   algo.critic_input=observations)
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  observation: entities        # own part, neighbours within R (masked), every PoI (covered: masked)

# @package _global_
# Graph actors (trainers/models/graph.py GraphActorNet): each agent encodes its own sensing, then
# rounds of message passing over the range graph of the step bring it what its neighbours within
# R know, hop by hop; one policy.pt runs on any N (and any M). They read an N-free observation.
model:                   # model settings (conf/model/*.yaml)
  architecture: gnn            # mlp | set | teammates | pointer | pointer_choice | gnn
  critic: flat                 # the critic or value, used in training only: flat (tied to the
                               #   training N: MADDPG's algo.critic_input, MAPPO's MLP on it)
  rounds: 1                    # rounds of message passing: agent i hears agents up to this many hops
                               #   away (1: as good as 2 and cheaper, docs/beyond/graph_policy.md)
env:                     # env settings this file sets (conf/env/paper.yaml lists them all)
  observation: team_sensing    # own position, its K nearest under-covered PoIs, the team's centroid
                               #   and PoIs as they reached it over links (sensing: the first two)

# Behaviour-cloning warm start (trainers.pretrain): before RL, the actor is fitted to a
# model-based controller's actions. A labelled warm start (+experiment=cca_warm), not learning
# from the task alone.
defaults:
  - schema
teacher: team      # the controller cloned, with arguments if any: team (spread 1.5 R: the plan of
                   #   team_target) | greedy | effective_coverage | random | 'team:spread=0'
                   #   (stacked)
episodes: 256      # teacher episodes collected
epochs: 30         # passes over them
batch_size: 2048   # transitions per cloning step
lr: 0.003          # Adam learning rate of the cloning
noise: 0.3         # sigma of the noise on executed actions

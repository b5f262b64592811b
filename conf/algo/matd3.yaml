# MATD3: MADDPG's actors, critic and settings (algo/maddpg.yaml) trained with TorchRL's TD3Loss:
# twin critics (the target takes their minimum), target policy smoothing, a delayed actor.
defaults:
  - maddpg
  - matd3_schema
  - _self_
name: matd3                    # the algorithm (trainers.algorithms.ALGORITHMS)
policy_noise: 0.2              # sigma of the noise on the target actor's next action
noise_clip: 0.5                # that noise is clipped to +-this
policy_delay: 2                # one actor step every 2 critic steps

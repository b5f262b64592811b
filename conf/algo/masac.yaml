# MASAC: MADDPG's off-policy critic and settings (algo/off_policy.yaml) trained with TorchRL's
# SACLoss: decentralised stochastic actors pi_i(a | o_i) (TanhNormal), twin critics (the target
# takes their minimum), a per-agent entropy bonus whose coefficient is tuned to a target entropy.
defaults:
  - masac_schema
  - off_policy                 # conf/algo/off_policy.yaml: what MADDPG, MATD3 and MASAC share
  - _self_
name: masac                    # the algorithm (trainers.algorithms.ALGORITHMS)
alpha_init: 0.1                # initial entropy coefficient alpha
lr_alpha: 0.0003               # Adam learning rate of log(alpha)
target_entropy: auto           # entropy of each agent's policy that alpha steers to (auto: -2)
init_scale: 0.5                # initial spread sigma(o_i) of the actor (pre-tanh)
min_scale: 0.01                # floor on sigma(o_i)
policy_delay: 1                # the actor (and alpha) step every that many critic steps

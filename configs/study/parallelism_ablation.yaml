# The paper's parallelism-constraint ablation (table IV) in simulation: CubeStack with the
# default retargeting against retargeting with the fingertip parallelism term, haptics on, the
# same six synthetic participants as sim_haptics.yaml, five trials per condition.
#   vihateleop-study run configs/study/parallelism_ablation.yaml --out results/study/parallelism
name: sim-parallelism-ablation
description: default retargeting vs the fingertip parallelism term on CubeStack, haptics on
seed: 1
factor: parallelism
haptics: true
trials_per_condition: 5
tasks: [CubeStack]
participants:
  - {id: S1, kind: synthetic}
  - {id: S2, kind: synthetic, operator: {speed_factor: [0.8, 0.95], noise_scale: 1.3}}
  - {id: S3, kind: synthetic, operator: {speed_factor: [1.15, 1.35], noise_scale: 0.8, reaction_time_s: [0.35, 0.55]}}
  - {id: S4, kind: synthetic, operator: {noise_scale: 2.0}}
  - {id: S5, kind: synthetic, operator: {reaction_time_s: [0.4, 0.6], visual_delay_s: 0.2, haptic_delay_s: 0.15}}
  - {id: S6, kind: synthetic, operator: {gap_bias_m: 0.0025, noise_scale: 1.2}}

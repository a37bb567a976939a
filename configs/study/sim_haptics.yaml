# The simulated counterpart of the paper's haptic-feedback study (section IV-D): six synthetic
# participants, the six tasks, five trials per condition, conditions counterbalanced.
# Synthetic operators are not people: this checks the pipeline and shows the mechanism; it does
# not replicate the human study, and they give no Likert ratings.
#   vihateleop-study run configs/study/sim_haptics.yaml --out results/study/haptics
name: sim-haptics-study
description: six synthetic participants, with and without vibration feedback, all six tasks
seed: 0
factor: haptics
trials_per_condition: 5
tasks: [PegInHole, CubeStack, FruitPlace, BimanualHandover, EggTransfer, ChipGrasp]
participants:
  - {id: S1, kind: synthetic}                                                     # the default operator
  - {id: S2, kind: synthetic, operator: {speed_factor: [0.8, 0.95], noise_scale: 1.3}}  # quick, a little shaky
  - {id: S3, kind: synthetic, operator: {speed_factor: [1.15, 1.35], noise_scale: 0.8, reaction_time_s: [0.35, 0.55]}}  # slow, careful
  - {id: S4, kind: synthetic, operator: {noise_scale: 2.0}}                        # twice the tremor and tracker noise
  - {id: S5, kind: synthetic, operator: {reaction_time_s: [0.4, 0.6], visual_delay_s: 0.2, haptic_delay_s: 0.15}}  # slow reactions
  - {id: S6, kind: synthetic, operator: {gap_bias_m: 0.0025, noise_scale: 1.2}}    # judges depth on the screen poorly

name: sim-parallelism-ablation
seed: 1
tasks:
- CubeStack
trials_per_condition: 5
factor: parallelism
haptics: true
participants:
- id: S1
  kind: synthetic
  operator: {}
- id: S2
  kind: synthetic
  operator:
    speed_factor:
    - 0.8
    - 0.95
    noise_scale: 1.3
- id: S3
  kind: synthetic
  operator:
    speed_factor:
    - 1.15
    - 1.35
    noise_scale: 0.8
    reaction_time_s:
    - 0.35
    - 0.55
- id: S4
  kind: synthetic
  operator:
    noise_scale: 2.0
- id: S5
  kind: synthetic
  operator:
    reaction_time_s:
    - 0.4
    - 0.6
    visual_delay_s: 0.2
    haptic_delay_s: 0.15
- id: S6
  kind: synthetic
  operator:
    gap_bias_m: 0.0025
    noise_scale: 1.2

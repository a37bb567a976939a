description: >
  cpu-small-rgb-flange-anchored-place-latched-in-order-companded-held-3d-latch-set (configs/policy/experiments/cpu-small-rgb-flange-anchored-place-latched-in-order-companded-held-3d-latch-set.yaml)
  trained without the windows whose action targets reach into the operators' mistakes
  (train.skip_mistakes): on demonstrations collected with --grasp-miss-share, the approach and
  close of a grasp's misjudged first attempt are left out, and what follows (the lift that shows
  it failed, opening, rising, taking hold again) is kept.
policy:
  point_colour: true
  action_space: flange
  flange_state_arm_joints: false
  object_anchor_offsets: true
  object_anchor_place_on: [-1, 0, 1]  # blue (1) on red (0), yellow (2) on blue (1)
  object_anchor_latch_fraction: 0.35
  object_anchor_in_order: true
  object_anchor_held_3d: true
  object_anchor_latch_set: true
  object_anchor_compand_m: 0.05
  object_anchor_colours:  # CubeStack's red, blue and yellow (vihateleop_envs/tasks/cube_stack.py)
    - [0.85, 0.2, 0.15]
    - [0.15, 0.35, 0.85]
    - [0.95, 0.8, 0.15]
  n_obs_steps: 1
  horizon: 16
  n_action_steps: 8
  chunk_blend_steps: 4
  num_visual_points: 128
  scene_context: true
  tactile_encoding: contact
  tactile_pool: 4
  point_encoder_dims: [32, 64, 128]
  point_feature_dim: 64
  state_feature_dim: 32
  contact_feature_dim: 32
  down_dims: [64, 128, 256]
  unet_blocks_per_level: 1
  kernel_size: 5
  n_groups: 8
  diffusion_step_embed_dim: 64
  num_train_timesteps: 100
  num_inference_steps: 2
train:
  epochs: 40
  batch_size: 64
  lr: 0.001
  warmup_steps: 200
  ema_decay: 0.995
  checkpoint_every: 2000
  log_every: 50
  num_threads: 1
  skip_mistakes: true

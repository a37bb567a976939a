description: >
  cpu-small-rgb-flange (configs/policy/experiments/cpu-small-rgb-flange.yaml) with twice the visual
  points (num_visual_points 256 of the farthest-point sample): each cube gets a median of 6-7
  points among the first 128, 12-14 among the first 256, and the policy takes hold of the cube
  8-13 mm off its centre. A diagnostic of whether the cubes' sampling limits the grasp.
policy:
  point_colour: true
  action_space: flange
  n_obs_steps: 1
  horizon: 16
  n_action_steps: 8
  chunk_blend_steps: 4
  num_visual_points: 256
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

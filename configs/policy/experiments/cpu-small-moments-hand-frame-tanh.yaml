description: >
  cpu-small-moments-hand-frame (configs/policy/experiments/cpu-small-moments-hand-frame.yaml) with
  the offsets from the hand bounded, tanh(d / 0.1 m): within about 10 cm of the hand they read as
  in the linear form, beyond it they saturate instead of outweighing the other point features.
policy:
  n_obs_steps: 1
  horizon: 16
  n_action_steps: 8
  chunk_blend_steps: 4
  num_visual_points: 128
  scene_context: true
  hand_frame_points: true
  hand_frame_scale_m: 0.1
  hand_frame_mapping: tanh
  tactile_encoding: contact
  tactile_pool: 4
  point_encoder_dims: [32, 64, 128]
  point_feature_dim: 64
  state_feature_dim: 32
  contact_feature_dim: 32
  contact_offset_scale_mm: 12.0
  contact_moments: true
  contact_passthrough: true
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

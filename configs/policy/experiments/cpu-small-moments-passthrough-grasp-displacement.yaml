description: >
  cpu-small-moments-passthrough-grasp-memory with the memory entering as each pad's contact
  displacement since the grasp (grasp_memory_relative, over 0.1 m) instead of the grasp's own
  contact features: the same in every PegInHole episode at the goal (the holes' 16 cm spacing),
  where the grasp's place names each demonstration. The vision policy is cpu-small's.
policy:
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
  contact_offset_scale_mm: 12.0
  contact_moments: true
  contact_passthrough: true
  grasp_memory: true
  grasp_memory_threshold_mm: 5.0
  grasp_memory_min_pads: 2
  grasp_memory_settle_steps: 10
  grasp_memory_relative: true
  grasp_memory_scale_m: 0.1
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

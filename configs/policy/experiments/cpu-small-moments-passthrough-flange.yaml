description: >
  cpu-small-moments-passthrough (the PegInHole contact-moments recipe) acting in the flange space
  (action_space: flange): the arm's flange pose in its base frame and the hand's joint targets,
  decoded at rollout by the teleoperation's IK with hold-last-valid. Lining the tube up over the
  hole is a sub-millimetre move of the flange along the base axes; in joint space it is a small
  coordinated change of seven joints.
policy:
  action_space: flange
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

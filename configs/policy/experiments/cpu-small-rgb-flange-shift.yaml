description: >
  cpu-small-rgb-flange (configs/policy/experiments/cpu-small-rgb-flange.yaml) with translation
  augmentation: each training window's scene (cloud, taxels, flange positions of state and action)
  moved by one shift drawn from [-4, 4] cm in x and y (translation_augment_m), and the arm's joints
  left out of the state (they would give the true place away). A hundred demonstrations show each
  cube at a hundred places; moved, they teach the same reach and place at every place between.
policy:
  point_colour: true
  action_space: flange
  flange_state_arm_joints: false
  translation_augment_m: 0.04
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

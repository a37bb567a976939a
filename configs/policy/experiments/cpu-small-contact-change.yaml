description: >
  cpu-small with the contact branch also reading how each pad's touch changed over the last 6
  steps (0.3 s; vihateleop_policy/contact_change.py): the contact centroid's motion over 1 cm and
  the relative change of the summed deformation. One observation step shows where the pads touch,
  not that a jammed tube is slipping in the pinch, the cue PegInHole's operators with haptics on
  stop their push on (--push-slip-drop). The vision policy is cpu-small's.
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
  contact_change_steps: 6
  contact_change_scale_m: 0.01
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

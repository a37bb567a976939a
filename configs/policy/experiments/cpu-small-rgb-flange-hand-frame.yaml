description: >
  cpu-small-rgb-flange (configs/policy/experiments/cpu-small-rgb-flange.yaml) with every cloud point's
  offset from the hand as three more point features (hand_frame_points): the operators hover a
  centimetre or so beside the cube and correct on the way down by what they see of hand against
  cube; the policies drift instead. A diagnostic of whether that offset, given directly, lets the
  policy correct.
policy:
  point_colour: true
  action_space: flange
  hand_frame_points: true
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

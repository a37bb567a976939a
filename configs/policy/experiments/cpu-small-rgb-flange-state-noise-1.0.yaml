description: >
  cpu-small-rgb-flange (configs/policy/experiments/cpu-small-rgb-flange.yaml) with Gaussian noise of
  1.0 (normalised units; about 20 cm of flange position) on every training sample's state
  (state_noise_std): the policies drift on the way down to the cube where the operators correct by
  what they see, and do so with the cubes' true poses in the state too. A diagnostic of whether
  they act on their own proprioception instead of the cloud.
policy:
  point_colour: true
  action_space: flange
  state_noise_std: 1.0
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

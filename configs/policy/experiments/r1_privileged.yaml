description: 'R1 plus the ground-truth object and target poses in the state: a diagnostic
  of perception, never a benchmark.'
policy:
  n_obs_steps: 1
  horizon: 16
  n_action_steps: 8
  num_visual_points: 128
  tactile_pool: 4
  point_encoder_dims:
  - 32
  - 64
  - 128
  point_feature_dim: 64
  state_feature_dim: 32
  down_dims:
  - 64
  - 128
  - 256
  unet_blocks_per_level: 1
  kernel_size: 5
  n_groups: 8
  diffusion_step_embed_dim: 64
  num_train_timesteps: 100
  num_inference_steps: 2
  privileged_state: true
train:
  steps: 10000
  batch_size: 64
  lr: 0.001
  warmup_steps: 200
  ema_decay: 0.995
  checkpoint_every: 1000
  log_every: 50
  num_threads: 1

description: >
  The CPU default of the first benchmark reports (until 2026-12-18), kept to reproduce them: a DP3-shaped point encoder (32-64-128, 64-d features) over the first 256 cloud
  points and the taxels pooled 4 x 4 per pad (48 tactile points), and a U-Net (32, 64, 128) with
  one residual block per level; trains at a few hundred samples/s on 2 cores. One torch thread:
  on a 2-core machine shared with simulation, two threads slowed training up to tenfold.
policy:
  n_obs_steps: 2
  horizon: 16
  n_action_steps: 8
  num_visual_points: 256
  tactile_pool: 4
  point_encoder_dims: [32, 64, 128]
  point_feature_dim: 64
  state_feature_dim: 32
  down_dims: [32, 64, 128]
  unet_blocks_per_level: 1
  kernel_size: 5
  n_groups: 8
  diffusion_step_embed_dim: 64
  num_train_timesteps: 100
  num_inference_steps: 10
train:
  steps: 2000
  batch_size: 64
  lr: 0.0003
  warmup_steps: 100
  ema_decay: 0.995
  checkpoint_every: 500
  log_every: 20
  num_threads: 1

description: >
  Published sizes: DP3's point encoder (64-128-256, 64-d features) and Diffusion Policy's U-Net
  (512, 1024, 2048), 100 DDPM steps, 10 DDIM steps. About 255M parameters; a GPU job.
policy:
  n_obs_steps: 2
  horizon: 16
  n_action_steps: 8
  point_encoder_dims: [64, 128, 256]
  point_feature_dim: 64
  state_feature_dim: 64
  down_dims: [512, 1024, 2048]
  kernel_size: 5
  n_groups: 8
  diffusion_step_embed_dim: 128
  num_train_timesteps: 100
  num_inference_steps: 10
train:
  steps: 100000
  batch_size: 128
  lr: 0.0001
  warmup_steps: 500
  ema_decay: 0.9999
  checkpoint_every: 5000
  log_every: 100
  num_threads: 8
  bf16: true

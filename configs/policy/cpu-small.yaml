description: >
  CPU default, chosen by closed-loop measurements on PegInHole operator demonstrations
  (results/benchmark/README.md): a DP3-shaped point encoder (32-64-128, 64-d features) over the
  first 128 cloud points, the episode's first cloud as scene context (static targets stay in view
  when the hand covers them), touch as per-pad contact features through their own MLP, a U-Net
  (64, 128, 256) with one residual block per level, one observation step, lr 1e-3, 2 DDIM steps.
  At rollout each new chunk's first 4 actions are cross-faded from the last chunk's (chunk
  blending: on ChipGrasp it removed most of the force spikes at chunk switches that broke chips).
  One torch thread: on a 2-core machine shared with simulation, two threads slowed training up
  to tenfold. Budgets are given in passes (train.py --epochs).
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

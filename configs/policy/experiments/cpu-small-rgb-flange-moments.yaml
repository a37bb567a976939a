description: >
  cpu-small-rgb-flange (flange actions) with the contact branch of the PegInHole contact-moments
  recipe: where on each pad the contact lies (contact_offset_scale_mm), the patch's second moments
  and the features passed through beside the branch's MLP. A held cube sits up to centimetres off
  the pinch centre, more than the tower's 8 mm tolerance, and the pads see where; the camera's few
  points on the cube hardly do. The vision policy is cpu-small-rgb-flange's network.
policy:
  point_colour: true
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

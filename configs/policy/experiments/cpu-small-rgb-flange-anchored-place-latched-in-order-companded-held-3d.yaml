description: >
  cpu-small-rgb-flange-anchored-place-latched-in-order-companded (configs/policy/experiments/cpu-small-rgb-flange-anchored-place-latched-in-order-companded.yaml) with held objects found in 3D
  (object_anchor_held_3d): a lifted cube is held while its centroid is within 4 cm of the pinch point
  in 3D, not only in the table plane. Measured in the plane, blue let go on red stays "held" while the
  hand rises from it, so the anchor stays red (6 of 12 tower-stage failures of the in-order
  visual-tactile benchmark policy held the hand over red to the end), and as yellow comes over the
  tower blue is taken for the held cube (of the 145 demonstrations' 18,422 yellow-carry frames 8,533
  anchored on red instead of blue; in 3D 18).
policy:
  point_colour: true
  action_space: flange
  flange_state_arm_joints: false
  object_anchor_offsets: true
  object_anchor_place_on: [-1, 0, 1]  # blue (1) on red (0), yellow (2) on blue (1)
  object_anchor_latch_fraction: 0.35
  object_anchor_in_order: true
  object_anchor_held_3d: true
  object_anchor_compand_m: 0.05
  object_anchor_colours:  # CubeStack's red, blue and yellow (vihateleop_envs/tasks/cube_stack.py)
    - [0.85, 0.2, 0.15]
    - [0.15, 0.35, 0.85]
    - [0.95, 0.8, 0.15]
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

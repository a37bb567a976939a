description: >
  PegInHole with CubeStack's object anchors: flange actions whose positions are taken relative to
  the observed centroid (found by colour) of the tube while the hand goes to it and of the hole
  block while the tube is carried (object_anchor_place_on: the tube goes into the block), held
  objects found in 3D, resting anchors latched where they were last seen well, positions
  companded; the state holds the other object's offset from the anchor. Probed, neither modality's
  features knew the tube's offset from the hole to better than 2.6 mm near it, while touch knew the
  tube's offset in the hand to 0.47 mm: anchored at the block, the network is given where the hole
  is (the block's centroid, the holes 8 cm either side of it), and with the contact branch's
  patch moments passed through (cpu-small-moments-passthrough.yaml) touch can add where the tube
  sits in the hand. The vision policy is the same network without the contact branch.
policy:
  point_colour: true
  action_space: flange
  flange_state_arm_joints: false
  object_anchor_offsets: true
  object_anchor_place_on: [1, -1]  # the tube (0) into the hole block (1)
  object_anchor_latch_fraction: 0.35
  object_anchor_held_3d: true
  object_anchor_compand_m: 0.05
  object_anchor_colours:  # PegInHole's tube and hole block (vihateleop_envs/tasks/peg_in_hole.py, assets/objects.py)
    - [0.95, 0.45, 0.1]
    - [0.55, 0.55, 0.6]
  n_obs_steps: 1
  horizon: 16
  n_action_steps: 8
  chunk_blend_steps: 0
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

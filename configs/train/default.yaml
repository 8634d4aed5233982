# The default 3D-CAVLA policy: compact, trained from scratch on the bench's demonstrations
# (no pretrained 7B backbone fits these machines). `cavla train --config` reads this file;
# every key is checked. Model keys are part of the checkpoint (a checkpoint loads only into
# the same shape).
model:
  width: 128                 # D, every token
  heads: 4
  fusion_layers: 4           # bidirectional transformer over all tokens
  text_layers: 2             # the narrative's own encoder (run once per task)
  ffn: 256
  max_text_tokens: 64
  chunk: 8                   # K waypoints, decoded in parallel
  relative_actions: true     # each waypoint relative to the current pose (ARCHITECTURE.md)
  cameras: [agentview, eye_in_hand]
  static_camera: agentview   # TA-ROI pools this camera's tokens
  image_size: 128
  static_grid: 8             # = cavla_roi's patch grid
  wrist_grid: 4
  vision_channels: [16, 32, 64, 96]
  depth_points: 128          # per camera: see ARCHITECTURE.md ("128 points per camera")
  use_cot: true
  use_depth: true
  use_roi: true
  roi_entities: 2            # the object's and the place's 3-D position as tokens (ARCHITECTURE.md)
  entity_position: top_centre  # an object's top-face centre, a place's free spot (mean: older checkpoints)
training:
  steps: 5000
  batch: 16
  lr: 0.0003
  weight_decay: 0.01
  warmup_steps: 200
  lr_min_ratio: 0.05
  grad_clip: 1.0
  roi_disable_rate: 0.3      # the paper's 30%
  val_fraction: 0.1
  validate_every: 250
  checkpoint_every: 1000
  threads: 2
  seed: 1
  shift_px: 4
  brightness: 0.1
  contrast: 0.1
  saturation: 0.1
  entity_noise_m: 0.01       # the deployed detector's masks are not the recorded segmentation's
cot:
  provider: decomposer

# A policy small enough to train in seconds, for the command-line tests.
model:
  width: 32
  heads: 2
  fusion_layers: 1
  text_layers: 1
  ffn: 64
  max_text_tokens: 40
  chunk: 4
  image_size: 32
  static_grid: 2
  wrist_grid: 1
  vision_channels: [8, 16, 16, 32]
  depth_points: 16
training:
  steps: 20
  batch: 4
  warmup_steps: 5
  validate_every: 10
  checkpoint_every: 20
cot:
  provider: decomposer

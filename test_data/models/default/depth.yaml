# The depth branch: back-projected points in the robot base frame (m), filtered, then sampled
# to the encoder's N points. Each filter can be switched off. The authors' release pushed all
# 50,176 pixels of a 224 x 224 image through the encoder; here a policy step reads 1024.
crop:                      # the workspace in front of the robot, table top at z = 0
  enabled: true
  min_m: [0.1, -0.6, -0.02]
  max_m: [1.0, 0.6, 0.6]
voxel:                     # one point per cube, its centroid. 2 cm is finer than the ~3 cm spacing
  enabled: true            # of 1024 samples over the workspace, and leaves ~1,800 points per
  size_m: 0.02             # camera for farthest-point sampling (1 cm left ~6,000: 3x the time)
outliers:                  # statistical outlier removal
  enabled: false
  neighbours: 16
  std_ratio: 2.0
table_plane:               # RANSAC removal of the largest plane (the table)
  enabled: false
  distance_m: 0.005
  iterations: 100
sampling:
  num_points: 1024
  method: farthest_point   # or random
  colour: false            # carry rgb with xyz
  seed: 0

# The bench's two RGB-D cameras. Every camera has its own intrinsics: the paper's release reused
# one hard-coded set (fx = fy = 309.02, cx = cy = 128) for both, which is wrong for the wrist
# camera's field of view. Poses are in the robot base frame B (x forward, z up, table top at
# z = 0); camera frames follow OpenCV (x right, y down, z forward).
cameras:
  - name: agentview          # static camera facing the robot across the table
    width: 128
    height: 128
    fovy_deg: 45.0           # fx = fy = 154.5 px at 128 x 128
    X_BC:
      eye: [1.25, 0.0, 0.75]
      target: [0.5, 0.0, 0.0]
    depth_min_m: 0.1
    depth_max_m: 3.0
  - name: eye_in_hand        # wrist camera, looking along the gripper's approach axis
    width: 128
    height: 128
    fovy_deg: 75.0
    X_EC:                    # pose in the end-effector (TCP) frame E, z along the fingers
      xyz: [0.06, 0.0, -0.09]
      rpy: [0.0, -0.35, 1.5707963267948966]
    depth_min_m: 0.02
    depth_max_m: 1.5

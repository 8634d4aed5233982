# Franka Panda-like arm: kinematics from panda.urdf, limits from the design brief (the public
# Franka limits). Another arm is another pair of files like these; no code changes.
robot:
  name: panda
  urdf: panda.urdf            # relative to this file
  base_link: panda_link0
  tip_link: panda_tcp         # the TCP between the fingertips
  # A comfortable posture in the middle of the joint ranges; IK's null space pulls toward it.
  rest_posture_rad: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
  gripper_max_width_m: 0.08

limits:
  position_min_rad: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
  position_max_rad: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
  velocity_rad_s: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
  acceleration_rad_s2: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
  jerk_rad_s3: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]
  cartesian_speed_m_s: 1.7
  cartesian_acceleration_m_s2: 13.0
  cartesian_jerk_m_s3: 6500.0

# The TCP must stay inside this box of the base frame (m).
workspace:
  min_m: [-0.95, -0.95, -0.02]
  max_m: [0.95, 0.95, 1.25]

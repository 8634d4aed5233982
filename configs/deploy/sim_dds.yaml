# `cavla sim serve --config configs/deploy/sim_dds.yaml`: the MuJoCo bench as an external
# controller over DDS, as a real arm with ros2_control would be. It takes trajectories on
# rt/cavla/joint_trajectory and gripper commands on rt/cavla/gripper_command (checked and
# interpolated by cavla_bridge's ControllerEndpoint), and publishes rt/joint_states and each
# camera's rt/<camera>/color/image_raw, depth/image_raw (32FC1, m) and color/camera_info.
suite: configs/suites/tabletop10.yaml
task: pick_soda_can_green       # a task id of the suite
seed: 0                         # the scene's placement seed
dds:
  domain: 0
  transport: profile            # profile (SHM + UDP), shm or udp
  profiles: configs/dds/profiles.xml
controller:
  deadline_s: 0.1               # no trajectory for this long while moving: stop and hold
  start_tolerance_rad: 0.1      # a trajectory must start within this of the setpoint
rates:
  joint_states_hz: 100
  cameras_hz: 20                # 0: no images

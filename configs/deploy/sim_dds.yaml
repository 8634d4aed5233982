# The two processes of the deployed loop on the bench, each reading this file:
# - `cavla sim serve --config configs/deploy/sim_dds.yaml`: the MuJoCo bench as an external
#   controller over DDS, as a real arm with ros2_control would be. It takes trajectories on
#   rt/cavla/joint_trajectory and gripper commands on rt/cavla/gripper_command (checked and
#   interpolated by cavla_bridge's ControllerEndpoint), and publishes rt/joint_states (the arm,
#   then the fingers) and each camera's rt/<camera>/color/image_raw, depth/image_raw (32FC1, m)
#   and color/camera_info.
# - `cavla run --config configs/deploy/sim_dds.yaml`: the policy side (the policy: block).
# Paths are relative to the working directory (the repository's root).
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
  finger_joints: [panda_finger_joint1, panda_finger_joint2]   # in joint_states, each half the width
rates:
  joint_states_hz: 100
  cameras_hz: 20                # 0: no images
policy:
  checkpoint: test_data/models/default   # a checkpoint directory or its TorchScript export
  rate_hz: 20                   # policy steps per second
  threads: 1                    # libtorch threads (0: one per core); the bench shares these 2 cores
  execution: ensembled          # replan every step, each chunk blended with the earlier ones; closed_loop: each replaces the last; open_loop: each to its end
  state_deadline_s: 0.1         # joint states older than this: hold
  frame_deadline_s: 0.3         # no new frame of a camera for this long: hold
  startup_timeout_s: 5          # a camera silent this long after start: hold, naming its topic
  finger_joints: [panda_finger_joint1, panda_finger_joint2]
  lexicon: configs/lexicon.yaml
  log: runs/run/log.jsonl       # one JSON line per step: stage latencies, status, hold reasons

#!/usr/bin/env bash
# The README's main-job command. It installs, builds, and runs the `cavla` command on the
# bundled data: the LIBERO-Object tasks, an episode the bench's scripted expert recorded, a
# replay of its waypoints through the trajectory smoother, the expert in closed loop, then the
# bundled default policy: open-loop against ground truth, its ROI and depth inputs, and a few
# episodes deployed over DDS (two processes, real time). runs/demo/report.md gathers the success
# table, the per-stage latency, the pictures and the video. Everything printed is computed from
# the files. Expected: under 10 minutes after the build on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."

./scripts/setup.sh
./scripts/build.sh
built=$(date +%s)
cavla=install/cavla_pipeline/bin/cavla
out=runs/demo
mkdir -p "$out/replay"

step() { printf '\n=== %s\n' "$*"; }

step "Bundled tasks (test_data/tasks/libero_object): instruction, object count, goal"
"$cavla" task list test_data/tasks/libero_object | tee "$out/tasks.txt"

task=test_data/tasks/libero_object/pick_up_the_ketchup_and_place_it_in_the_basket.bddl
step "One task in full: $task -> $out/task.json"
"$cavla" task show "$task" > "$out/task.json"
/usr/bin/python3 - "$out/task.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
print("instruction:", t["language"])
print("objects:    ", ", ".join(f'{o["name"]} ({o["type"]})' for o in t["objects"]))
print("regions:    ", ", ".join(r["name"] for r in t["regions"]))
print("goal:       ", t["goal_text"])
PY

episode=test_data/episodes/bench/pick_soda_can_green.hdf5
step "Bundled episode: $episode -> $out/episode.json"
"$cavla" episode info "$episode" > "$out/episode.json"
/usr/bin/python3 - "$out/episode.json" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
print("instruction:", e["instruction"])
print("narrative:  ", e["cot"])
print("demos:      ", e["num_demos"], "with", e["total_steps"], "steps in all")
for c in e["cameras"]:
    mount = "wrist (X_EC)" if "X_EC" in c else "static (X_BC)"
    print(f'camera:      {c["name"]:12s} {c["width"]}x{c["height"]}  fx={c["fx"]:.1f} fy={c["fy"]:.1f} '
          f'cx={c["cx"]:.1f} cy={c["cy"]:.1f}  depth {c["depth_min_m"]}-{c["depth_max_m"]} m  {mount}')
for d in e["demos"]:
    print(f'{d["name"]}: {d["length"]} steps, waypoints {d["waypoints"]}')
    for k in d["keys"]:
        print(f'    {k["key"]:24s} {str(tuple(k["shape"])):20s} {k["dtype"]}')
PY

step "A frame of the episode: RGB | depth | segmentation per camera -> $out/frame_step30.png"
"$cavla" episode frame "$episode" --step 30 --out "$out/frame_step30.png"

step "Replay the demo's ground-truth waypoints through the Ipopt smoother (8-waypoint chunks at 20 Hz,
    replanned every 0.05 s from the exact hand-off state) -> $out/replay/"
"$cavla" replay --episode "$episode" --out "$out/replay" > /dev/null
/usr/bin/python3 - "$out/replay/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print(f'{m["steps"]} steps in {m["chunks"]} chunks ({m["slowed_down"]} slowed down, {m["refused"]} refused); '
      f'executed trajectory: {m["validation"]}')
print(f'ADE {m["ade_m"]*1e3:.3f} mm, FDE {m["fde_m"]*1e3:.3f} mm, rotation mean/max '
      f'{m["rot_mean_deg"]:.3f}/{m["rot_max_deg"]:.3f} deg, DTW {m["dtw_m"]*1e3:.3f} mm, '
      f'Frechet {m["frechet_m"]*1e3:.3f} mm, gripper accuracy {m["gripper_accuracy"]:.2f}')
print(f'chunk solve time: median {m["chunk_solve_ms_p50"]:.2f} ms, max {m["chunk_solve_ms_max"]:.2f} ms')
print("plots: positions.png paths.png joints.png gripper.png, summary: report.md")
PY

step "The scripted expert in closed loop on the bench: a single, a compound and a LIBERO task,
    3 seeded trials each, one rollout video -> $out/sim_eval/"
"$cavla" sim eval --policy expert --suite configs/suites/tabletop10.yaml --split all \
  --tasks pick_mustard_bottle_orange,both_sugar_box_soda_can_green --trials 3 --seed 1 --video 1 \
  --out "$out/sim_eval/tabletop10"
"$cavla" sim eval --policy expert --suite configs/suites/libero_object.yaml --split all \
  --tasks ketchup --trials 3 --seed 1 --out "$out/sim_eval/libero_object"

model=test_data/models/default
step "The bundled default policy ($model, trained by scripts/train_default.sh on tabletop10
    split0's 7 seen tasks): open-loop predictions along a recorded demo against its ground truth
    -> $out/policy_replay/"
"$cavla" replay --policy "$model" --episode "$episode" --out "$out/policy_replay" > /dev/null
/usr/bin/python3 - "$out/policy_replay/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print(f'each step\'s first predicted waypoint against the recorded one: position error mean '
      f'{m["prediction_position_mean_m"]*100:.2f} cm, max {m["prediction_position_max_m"]*100:.2f} cm, '
      f'gripper agreement {m["prediction_gripper_accuracy"]:.2f}')
print(f'those waypoints replayed through the smoother: {m["chunks"]} chunks, {m["refused"]} refused '
      f'({m["refusal"] or "none"}); ADE {m["ade_m"]*100:.2f} cm over {m["duration_ratio"]*100:.0f}% of the demo\'s duration')
PY

step "What the policy attends to: the task-aware ROI tracked through the episode -> $out/roi/strip.png;
    the depth branch's metric point cloud of one frame -> $out/depth/cloud.png"
"$cavla" roi show --episode "$episode" --out "$out/roi" --pictures 2 --strip 8 > /dev/null
mkdir -p "$out/depth"
"$cavla" depth cloud --episode "$episode" --step 30 --out "$out/depth/cloud.ply" > "$out/depth/cloud.json"

step "The default policy deployed on the bench over DDS: per episode, this process serves the
    bench as an external controller in real time and \`cavla run\` is the policy side (ROI
    tracking, chunks, IK and Ipopt smoothing, validation every step) -> $out/policy_eval/"
# A few episodes per split of split0: seen, unseen and one similar compound, each with the
# suite's step budget (500 steps, 25 s; 900 for the compound, which has two motions to make).
"$cavla" sim eval --policy "$model" --transport dds --suite configs/suites/tabletop10.yaml --split all \
  --tasks pick_soda_can_green,pick_sugar_box_orange,pick_can_of_peas_green,pick_mustard_bottle_green,both_sugar_box_soda_can_green \
  --trials 1 --seed 2000 --video 1 --out "$out/policy_eval" > /dev/null
cat "$out/policy_eval/results.md"

step "Report -> $out/report.md"
/usr/bin/python3 scripts/demo_report.py "$out"

printf '\ndemo.sh: done in %s s after the build; outputs in %s/\n' "$(( $(date +%s) - built ))" "$out"

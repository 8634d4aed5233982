#!/usr/bin/env bash
# Regenerates the bundled default policy, test_data/models/default/, from seeds:
#   1. demos: the scripted expert records 50 successful demos of each of the 7 seen tasks of
#      tabletop10's split0 (`cavla sim generate`, settings in scripts/demo_settings.sh: seed 1001;
#      each demo starts from the rest posture with every joint moved by up to 0.3 rad, or for 30%
#      of them just above and beside the object; two processes, one per core);
#   2. training: `cavla train --config configs/train/default.yaml` on them (its seed is in the
#      config; 10% of the demos are held out for validation);
#   3. the checkpoint is copied to test_data/models/default/, with train.json and loss.png.
# The evaluation seeds (scripts/evaluate.sh) are apart from 1001 and from the config's seed.
# Expected time on this 2-core machine: demos about 10 min, training about 46 min (the figures
# of the last run are in test_data/models/default/README.md).
#
#   ./scripts/train_default.sh [--steps N] [--keep-demos]
#     --steps N      override the config's optimizer steps (a quicker, weaker model)
#     --keep-demos   reuse runs/train_default/demos when it is complete
set -euo pipefail
cd "$(dirname "$0")/.."

steps=()
keep=0
while [ $# -gt 0 ]; do
  case "$1" in
    --steps) steps=(--steps "$2"); shift ;;
    --keep-demos) keep=1 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "train_default.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

./scripts/build.sh >/dev/null
cavla=install/cavla_pipeline/bin/cavla
suite=configs/suites/tabletop10.yaml
out=runs/train_default
demos=$out/demos
seen=(pick_sugar_box_orange pick_mustard_bottle_orange pick_can_of_peas_orange pick_soda_can_orange
      pick_sugar_box_green pick_soup_container_green pick_soda_can_green)
# The split's seen tasks must be these: the config is the truth, this list only splits the work.
/usr/bin/python3 - "$suite" "${seen[@]}" <<'PY'
import sys, yaml
suite = yaml.safe_load(open(sys.argv[1]))
split0 = next(s for s in suite["splits"] if s["name"] == "split0")
if sorted(split0["seen"]) != sorted(sys.argv[2:]):
    sys.exit(f"train_default.sh: split0's seen tasks are {split0['seen']}, the script lists {sys.argv[2:]}")
PY

start=$(date +%s)
reused=0
source scripts/demo_settings.sh
complete() {  # both halves written, with these settings
  for p in part0 part1; do
    /usr/bin/python3 -c "import json,sys; j=json.load(open('$demos/$p/generate.json')); sys.exit(not ($demo_json_check))" \
      2>/dev/null || return 1
  done
}
if [ "$keep" -eq 0 ] || ! complete; then
  rm -rf "$demos"
  mkdir -p "$demos"
  join() { local IFS=,; echo "$*"; }
  "$cavla" sim generate --suite "$suite" --episodes-per-task "$demo_episodes" "${demo_args[@]}" \
    --tasks "$(join "${seen[@]:0:4}")" --out "$demos/part0" >"$out/generate0.log" 2>&1 &
  first=$!
  "$cavla" sim generate --suite "$suite" --episodes-per-task "$demo_episodes" "${demo_args[@]}" \
    --tasks "$(join "${seen[@]:4}")" --out "$demos/part1" 2>&1 | tee "$out/generate1.log"
  wait "$first" || { echo "train_default.sh: the first generator failed, see $out/generate0.log" >&2; exit 1; }
else
  reused=1
fi
generated=$(date +%s)
echo "demos: $((generated - start)) s"

rm -rf "$out/model"
"$cavla" train --config configs/train/default.yaml --data "$demos/part0" "$demos/part1" --out "$out/model" "${steps[@]}" >/dev/null
trained=$(date +%s)
echo "training: $((trained - generated)) s"

target=test_data/models/default
rm -rf "$target"
mkdir -p "$target"
# The checkpoint's model files only (not the optimizer state that --resume reads).
for f in model.json weights.pt depth.yaml adapters.pt vision_encoder.pt; do
  [ -f "$out/model/checkpoint/$f" ] && cp "$out/model/checkpoint/$f" "$target/"
done
cp "$out/model/train.json" "$out/model/loss.png" "$out/model/metrics.csv" "$target/"
/usr/bin/python3 - "$target" "$((generated - start))" "$((trained - generated))" "$reused" "$demo_episodes" "${demo_args[*]}" <<'PY'
import json, sys
target, gen_s, train_s, reused = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "1"
episodes, generate_args = sys.argv[5], sys.argv[6]
t = json.load(open(f"{target}/train.json"))
with open(f"{target}/README.md", "w") as f:
    f.write("# The default 3D-CAVLA policy\n\n")
    f.write("Written by `scripts/train_default.sh`; do not edit. Trained on tabletop10 split0's 7 seen tasks,\n")
    f.write(f"{episodes} scripted demos each (`cavla sim generate {generate_args}`), with `configs/train/default.yaml`.\n\n")
    f.write("| what | figure |\n| --- | --- |\n")
    f.write(f"| demo generation | {'reused (--keep-demos)' if reused else f'{gen_s / 60:.1f} min'} |\n")
    f.write(f"| `cavla train` wall time (reading the demos, training, the final validation) | {train_s / 60:.1f} min |\n")
    rows = [("optimizer steps", t["steps"]), ("demos (train + validation)", t["demos"]),
            ("training samples", t["train_samples"]), ("validation samples", t["val_samples"]),
            ("parameters", t["parameters"]), ("validation L1 (normalized)", t.get("val_l1")),
            ("validation waypoint position error, cm (mean over the chunk's K waypoints)", t.get("val_position_cm")),
            ("validation gripper accuracy", t.get("val_gripper_accuracy"))]
    for k, v in rows:
        f.write(f"| {k} | {v if not isinstance(v, float) else f'{v:.4g}'} |\n")
    f.write("\n![loss](loss.png)\n")
print(open(f"{target}/README.md").read())
PY

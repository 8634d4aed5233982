#!/usr/bin/env bash
# Regenerates the bundled default policy, test_data/models/default/, from seeds:
#   1. demos: the scripted expert records 50 successful demos of each of the 7 seen tasks of
#      tabletop10's split0 (`cavla sim generate`, settings in scripts/demo_settings.sh: seed 1001;
#      each demo starts from the rest posture with every joint moved by up to 0.3 rad, or for 30%
#      of them just above and beside the object; two processes, one per core);
#   2. training: `cavla train --config configs/train/default.yaml` on them (its seed is in the
#      config; 10% of the demos are held out for validation);
#   3. DAgger, for each round r (3 by default): the previous model (round 0: stage 2's) drives
#      each seen task from near the rest posture (seed 1001 + r) and hands over to the expert
#      after a seeded 10-400 steps; the expert's demo from there is kept (`sim generate
#      --lead-policy`, 20 per task), labelling the states the policy reaches; then that model is
#      fine-tuned on every demo so far (`cavla train --finetune-from`, 2000 steps);
#   4. the last checkpoint is copied to test_data/models/default/, with train.json and loss.png;
#   5. its validation curves (round 0's and the last fine-tuning's) are compared with those of the
#      checkpoint it replaced (scripts/compare_metrics.py), and its README says whether they agree.
# The evaluation seeds (scripts/evaluate.sh: 3000, and 2000 for development) are apart from
# these and from the config's seed.
# Expected time on this 2-core machine when nothing else runs: demos 8-17 min, training 36-59
# min (0.42-0.59 s a step), then per DAgger round 10-33 min of demos (fewer attempts as the lead
# policy gets better) and 21-35 min of fine-tuning (reading the demos included): 2.3 to 4.7 h in
# all (the last run, 2.7 h: 8.3 + 35.8, then 21.9 + 21.3, 14.6 + 24.4 and 10.0 + 23.8 min).
# Anything beside it on the two cores, even a niced build or test, slows the training's torch
# threads several-fold. A run cut off goes on with --keep-demos --keep-model (below).
#
#   ./scripts/train_default.sh [--steps N] [--mirror-rate R] [--keep-demos] [--keep-model]
#                              [--dagger-rounds N]
#     --steps N          override the config's optimizer steps of stage 2 (a quicker, weaker model)
#     --mirror-rate R    mirror a share R of the training samples left to right, in stage 2 and in
#                        every DAgger fine-tuning (`cavla train --mirror-rate`; default: the
#                        config's, 0). --keep-model reuses a model only if it was trained with R
#     --keep-demos       reuse runs/train_default/demos when it is complete
#     --keep-model       with --keep-demos, also reuse stage 2's model and the DAgger rounds that
#                        are complete (each only when everything before it was reused); the
#                        README gives a reused stage's wall time from the run that made it. A
#                        training cut off resumes from its last periodic checkpoint, and a round
#                        cut off in its fine-tuning keeps its DAgger demos: a run that a
#                        session's end interrupts goes on in the next with the same weights
#     --dagger-rounds N  DAgger rounds (default 3)
set -euo pipefail
cd "$(dirname "$0")/.."

steps=()
mirror_rate=
keep=0
keep_model=0
dagger_rounds_arg=
while [ $# -gt 0 ]; do
  case "$1" in
    --steps) steps=(--steps "$2"); shift ;;
    --mirror-rate) mirror_rate="$2"; shift ;;
    --keep-demos) keep=1 ;;
    --keep-model) keep_model=1 ;;
    --dagger-rounds) dagger_rounds_arg="$2"; shift ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;  # the header comment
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

# The training settings that a reused model must share ("config" for the config's own rate).
mirror=()
if [ -n "$mirror_rate" ]; then
  /usr/bin/python3 -c "import sys; r = float(sys.argv[1]); sys.exit(not 0 <= r <= 1)" "$mirror_rate" 2>/dev/null ||
    { echo "train_default.sh: --mirror-rate needs a share from 0 to 1, got '$mirror_rate'" >&2; exit 2; }
  mirror=(--mirror-rate "$mirror_rate")
fi
settings="{\"mirror_rate\": \"${mirror_rate:-config}\"}"
if [ "$keep_model" -eq 1 ] && [ "$(cat "$out/settings.json" 2>/dev/null)" != "$settings" ]; then
  echo "train_default.sh: the models in $out were trained with $(cat "$out/settings.json" 2>/dev/null || echo 'unrecorded settings'), not $settings: training them again"
  keep_model=0
fi
mkdir -p "$out"
echo "$settings" >"$out/settings.json"

start=$(date +%s)
reused=0
join() { local IFS=,; echo "$*"; }
# `sim generate` over the seen tasks in two processes, one per core: DIR/part0 and DIR/part1,
# logs LOG_0.log (in the background) and LOG_1.log (shown).
generate_halves() {
  local dir=$1 log=$2 first
  shift 2
  "$cavla" sim generate --suite "$suite" --tasks "$(join "${seen[@]:0:4}")" --out "$dir/part0" "$@" \
    >"${log}_0.log" 2>&1 &
  first=$!
  "$cavla" sim generate --suite "$suite" --tasks "$(join "${seen[@]:4}")" --out "$dir/part1" "$@" 2>&1 |
    tee "${log}_1.log"
  wait "$first" || { echo "train_default.sh: the first generator failed, see ${log}_0.log" >&2; exit 1; }
}
dagger_rounds=${dagger_rounds_arg:-3}
case "$dagger_rounds" in
  ''|*[!0-9]*) echo "train_default.sh: --dagger-rounds needs a whole number, got '$dagger_rounds'" >&2; exit 2 ;;
esac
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
  generate_halves "$demos" "$out/generate" --episodes-per-task "$demo_episodes" "${demo_args[@]}"
  # Its wall time, for the README of a later run that reuses these demos.
  echo "{\"generate_s\": $(($(date +%s) - start))}" >"$demos/time.json"
else
  reused=1
fi
generated=$(date +%s)
echo "demos: $((generated - start)) s"

# A training cut off (a session's end) resumes, with --keep-model, from its last periodic
# checkpoint (checkpoint_every in the config) and ends as it would have (cavla train --resume).
resume_args() {  # resume_args MODEL_DIR REUSABLE: --resume when REUSABLE and MODEL_DIR has a checkpoint
  if [ "$2" -eq 1 ] && [ -f "$1/checkpoint/trainer_state.json" ]; then echo --resume; else rm -rf "$1"; fi
}
if [ "$reused" -eq 1 ] && [ "$keep_model" -eq 1 ] && [ -f "$out/model/train.json" ]; then
  model_reused=1
else
  model_reused=0
  resume=$(resume_args "$out/model" $((reused * keep_model)))
  # shellcheck disable=SC2086
  "$cavla" train --config configs/train/default.yaml --data "$demos/part0" "$demos/part1" --out "$out/model" \
    "${steps[@]}" "${mirror[@]}" $resume >/dev/null
  echo "{\"train_s\": $(($(date +%s) - generated)), \"resumed\": $(if [ -n "$resume" ]; then echo true; else echo false; fi)}" >"$out/model/time.json"
fi
trained=$(date +%s)
echo "training: $((trained - generated)) s"

# DAgger rounds: the expert's demos from the states the previous round's model reaches, then
# that model fine-tuned on every demo so far. Two generators, one per core, with one torch
# thread each (two processes of two threads on two cores slow each other down). A round is
# reused, with --keep-demos --keep-model, when everything before it was and it is complete.
previous=$out/model/checkpoint
data=("$demos/part0" "$demos/part1")
chain=$model_reused
for round in $(seq 1 "$dagger_rounds"); do
  dagger=$out/dagger$round
  model=$out/model_dagger$round
  dagger_round_args "$round" "$previous"
  data+=("$dagger/part0" "$dagger/part1")
  if [ "$chain" -eq 1 ] && [ -f "$model/train.json" ] && [ -f "$out/round$round.json" ]; then
    echo "DAgger round $round: reused"
  else
    # A round cut off in its fine-tuning keeps its demos (dagger/time.json, written when both
    # halves are done) and resumes the fine-tuning, when everything before it was reused.
    if [ "$chain" -eq 1 ] && [ -f "$dagger/time.json" ]; then
      echo "DAgger round $round demos: reused"
      aggregated=$(date +%s)
      dagger_s=$(/usr/bin/python3 -c "import json; print(json.load(open('$dagger/time.json'))['dagger_s'])")
      resume=$(resume_args "$model" 1)
    else
      round_start=$(date +%s)
      rm -rf "$dagger" "$model"
      mkdir -p "$dagger"
      OMP_NUM_THREADS=1 generate_halves "$dagger" "$out/dagger$round" --episodes-per-task "$dagger_episodes" \
        "${dagger_args[@]}"
      aggregated=$(date +%s)
      dagger_s=$((aggregated - round_start))
      echo "{\"dagger_s\": $dagger_s}" >"$dagger/time.json"
      echo "DAgger round $round demos: $dagger_s s"
      resume=
    fi
    chain=0
    # shellcheck disable=SC2086
    "$cavla" train --config configs/train/default.yaml --finetune-from "$previous" --steps "$dagger_steps" \
      "${mirror[@]}" --data "${data[@]}" --out "$model" $resume >/dev/null
    finetuned=$(date +%s)
    echo "DAgger round $round fine-tuning: $((finetuned - aggregated)) s"
    echo "{\"round\": $round, \"dagger_s\": $dagger_s, \"finetune_s\": $((finetuned - aggregated)), \"resumed\": $(if [ -n "$resume" ]; then echo true; else echo false; fi), \"generate_args\": \"${dagger_args[*]}\"}" >"$out/round$round.json"
  fi
  previous=$model/checkpoint
done
final=$(dirname "$previous")

target=test_data/models/default
# The validation curves of the checkpoint this run replaces, to say whether it reproduced them.
replaced=$out/replaced
rm -rf "$replaced"
mkdir -p "$replaced"
for f in metrics_round0.csv metrics.csv; do
  if [ -f "$target/$f" ]; then cp "$target/$f" "$replaced/"; fi
done
rm -rf "$target"
mkdir -p "$target"
# The checkpoint's model files only (not the optimizer state that --resume reads).
for f in model.json weights.pt depth.yaml adapters.pt vision_encoder.pt; do
  [ -f "$final/checkpoint/$f" ] && cp "$final/checkpoint/$f" "$target/"
done
cp "$final/train.json" "$final/loss.png" "$final/metrics.csv" "$target/"
cp "$out/model/metrics.csv" "$target/metrics_round0.csv"  # training from scratch: evaluate.sh's convergence
/usr/bin/python3 - "$target" "$out" "$dagger_rounds" "$((generated - start))" "$((trained - generated))" "$reused" \
  "$model_reused" "$demo_episodes" "${demo_args[*]}" "$dagger_episodes" "$dagger_steps" "$mirror_rate" <<'PY'
import json, sys
target, out, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3])
gen_s, train_s, reused, model_reused = int(sys.argv[4]), int(sys.argv[5]), sys.argv[6] == "1", sys.argv[7] == "1"
episodes, generate_args, dagger_episodes, dagger_steps = sys.argv[8], sys.argv[9], sys.argv[10], sys.argv[11]
mirrored = f", a share {sys.argv[12]} of the samples mirrored left to right (`--mirror-rate {sys.argv[12]}`)" if sys.argv[12] else ""
t = json.load(open(f"{target}/train.json"))
def measured(path, key):  # a reused stage's wall time, from the run that made it
    try:
        return f"; {json.load(open(path))[key] / 60:.1f} min when made"
    except (OSError, ValueError, KeyError):
        return ""
def figures(j):
    return f"{j.get('val_position_cm', float('nan')):.4g} cm, {j.get('val_gripper_accuracy', float('nan')):.4g}"
with open(f"{target}/README.md", "w") as f:
    f.write("# The default 3D-CAVLA policy\n\n")
    f.write("Written by `scripts/train_default.sh`; do not edit. Trained on tabletop10 split0's 7 seen tasks,\n")
    f.write(f"{episodes} scripted demos each (`cavla sim generate {generate_args}`), with `configs/train/default.yaml`{mirrored};\n")
    f.write(f"then {rounds} DAgger round(s): {dagger_episodes} expert demos per task from the states the previous model\n")
    f.write(f"reaches (`cavla sim generate --lead-policy`), and that model fine-tuned for {dagger_steps} steps on every demo so far.\n\n")
    f.write("| stage | wall time | figures |\n| --- | --- | --- |\n")
    demos_time = f"reused (--keep-demos{measured(out + '/demos/time.json', 'generate_s')})" if reused else f"{gen_s / 60:.1f} min"
    try:
        r0_resumed = json.load(open(f"{out}/model/time.json")).get("resumed", False)
    except (OSError, ValueError):
        r0_resumed = False
    model_time = (f"reused (--keep-model{measured(out + '/model/time.json', 'train_s')})" if model_reused
                  else f"{train_s / 60:.1f} min" + (" (this run's part: it resumed one cut off)" if r0_resumed else ""))
    f.write(f"| expert demos | {demos_time} | |\n")
    r0 = json.load(open(f"{out}/model/train.json"))
    f.write(f"| round 0: `cavla train` (reading the demos, training, the final validation) | "
            f"{model_time} | {r0['steps']} steps; "
            f"validation position error, gripper accuracy: {figures(r0)} |\n")
    for r in range(1, rounds + 1):
        info = json.load(open(f"{out}/round{r}.json"))
        tasks = [x for p in ("part0", "part1") for x in json.load(open(f"{out}/dagger{r}/{p}/generate.json"))["tasks"]]
        kept, attempts = sum(x["kept"] for x in tasks), sum(x["attempts"] for x in tasks)
        solved = sum(x.get("lead_successes", 0) for x in tasks)
        m = json.load(open(f"{out}/model_dagger{r}/train.json"))
        f.write(f"| round {r}: DAgger demos (`{info['generate_args']}`) | {info['dagger_s'] / 60:.1f} min | "
                f"{kept} kept of {attempts} attempts; the lead policy had already succeeded in {solved} |\n")
        resumed = " (this run's part: it resumed one cut off)" if info.get("resumed") else ""
        f.write(f"| round {r}: fine-tuning | {info['finetune_s'] / 60:.1f} min{resumed} | validation position error, "
                f"gripper accuracy: {figures(m)} |\n")
    f.write("\n| the committed checkpoint | figure |\n| --- | --- |\n")
    rows = [("optimizer steps (its last fine-tuning)", t["steps"]), ("demos (train + validation)", t["demos"]),
            ("training samples", t["train_samples"]), ("validation samples", t["val_samples"]),
            ("parameters", t["parameters"]), ("validation L1 (normalized)", t.get("val_l1")),
            ("validation waypoint position error, cm (mean over the chunk's K waypoints)", t.get("val_position_cm")),
            ("validation gripper accuracy", t.get("val_gripper_accuracy"))]
    for k, v in rows:
        f.write(f"| {k} | {v if not isinstance(v, float) else f'{v:.4g}'} |\n")
    f.write("\n![loss](loss.png)\n")
print(open(f"{target}/README.md").read())
PY
# Against the replaced checkpoint (the same seeds and code should give the same numbers), in the
# README and on stdout.
{
  printf '\n## Against the checkpoint this run replaced\n\n'
  for pair in "metrics_round0.csv:round 0, training from scratch" "metrics.csv:the last fine-tuning"; do
    f=${pair%%:*}
    if [ -f "$replaced/$f" ]; then
      # Its verdict, or why it could not compare, on the same line.
      printf -- '- %s (%s): %s\n' "$f" "${pair#*:}" "$(scripts/compare_metrics.py "$target/$f" "$replaced/$f" 2>&1)"
    else
      printf -- '- %s: the replaced checkpoint had none\n' "$f"
    fi
  done
} | tee -a "$target/README.md"

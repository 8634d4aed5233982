#!/usr/bin/env bash
# The paper's evaluation reproduced on the bench; writes docs/results.md and docs/results.json.
# Never edit those two by hand: every number in them comes from the runs below.
#
# Protocol (the paper's real-robot one, on tabletop10): 5 objects x 2 areas, each split 7 seen /
# 3 unseen single tasks plus the similar compounds of its seen motions; 50 expert demos per seen
# task; N closed-loop trials per task. Per split, these models are trained on the same demos:
#   full      3D-CAVLA (configs/train/default.yaml: CoT, depth tokens, TA-ROI); split 0's is the
#             bundled default, which is also fine-tuned after DAgger rounds (train_default.sh)
#   full_ensembled  full's checkpoint replanning every step with each chunk blended with the
#             earlier ones (sim eval --execution ensembled, ACT's temporal ensembling)
#   full_open_loop  full's checkpoint with each chunk run to its end before the next is planned
#             (sim eval --execution open_loop, the paper's execution); every other row replans every
#             step, each chunk replacing the last (--execution closed_loop)
#   full_no_dagger  the same without DAgger, trained like the rows below: split 0's is the
#             bundled default's round 0 (reused from runs/train_default when it is that run's and
#             was trained without mirroring); on the other splits full has no DAgger, and the two
#             are one run
#   full_no_dagger_ensembled  full_no_dagger's checkpoint executed as full_ensembled is: with
#             baseline_ensembled, the like-for-like pair in the deployed execution
#   full_mirror_ensembled  full_no_dagger with half of its training samples mirrored left to right
#             (cavla train --mirror-rate 0.5: the scene's y -> -y, each area then on either side),
#             executed as full_ensembled is: against full_no_dagger_ensembled, what mirroring does;
#             split 0's is the bundled default's round 0 when that was trained so
#             (train_default.sh --mirror-rate 0.5)
#   full_mirror_ft_ensembled  full (split 0: the bundled default, DAgger included) fine-tuned for
#             2000 steps, as a DAgger round is, on the split's demos with half of its samples
#             mirrored (--finetune-from, --mirror-rate 0.5), executed as full_ensembled is: whether
#             mirroring mends the deployed model's unseen tasks without a training from scratch
#             (the fine-tuning has no DAgger demos of its own). Each fine-tuning records the
#             checkpoint it began from (model/base.sha1); when full's is another now (a new bundled
#             default), --models with it fine-tunes it again; otherwise its row is marked [fine-tuned
#             from an earlier checkpoint]
#   full_ft_ensembled  the same fine-tuning without mirroring: full_mirror_ft_ensembled's control
#   full_hold_ft_ensembled  the same fine-tuning with each object read from its last clear view
#             while the hand hides it (cavla train --hold-hidden-entities, in training and in the
#             loop): against full_ft_ensembled, whether an object token that stays on the object's
#             axis through the last steps before the grasp (not 2-4 cm off it) mends the grasps
#   full_dagger_ft_ensembled  full after one DAgger round more (split 0: the bundled default's
#             round 4, as train_default.sh --dagger-rounds 4 would make it): the expert's demos from
#             the states full reaches (scripts/demo_settings.sh, seed 1001 + round), then full
#             fine-tuned on the split's demos, those and the earlier rounds' DAgger demos when
#             runs/train_default holds the run that made the bundled default (otherwise without
#             them, and its row says so), executed as full_ensembled is: whether another round
#             mends what the deployed model still fails
#   full_clutter_ft_ensembled  the same fine-tuning with cluttered demos added: of each seen task,
#             5 demos for each other object standing in the middle of the area from the start
#             (configs/suites/tabletop10_cluttered.yaml, 20 per task), set down beside it where the
#             place token says there is room: against full_ft_ensembled, whether the similar tasks'
#             second motion, onto an area the first object stands on, then succeeds
#   baseline  OpenVLA-OFT-like: the same backbone on RGB + instruction + proprio (--ablate cot,depth,roi)
#   baseline_ensembled  baseline's checkpoint executed as full_ensembled is (the deployed
#             execution): the row to set beside full_ensembled, where the closed-loop rows are all
#             near zero
#   no_cot    --ablate cot      no_depth  --ablate depth      no_roi  --ablate roi
#   no_cot_ensembled, no_depth_ensembled, no_roi_ensembled  each ablation's checkpoint executed as
#             full_ensembled is: against full_no_dagger_ensembled, the ablations as deployed
# Also: libero_object success of full and baseline (trained on the bench's libero_object
# demos), convergence (the first validation step at which val L1 <= --l1-threshold, and at
# which the validation position error <= --position-threshold-cm, full against no_roi) and the
# policy rate of the whole loop (cavla bench pipeline); and how each model's failed trials fail
# (knocked over, never touched, not lifted, not placed, set down on another area), from the
# episodes' failure messages.
#
# Seeds: demos 1001 (as train_default.sh), training seed in the config, evaluation episodes 3000.
# None of them is tuned on; demo.sh's episodes use 2000.
#
# Everything is resumable: a model whose training finished is not trained again (one cut off
# resumes from its last periodic checkpoint), an evaluation whose results.json exists is not run
# again (--reevaluate LIST redoes those of the models listed that ran on other code; delete
# runs/evaluate/... to redo a training). Each evaluation records the
# commit it ran on (eval/code.txt), and results.md lists it beside the figures, and a hash of the
# checkpoint it evaluated (eval/checkpoint.sha1): one whose checkpoint has since been replaced at
# the same path (a new bundled default) is run again when its model is among --models, and
# otherwise reported marked [an earlier checkpoint], as are the bundled default's rows carried
# over from a results.json written with another bundled checkpoint. Split 0's full
# model is the bundled default (test_data/models/default, from train_default.sh) unless --steps
# is given; tabletop10's demos are made only when a training is left to do, so evaluating the
# bundled default alone (--models full --splits 1) starts with its episodes. An evaluation made
# with another number of trials per task than --trials is run again when its model is among
# --models. The runs are not committed: a row not in --out (a new machine, or --no-tabletop) is
# carried over from the previous results.json when that was made with the same splits, demos,
# training steps and evaluation seed, and results.md says which rows were. Rows may so differ in
# their trials per task: each row records its own, and one evaluated with another number than
# this invocation's --trials is marked with it (so `--trials 10 --models full_ensembled` measures
# the deployed row at the paper's 10 and keeps the other rows at theirs).
#
# Expected time on this 2-core machine, per split at the full protocol: demos 10.5 to 17.4 min for
# split0's 7 tasks (two generators at a time; all splits' 10 tasks about 10/7 of that),
# 6 trainings x 32-39 min (full, full_mirror, baseline and the three ablations), 4 fine-tunings
# (full_ft, full_mirror_ft, full_hold_ft, full_clutter_ft, full_dagger_ft: 2000 steps, about 20 min each;
# full_clutter_ft's 140 cluttered demos about 4 min more, full_dagger_ft's 140 DAgger demos 9 min
# more: `--models full_dagger_ft_ensembled` took 52 min from nothing, demos 8, DAgger demos 9,
# fine-tuning 21 with reading the demos, evaluation 14), and 18 rows x 19 tasks x 10 trials of
# closed-loop episodes at 15 to 45 s each (split 0's 3 trials per task took 19-22 min a row):
# about 5 h of training and 21 h of evaluation (split 0 has one more training,
# full_no_dagger: about 55 min more of training unless train_default.sh's round 0 is in runs/,
# and 1.6 h of evaluation). Measured: `--splits 1 --trials 3 --models full,baseline
# --libero-trials 0` took 83 min from nothing (demos 10.5, the full model's evaluation 22, the
# baseline's training 32 and evaluation 16); adding no_roi to the
# same run, with the demos and the baseline's training reused, 115 min (no_roi's training 53,
# its evaluation 22); no_cot then took 73 min to train (sharing the cores with builds for about
# half of it; about 35 alone) and 22 to evaluate; no_depth 26 to train on an idle machine and
# 23 to evaluate (on another machine; here, 87 min wall, builds and a test run sharing the cores
# for about 50 of them, 140 steps/min alone, so about 36; no_depth_ensembled 22 to evaluate);
# `--models full,full_no_dagger` with train_default.sh's round 0 in runs/ 63 min
# (evaluations 30 and 33); `--models full_no_dagger_ensembled,full_no_dagger` without it 105 min
# (round 0's training 46 with reading the demos, evaluations 28 and 30). libero_object, per
# model: its demos (10 tasks x 50, once) took 25 min with two generators, reading them into a
# training 3.5 to 9 min; the config's 5000 steps took 71
# min for the full model (nice-19 builds sharing the cores) and 39 min for the baseline (idle), and 3
# trials x 10 tasks 9 to 11 min. The two models do not fit in a 3-hour session on a new machine,
# so run one per invocation (--no-tabletop --libero-models full, then baseline): the second
# carries the first over.
# The options below scale it down;
# docs/results.md states the protocol that produced it and what each run cost.
#
#   ./scripts/evaluate.sh [--splits N] [--trials N] [--models LIST] [--steps N] [--demos N]
#                         [--max-steps N] [--libero-trials N] [--libero-models LIST]
#                         [--l1-threshold X] [--position-threshold-cm X] [--out DIR] [--results DIR]
#                         [--reevaluate LIST] [--no-tabletop]
#     --splits N          how many of the 5 splits, from split0 (default 5)
#     --trials N          closed-loop trials per task (default 10)
#     --models LIST       comma-separated among full,full_ensembled,full_open_loop,full_no_dagger,
#                         full_no_dagger_ensembled,full_mirror_ensembled,full_ft_ensembled,
#                         full_mirror_ft_ensembled,full_hold_ft_ensembled,full_clutter_ft_ensembled,
#                         full_dagger_ft_ensembled,
#                         baseline,baseline_ensembled,
#                         no_cot,no_depth,no_roi,
#                         no_cot_ensembled,no_depth_ensembled,no_roi_ensembled (default all)
#     --steps N           optimizer steps per training (default: the config's)
#     --demos N           demos per seen task (default 50)
#     --max-steps N       step budget per episode (default: the suite's, 500 single / 900 compound)
#     --libero-trials N   libero_object trials per task, 0 to skip (default 10)
#     --libero-models LIST  which of full,baseline to train and evaluate on libero_object (default
#                         both; with --models, those in both lists): one can be run at a time
#     --out DIR           the runs (default runs/evaluate)
#     --results DIR       where results.md / results.json go (default docs; only then the README's table)
#     --reevaluate LIST   comma-separated models whose evaluations ran on other code: run them again
#                         on this code (their trainings are kept; default none)
#     --no-tabletop       skip tabletop10's demos, trainings and evaluations (libero_object and the
#                         rate only); its rows are carried over from the previous results.json
#     --l1-threshold X    the convergence threshold on validation L1 (default 0.1)
#     --position-threshold-cm X   and on the validation position error (default 2.0)
set -euo pipefail
cd "$(dirname "$0")/.."

source scripts/demo_settings.sh
all_models="full full_ensembled full_open_loop full_no_dagger full_no_dagger_ensembled full_mirror_ensembled"
all_models+=" full_ft_ensembled full_mirror_ft_ensembled full_hold_ft_ensembled full_clutter_ft_ensembled"
all_models+=" full_dagger_ft_ensembled"
all_models+=" baseline baseline_ensembled"
all_models+=" no_cot no_depth no_roi no_cot_ensembled no_depth_ensembled no_roi_ensembled"
splits=5 trials=10 models=${all_models// /,} steps="" demos=$demo_episodes libero_trials=10 libero_models=full,baseline
threshold=0.1 pos_threshold=2.0 max_steps="" out=runs/evaluate results=docs reevaluate="" tabletop=1
while [ $# -gt 0 ]; do
  case "$1" in
    --splits) splits=$2; shift ;;
    --trials) trials=$2; shift ;;
    --models) models=$2; shift ;;
    --steps) steps=$2; shift ;;
    --demos) demos=$2; shift ;;
    --max-steps) max_steps=$2; shift ;;
    --libero-trials) libero_trials=$2; shift ;;
    --libero-models) libero_models=$2; shift ;;
    --l1-threshold) threshold=$2; shift ;;
    --out) out=$2; shift ;;
    --results) results=$2; shift ;;
    --reevaluate) reevaluate=$2; shift ;;
    --no-tabletop) tabletop=0 ;;
    --position-threshold-cm) pos_threshold=$2; shift ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;  # the header comment
    *) echo "evaluate.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
for m in ${models//,/ } ${reevaluate//,/ }; do
  case " $all_models " in *" $m "*) ;; *) echo "evaluate.sh: unknown model '$m'" >&2; exit 2 ;; esac
done
for m in ${libero_models//,/ }; do
  case "$m" in full|baseline) ;; *) echo "evaluate.sh: --libero-models takes full and baseline, not '$m'" >&2; exit 2 ;; esac
done
[ "$splits" -ge 1 ] && [ "$splits" -le 5 ] || { echo "evaluate.sh: --splits must be 1..5" >&2; exit 2; }

./scripts/build.sh >/dev/null
cavla=install/cavla_pipeline/bin/cavla
suite=configs/suites/tabletop10.yaml
mkdir -p "$out" "$results"
start=$(date +%s)
log() { printf '[evaluate %s] %s\n' "$(date +%H:%M:%S)" "$*"; }
# The code an evaluation runs on: the commit, marked when the tree differs from it with a hash of
# the difference, so that two sets of uncommitted changes do not read alike.
code=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
if [ -n "$(git status --porcelain --untracked-files=no -- src configs 2>/dev/null)" ]; then
  code="$code+changes-$(git diff HEAD -- src configs | sha1sum | cut -c1-8)"
fi
# What an evaluation's figures belong to: a hash of the checkpoint's model files (not its README
# or optimizer state), so that a checkpoint replaced at the same path (train_default.sh) is not
# reported with the figures of the one before it.
fingerprint() {
  local f files=()
  if [ -f "$1" ]; then
    files=("$1")
  else
    for f in "$1"/model.json "$1"/depth.yaml "$1"/*.pt; do
      if [ -f "$f" ] && [ "${f##*/}" != optimizer.pt ]; then files+=("$f"); fi
    done
  fi
  [ "${#files[@]}" -gt 0 ] || { echo "evaluate.sh: no checkpoint files in '$1'" >&2; exit 1; }
  cat "${files[@]}" | sha1sum | cut -c1-12
}

# evaluate MODEL DIR CHECKPOINT ARGS...: sim eval of CHECKPOINT into DIR/eval unless done on this
# code (or, without --reevaluate MODEL, on any code), on this checkpoint and with the --trials of
# ARGS; records the first two.
evaluate() {
  local model=$1 dir=$2 ckpt=$3 fp want="" before="" a recorded
  shift 3
  fp=$(fingerprint "$ckpt")
  for a in "$@"; do [ "$before" = --trials ] && want=$a; before=$a; done  # ARGS' --trials
  if [ -n "$want" ] && [ -f "$dir/eval/results.json" ]; then
    recorded=$(/usr/bin/python3 -c "import json, sys; print(','.join(sorted({str(t['trials']) for t in json.load(open(sys.argv[1]))['tasks']})))" \
      "$dir/eval/results.json")
    if [ "$recorded" != "$want" ]; then
      log "$model: $dir/eval has $recorded trials per task, not $want: evaluating again"
      rm -rf "$dir/eval"
    fi
  fi
  if [[ ",$reevaluate," == *",$model,"* ]] && [ -f "$dir/eval/results.json" ] &&
    [ "$(cat "$dir/eval/code.txt" 2>/dev/null)" != "$code" ]; then
    rm -rf "$dir/eval"
  fi
  if [ -f "$dir/eval/checkpoint.sha1" ] && [ "$(cat "$dir/eval/checkpoint.sha1")" != "$fp" ]; then
    log "$model: $ckpt is not the checkpoint $dir/eval was made with ($(cat "$dir/eval/checkpoint.sha1"), now $fp): evaluating again"
    rm -rf "$dir/eval"
  fi
  [ -f "$dir/eval/results.json" ] && return 0
  "$cavla" sim eval --policy "$ckpt" "$@" --out "$dir/eval" >/dev/null
  echo "$code" > "$dir/eval/code.txt"
  echo "$fp" > "$dir/eval/checkpoint.sha1"
}

# train_model WHAT MODEL_DIR ARGS...: cavla train into MODEL_DIR unless it finished there (train.json,
# written last). A training that was cut off resumes from its periodic checkpoint
# (checkpoint_every in the config), which alone is not a finished model.
train_model() {
  local what=$1 mdir=$2 resume=()
  shift 2
  [ -f "$mdir/train.json" ] && return 0
  if [ -f "$mdir/checkpoint/trainer_state.json" ]; then
    resume=(--resume)
    log "$what: resuming the training cut off at step $(/usr/bin/python3 -c "import json; print(json.load(open('$mdir/checkpoint/trainer_state.json'))['step'])")"
  else
    log "$what: training"
  fi
  "$cavla" train --config configs/train/default.yaml --out "$mdir" "${resume[@]}" "$@" >/dev/null
}

step_args=(); [ -n "$steps" ] && step_args=(--steps "$steps")
# ablation MODEL [SPLIT]: what its training leaves out or adds (of the model it evaluates, see
# trained()), and its steps: the config's or --steps, a fine-tuning's own.
ablation() {
  case "$(trained "$1")" in baseline) echo "--ablate cot,depth,roi" ;; no_cot) echo "--ablate cot" ;;
    no_depth) echo "--ablate depth" ;; no_roi) echo "--ablate roi" ;; full_mirror) echo "--mirror-rate 0.5" ;;
    full_ft) echo "--steps 2000 --finetune-from $(full_checkpoint "$2")"; return ;;
    full_mirror_ft) echo "--mirror-rate 0.5 $(ablation full_ft "$2")"; return ;;
    full_hold_ft) echo "--hold-hidden-entities $(ablation full_ft "$2")"; return ;;
    full_clutter_ft | full_dagger_ft) ablation full_ft "$2"; return ;;
    *) echo "" ;; esac
  echo "${step_args[@]}"
}
budget_args=(); [ -n "$max_steps" ] && budget_args=(--max-steps "$max_steps")

# Demos per single task, shared by every split (a task's demo seeds do not depend on the split),
# with train_default.sh's settings (scripts/demo_settings.sh).
demo_dir=$out/demos_${demos}_$demo_tag
# full_clutter_ft's: 5 per task of tabletop10_cluttered, with the same settings.
csuite=configs/suites/tabletop10_cluttered.yaml
cdemo_dir=$out/demos_cluttered_5_$demo_tag
tasks_needed=$(/usr/bin/python3 - "$suite" "$splits" <<'PY'
import sys, yaml
s = yaml.safe_load(open(sys.argv[1]))
print(" ".join(sorted({t for sp in s["splits"][: int(sys.argv[2])] for t in sp["seen"]})))
PY
)
train_default_demos() {  # train_default.sh's demos of $task in part $1 are there, made with these settings
  [ -f "runs/train_default/demos/$1/$task.hdf5" ] &&
    /usr/bin/python3 -c "import json,sys; j=json.load(open('runs/train_default/demos/$1/generate.json')); sys.exit(not ($demo_json_check))" 2>/dev/null
}
# generate_demos [--args ARRAY] SUITE DIR N TASKS...: DIR/TASK.hdf5 of N demos for each task that
# lacks one (and its generate.json as DIR/TASK.generate.json), one generator per core (sim
# generate runs on one thread, and a lead policy on one torch thread), with the expert demos'
# settings or the `sim generate` options in the array named ARRAY; train_default.sh's demos are
# linked where they match.
generate_demos() {
  local -n gen_args=demo_args
  if [ "$1" = --args ]; then local -n gen_args=$2; shift 2; fi
  local gsuite=$1 dir=$2 n=$3 task
  shift 3
  mkdir -p "$dir"
  for task in "$@"; do
    if [ -f "$dir/$task.hdf5" ]; then continue; fi
    if [ "$gsuite" = "$suite" ] && [ "$n" = "$demo_episodes" ] && [ "${!gen_args}" = demo_args ]; then
      if train_default_demos part0; then
        ln -sf "$(realpath "runs/train_default/demos/part0/$task.hdf5")" "$dir/$task.hdf5"; continue
      fi
      if train_default_demos part1; then
        ln -sf "$(realpath "runs/train_default/demos/part1/$task.hdf5")" "$dir/$task.hdf5"; continue
      fi
    fi
    while [ "$(jobs -rp | wc -l)" -ge "$(nproc)" ]; do wait -n || true; done
    log "demos: $(basename "$gsuite" .yaml) $task x $n"
    (
      OMP_NUM_THREADS=1 "$cavla" sim generate --suite "$gsuite" --episodes-per-task "$n" "${gen_args[@]}" \
        --tasks "$task" --out "$dir/gen_$task" >"$dir/gen_$task.log" 2>&1 ||
        { echo "evaluate.sh: sim generate failed for $task, see $dir/gen_$task.log" >&2; exit 1; }
      mv "$dir/gen_$task/generate.json" "$dir/$task.generate.json"
      mv "$dir/gen_$task/$task.hdf5" "$dir/$task.hdf5"
      rm -rf "$dir/gen_$task" "$dir/gen_$task.log"
    ) &
  done
  wait
  for task in "$@"; do
    [ -f "$dir/$task.hdf5" ] || { echo "evaluate.sh: no demos of $task in $dir" >&2; exit 1; }
  done
}
# dagger_demos SPLIT: full_dagger_ft's training data beyond the split's demos, appended to tfiles:
# the DAgger round after full's last (the bundled default's rounds, from its README; another
# split's full has none), led by full's checkpoint, in $out/splitSPLIT/dagger_roundR; and before
# it the earlier rounds' demos, from runs/train_default when its last round's model is the bundled
# default. What it used goes to model/dagger.json, which the report reads.
dagger_demos() {
  local split=$1 base rounds=0 r earlier=() task
  base=$(full_checkpoint "$split")
  if bundled_default full "$split"; then
    rounds=$(sed -nE 's/.*then ([0-9]+) DAgger round.*/\1/p' "$base/README.md")
    [ -n "$rounds" ] || { echo "evaluate.sh: $base/README.md does not say how many DAgger rounds it had" >&2; exit 1; }
    if [ "$rounds" -gt 0 ] && [ -e "runs/train_default/model_dagger$rounds/checkpoint/model.json" ] &&
      [ "$(fingerprint "runs/train_default/model_dagger$rounds/checkpoint")" = "$(fingerprint "$base")" ]; then
      for ((r = 1; r <= rounds; r++)); do earlier+=("runs/train_default/dagger$r/part0" "runs/train_default/dagger$r/part1"); done
    fi
  fi
  # Named by its lead: a new bundled default leads a new round.
  local round=$((rounds + 1)) ddir
  ddir=$out/split$split/dagger_round${round}_$(fingerprint "$base")
  dagger_round_args "$round" "$base"
  log "split$split full_dagger_ft: DAgger round $round's demos, led by $base"
  # shellcheck disable=SC2086
  generate_demos --args dagger_args "$suite" "$ddir" "$dagger_episodes" $seen
  for task in $seen; do tfiles+=("$ddir/$task.hdf5"); done
  tfiles+=("${earlier[@]}")
  /usr/bin/python3 - "$tdir/model/dagger.json" "$round" "${#earlier[@]}" "${dagger_args[*]}" "$ddir" $seen <<'PY'
import json, sys
path, round_, earlier, args, ddir, tasks = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]) // 2, sys.argv[4], sys.argv[5], sys.argv[6:]
g = [json.load(open(f"{ddir}/{t}.generate.json"))["tasks"][0] for t in tasks]
json.dump({"round": round_, "earlier_rounds_included": earlier, "generate_args": args,
           "kept": sum(x["kept"] for x in g), "attempts": sum(x["attempts"] for x in g),
           "lead_successes": sum(x.get("lead_successes", 0) for x in g)}, open(path, "w"), indent=1)
PY
}
# trained MODEL: the model whose training MODEL evaluates (full_open_loop runs full's checkpoint,
# X_ensembled X's).
trained() {
  case "$1" in full_open_loop) echo full ;; *_ensembled) echo "${1%_ensembled}" ;; *) echo "$1" ;; esac
}
# execution_args MODEL: how sim eval executes the model's chunks, given whatever its default is.
execution_args() {
  case "$1" in *_ensembled) echo "--execution ensembled" ;; full_open_loop) echo "--execution open_loop" ;;
    *) echo "--execution closed_loop" ;; esac
}
# Split 0's full model is the bundled default (train_default.sh made it from the same demos,
# config and seed) unless the steps or the demo count differ.
bundled_default() { [ "$1" = full ] && [ "$2" = 0 ] && [ -z "$steps" ] && [ "$demos" = "$demo_episodes" ]; }
# full_checkpoint SPLIT: the checkpoint full evaluates (trained in the split's loop before the rows
# after it).
full_checkpoint() {
  if bundled_default full "$1"; then echo test_data/models/default; else echo "$(model_dir full "$1")/model/checkpoint"; fi
}
# model_dir MODEL SPLIT: where the model's training and evaluation go. full_no_dagger is full
# itself where full has no DAgger (it is not the bundled default): one run, reported in both rows.
model_dir() {
  if [ "$1" = full_no_dagger ] && ! bundled_default full "$2"; then echo "$out/split$2/full"; else echo "$out/split$2/$1"; fi
}
# reuses_round0 MODEL SPLIT: whether the model is the bundled default's round 0 (its training from
# scratch, before DAgger) and runs/train_default/model is that run (the same metrics row for row):
# full_no_dagger when that round was trained without mirroring, full_mirror when with half of its
# samples mirrored (train_default.sh --mirror-rate 0.5).
reuses_round0() {
  local rate
  case "$1" in full_no_dagger) rate=0 ;; full_mirror) rate=0.5 ;; *) return 1 ;; esac
  bundled_default full "$2" &&
    [ -f runs/train_default/model/train.json ] && [ -f test_data/models/default/metrics_round0.csv ] &&
    /usr/bin/python3 -c "import json,sys; sys.exit(json.load(open(sys.argv[1])).get('mirror_rate', 0) != $rate)" \
      runs/train_default/model/train.json &&
    /usr/bin/python3 scripts/compare_metrics.py runs/train_default/model/metrics.csv \
      test_data/models/default/metrics_round0.csv >/dev/null 2>&1
}
# stale_finetune MODEL SPLIT: whether the model is a fine-tuning of full (full_ft, full_mirror_ft,
# full_hold_ft, full_clutter_ft), finished or cut off, begun from another checkpoint than full's now (a new
# bundled default): its base.sha1, written as it began, is not full's fingerprint. One without it
# counts as stale.
stale_finetune() {
  local base
  [[ "$1" = full*_ft ]] && [ -e "$(model_dir "$1" "$2")/model" ] || return 1
  base=$(full_checkpoint "$2")
  [ -e "$base/model.json" ] && [ "$(cat "$(model_dir "$1" "$2")/model/base.sha1" 2>/dev/null)" != "$(fingerprint "$base")" ]
}
# The demos are needed only by a training that has not finished: evaluating the bundled default
# again, or models trained before, does not make them (10.5 min for split0's 7 tasks).
trainings_left=0
for ((s = 0; s < splits * tabletop; s++)); do
  for m in ${models//,/ }; do
    t=$(trained "$m")
    bundled_default "$t" "$s" || { [ -f "$(model_dir "$t" "$s")/model/train.json" ] && ! stale_finetune "$t" "$s"; } ||
      reuses_round0 "$t" "$s" || trainings_left=1
  done
done
if [ "$trainings_left" = 1 ]; then
  # shellcheck disable=SC2086
  generate_demos "$suite" "$demo_dir" "$demos" $tasks_needed
fi

for ((s = 0; s < splits * tabletop; s++)); do
  seen=$(/usr/bin/python3 -c "import yaml,sys; print(' '.join(yaml.safe_load(open('$suite'))['splits'][$s]['seen']))")
  # The split's own tasks: seen, similar and unseen (--split all would add the other compounds).
  split_tasks=$(/usr/bin/python3 -c "import yaml; s=yaml.safe_load(open('$suite'))['splits'][$s]; print(','.join(s['seen']+s['similar']+s['unseen']))")
  files=(); for t in $seen; do files+=("$demo_dir/$t.hdf5"); done
  for m in ${models//,/ }; do
    dir=$(model_dir "$m" "$s")
    t=$(trained "$m")
    tdir=$(model_dir "$t" "$s")  # where its training goes: full_open_loop evaluates full's
    ckpt=$tdir/model/checkpoint
    if [ "$dir" != "$out/split$s/$m" ]; then
      mkdir -p "$out/split$s"
      ln -sfn "$(basename "$dir")" "$out/split$s/$m"  # the python below reads each row's own path
    fi
    if bundled_default "$t" "$s"; then
      ckpt=test_data/models/default
    else
      # A link to runs/train_default/model made for an earlier bundled default's round 0 is not
      # this model once train_default.sh has run again with other settings.
      if [ -L "$tdir/model" ] && ! reuses_round0 "$t" "$s"; then
        log "split$s $m: $tdir/model is no longer the bundled default's round 0 (runs/train_default/model): training it"
        rm "$tdir/model"
      fi
      if [ ! -e "$tdir/model" ] && reuses_round0 "$t" "$s"; then
        mkdir -p "$tdir"
        ln -s "$(realpath runs/train_default/model)" "$tdir/model"
        log "split$s $m: the bundled default's round 0, runs/train_default/model"
      fi
      if stale_finetune "$t" "$s"; then
        log "split$s $m: $tdir/model was fine-tuned from another checkpoint than $(full_checkpoint "$s") now: fine-tuning it again"
        rm -rf "$tdir/model"
      fi
      if [[ "$t" = full*_ft ]] && [ ! -e "$(full_checkpoint "$s")/model.json" ]; then
        echo "evaluate.sh: split$s $m fine-tunes full's checkpoint, $(full_checkpoint "$s"), which is not there: add full to --models" >&2
        exit 1
      fi
      tfiles=("${files[@]}")
      if [ "$t" = full_clutter_ft ] && [ ! -f "$tdir/model/train.json" ]; then
        # shellcheck disable=SC2046,SC2086
        cluttered=$(/usr/bin/python3 -c "import yaml; print(' '.join(t['id'] for t in yaml.safe_load(open('$csuite'))['tasks'] if t['id'].split('_beside_')[0] in '$seen'.split()))")
        # shellcheck disable=SC2086
        generate_demos "$csuite" "$cdemo_dir" 5 $cluttered
        for c in $cluttered; do tfiles+=("$cdemo_dir/$c.hdf5"); done
      fi
      if [[ "$t" = full*_ft ]] && [ ! -f "$tdir/model/base.sha1" ]; then  # what it begins from
        mkdir -p "$tdir/model"
        fingerprint "$(full_checkpoint "$s")" >"$tdir/model/base.sha1"
      fi
      if [ "$t" = full_dagger_ft ] && [ ! -f "$tdir/model/train.json" ]; then
        mkdir -p "$tdir/model"
        dagger_demos "$s"
      fi
      # shellcheck disable=SC2046
      train_model "split$s $t (${#tfiles[@]} tasks)" "$tdir/model" --data "${tfiles[@]}" $(ablation "$t" "$s")
    fi
    mkdir -p "$dir"
    echo "$ckpt" > "$dir/checkpoint.txt"
    log "split$s $m: evaluating $trials trials per task (or reusing $dir/eval)"
    # shellcheck disable=SC2046
    evaluate "$m" "$dir" "$ckpt" --suite "$suite" --split all --split-index "$s" --tasks "$split_tasks" \
      --trials "$trials" --seed 3000 "${budget_args[@]}" $(execution_args "$m")
  done
done

# LIBERO-Object: full and baseline, trained on the bench's libero_object demos.
if [ "$libero_trials" -gt 0 ]; then
  lsuite=configs/suites/libero_object.yaml
  ldemos=$out/libero_object/demos_${demos}_$demo_tag
  # shellcheck disable=SC2046
  generate_demos "$lsuite" "$ldemos" "$demos" $(/usr/bin/python3 -c "import yaml; print(' '.join(t['id'] for t in yaml.safe_load(open('$lsuite'))['tasks']))")
  for m in ${libero_models//,/ }; do
    case ",$models," in *",$m,"*) ;; *) continue ;; esac
    dir=$out/libero_object/$m
    # shellcheck disable=SC2046
    train_model "libero_object $m" "$dir/model" --suite "$lsuite" --data "$ldemos" $(ablation "$m")
    echo "$dir/model/checkpoint" > "$dir/checkpoint.txt"
    log "libero_object $m: evaluating (or reusing $dir/eval)"
    evaluate "$m" "$dir" "$dir/model/checkpoint" --suite "$lsuite" --split all --trials "$libero_trials" \
      --seed 3000 "${budget_args[@]}"
  done
fi

# The rate of the whole loop (frames in to trajectory published), with the full model: the
# simulated arm following what it is sent (as deployed), and the recorded episode replayed (every
# step cold). Measured again when the code has changed since (the rate is the code's, not a model's).
if [ ! -f "$out/pipeline.json" ] || [ ! -f "$out/pipeline_recorded.json" ] ||
   [ "$(cat "$out/pipeline.code.txt" 2>/dev/null)" != "$code" ]; then
  log "policy rate: cavla bench pipeline (--robot sim, then --robot recorded)"
  for robot in sim recorded; do
    suffix=${robot/sim/}
    "$cavla" bench pipeline --checkpoint test_data/models/default --robot "$robot" --steps 150 \
      --out "$out/pipeline${suffix:+_$suffix}.json" >/dev/null
  done
  echo "$code" > "$out/pipeline.code.txt"
fi

# What each reported row's checkpoint path holds now (DIR FINGERPRINT per line), so that a row
# evaluated on a checkpoint since replaced there (a new bundled default) says so.
checkpoints_now=$out/checkpoints_now.txt
: >"$checkpoints_now"
for f in "$out"/split*/*/checkpoint.txt; do
  if [ -f "$f" ] && [ -e "$(cat "$f")" ]; then echo "${f%/checkpoint.txt} $(fingerprint "$(cat "$f")")" >>"$checkpoints_now"; fi
done

log "writing $results/results.md and $results/results.json"
# trained()'s mapping for every model, so that the report shares it rather than listing it again.
trained_map=$(for m in $all_models; do printf '%s=%s ' "$m" "$(trained "$m")"; done)
/usr/bin/python3 - "$results" "$out" "$splits" "$trials" "$models" "${steps:-config}" "$demos" "$libero_trials" "$threshold" "$pos_threshold" \
  "$(( $(date +%s) - start ))" "$(fingerprint test_data/models/default)" "$trained_map" <<'PY'
import csv, json, math, os, re, sys
results, out, splits, trials, _models, steps, demos, libero_trials, threshold, pos_threshold, wall, bundled_fp, \
    trained_map = sys.argv[1:]
trained_of = dict(pair.split("=") for pair in trained_map.split())  # the script's trained()
pos_threshold = float(pos_threshold)
splits, trials, demos, libero_trials, threshold = int(splits), int(trials), int(demos), int(libero_trials), float(threshold)
# Every model is reported, not only --models: what is in $out, else carried over, so that
# evaluating one again keeps the others' rows.
# In the tables' order: the deployed execution (ensembled) first, each model's closed-loop row after it.
all_models = ("full_ensembled", "full", "full_open_loop", "full_no_dagger_ensembled", "full_no_dagger",
              "full_mirror_ensembled", "full_ft_ensembled", "full_mirror_ft_ensembled", "full_hold_ft_ensembled",
              "full_clutter_ft_ensembled",
              "full_dagger_ft_ensembled", "baseline_ensembled", "baseline", "no_cot_ensembled", "no_cot",
              "no_depth_ensembled", "no_depth", "no_roi_ensembled", "no_roi")

def wilson(k, n, z=1.959964):
    if n == 0:
        return [0.0, 1.0]
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [max(0.0, c - h), min(1.0, c + h)]

def load(path):
    return json.load(open(path)) if os.path.exists(path) else None

def convergence(metrics, column, limit):
    if not os.path.exists(metrics):
        return None
    for row in csv.DictReader(open(metrics)):
        if row[column] and float(row[column]) <= limit:
            return int(row["step"])
    return None

def metrics_of(ckpt_file):
    ckpt = open(ckpt_file).read().strip()
    # a run's checkpoint/ sits beside its metrics.csv; the bundled default keeps it inside, with
    # its training from scratch (round 0, before DAgger's fine-tuning) as metrics_round0.csv
    for m in (os.path.join(os.path.dirname(ckpt), "metrics.csv"), os.path.join(ckpt, "metrics_round0.csv"),
              os.path.join(ckpt, "metrics.csv")):
        if os.path.exists(m):
            return m
    return ""

table = {}
for m in all_models:
    agg = {c: [0, 0] for c in ("seen", "similar", "unseen")}
    per_task = set()  # trials per task: --trials, unless the row's evaluations were made with another
    for s in range(splits):
        r = load(f"{out}/split{s}/{m}/eval/results.json")
        if not r:
            continue
        for c, v in r["splits"].items():
            agg[c][0] += v["successes"]
            agg[c][1] += v["trials"]
        per_task |= {t["trials"] for t in r["tasks"]}
    table[m] = {c: {"successes": k, "trials": n, "rate": k / n if n else None, "ci95": wilson(k, n)}
                for c, (k, n) in agg.items()}
    if per_task:
        table[m]["trials_per_task"] = sorted(per_task)

libero = {}
for m in ("full", "baseline"):
    r = load(f"{out}/libero_object/{m}/eval/results.json")
    if r:
        k = sum(v["successes"] for v in r["splits"].values())
        n = sum(v["trials"] for v in r["splits"].values())
        d = f"{out}/libero_object/{m}"
        libero[m] = {"successes": k, "trials": n, "rate": k / n if n else None, "ci95": wilson(k, n),
                     "train_s": (load(f"{d}/model/train.json") or {}).get("wall_s"), "eval_s": r.get("wall_s"),
                     "code": open(f"{d}/eval/code.txt").read().strip() if os.path.exists(f"{d}/eval/code.txt")
                     else "not recorded"}

conv = {}
for m in ("full", "no_roi"):
    # The model's own row, else a row that runs its checkpoint (no_roi_ensembled no_roi's).
    f = next((f for f in (f"{out}/split0/{x}/checkpoint.txt" for x in [m] + [x for x in all_models
                                                                             if trained_of[x] == m])
              if os.path.exists(f)), "")
    if f:
        conv[m] = {"val_l1": convergence(metrics_of(f), "val_l1", threshold),
                   "val_position_cm": convergence(metrics_of(f), "val_position_cm", pos_threshold)}

def loop_rate(path):
    pipe = load(path)
    if not pipe:
        return None
    step = pipe["metrics"]["loop_step_ms"]
    return {"loop_step_ms_p50": step["p50"], "loop_step_ms_p99": step["p99"],
            "rate_hz_p50": 1000.0 / step["p50"], "rate_hz_p99": 1000.0 / step["p99"], "steps": step.get("n"),
            "robot": step.get("robot", "recorded"), "cold_starts": step.get("cold_starts"),
            "kept_running": step.get("kept_running"),
            "stages_p99_ms": {k[len("stage_"):-len("_ms")]: v["p99"] for k, v in pipe["metrics"].items()
                              if k.startswith("stage_")}}

rate = loop_rate(f"{out}/pipeline.json")
if rate:
    code_file = f"{out}/pipeline.code.txt"
    rate["code"] = open(code_file).read().strip() if os.path.exists(code_file) else "not recorded"
    rate["recorded"] = loop_rate(f"{out}/pipeline_recorded.json")

now = dict(line.split() for line in open(f"{out}/checkpoints_now.txt") if line.strip())
# What the reported runs cost, as each recorded it: a resumed invocation's own time leaves out
# the trainings and evaluations it reused.
cost = {}
for m in all_models:
    c = {"train_s": 0.0, "eval_s": 0.0}
    # A row whose model has no row of its own (full_mirror_ensembled's full_mirror) has its training.
    trained_dir = trained_of[m] if trained_of[m] not in all_models else m
    for s in range(splits):
        c["train_s"] += (load(f"{out}/split{s}/{trained_dir}/model/train.json") or {}).get("wall_s", 0.0)
        c["eval_s"] += (load(f"{out}/split{s}/{m}/eval/results.json") or {}).get("wall_s", 0.0)
    codes = set()
    for s in range(splits):
        f = f"{out}/split{s}/{m}/eval/code.txt"
        if os.path.exists(f"{out}/split{s}/{m}/eval/results.json"):
            codes.add(open(f).read().strip() if os.path.exists(f) else "not recorded")
    c["code"] = sorted(codes)
    # The checkpoint each evaluation ran (its fingerprint), and whether its path holds another now.
    ckpts, c["checkpoint_replaced"] = set(), False
    for s in range(splits):
        d = f"{out}/split{s}/{m}"
        if os.path.exists(f"{d}/eval/results.json"):
            fp = open(f"{d}/eval/checkpoint.sha1").read().strip() if os.path.exists(f"{d}/eval/checkpoint.sha1") \
                else "not recorded"
            ckpts.add(fp)
            c["checkpoint_replaced"] |= now.get(d, fp) != fp
            # A fine-tuning of full begun from another checkpoint than full's now (base.sha1).
            if trained_of[m].endswith("_ft"):
                base = f"{out}/split{s}/{trained_of[m]}/model/base.sha1"
                base_now = now.get(f"{out}/split{s}/full", bundled_fp if s == 0 else None)
                c["base_replaced"] = c.get("base_replaced", False) or not os.path.exists(base) or \
                    open(base).read().strip() != base_now
    c["checkpoint"] = sorted(ckpts)
    cost[m] = c

# Runs are not committed: on a new machine $out starts empty. What this invocation did not find in
# $out is carried over from the previous results.json, when that was made under the same protocol,
# and marked as such; each entry keeps the commit it was evaluated on.
carried, prev_failures = [], {}
prev = load(f"{results}/results.json") or {}
pp = prev.get("protocol", {})
# A row keeps its own trials per task (a results.json from before rows recorded theirs: its protocol's).
if all(pp.get(k) == v for k, v in (("splits", splits), ("demos_per_task", demos), ("training_steps", steps),
                                    ("evaluation_seed", 3000))):
    for m in all_models:
        if not table[m]["seen"]["trials"] and prev.get("tabletop10", {}).get(m, {}).get("seen", {}).get("trials"):
            table[m], cost[m] = dict(prev["tabletop10"][m]), dict(prev["wall_s_by_model"][m])
            table[m].setdefault("trials_per_task", [pp["trials_per_task"]])
            # The bundled default's rows (and its round 0's) belong to the bundled checkpoint then.
            if trained_of[m] in ("full", "full_no_dagger") and pp.get("split0_full_bundled", True):
                cost[m]["checkpoint_replaced"] = cost[m].get("checkpoint_replaced") or \
                    pp.get("bundled_checkpoint") != bundled_fp
            if trained_of[m].endswith("_ft"):  # fine-tunings of the bundled checkpoint then
                cost[m]["base_replaced"] = cost[m].get("base_replaced") or pp.get("bundled_checkpoint") != bundled_fp
            if m in prev.get("failures", {}):
                prev_failures[m] = prev["failures"][m]
            carried.append(f"tabletop10 {m}")
    for m, v in prev.get("convergence_step", {}).items():
        if m not in conv:
            conv[m] = v
            carried.append(f"convergence {m}")
if pp.get("libero_trials_per_task") == libero_trials and pp.get("demos_per_task") == demos:
    for m, v in prev.get("libero_object", {}).items():
        if m not in libero:
            libero[m] = v
            carried.append(f"libero_object {m}")
if rate is None and prev.get("policy_rate"):
    rate = prev["policy_rate"]
    carried.append("policy rate")

full_ckpt = f"{out}/split0/full/checkpoint.txt"
bundled_full = os.path.exists(full_ckpt) and open(full_ckpt).read().strip() == "test_data/models/default"
if "tabletop10 full" in carried:  # at the default steps and demos split0's full model is the bundled one
    bundled_full = pp.get("split0_full_bundled", steps == "config")
# The bundled default's mirroring (train_default.sh --mirror-rate; its last fine-tuning's train.json).
bundled_mirror = (load("test_data/models/default/train.json") or {}).get("mirror_rate", 0.0) if bundled_full else 0.0
# Which row, if any, evaluates its round 0 (evaluate.sh links runs/train_default/model there).
round0_row = next((m for m in ("full_no_dagger", "full_mirror") if os.path.islink(f"{out}/split0/{m}/model")
                   and os.path.realpath(f"{out}/split0/{m}/model") == os.path.realpath("runs/train_default/model")), None)
# full_dagger_ft's round (split 0's), as dagger_demos() recorded it.
dagger = load(f"{out}/split0/full_dagger_ft/model/dagger.json") or prev.get("dagger_round")
dagger_note = ""
if dagger:
    before = dagger["round"] - 1  # the rounds before it, whose demos it may or may not include
    dagger_note = (f" (round {dagger['round']}: {dagger['kept']} kept of {dagger['attempts']} attempts, the policy "
                   f"had already succeeded in {dagger['lead_successes']}"
                   + ("" if before == 0 else f"; with rounds 1-{before}'s DAgger demos"
                      if dagger["earlier_rounds_included"] == before else
                      f"; without rounds 1-{before}'s DAgger demos, which were not in runs/train_default") + ")")
paper = {"diffusion_policy": [84.2, 46.0, 21.8], "openvla_oft": [88.6, 54.4, 30.2], "3d_cavla": [90.0, 60.0, 38.0]}
protocol = {"suite": "tabletop10", "splits": splits, "trials_per_task": trials, "demos_per_task": demos,
            "training_steps": steps, "evaluation_seed": 3000, "demo_seed": 1001, "libero_trials_per_task": libero_trials,
            "l1_threshold": threshold, "position_threshold_cm": pos_threshold, "wall_s": int(wall),
            "split0_full_bundled": bundled_full, "bundled_checkpoint": bundled_fp}
result = {"protocol": protocol, "tabletop10": table, "paper": paper, "libero_object": libero,
          "convergence_step": conv, "policy_rate": rate, "dagger_round": dagger, "wall_s_by_model": cost, "carried_over": carried}

# The libero_object and convergence tables name a model, not an execution.
model_names = {"full": "3D-CAVLA (ours, full)", "baseline": "baseline (OFT-like: RGB + instruction + proprio)",
               "no_roi": "without TA-ROI"}
names = {"full_ensembled": "3D-CAVLA (ours, full), as deployed: chunks ensembled (replanning every step, each chunk "
                           "blended with the earlier ones)",
         "full": "3D-CAVLA, each chunk replacing the last",
         "full_open_loop": "3D-CAVLA, each chunk run to its end (open loop, the paper's execution)",
         "full_no_dagger_ensembled": "3D-CAVLA without DAgger (trained like the rows below), chunks ensembled",
         "full_no_dagger": "3D-CAVLA without DAgger, each chunk replacing the last",
         "full_mirror_ensembled": "3D-CAVLA without DAgger, half its training samples mirrored left to right "
                                  "(--mirror-rate 0.5), chunks ensembled",
         "full_ft_ensembled": "3D-CAVLA (full, DAgger included) fine-tuned 2000 steps more on the demos, chunks "
                              "ensembled",
         "full_mirror_ft_ensembled": "3D-CAVLA (full, DAgger included) fine-tuned 2000 steps on the demos with half "
                                     "its samples mirrored, chunks ensembled",
         "full_hold_ft_ensembled": "3D-CAVLA (full, DAgger included) fine-tuned 2000 steps on the demos with each "
                                   "object read from its last clear view while the hand hides it "
                                   "(--hold-hidden-entities), chunks ensembled",
         "full_clutter_ft_ensembled": "3D-CAVLA (full, DAgger included) fine-tuned 2000 steps on the demos and on "
                                      "demos with another object already on the area (tabletop10_cluttered), "
                                      "chunks ensembled",
         "full_dagger_ft_ensembled": "3D-CAVLA (full, DAgger included) after one DAgger round more: expert demos "
                                     "from the states it reaches, then fine-tuned 2000 steps on the demos and those"
                                     + dagger_note + ", chunks ensembled",
         "baseline_ensembled": "baseline (OFT-like: RGB + instruction + proprio), chunks ensembled",
         "baseline": "baseline, each chunk replacing the last",
         "no_cot": "without CoT", "no_depth": "without depth", "no_roi": "without TA-ROI"}
for m in ("no_cot", "no_depth", "no_roi"):  # without DAgger, as the rows above them
    names[m + "_ensembled"] = names[m] + ", chunks ensembled"
    names[m] += ", each chunk replacing the last"
replaced = [m for m in all_models if table[m]["seen"]["trials"] and cost[m].get("checkpoint_replaced")]
for m in replaced:
    names[m] += " [an earlier checkpoint]"
rebased = [m for m in all_models if table[m]["seen"]["trials"] and cost[m].get("base_replaced")]
for m in rebased:
    names[m] += " [fine-tuned from an earlier checkpoint]"
other_trials = [m for m in all_models if table[m].get("trials_per_task", [trials]) != [trials]]
for m in other_trials:
    names[m] += f" [{', '.join(map(str, table[m]['trials_per_task']))} trials per task]"
def cell(v):
    if not v or not v["trials"]:
        return "not run"
    lo, hi = v["ci95"]
    return f'{100 * v["rate"]:.1f} ({100 * lo:.0f}-{100 * hi:.0f}) [{v["successes"]}/{v["trials"]}]'
md = ["# Results on the bench", "",
      "Written by `scripts/evaluate.sh`; do not edit. Success rates in %, with Wilson 95% intervals and",
      "successes/trials. The paper's rows are its real-robot numbers, for comparison only.", "",
      f"Protocol of this run: tabletop10, **{splits} of 5 splits**, {trials} closed-loop trials per task "
      f"(replanning every step, each chunk replacing the last, unless the row says otherwise: a row marked "
      f"[N trials per task] was evaluated with N), "
      f"{demos} demos per seen task, training steps: {steps}, evaluation seed 3000 (demos 1001). "
      f"This invocation took {int(wall) // 60} min (a resumed run reuses the trainings and evaluations it finds)."
      + (" Split 0's full model is the bundled default: trained like the others"
         + (f" but with a share {bundled_mirror:g} of its samples mirrored left to right" if bundled_mirror else "")
         + ", then fine-tuned after DAgger "
         "rounds (expert demos from its own states, `scripts/train_default.sh`, test_data/models/default/README.md); "
         "the other models have no DAgger, so the comparison with them is not like for like"
         + ("; the mirrored row without DAgger is its round 0, and the rows without DAgger and without mirroring "
            "are trained like the rest: compare those." if bundled_mirror and round0_row == "full_mirror"
            else "; its round 0 has no row of its own, and the rows without DAgger and without mirroring are trained "
            "like the rest: compare those." if bundled_mirror else "; the rows without DAgger are its round 0, trained like them: compare those."
            if table["full_no_dagger"]["seen"]["trials"] else ".")
         + (" The ensembled baseline row runs the baseline's checkpoint in the deployed 3D-CAVLA row's "
            "execution: against that row the two differ in the 3D-CAVLA additions and in DAgger"
            + (" and mirroring" if bundled_mirror else "")
            + (", against the ensembled row without DAgger in the 3D-CAVLA additions alone."
               if table["full_no_dagger_ensembled"]["seen"]["trials"] else ".")
            if table["baseline_ensembled"]["seen"]["trials"] else "")
         if bundled_full else "")
      + (f" Carried over from the previous results.json, made with these splits, demos, training steps and "
         f"seed by runs that are not in {out} "
         f"(another machine): {', '.join(carried)}." if carried else "")
      + (" Rows marked [an earlier checkpoint] were evaluated on a checkpoint that has since been replaced at its "
         f"path (the bundled default is now {bundled_fp}); they are not this checkpoint's figures." if replaced else "")
      + (" Rows marked [fine-tuned from an earlier checkpoint] fine-tuned another full model than today's "
         f"(the bundled default is now {bundled_fp}); `--models` with them fine-tunes them again." if rebased else ""), "",
      "| model | seen | similar | unseen |", "|---|---|---|---|"]
for m in all_models:
    md.append(f"| {names[m]} | " + " | ".join(cell(table.get(m, {}).get(c)) for c in ("seen", "similar", "unseen")) + " |")
for k, label in (("diffusion_policy", "Diffusion Policy (paper)"), ("openvla_oft", "OpenVLA-OFT (paper)"),
                 ("3d_cavla", "3D-CAVLA (paper)")):
    md.append(f"| {label} | " + " | ".join(f"{x:.1f}" for x in paper[k]) + " |")
md += ["", "Compute of the runs in this table, as each recorded it (min; a resumed invocation reuses them, "
       "and the trainings may have shared the cores with other work), and the commit each evaluation ran on "
       "(\"+changes-H\": with uncommitted changes whose diff hashes to H; \"not recorded\": run before evaluate.sh kept it), "
       "and the fingerprint of the checkpoint it evaluated (a hash of its model files):", "",
       "| model | training | evaluation | evaluated on | checkpoint |", "|---|---|---|---|---|"]
for m in (m for m in all_models if table.get(m, {}).get("seen", {}).get("trials")):
    own = cost[m]["train_s"] > 0
    # A row that runs another's checkpoint: that row's training, unless that row is carried over
    # (another machine's training): then this one's, from $out.
    trained_here = sum((load(f"{out}/split{s}/{trained_of[m]}/model/train.json") or {}).get("wall_s", 0.0)
                       for s in range(splits))
    train = (f'{cost[m]["train_s"] / 60:.0f}' if own else
             "bundled (train_default.sh)" if trained_of[m] == "full" and (m == "full" or bundled_full) else
             "not recorded" if trained_of[m] not in all_models else
             "the closed-loop row's" if trained_of[m] != m and f"tabletop10 {trained_of[m]}" not in carried else
             f"{trained_here / 60:.0f} (its own; the closed-loop row was another machine's)" if trained_of[m] != m
             else "-")
    md.append(f"| {names[m]} | {train} | {cost[m]['eval_s'] / 60:.0f} | {', '.join(cost[m]['code']) or '-'} | "
              f"{', '.join(cost[m].get('checkpoint', [])) or 'not recorded'} |")
# How the failed trials of each model fail, from the failure messages (GoalProgress): the fate of
# the first goal object whose atom does not hold. Messages from before they said whether an object
# stands read "lifted 3 cm" for one knocked over, so those are not classified.
fates = ["knocked over", "never touched", "touched, not lifted", "lifted, not placed", "placed on another area",
         "placed, still moving"]
def first_failing(failure, pattern):
    """The groups after the name of `pattern`'s match (its first group the object's name) for the
    first goal object whose atom does not hold, or None."""
    failing = re.findall(r"\((?:On|In) (\S+) \S+\) does not hold", failure)
    for groups in re.findall(pattern, failure):
        if not failing or groups[0] == failing[0]:
            return groups[1:]
    return None
def fate(failure):
    if "the goals hold but the objects are not at rest" in failure:
        return "placed, still moving"
    if not re.search(r"from its start, (standing|tilted|knocked over)", failure):
        return "not classified"
    m = first_failing(failure, r"(\S+) (touched|never touched) by the fingers, lifted ([0-9.]+) cm at most, ends "
                               r"[0-9.]+ cm from its start, (standing|tilted [0-9]+ deg|knocked over)"
                               r"(?: \(tilted [0-9]+ deg\))?(?:, on (\w+))?")
    if m is None:
        return "other"
    touched, lift, pose, on = m
    if pose == "knocked over":
        return "knocked over"
    if touched == "never touched":
        return "never touched"
    if float(lift) < 2.0:
        return "touched, not lifted"
    # Set down on an area that is not its goal's (the messages say where from 2026-12-21 on).
    goal = re.search(r"\((?:On|In) \S+ (\S+)\) does not hold", failure)
    return "placed on another area" if on and goal and on != goal.group(1) else "lifted, not placed"
def first_touch(failure):
    """The first failing goal object's first touch: (TCP off its axis, cm; below its top, cm), or None
    (never touched, or a message from before it said)."""
    m = first_failing(failure, r"(\S+) touched by the fingers, [^;]*?first touched with the TCP (-?[0-9.]+) cm along "
                               r"the fingers' axis and (-?[0-9.]+) across from its axis, (-?[0-9.]+) cm below its top")
    return None if m is None else (math.hypot(float(m[0]), float(m[1])), float(m[2]))
failure_rows = {}
for m in all_models:
    counts, held, touches = {f: 0 for f in fates + ["other", "not classified"]}, 0, []
    for s in range(splits):
        r = load(f"{out}/split{s}/{m}/eval/results.json")
        for t in (r or {}).get("tasks", []):
            for f in t.get("failures", []):
                counts[fate(f)] += 1
                h = re.search(r"the arm held at ([0-9]+) of them", f)
                n = re.search(r"no success within ([0-9]+) steps", f)
                held += bool(h and n and 2 * int(h.group(1)) >= int(n.group(1)))
                touch = first_touch(f)
                if touch:
                    touches.append(touch)
    if sum(counts.values()):
        failure_rows[m] = {"counts": {k: v for k, v in counts.items() if v}, "held_half": held}
        if touches:
            off = sorted(t[0] for t in touches)
            failure_rows[m]["first_touch"] = {
                "trials": len(touches), "on_top": sum(t[1] <= 1.0 for t in touches),
                "off_axis_cm_median": off[len(off) // 2]}
for m, v in prev_failures.items():
    failure_rows.setdefault(m, v)
failure_rows = {m: failure_rows[m] for m in all_models if m in failure_rows}  # the main table's order
result["failures"] = failure_rows
json.dump(result, open(f"{results}/results.json", "w"), indent=2)
md += ["", "## How the trials fail", "",
       "Each failed trial of tabletop10 by what became of the first goal object not in its place (from the "
       "failure messages in each evaluation's results.json): knocked over (tilted 45 degrees or more), never "
       "touched by the fingers, touched but its lowest point never 2 cm off the table, lifted but not placed, "
       "set down on another area than its goal's (which the failure messages say since 21 December 2026: "
       "earlier evaluations count those among lifted but not placed), or placed but still moving when the steps "
       "ran out. \"Not classified\": evaluated before the messages said "
       "whether an object stands. \"Held half\": trials whose arm was held at half of their steps or more. "
       "\"First touch\": of the failed trials that touched that object (where the messages say how), in how "
       "many the fingers first touched it within 1 cm of its top, landing on it rather than closing around it, "
       "and the median distance of the TCP from the object's axis then (the open fingers clear a 6.6 cm can by "
       "0.7 cm on each side).", "",
       "| model | failed | " + " | ".join(fates) + " | other | not classified | held half | first touch: on its top | "
       "TCP off its axis (cm) |",
       "|---" * (len(fates) + 7) + "|"]
for m, v in failure_rows.items():
    c, t = v["counts"], v.get("first_touch")
    md.append(f"| {names[m]} | {sum(c.values())} | " + " | ".join(str(c.get(f, 0)) for f in fates)
              + f" | {c.get('other', 0)} | {c.get('not classified', 0)} | {v['held_half']} | "
              + (f"{t['on_top']} of {t['trials']} | {t['off_axis_cm_median']:.1f} |" if t else "- | - |"))
md += ["", "## LIBERO-Object (bench)", ""]
if libero:
    def minutes(x):
        return "-" if x is None else str(round(x / 60))
    md += [f"The bench's libero_object suite: its 10 tasks, all seen (LIBERO-Object has no held-out tasks), "
           f"{demos} demos per task with the same settings, trained with the config and no DAgger; "
           f"{libero_trials} closed-loop trials per task, seed 3000.", "",
           "| model | success | training (min) | evaluation (min) | evaluated on |", "|---|---|---|---|---|"]
    for m in ("full", "baseline"):
        v = libero.get(m)
        md.append(f"| {model_names[m]} | not run yet | | | |" if v is None else
                  f"| {model_names[m]} | {cell(v)} | {minutes(v['train_s'])} | {minutes(v['eval_s'])} | {v['code']} |")
else:
    md.append("Not run (--libero-trials 0 or no model).")
md += ["", "## Convergence", "",
       f"The first validation step (every 250) at which validation L1 <= {threshold} and at which the validation "
       f"position error <= {pos_threshold} cm, split0:", "",
       "| model | val L1 | val position |", "|---|---|---|"]
def reached(v):
    return "not run" if v == "not run" else ("not reached" if v is None else str(v))
for m in ("full", "no_roi"):
    c = conv.get(m, {"val_l1": "not run", "val_position_cm": "not run"})
    md.append(f"| {model_names[m]} | {reached(c['val_l1'])} | {reached(c['val_position_cm'])} |")
for key in ("val_l1", "val_position_cm"):
    a, b = conv.get("full", {}).get(key), conv.get("no_roi", {}).get(key)
    if a and b:
        md.append(f"\nSteps without / with TA-ROI ({key}): {b / a:.2f} (the paper reports about 3).")
md += ["", "## Policy rate of the whole loop", ""]
def rate_line(r):
    cold = (f"; {r['cold_starts']} trajectories smoothed from a cold start, {r['kept_running']} steps kept the running "
            f"one (smoothing out of time, or a reach under way)" if r.get("cold_starts") is not None else "")
    return (f"step p50 {r['loop_step_ms_p50']:.1f} ms ({r['rate_hz_p50']:.1f} Hz), p99 {r['loop_step_ms_p99']:.1f} ms "
            f"({r['rate_hz_p99']:.1f} Hz)" + (f" over {r['steps']} steps" if r.get("steps") else "") + cold)
if rate:
    robots = {"sim": "the bench's simulated arm following what it is sent, stepped one period between the policy's "
                     "steps (outside the timed step, as a robot's own computer would)",
              "recorded": "a recorded episode's frames and joint states replayed, never where the plan says the arm "
                          "is, so that each trajectory is smoothed from the measured state, cold, as the first "
                          "after a hold is: the worst case"}
    md.append(f"`cavla bench pipeline` (frames in over DDS to trajectory published, the target's p99 <= 50 ms), the "
              f"full model" + (f", measured on {rate['code']}" if rate.get("code", "not recorded") != "not recorded"
                               else "") + ":")
    md.append("")
    for r in (rate, rate.get("recorded")):
        if r:
            md.append(f"- {robots.get(r['robot'], r['robot'])}: {rate_line(r)}.")
    if rate.get("stages_p99_ms"):
        md.append("")
        md.append("Stage p99 (ms) with " + rate["robot"] + ": " + ", ".join(
            f"{k} {v:.1f}" for k, v in rate["stages_p99_ms"].items()) + ".")
    md.append("")
    md.append("The paper rolls out at 4.3 Hz on an A100.")
open(f"{results}/results.md", "w").write("\n".join(md) + "\n")
# The README's headline table: the same rows, between its markers.
head = md[md.index("| model | seen | similar | unseen |"):]
head = head[: head.index("") if "" in head else len(head)]
start, end = "<!-- results:start (scripts/evaluate.sh) -->", "<!-- results:end -->"
readme = open("README.md").read()
if os.path.realpath(results) == os.path.realpath("docs") and start in readme and end in readme:
    protocol_line = next(line for line in md if line.startswith("Protocol"))
    block = "\n".join([start, "", protocol_line, ""] + head + ["", end])
    readme = readme[: readme.index(start)] + block + readme[readme.index(end) + len(end):]
    open("README.md", "w").write(readme)
print("\n".join(md))
PY
log "done in $(( $(date +%s) - start )) s"

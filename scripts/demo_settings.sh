# The expert demos' settings, sourced by train_default.sh and evaluate.sh so that both record
# the same demos (evaluate.sh reuses train_default.sh's for split0's full model).
# - seed 1001: apart from the training seed (the config's) and the evaluation seeds (3000, 2000);
# - 50 successful demos per seen task: the paper's protocol;
# - start poses (docs/ARCHITECTURE.md, "Start poses"): every joint of the rest posture moved by
#   up to 0.3 rad, and 30% of the demos from just above and beside the object instead.
demo_episodes=50
demo_args=(--seed 1001 --start-jitter 0.3 --near-object 0.3)
# generate.json's record of those settings, checked before demos are reused.
demo_json_check='j["seed"] == 1001 and j.get("start_jitter_rad") == 0.3 and j.get("near_object_fraction") == 0.3'
demo_tag=jitter0.3_near0.3

# DAgger rounds (train_default.sh's, and evaluate.sh's full_dagger_ft: one round more from the
# bundled default): 20 expert demos per seen task, each from a state the lead policy reaches when
# the expert takes over after a seeded 10-400 steps from near the rest posture, then a fine-tuning
# of that policy for 2000 steps on every demo so far.
dagger_episodes=20
dagger_steps=2000
# dagger_round_args ROUND LEAD_CHECKPOINT: sets dagger_args, round ROUND's `sim generate` options.
dagger_round_args() {
  dagger_args=(--seed $((1001 + $1)) --start-jitter 0.1 --lead-policy "$2" --handover 10,400)
}

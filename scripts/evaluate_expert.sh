#!/usr/bin/env bash
# The scripted expert's success on every task of the bench's suites: 20 seeded episodes per
# task of tabletop10 (single and compound) and of libero_object, seed 0. Writes
# docs/expert/<suite>.md and .json from `cavla sim eval`; never edit those by hand.
# About 17 minutes on 2 cores (one episode at a time).
#   ./scripts/evaluate_expert.sh [TRIALS]
set -euo pipefail
cd "$(dirname "$0")/.."
trials=${1:-20}
./scripts/build.sh >/dev/null
cavla=install/cavla_pipeline/bin/cavla
mkdir -p docs/expert
for suite in tabletop10 libero_object; do
  out=runs/expert/$suite
  "$cavla" sim eval --policy expert --suite "configs/suites/$suite.yaml" --split all \
    --trials "$trials" --seed 0 --out "$out" >/dev/null
  cp "$out/results.md" "docs/expert/$suite.md"
  cp "$out/results.json" "docs/expert/$suite.json"
  echo "docs/expert/$suite.md"
done

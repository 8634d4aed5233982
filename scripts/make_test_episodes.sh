#!/usr/bin/env bash
# Regenerates the bench episodes bundled in test_data/episodes/bench/ (about 17 MB, 2 minutes):
# one scripted-expert demo of a tabletop10 task and one of a LIBERO-Object task, 128x128 RGB,
# depth (0.1 mm) and segmentation of both cameras. Tests, `cavla replay` and the demo read them.
# Same seed, same bytes of the arrays (HDF5 headers carry no timestamps of ours).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh >/dev/null
cavla=install/cavla_pipeline/bin/cavla
out=test_data/episodes/bench
mkdir -p "$out"
"$cavla" sim generate --suite configs/suites/tabletop10.yaml --tasks pick_soda_can_green \
  --episodes-per-task 1 --seed 0 --out "$out" >/dev/null
mv "$out/generate.json" "$out/generate_tabletop10.json"
"$cavla" sim generate --suite configs/suites/libero_object.yaml --tasks ketchup \
  --episodes-per-task 1 --seed 0 --out "$out" >/dev/null
mv "$out/generate.json" "$out/generate_libero_object.json"
du -sh "$out"

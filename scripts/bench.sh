#!/usr/bin/env bash
# Measures the issues' targets with `cavla bench` (never in the test run: timings belong here).
#   ./scripts/bench.sh [OUT_DIR]     default runs/bench; builds first
# Writes OUT_DIR/<verb>.json in the design brief's bench shape and prints a summary.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/bench}
mkdir -p "$out"
./scripts/build.sh > /dev/null
cavla=install/cavla_pipeline/bin/cavla
for verb in waypoints reach sim depth bridge roi; do
  echo "bench $verb -> $out/$verb.json"
  "$cavla" bench "$verb" --out "$out/$verb.json" > /dev/null
done
/usr/bin/python3 - "$out" <<'PY'
import json, os, sys
for name in sorted(os.listdir(sys.argv[1])):
    if not name.endswith(".json"):
        continue
    data = json.load(open(os.path.join(sys.argv[1], name)))
    print(f'== {data["bench"]} ({data["machine"]["cores"]} cores, {data["machine"]["build_type"]})')
    for metric, v in data["metrics"].items():
        fields = {k: (round(x, 4) if isinstance(x, float) else x) for k, x in v.items() if k != "failures"}
        print(f"  {metric}: {fields}")
PY

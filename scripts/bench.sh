#!/usr/bin/env bash
# Measures the issues' targets with `cavla bench` (never in the test run: timings belong here).
#   ./scripts/bench.sh [OUT_DIR]     default runs/bench; builds first
# Writes OUT_DIR/<verb>.json in the design brief's bench shape, prints a summary and writes
# docs/bench.md (every figure from those files). About 15 minutes on 2 cores.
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
# The policy: the bundled default checkpoint, then its TorchScript export (cavla export).
model=test_data/models/default
if "$cavla" bench policy --help > /dev/null 2>&1; then
  if [ -f "$model/model.json" ]; then
    echo "bench policy ($model) -> $out/policy.json"
    "$cavla" bench policy --checkpoint "$model" --out "$out/policy.json" > /dev/null
    "$cavla" export --checkpoint "$model" --out "$out/policy.pt" > /dev/null
    echo "bench policy ($out/policy.pt, TorchScript) -> $out/policy_torchscript.json"
    "$cavla" bench policy --checkpoint "$out/policy.pt" --out "$out/policy_torchscript.json" > /dev/null
    # The simulated arm following the trajectories (as deployed), then the recorded episode's
    # states, which no plan matches: every step smooths cold, the worst case.
    echo "bench pipeline ($model, --robot sim) -> $out/pipeline.json"
    "$cavla" bench pipeline --checkpoint "$model" --robot sim --out "$out/pipeline.json" > /dev/null
    echo "bench pipeline ($model, --robot recorded) -> $out/pipeline_recorded.json"
    "$cavla" bench pipeline --checkpoint "$model" --robot recorded --out "$out/pipeline_recorded.json" > /dev/null
  else
    echo "bench policy (no $model: an untrained model of the default shape) -> $out/policy.json"
    "$cavla" bench policy --out "$out/policy.json" > /dev/null
  fi
else
  echo "bench policy: this build has no cavla_core (libtorch); skipped"
fi
/usr/bin/python3 - "$out" docs/bench.md <<'PY'
import datetime, json, os, sys
out_dir, md_path = sys.argv[1], sys.argv[2]
lines = ["# Benchmarks", "",
         "Written by `scripts/bench.sh` from the `cavla bench <verb>` JSON files; never edit by hand.",
         f"Run of {datetime.date.today().isoformat()}.", ""]
for name in sorted(os.listdir(out_dir)):
    if not name.endswith(".json"):
        continue
    data = json.load(open(os.path.join(out_dir, name)))
    m = data["machine"]
    print(f'== {data["bench"]} ({name}; {m["cores"]} cores, {m["build_type"]})')
    lines += [f'## {data["bench"]} (`{name}`)', "", f'{m["cores"]} cores, {m.get("cpu", "")}, {m["build_type"]}.', "",
              "| metric | p50 | p99 | value | n | more |", "| --- | --- | --- | --- | --- | --- |"]
    for metric, v in data["metrics"].items():
        fields = {k: (round(x, 4) if isinstance(x, float) else x) for k, x in v.items() if k != "failures"}
        print(f"  {metric}: {fields}")
        def cell(k):
            x = fields.get(k)
            return "" if x is None else str(x)
        more = ", ".join(f"{k} {x}" for k, x in fields.items() if k not in ("p50", "p99", "value", "n", "min", "mean"))
        lines.append(f"| `{metric}` | {cell('p50')} | {cell('p99')} | {cell('value')} | {cell('n')} | {more} |")
    lines.append("")
with open(md_path, "w") as f:
    f.write("\n".join(lines))
print(f"wrote {md_path}")
PY

#!/usr/bin/python3
"""Gathers demo.sh's outputs into DIR/report.md: the success table of the episodes deployed over
DDS, the per-stage latency of the loop from `cavla run`'s JSON-lines logs, and links to the
pictures and the video. Reads only files that demo.sh wrote; every figure is computed here.

    /usr/bin/python3 scripts/demo_report.py runs/demo
"""
import glob
import json
import os
import sys


def percentile(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q / 100.0 * (len(v) - 1))))]


def main(out):
    lines = ["# cavla demo report", "",
             "Written by `scripts/demo.sh` (via `scripts/demo_report.py`) from the files beside this one.", ""]

    ev = json.load(open(os.path.join(out, "policy_eval", "results.json")))
    lines += ["## The default policy deployed over DDS", "",
              f"`{ev['policy']}` on {ev['suite']}, evaluation seed {ev['seed']}: each episode is the bench "
              "serving DDS in real time and `cavla run` as the policy side in another process.", "",
              "| split | trials | successes | rate % | Wilson 95% % |", "|---|---|---|---|---|"]
    for split, v in ev["splits"].items():
        lo, hi = v["ci95"]
        lines.append(f"| {split} | {v['trials']} | {v['successes']} | {100 * v['rate']:.1f} | {100 * lo:.0f}-{100 * hi:.0f} |")
    lines += ["", "| task | split | success | steps | why not |", "|---|---|---|---|---|"]
    for t in ev["tasks"]:
        why = "; ".join(f.split(": ", 1)[-1] for f in t.get("failures", []))
        lines.append(f"| {t['task']} | {t['split']} | {t['successes']}/{t['trials']} | {t['mean_steps']:.0f} | {why} |")

    # Per-stage latency and holds, from every episode's log.
    stages, holds, kept, statuses, reaches, steps, followed, detections = {}, {}, {}, {}, {}, 0, 0, []
    for log in sorted(glob.glob(os.path.join(out, "policy_eval", "dds", "*.jsonl"))):
        for raw in open(log):
            try:
                line = json.loads(raw)
            except json.JSONDecodeError:
                continue  # a line cut by the end of the run
            steps += 1
            statuses[line.get("status", "?")] = statuses.get(line.get("status", "?"), 0) + 1
            if "reason" in line:  # a hold's, or why a step kept the running trajectory (not a hold)
                key = line["reason"].split(":")[0]
                into = kept if line.get("status") == "kept_running" else holds
                into[key] = into.get(key, 0) + 1
            followed += bool(line.get("followed_targets"))
            if "detect_ms" in line:  # once per episode, in a period of its own before the first step
                detections.append(line["detect_ms"])
            if "reach" in line:
                reaches[line["reach"]] = reaches.get(line["reach"], 0) + 1
            for name, ms in line.get("ms", {}).items():
                stages.setdefault(name, []).append(ms)
    order = ["frames_in", "roi", "depth", "network", "reach", "smooth", "validate", "publish", "loop_step"]
    lines += ["", "## Latency per stage", "",
              f"From `cavla run`'s logs of those episodes ({steps} policy steps; statuses: "
              + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) + "). "
              "The target for `loop_step` (frames in to trajectory published) is p99 <= 50 ms.", "",
              "| stage | p50 ms | p99 ms | n |", "|---|---|---|---|"]
    for name in order + sorted(set(stages) - set(order)):
        if name in stages:
            v = stages[name]
            lines.append(f"| {name} | {percentile(v, 50):.2f} | {percentile(v, 99):.2f} | {len(v)} |")
    if detections:
        lines += ["", f"The entities' detection on each episode's first frames, once per task before the first "
                  f"step (not a step, so not in the table): {', '.join(f'{ms:.1f}' for ms in detections)} ms."]
    if holds:
        lines += ["", "Holds by reason: " + ", ".join(f"{k} {v}" for k, v in sorted(holds.items())) + "."]
    if kept:
        lines += ["", "Steps that kept the running trajectory (sent again with its stamp), by reason: "
                  + ", ".join(f"{k} {v}" for k, v in sorted(kept.items())) + "."]
    lines += ["", f"Steps whose smoothing ran out of time with nothing left running, which followed the chunk's "
              f"joint targets without the solver instead of holding: {followed}."]
    lines += ["", "Blocked ways (a joint-space straight line to the chunk within 1 cm of an obstacle in the "
              "static camera's cloud, or within the clearance the chunk's end keeps when that is less) and "
              "OMPL's answers: "
              + (", ".join(f"{k} {v}" for k, v in sorted(reaches.items())) if reaches else "none") + "."]

    rp = json.load(open(os.path.join(out, "policy_replay", "metrics.json")))
    lines += ["", "## Open loop against ground truth", "",
              f"On a recorded demo the policy's first predicted waypoint is {100 * rp['prediction_position_mean_m']:.2f} cm "
              f"from the recorded one on average ({100 * rp['prediction_position_max_m']:.2f} cm at worst), with "
              f"{100 * rp['prediction_gripper_accuracy']:.0f}% gripper agreement. The plot shows the predictions "
              "(waypoints), the smoothed trajectory and the ground truth:", "",
              "![policy against ground truth](policy_replay/positions.png)", ""]
    lines += ["## What the policy sees", "",
              "The task-aware ROI tracked through the bundled episode (entities outlined, the patch grid's weights):",
              "", "![ROI](roi/strip.png)", "",
              "The depth branch's metric point cloud of one frame, in the robot's base frame:", "",
              "![depth cloud](depth/cloud.png)", ""]
    videos = ev.get("videos", [])
    if videos:
        lines += ["## Rollout video", ""]
        for v in videos:
            lines.append(f"- [{os.path.basename(v)}]({os.path.relpath(v, out)})")
        lines.append("")
    lines += ["## The smoother on the expert's waypoints", "",
              "![replay](replay/positions.png)", ""]
    path = os.path.join(out, "report.md")
    open(path, "w").write("\n".join(lines) + "\n")
    print("\n".join(lines[:40]))
    print(f"... written to {path}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

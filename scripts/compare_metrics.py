#!/usr/bin/python3
"""Whether two training runs agree: compares two `cavla train` metrics.csv files row by row.

    scripts/compare_metrics.py NEW.csv OLD.csv

Every column but the wall time (elapsed_s) is compared as written (6 significant digits), at
the steps both files have. Prints one line and exits 0 when they agree, 1 when they differ
(the first step and column that differ, with both values), 2 on bad input. train_default.sh
uses it to say whether a run reproduced the checkpoint it replaces.
"""
import csv
import sys


def fail(message):
    print(f"compare_metrics.py: {message}", file=sys.stderr)
    sys.exit(2)


def rows(path):
    try:
        with open(path, newline="") as f:
            table = list(csv.DictReader(f))
    except OSError as e:
        fail(f"cannot read {path}: {e.strerror}")
    if not table or "step" not in table[0]:
        fail(f"{path} is not a metrics.csv (no 'step' column)")
    return {r["step"]: r for r in table}


def compare(new_path, old_path):
    """(agree, message) for two metrics files."""
    new, old = rows(new_path), rows(old_path)
    steps = [s for s in new if s in old]
    if not steps:
        return False, f"no step in common ({len(new)} rows against {len(old)})"
    columns = [c for c in new[steps[0]] if c != "elapsed_s" and c in old[steps[0]]]
    for s in sorted(steps, key=int):
        for c in columns:
            if new[s][c] != old[s][c]:
                return False, f"differs from step {s} on: {c} {new[s][c]} against {old[s][c]}"
    extra = "" if len(new) == len(old) else f" (of {len(new)} and {len(old)} rows)"
    return True, f"identical at all {len(steps)} validation steps{extra}, wall time aside"


def main(argv):
    if len(argv) != 2:
        print("usage: " + __doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    agree, message = compare(*argv)
    print(message)
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/env python3
"""Writes the tabletop10 suite: the paper's real-robot protocol on the bench.

10 single tasks "pick up the <object> and place it in the <colour> area" (5 objects x 2 areas),
20 compound "similar" tasks "place both the <a> and the <b> in the <colour> area", the BDDL file
of each in test_data/tasks/tabletop10/, and configs/suites/tabletop10.yaml with 5 seeded splits
of 7 seen and 3 unseen single tasks. A split's similar tasks are the compounds made only of its
seen single motions. Also configs/suites/tabletop10_cluttered.yaml, for training only: each single
task with one other object already standing in the middle of its area ("pick_<o>_<area>_beside_<p>",
the same instruction; BDDL in test_data/tasks/tabletop10_cluttered/), which the expert sets the
object down beside. Deterministic: run it again and nothing changes.

    /usr/bin/python3 configs/suites/make_tabletop10.py
"""
import itertools
import pathlib
import random

ROOT = pathlib.Path(__file__).resolve().parents[2]
TASKS = ROOT / "test_data" / "tasks" / "tabletop10"
CLUTTERED_TASKS = ROOT / "test_data" / "tasks" / "tabletop10_cluttered"
SUITE = ROOT / "configs" / "suites" / "tabletop10.yaml"
CLUTTERED = ROOT / "configs" / "suites" / "tabletop10_cluttered.yaml"
SEED = 2025

OBJECTS = ["sugar_box", "soup_container", "mustard_bottle", "can_of_peas", "soda_can"]
AREAS = ["orange", "green"]
# Five object slots and the two areas, in the table frame (m); each slot is a 4 cm square.
# Every object may take any slot: the seeded sampler deals them out, so layouts differ per seed.
SLOTS = [(0.15, -0.14), (0.15, 0.0), (0.15, 0.14), (0.0, -0.07), (0.0, 0.07)]
AREA_AT = {"orange": (-0.13, 0.2), "green": (-0.13, -0.2)}
# Where a cluttered task's occupant stands: within 2.5 cm of its area's nominal centre, as a
# compound's first object ends up there.
MIDDLE_HALF = 0.025


def words(name):
    return name.replace("_", " ")


def ranges(centres, half):
    return "\n".join(f"          ({x - half:.3f} {y - half:.3f} {x + half:.3f} {y + half:.3f})" for x, y in centres)


def bddl(problem, language, goal_atoms, occupant=None):
    """occupant: (object, area) standing in the middle of that area from the start."""
    regions = [f"""      (object_region
          (:target main_table)
          (:ranges (
{ranges(SLOTS, 0.02)}
            )
          )
      )"""]
    for area in AREAS:
        regions.append(f"""      ({area}_area_region
          (:target main_table)
          (:ranges (
{ranges([AREA_AT[area]], 0.01)}
            )
          )
      )""")
    if occupant:
        regions.append(f"""      ({occupant[1]}_middle_region
          (:target main_table)
          (:ranges (
{ranges([AREA_AT[occupant[1]]], MIDDLE_HALF)}
            )
          )
      )""")
    objects = "\n".join(f"    {o}_1 - {o}" for o in OBJECTS)
    areas = "\n".join(f"    {a}_area_1 - {a}_area" for a in AREAS)
    init = "\n".join(
        f"    (On {o}_1 main_table_{occupant[1]}_middle_region)"
        if occupant and o == occupant[0]
        else f"    (On {o}_1 main_table_object_region)"
        for o in OBJECTS
    )
    init += "\n" + "\n".join(f"    (On {a}_area_1 main_table_{a}_area_region)" for a in AREAS)
    goal = " ".join(goal_atoms)
    return f"""(define (problem {problem})
  (:domain robosuite)
  (:language {language})
    (:regions
{chr(10).join(regions)}
    )

  (:fixtures
    main_table - table
  )

  (:objects
{objects}
{areas}
  )

  (:init
{init}
  )

  (:goal
    (And {goal})
  )

)
"""


def header(name, comment):
    """A suite file's lines up to its task list: the comment, then what both suites share (each
    suite's BDDL files are in test_data/tasks/<name>/)."""
    return [f"# {c}" for c in comment] + [
        f"name: {name}",
        "robot: ../robots/panda.yaml          # paths are relative to this file",
        "cameras: ../cameras/tabletop.yaml",
        "catalog: ../sim/objects.yaml",
        f"tasks_dir: ../../test_data/tasks/{name}",
        "max_steps: 500                       # per single task, at 20 Hz",
        "tasks:",
    ]


def main():
    TASKS.mkdir(parents=True, exist_ok=True)
    CLUTTERED_TASKS.mkdir(parents=True, exist_ok=True)
    single, compound = [], []
    for area in AREAS:
        for o in OBJECTS:
            tid = f"pick_{o}_{area}"
            text = f"Pick up the {words(o)} and place it in the {area} area"
            (TASKS / f"{tid}.bddl").write_text(bddl(tid, text, [f"(On {o}_1 {area}_area_1)"]))
            single.append((tid, o, area))
    for area in AREAS:
        for a, b in itertools.combinations(OBJECTS, 2):
            tid = f"both_{a}_{b}_{area}"
            text = f"Place both the {words(a)} and the {words(b)} in the {area} area"
            atoms = [f"(On {a}_1 {area}_area_1)", f"(On {b}_1 {area}_area_1)"]
            (TASKS / f"{tid}.bddl").write_text(bddl(tid, text, atoms))
            compound.append((tid, a, b, area))

    rng = random.Random(SEED)
    lines = header(
        "tabletop10",
        [
            "The paper's real-robot protocol on the bench. Written by make_tabletop10.py; edit that, not this.",
            "5 objects x 2 areas = 10 single pick-and-place tasks; 5 seeded splits of 7 seen / 3 unseen;",
            "a split's similar tasks are the compounds made only of its seen single motions.",
        ],
    )
    for tid, _, _ in single:
        lines.append(f"  - {{id: {tid}, bddl: {tid}.bddl, kind: single}}")
    for tid, _, _, _ in compound:
        lines.append(f"  - {{id: {tid}, bddl: {tid}.bddl, kind: compound, max_steps: 900}}")
    lines.append("splits:")
    for k in range(5):
        unseen = sorted(rng.sample([t for t, _, _ in single], 3))
        seen = [t for t, _, _ in single if t not in unseen]
        similar = [c for c, a, b, area in compound if f"pick_{a}_{area}" in seen and f"pick_{b}_{area}" in seen]
        lines.append(f"  - name: split{k}")
        lines.append(f"    seen: [{', '.join(seen)}]")
        lines.append(f"    unseen: [{', '.join(unseen)}]")
        lines.append(f"    similar: [{', '.join(similar)}]")
    SUITE.write_text("\n".join(lines) + "\n")

    lines = header(
        "tabletop10_cluttered",
        [
            "Training layouts, not an evaluation suite. Written by make_tabletop10.py; edit that, not this.",
            "Each single task of tabletop10 with one other object already standing in the middle of its",
            "area: the same instruction, the object set down beside the one there.",
        ],
    )
    for tid, o, area in single:
        for p in OBJECTS:
            if p == o:
                continue
            cid = f"{tid}_beside_{p}"
            text = f"Pick up the {words(o)} and place it in the {area} area"
            (CLUTTERED_TASKS / f"{cid}.bddl").write_text(bddl(cid, text, [f"(On {o}_1 {area}_area_1)"], (p, area)))
            lines.append(f"  - {{id: {cid}, bddl: {cid}.bddl, kind: single}}")
    CLUTTERED.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()

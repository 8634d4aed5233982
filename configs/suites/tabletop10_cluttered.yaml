# Training layouts, not an evaluation suite. Written by make_tabletop10.py; edit that, not this.
# Each single task of tabletop10 with one other object already standing in the middle of its
# area: the same instruction, the object set down beside the one there.
name: tabletop10_cluttered
robot: ../robots/panda.yaml          # paths are relative to this file
cameras: ../cameras/tabletop.yaml
catalog: ../sim/objects.yaml
tasks_dir: ../../test_data/tasks/tabletop10_cluttered
max_steps: 500                       # per single task, at 20 Hz
tasks:
  - {id: pick_sugar_box_orange_beside_soup_container, bddl: pick_sugar_box_orange_beside_soup_container.bddl, kind: single}
  - {id: pick_sugar_box_orange_beside_mustard_bottle, bddl: pick_sugar_box_orange_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_sugar_box_orange_beside_can_of_peas, bddl: pick_sugar_box_orange_beside_can_of_peas.bddl, kind: single}
  - {id: pick_sugar_box_orange_beside_soda_can, bddl: pick_sugar_box_orange_beside_soda_can.bddl, kind: single}
  - {id: pick_soup_container_orange_beside_sugar_box, bddl: pick_soup_container_orange_beside_sugar_box.bddl, kind: single}
  - {id: pick_soup_container_orange_beside_mustard_bottle, bddl: pick_soup_container_orange_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_soup_container_orange_beside_can_of_peas, bddl: pick_soup_container_orange_beside_can_of_peas.bddl, kind: single}
  - {id: pick_soup_container_orange_beside_soda_can, bddl: pick_soup_container_orange_beside_soda_can.bddl, kind: single}
  - {id: pick_mustard_bottle_orange_beside_sugar_box, bddl: pick_mustard_bottle_orange_beside_sugar_box.bddl, kind: single}
  - {id: pick_mustard_bottle_orange_beside_soup_container, bddl: pick_mustard_bottle_orange_beside_soup_container.bddl, kind: single}
  - {id: pick_mustard_bottle_orange_beside_can_of_peas, bddl: pick_mustard_bottle_orange_beside_can_of_peas.bddl, kind: single}
  - {id: pick_mustard_bottle_orange_beside_soda_can, bddl: pick_mustard_bottle_orange_beside_soda_can.bddl, kind: single}
  - {id: pick_can_of_peas_orange_beside_sugar_box, bddl: pick_can_of_peas_orange_beside_sugar_box.bddl, kind: single}
  - {id: pick_can_of_peas_orange_beside_soup_container, bddl: pick_can_of_peas_orange_beside_soup_container.bddl, kind: single}
  - {id: pick_can_of_peas_orange_beside_mustard_bottle, bddl: pick_can_of_peas_orange_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_can_of_peas_orange_beside_soda_can, bddl: pick_can_of_peas_orange_beside_soda_can.bddl, kind: single}
  - {id: pick_soda_can_orange_beside_sugar_box, bddl: pick_soda_can_orange_beside_sugar_box.bddl, kind: single}
  - {id: pick_soda_can_orange_beside_soup_container, bddl: pick_soda_can_orange_beside_soup_container.bddl, kind: single}
  - {id: pick_soda_can_orange_beside_mustard_bottle, bddl: pick_soda_can_orange_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_soda_can_orange_beside_can_of_peas, bddl: pick_soda_can_orange_beside_can_of_peas.bddl, kind: single}
  - {id: pick_sugar_box_green_beside_soup_container, bddl: pick_sugar_box_green_beside_soup_container.bddl, kind: single}
  - {id: pick_sugar_box_green_beside_mustard_bottle, bddl: pick_sugar_box_green_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_sugar_box_green_beside_can_of_peas, bddl: pick_sugar_box_green_beside_can_of_peas.bddl, kind: single}
  - {id: pick_sugar_box_green_beside_soda_can, bddl: pick_sugar_box_green_beside_soda_can.bddl, kind: single}
  - {id: pick_soup_container_green_beside_sugar_box, bddl: pick_soup_container_green_beside_sugar_box.bddl, kind: single}
  - {id: pick_soup_container_green_beside_mustard_bottle, bddl: pick_soup_container_green_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_soup_container_green_beside_can_of_peas, bddl: pick_soup_container_green_beside_can_of_peas.bddl, kind: single}
  - {id: pick_soup_container_green_beside_soda_can, bddl: pick_soup_container_green_beside_soda_can.bddl, kind: single}
  - {id: pick_mustard_bottle_green_beside_sugar_box, bddl: pick_mustard_bottle_green_beside_sugar_box.bddl, kind: single}
  - {id: pick_mustard_bottle_green_beside_soup_container, bddl: pick_mustard_bottle_green_beside_soup_container.bddl, kind: single}
  - {id: pick_mustard_bottle_green_beside_can_of_peas, bddl: pick_mustard_bottle_green_beside_can_of_peas.bddl, kind: single}
  - {id: pick_mustard_bottle_green_beside_soda_can, bddl: pick_mustard_bottle_green_beside_soda_can.bddl, kind: single}
  - {id: pick_can_of_peas_green_beside_sugar_box, bddl: pick_can_of_peas_green_beside_sugar_box.bddl, kind: single}
  - {id: pick_can_of_peas_green_beside_soup_container, bddl: pick_can_of_peas_green_beside_soup_container.bddl, kind: single}
  - {id: pick_can_of_peas_green_beside_mustard_bottle, bddl: pick_can_of_peas_green_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_can_of_peas_green_beside_soda_can, bddl: pick_can_of_peas_green_beside_soda_can.bddl, kind: single}
  - {id: pick_soda_can_green_beside_sugar_box, bddl: pick_soda_can_green_beside_sugar_box.bddl, kind: single}
  - {id: pick_soda_can_green_beside_soup_container, bddl: pick_soda_can_green_beside_soup_container.bddl, kind: single}
  - {id: pick_soda_can_green_beside_mustard_bottle, bddl: pick_soda_can_green_beside_mustard_bottle.bddl, kind: single}
  - {id: pick_soda_can_green_beside_can_of_peas, bddl: pick_soda_can_green_beside_can_of_peas.bddl, kind: single}

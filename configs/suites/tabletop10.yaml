# The paper's real-robot protocol on the bench. Written by make_tabletop10.py; edit that, not this.
# 5 objects x 2 areas = 10 single pick-and-place tasks; 5 seeded splits of 7 seen / 3 unseen;
# a split's similar tasks are the compounds made only of its seen single motions.
name: tabletop10
robot: ../robots/panda.yaml          # paths are relative to this file
cameras: ../cameras/tabletop.yaml
catalog: ../sim/objects.yaml
tasks_dir: ../../test_data/tasks/tabletop10
max_steps: 500                       # per single task, at 20 Hz
tasks:
  - {id: pick_sugar_box_orange, bddl: pick_sugar_box_orange.bddl, kind: single}
  - {id: pick_soup_container_orange, bddl: pick_soup_container_orange.bddl, kind: single}
  - {id: pick_mustard_bottle_orange, bddl: pick_mustard_bottle_orange.bddl, kind: single}
  - {id: pick_can_of_peas_orange, bddl: pick_can_of_peas_orange.bddl, kind: single}
  - {id: pick_soda_can_orange, bddl: pick_soda_can_orange.bddl, kind: single}
  - {id: pick_sugar_box_green, bddl: pick_sugar_box_green.bddl, kind: single}
  - {id: pick_soup_container_green, bddl: pick_soup_container_green.bddl, kind: single}
  - {id: pick_mustard_bottle_green, bddl: pick_mustard_bottle_green.bddl, kind: single}
  - {id: pick_can_of_peas_green, bddl: pick_can_of_peas_green.bddl, kind: single}
  - {id: pick_soda_can_green, bddl: pick_soda_can_green.bddl, kind: single}
  - {id: both_sugar_box_soup_container_orange, bddl: both_sugar_box_soup_container_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_mustard_bottle_orange, bddl: both_sugar_box_mustard_bottle_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_can_of_peas_orange, bddl: both_sugar_box_can_of_peas_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_soda_can_orange, bddl: both_sugar_box_soda_can_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_soup_container_mustard_bottle_orange, bddl: both_soup_container_mustard_bottle_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_soup_container_can_of_peas_orange, bddl: both_soup_container_can_of_peas_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_soup_container_soda_can_orange, bddl: both_soup_container_soda_can_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_mustard_bottle_can_of_peas_orange, bddl: both_mustard_bottle_can_of_peas_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_mustard_bottle_soda_can_orange, bddl: both_mustard_bottle_soda_can_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_can_of_peas_soda_can_orange, bddl: both_can_of_peas_soda_can_orange.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_soup_container_green, bddl: both_sugar_box_soup_container_green.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_mustard_bottle_green, bddl: both_sugar_box_mustard_bottle_green.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_can_of_peas_green, bddl: both_sugar_box_can_of_peas_green.bddl, kind: compound, max_steps: 900}
  - {id: both_sugar_box_soda_can_green, bddl: both_sugar_box_soda_can_green.bddl, kind: compound, max_steps: 900}
  - {id: both_soup_container_mustard_bottle_green, bddl: both_soup_container_mustard_bottle_green.bddl, kind: compound, max_steps: 900}
  - {id: both_soup_container_can_of_peas_green, bddl: both_soup_container_can_of_peas_green.bddl, kind: compound, max_steps: 900}
  - {id: both_soup_container_soda_can_green, bddl: both_soup_container_soda_can_green.bddl, kind: compound, max_steps: 900}
  - {id: both_mustard_bottle_can_of_peas_green, bddl: both_mustard_bottle_can_of_peas_green.bddl, kind: compound, max_steps: 900}
  - {id: both_mustard_bottle_soda_can_green, bddl: both_mustard_bottle_soda_can_green.bddl, kind: compound, max_steps: 900}
  - {id: both_can_of_peas_soda_can_green, bddl: both_can_of_peas_soda_can_green.bddl, kind: compound, max_steps: 900}
splits:
  - name: split0
    seen: [pick_sugar_box_orange, pick_mustard_bottle_orange, pick_can_of_peas_orange, pick_soda_can_orange, pick_sugar_box_green, pick_soup_container_green, pick_soda_can_green]
    unseen: [pick_can_of_peas_green, pick_mustard_bottle_green, pick_soup_container_orange]
    similar: [both_sugar_box_mustard_bottle_orange, both_sugar_box_can_of_peas_orange, both_sugar_box_soda_can_orange, both_mustard_bottle_can_of_peas_orange, both_mustard_bottle_soda_can_orange, both_can_of_peas_soda_can_orange, both_sugar_box_soup_container_green, both_sugar_box_soda_can_green, both_soup_container_soda_can_green]
  - name: split1
    seen: [pick_soup_container_orange, pick_can_of_peas_orange, pick_soda_can_orange, pick_sugar_box_green, pick_soup_container_green, pick_mustard_bottle_green, pick_soda_can_green]
    unseen: [pick_can_of_peas_green, pick_mustard_bottle_orange, pick_sugar_box_orange]
    similar: [both_soup_container_can_of_peas_orange, both_soup_container_soda_can_orange, both_can_of_peas_soda_can_orange, both_sugar_box_soup_container_green, both_sugar_box_mustard_bottle_green, both_sugar_box_soda_can_green, both_soup_container_mustard_bottle_green, both_soup_container_soda_can_green, both_mustard_bottle_soda_can_green]
  - name: split2
    seen: [pick_sugar_box_orange, pick_soup_container_orange, pick_mustard_bottle_orange, pick_soda_can_orange, pick_mustard_bottle_green, pick_can_of_peas_green, pick_soda_can_green]
    unseen: [pick_can_of_peas_orange, pick_soup_container_green, pick_sugar_box_green]
    similar: [both_sugar_box_soup_container_orange, both_sugar_box_mustard_bottle_orange, both_sugar_box_soda_can_orange, both_soup_container_mustard_bottle_orange, both_soup_container_soda_can_orange, both_mustard_bottle_soda_can_orange, both_mustard_bottle_can_of_peas_green, both_mustard_bottle_soda_can_green, both_can_of_peas_soda_can_green]
  - name: split3
    seen: [pick_sugar_box_orange, pick_mustard_bottle_orange, pick_can_of_peas_orange, pick_soda_can_orange, pick_sugar_box_green, pick_mustard_bottle_green, pick_soda_can_green]
    unseen: [pick_can_of_peas_green, pick_soup_container_green, pick_soup_container_orange]
    similar: [both_sugar_box_mustard_bottle_orange, both_sugar_box_can_of_peas_orange, both_sugar_box_soda_can_orange, both_mustard_bottle_can_of_peas_orange, both_mustard_bottle_soda_can_orange, both_can_of_peas_soda_can_orange, both_sugar_box_mustard_bottle_green, both_sugar_box_soda_can_green, both_mustard_bottle_soda_can_green]
  - name: split4
    seen: [pick_mustard_bottle_orange, pick_can_of_peas_orange, pick_soda_can_orange, pick_sugar_box_green, pick_soup_container_green, pick_mustard_bottle_green, pick_can_of_peas_green]
    unseen: [pick_soda_can_green, pick_soup_container_orange, pick_sugar_box_orange]
    similar: [both_mustard_bottle_can_of_peas_orange, both_mustard_bottle_soda_can_orange, both_can_of_peas_soda_can_orange, both_sugar_box_soup_container_green, both_sugar_box_mustard_bottle_green, both_sugar_box_can_of_peas_green, both_soup_container_mustard_bottle_green, both_soup_container_can_of_peas_green, both_mustard_bottle_can_of_peas_green]

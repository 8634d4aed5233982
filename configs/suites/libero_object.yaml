# LIBERO-Object's 10 tasks (BDDL files from the LIBERO project, MIT licence) on the bench's
# primitive catalog: pick a grocery item and place it in the basket. LIBERO-Object has no held-out
# tasks, so its one split lists all ten as seen.
name: libero_object
robot: ../robots/panda.yaml          # paths are relative to this file
cameras: ../cameras/tabletop.yaml
catalog: ../sim/objects.yaml
tasks_dir: ../../test_data/tasks/libero_object
max_steps: 500
tasks:
  - {id: alphabet_soup, bddl: pick_up_the_alphabet_soup_and_place_it_in_the_basket.bddl, kind: single}
  - {id: bbq_sauce, bddl: pick_up_the_bbq_sauce_and_place_it_in_the_basket.bddl, kind: single}
  - {id: butter, bddl: pick_up_the_butter_and_place_it_in_the_basket.bddl, kind: single}
  - {id: chocolate_pudding, bddl: pick_up_the_chocolate_pudding_and_place_it_in_the_basket.bddl, kind: single}
  - {id: cream_cheese, bddl: pick_up_the_cream_cheese_and_place_it_in_the_basket.bddl, kind: single}
  - {id: ketchup, bddl: pick_up_the_ketchup_and_place_it_in_the_basket.bddl, kind: single}
  - {id: milk, bddl: pick_up_the_milk_and_place_it_in_the_basket.bddl, kind: single}
  - {id: orange_juice, bddl: pick_up_the_orange_juice_and_place_it_in_the_basket.bddl, kind: single}
  - {id: salad_dressing, bddl: pick_up_the_salad_dressing_and_place_it_in_the_basket.bddl, kind: single}
  - {id: tomato_sauce, bddl: pick_up_the_tomato_sauce_and_place_it_in_the_basket.bddl, kind: single}
splits:
  - name: all_seen
    seen: [alphabet_soup, bbq_sauce, butter, chocolate_pudding, cream_cheese, ketchup, milk, orange_juice, salad_dressing, tomato_sauce]

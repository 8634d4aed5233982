# The bench's object catalog: every object is a primitive. Sizes are full extents in metres
# (box: x y z; cylinder: diameter diameter height), masses in kg, colours RGBA in [0, 1].
# grasp: how the scripted expert grasps it (top = from above across the short side).
objects:
  - {type: sugar_box,         shape: box,      size: [0.09, 0.04, 0.17], mass_kg: 0.5,  rgba: [0.95, 0.85, 0.35, 1], grasp: top}
  - {type: soup_container,    shape: cylinder, size: [0.07, 0.07, 0.10], mass_kg: 0.3,  rgba: [0.85, 0.15, 0.15, 1], grasp: top}
  - {type: mustard_bottle,    shape: box,      size: [0.06, 0.09, 0.18], mass_kg: 0.4,  rgba: [1.0, 0.85, 0.0, 1],   grasp: top}
  - {type: can_of_peas,       shape: cylinder, size: [0.065, 0.065, 0.10], mass_kg: 0.35, rgba: [0.25, 0.6, 0.25, 1], grasp: top}
  - {type: soda_can,          shape: cylinder, size: [0.066, 0.066, 0.12], mass_kg: 0.35, rgba: [0.8, 0.1, 0.2, 1],   grasp: top}
  - {type: alphabet_soup,     shape: cylinder, size: [0.07, 0.07, 0.10], mass_kg: 0.3,  rgba: [0.9, 0.3, 0.2, 1],    grasp: top}
  - {type: bbq_sauce,         shape: box,      size: [0.06, 0.05, 0.15], mass_kg: 0.3,  rgba: [0.4, 0.15, 0.1, 1],   grasp: top}
  - {type: butter,            shape: box,      size: [0.10, 0.05, 0.04], mass_kg: 0.15, rgba: [0.95, 0.9, 0.6, 1],   grasp: top}
  - {type: chocolate_pudding, shape: box,      size: [0.08, 0.05, 0.04], mass_kg: 0.15, rgba: [0.4, 0.25, 0.15, 1],  grasp: top}
  - {type: cream_cheese,      shape: box,      size: [0.09, 0.05, 0.04], mass_kg: 0.15, rgba: [0.85, 0.9, 0.95, 1],  grasp: top}
  - {type: ketchup,           shape: box,      size: [0.06, 0.04, 0.15], mass_kg: 0.3,  rgba: [0.85, 0.1, 0.1, 1],   grasp: top}
  - {type: milk,              shape: box,      size: [0.06, 0.06, 0.16], mass_kg: 0.4,  rgba: [0.95, 0.95, 0.95, 1], grasp: top}
  - {type: orange_juice,      shape: box,      size: [0.06, 0.06, 0.16], mass_kg: 0.4,  rgba: [1.0, 0.6, 0.1, 1],    grasp: top}
  - {type: salad_dressing,    shape: cylinder, size: [0.055, 0.055, 0.16], mass_kg: 0.3, rgba: [0.6, 0.75, 0.3, 1],  grasp: top}
  - {type: tomato_sauce,      shape: cylinder, size: [0.07, 0.07, 0.09], mass_kg: 0.3,  rgba: [0.75, 0.2, 0.15, 1],  grasp: top}
  - {type: basket,            shape: basket,   size: [0.20, 0.16, 0.07], mass_kg: 0.5,  rgba: [0.55, 0.4, 0.25, 1],  grasp: none}
# Flat target areas on the table (full extents x y, m).
areas:
  - {type: orange_area, size: [0.14, 0.14], rgba: [1.0, 0.55, 0.1, 1]}
  - {type: green_area,  size: [0.14, 0.14], rgba: [0.2, 0.75, 0.25, 1]}
# The table: its top is the plane z = 0 of the robot base frame; BDDL region ranges are read
# in a frame centred at table_centre_m (x forward from the base, y left).
table:
  size_m: [0.8, 1.2]
  table_centre_m: [0.55, 0.0]
  rgba: [0.62, 0.5, 0.36, 1]

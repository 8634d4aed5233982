# What else an instruction may call a type, beyond its own name ("alphabet_soup" is already
# "alphabet soup"). Used by cavla_roi's entity extraction with the scene's vocabulary: a phrase
# names only what the scene has, so "soup" is alphabet_soup in one scene and soup_container in
# another; where both are present, the longer phrase or the type's own name decides.
types:
  alphabet_soup: [soup, soup can, alphabet soup can]
  soup_container: [soup, tomato soup, soup can]
  tomato_sauce: [sauce, tomato sauce bottle]
  bbq_sauce: [barbecue sauce, bbq, sauce]
  ketchup: [ketchup bottle, catsup]
  cream_cheese: [cheese, cream cheese box, philadelphia]
  butter: [butter box, stick of butter]
  milk: [milk carton, carton of milk]
  orange_juice: [juice, oj, orange juice carton]
  chocolate_pudding: [pudding, chocolate pudding box]
  salad_dressing: [dressing, salad dressing bottle]
  can_of_peas: [peas, can, pea can]
  soda_can: [soda, coke, can of soda, can]
  mustard_bottle: [mustard]
  sugar_box: [sugar, box of sugar]
  basket: [bin, container]
  plate: [dish]
  white_yellow_mug: [yellow and white mug, white and yellow mug, yellow mug]
  white_mug: [mug]
  porcelain_mug: [mug, porcelain cup]
  akita_black_bowl: [black bowl, bowl]
  green_area: [green region, green zone, green square]
  orange_area: [orange region, orange zone, orange square]

# A cup somewhere on the left half of the table; tasks put it down on the right half.
scene: table_cup_place
description: Panda at the near edge of the table; a 70 mm cup placed by the seed on the robot's left.
objects:
  - name: cup
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: [0.15, 0.3]
    friction: [0.8, 1.2]
    color_rgba: [0.2, 0.45, 0.85, 1.0]
    region: {x_m: [0.40, 0.64], y_m: [0.0, 0.25]}

# Two cups on the table, one on each side of a free strip in front of the robot (for wiping).
scene: table_two_cups
description: >
  Panda at the near edge of the table; cup_a stands at a fixed spot on the left, cup_b is placed
  by the seed in a small region on the right; the strip between them (|y| < 0.1 m) is free.
robot:
  base_position_m: [0.0, 0.0, 0.625]
table:
  urdf: table/table.urdf
  position_m: [0.5, 0.0, 0.0]
  top_height_m: 0.625
objects:
  - name: cup_a
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: 0.2
    friction: 1.0
    color_rgba: [0.2, 0.45, 0.85, 1.0]
    position_m: [0.50, 0.22]
    yaw_rad: [-3.14159, 3.14159]
  - name: cup_b
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: 0.2
    friction: 1.0
    color_rgba: [0.85, 0.35, 0.2, 1.0]
    region: {x_m: [0.46, 0.56], y_m: [-0.25, -0.19]}
    yaw_rad: [-3.14159, 3.14159]

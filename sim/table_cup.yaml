# A Franka Panda on a table, and one cup placed by the seed inside a region in front of it.
scene: table_cup
description: Panda at the near edge of the table; a 70 mm cup within reach.
robot:
  base_position_m: [0.0, 0.0, 0.625]
table:
  urdf: table/table.urdf
  position_m: [0.5, 0.0, 0.0]
  top_height_m: 0.625
objects:
  - name: cup
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: 0.2
    friction: 1.0
    color_rgba: [0.2, 0.45, 0.85, 1.0]
    region: {x_m: [0.45, 0.62], y_m: [-0.15, 0.15]}
    yaw_rad: [-3.14159, 3.14159]

# Three boxes for stacking, each placed by the seed in its own part of the table with a random yaw:
# a wide, heavy base, a middle box and a small top box (every box's short side fits the gripper).
scene: table_boxes
description: Three boxes of decreasing size within reach of the Panda, for stacking.
objects:
  - name: base
    category: box
    shape: box
    size_m: [0.14, 0.09, 0.05]
    mass_kg: [0.6, 0.8]
    friction: [0.8, 1.0]
    yaw_rad: [-3.14159, 3.14159]
    color_rgba: [0.3, 0.5, 0.8, 1.0]
    region: {x_m: [0.44, 0.56], y_m: [-0.22, -0.10]}
  - name: middle
    category: box
    shape: box
    size_m: [0.10, 0.06, 0.05]
    mass_kg: [0.2, 0.3]
    friction: [0.8, 1.0]
    yaw_rad: [-3.14159, 3.14159]
    color_rgba: [0.9, 0.7, 0.2, 1.0]
    region: {x_m: [0.42, 0.58], y_m: [0.05, 0.14]}
  - name: top
    category: box
    shape: box
    size_m: [0.07, 0.05, 0.045]
    mass_kg: [0.1, 0.2]
    friction: [0.8, 1.0]
    yaw_rad: [-3.14159, 3.14159]
    color_rgba: [0.8, 0.3, 0.3, 1.0]
    region: {x_m: [0.42, 0.58], y_m: [0.24, 0.32]}

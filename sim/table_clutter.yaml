# Clutter for the grasp benchmark: a box and a bottle among cans packed close around them. The
# seed places everything, turns the box, and draws masses and frictions.
scene: table_clutter
description: Box and bottle to pick among three cans a centimetre or two away.
min_separation_m: 0.008
objects:
  - name: box
    category: box
    shape: box
    size_m: [0.11, 0.055, 0.09]
    mass_kg: [0.2, 0.9]
    friction: [0.5, 1.0]
    yaw_rad: [-3.14159, 3.14159]
    color_rgba: [0.9, 0.7, 0.2, 1.0]
    region: {x_m: [0.45, 0.58], y_m: [-0.06, 0.06]}
  - name: bottle
    category: bottle
    shape: cylinder
    radius_m: 0.03
    height_m: 0.22
    mass_kg: [0.3, 0.7]
    friction: [0.5, 1.0]
    color_rgba: [0.2, 0.7, 0.3, 1.0]
    region: {x_m: [0.42, 0.62], y_m: [-0.14, 0.14]}
  - name: can1
    category: can
    shape: cylinder
    radius_m: 0.033
    height_m: 0.12
    mass_kg: 0.35
    color_rgba: [0.7, 0.2, 0.2, 1.0]
    region: {x_m: [0.42, 0.62], y_m: [-0.14, 0.14]}
  - name: can2
    category: can
    shape: cylinder
    radius_m: 0.033
    height_m: 0.12
    mass_kg: 0.35
    color_rgba: [0.7, 0.2, 0.5, 1.0]
    region: {x_m: [0.42, 0.62], y_m: [-0.14, 0.14]}
  - name: can3
    category: can
    shape: cylinder
    radius_m: 0.033
    height_m: 0.12
    mass_kg: 0.35
    color_rgba: [0.5, 0.2, 0.7, 1.0]
    region: {x_m: [0.42, 0.62], y_m: [-0.14, 0.14]}

# The kitchen-table objects: a cup, a bottle, a box, a mug (only its handle fits the gripper) and a
# tray to put things in. The seed places each in its region with a random yaw.
scene: table_objects
description: Cup, bottle, box and mug within reach of the Panda; a tray on its right.
objects:
  - name: cup
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: [0.15, 0.3]
    friction: [0.8, 1.2]
    color_rgba: [0.2, 0.45, 0.85, 1.0]
    region: {x_m: [0.38, 0.66], y_m: [-0.08, 0.35]}
  - name: bottle
    category: bottle
    shape: cylinder
    radius_m: 0.03
    height_m: 0.22
    mass_kg: [0.3, 0.5]
    friction: [0.8, 1.2]
    color_rgba: [0.2, 0.7, 0.3, 1.0]
    region: {x_m: [0.38, 0.66], y_m: [-0.08, 0.35]}
  - name: box
    category: box
    shape: box
    size_m: [0.12, 0.06, 0.07]
    mass_kg: [0.2, 0.4]
    friction: [0.8, 1.2]
    yaw_rad: [-3.14159, 3.14159]
    color_rgba: [0.9, 0.7, 0.2, 1.0]
    region: {x_m: [0.38, 0.66], y_m: [-0.08, 0.35]}
  - name: mug
    category: mug
    shape: urdf
    urdf: objects/mug.urdf
    footprint_m: 0.08
    yaw_rad: [-3.14159, 3.14159]
    region: {x_m: [0.38, 0.66], y_m: [-0.08, 0.35]}
  - name: tray
    category: tray
    shape: urdf
    urdf: tray/traybox.urdf
    scale: 0.5
    fixed: true
    footprint_m: 0.17
    position_m: [0.45, -0.30]

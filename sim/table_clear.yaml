# A cup, a bottle and a box scattered on the robot's left, and a tray on its right to put them in.
scene: table_clear
description: Three objects to clear into the tray; the seed places them and turns the box.
objects:
  - name: cup
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: [0.15, 0.3]
    friction: [0.8, 1.2]
    color_rgba: [0.2, 0.45, 0.85, 1.0]
    region: {x_m: [0.40, 0.64], y_m: [0.0, 0.34]}
  - name: bottle
    category: bottle
    shape: cylinder
    radius_m: 0.03
    height_m: 0.22
    mass_kg: [0.3, 0.5]
    friction: [0.8, 1.2]
    color_rgba: [0.2, 0.7, 0.3, 1.0]
    region: {x_m: [0.40, 0.64], y_m: [0.0, 0.34]}
  - name: box
    category: box
    shape: box
    size_m: [0.12, 0.06, 0.07]
    mass_kg: [0.2, 0.4]
    friction: [0.8, 1.2]
    yaw_rad: [-3.14159, 3.14159]
    color_rgba: [0.9, 0.7, 0.2, 1.0]
    region: {x_m: [0.40, 0.64], y_m: [0.0, 0.34]}
  - name: tray
    category: tray
    shape: urdf
    urdf: tray/traybox.urdf
    scale: 0.6
    fixed: true
    footprint_m: 0.2
    position_m: [0.45, -0.29]

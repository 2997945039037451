# The table_cup scene with a person standing beside the table, within half a metre of the arm, when
# the run begins; they stay for 3-4 s, then walk away. For tasks that must wait for them first:
#   bt-run tasks/wait_for_person.yaml
scene: table_cup_person_leaves
description: Panda, a 70 mm cup, and a person next to the arm who leaves after a few seconds.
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
humans:
  - name: visitor
    start_m: [0.30, -0.72]
    height_m: 1.75
    path:
      - {wait_s: [3.0, 4.0]}
      - {walk_to_m: [2.5, -2.4], speed_mps: 1.2}

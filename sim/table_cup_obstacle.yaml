# The table_cup scene with an obstacle the robot knows nothing about (no scene object, no camera
# label): a bar across the table, 0.3 m above it, in the way of the gripper on its way down to the
# cup. Use it with any task:
#   bt-run tasks/pick_cup.yaml --scene sim/table_cup_obstacle.yaml
# The first robot link to touch the bar must latch an emergency stop naming the link and the bar
# (exit code 3).
scene: table_cup_obstacle
description: Panda, a 70 mm cup, and an unmodelled bar 0.3 m above the table in the arm's path.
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
obstacles:
  - name: bar
    center_m: [0.51, 0.0, 0.92]
    size_m: [0.12, 0.80, 0.03]

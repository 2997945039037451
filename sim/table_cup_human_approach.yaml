# The table_cup scene with a person who walks up while the robot works, reaches toward the gripper,
# holds the hand there, pulls it back and walks away. Use it with any task:
#   bt-run tasks/pick_cup.yaml --scene sim/table_cup_human_approach.yaml
# The robot must slow down as the person comes near, stop while the hand is within 0.3 m, resume by
# itself when the hand is back, and still finish the task.
scene: table_cup_human_approach
description: Panda, a 70 mm cup, and a person who reaches toward the gripper and leaves.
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
    start_m: [1.7, -1.7]
    height_m: 1.75
    jitter_m: 0.05
    path:
      - {wait_s: [0.3, 1.2]}
      - {walk_to_m: [0.62, -0.70], speed_mps: 1.2}
      - {reach: tcp, clearance_m: 0.2, speed_mps: 0.5, hold_s: [1.0, 2.0]}
      - {walk_to_m: [2.5, -2.4], speed_mps: 1.2}

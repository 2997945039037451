# The table_cup scene with a person who walks up and pushes the robot's hand sideways, with a force
# that rises from the first contact (40 N/s, up to 120 N), holds, and lets go. Use it with any task:
#   bt-run tasks/pick_cup.yaml --scene sim/table_cup_push.yaml
# The hand comes within the e-stop distance first (a latched stop, exit code 3); the arm, held, must
# still yield to the push so that the filtered wrist force stays under 1.5 x max_force_n.
# An operator watches the cell: 2 s after an emergency stop they press its reset, and again every
# second while its cause is still there (tasks/pick_cup_recover.yaml waits for that reset).
scene: table_cup_push
description: Panda, a 70 mm cup, and a person who pushes the robot's hand with a rising force.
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
  - name: pusher
    start_m: [1.6, -1.6]
    height_m: 1.75
    jitter_m: 0.05
    path:
      - {wait_s: [0.3, 1.0]}
      - {walk_to_m: [0.45, -0.72], speed_mps: 1.2}
      - {push: hand, speed_mps: 0.15, depth_m: 0.12, force_rate_nps: 40, max_force_n: 120, hold_s: 2.0}
      - {walk_to_m: [2.5, -2.4], speed_mps: 1.2}
operator:
  acknowledge_after_s: 2.0
  retry_s: 1.0

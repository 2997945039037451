# The handover scene (sim/table_cup_handover.yaml) with a second person: a bystander who stands
# off the far corner of the table while the robot picks the cup, walks up as the robot holds the
# cup out to the partner, and reaches for the robot's hand. The handover exception is for the
# partner's hand only: the bystander keeps every rule, so the robot must stop (a latched e-stop
# once they are within 0.1 m), whatever the partner does.
#   bt-run tasks/handover_cup.yaml --scene sim/table_cup_handover_bystander.yaml
scene: table_cup_handover_bystander
description: The handover scene with a bystander who reaches for the robot's hand during the hold.
robot:
  wrist_force_noise_n: 0.5
objects:
  - name: cup
    category: cup
    shape: cylinder
    radius_m: 0.035
    height_m: 0.10
    mass_kg: [0.15, 0.3]
    friction: [0.8, 1.2]
    color_rgba: [0.2, 0.45, 0.85, 1.0]
    region: {x_m: [0.40, 0.62], y_m: [-0.05, 0.25]}
handover_partner:
  rest_position_m: [0.45, -1.15, 0.95]
  pull_direction: [0.0, -1.0, 0.0]
  reach_radius_m: 1.0
  reach_speed_mps: 0.5
  delay_s: [1.5, 3.0]
  pull_force_n: [8.0, 20.0]
  ramp_s: [0.1, 0.6]
humans:
  - name: bystander
    start_m: [2.4, -1.6]
    height_m: 1.75
    jitter_m: 0.05
    path:
      - {wait_s: [11.0, 11.5]}
      - {walk_to_m: [0.85, -0.62], speed_mps: 1.2}
      - {reach: hand, clearance_m: 0.0, speed_mps: 0.5, hold_s: 2.0}
      - {walk_to_m: [2.5, -2.4], speed_mps: 1.2}

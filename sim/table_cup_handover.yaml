# A cup on the table and a person standing off the robot's right who takes it: their hand waits
# 1.15 m to the side, reaches for the cup when the robot holds it out, and pulls with a force the
# seed picks (8-20 N, ramped over 0.1-0.6 s, after a 0.3-1.5 s pause). The wrist sensor is noisy.
scene: table_cup_handover
description: Cup within reach; a person's hand at the right edge of the table takes it.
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
  delay_s: [0.3, 1.5]
  pull_force_n: [8.0, 20.0]
  ramp_s: [0.1, 0.6]

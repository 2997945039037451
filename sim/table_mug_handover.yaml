# The mug of table_mug (1 kg, only its handle fits the gripper) with the person of
# table_cup_handover, whose hand waits off the robot's right and takes what the robot holds out.
scene: table_mug_handover
description: A mug within reach, its handle pointing anywhere; a person's hand at the right edge of the table takes it.
robot:
  wrist_force_noise_n: 0.5
objects:
  - name: mug
    category: mug
    shape: urdf
    urdf: objects/mug.urdf
    footprint_m: 0.085
    yaw_rad: [-3.14159, 3.14159]
    friction: [0.8, 1.2]
    region: {x_m: [0.42, 0.62], y_m: [-0.05, 0.18]}
handover_partner:
  rest_position_m: [0.45, -1.15, 0.95]
  pull_direction: [0.0, -1.0, 0.0]
  reach_radius_m: 1.0
  reach_speed_mps: 0.5
  delay_s: [0.3, 1.5]
  pull_force_n: [8.0, 20.0]
  ramp_s: [0.1, 0.6]

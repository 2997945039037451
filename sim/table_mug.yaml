# The mug of pybullet_data (1 kg; its 82 mm body is wider than the gripper: only the handle fits),
# placed by the seed with a random yaw.
scene: table_mug
description: A mug within reach, its handle pointing anywhere.
objects:
  - name: mug
    category: mug
    shape: urdf
    urdf: objects/mug.urdf
    footprint_m: 0.085
    yaw_rad: [-3.14159, 3.14159]
    friction: [0.8, 1.2]
    region: {x_m: [0.42, 0.62], y_m: [-0.18, 0.18]}

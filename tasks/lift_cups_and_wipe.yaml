# yaml-language-server: $schema=../task.schema.json
task: lift_cups_and_wipe
description: >
  Lift cup_a and set it back down, wipe the free strip between the two cups with the wipe plugin,
  then pick cup_b, unless the gripper already holds it, and hold it up. One included subtree
  (pick) is used twice with different parameters; the last fallback reacts only to NOT_HELD.
scene: ../sim/table_two_cups.yaml
include: [lib/pick_place.yaml]
plugins: [../plugins/wipe.py]
safety: {max_force_n: 40}
max_sim_time_s: 120
tree:
  sequence:
    - pick: {object: cup_a, lift_m: 0.05, grasps: "{grasps_a}"}
    - put_back: {lower_m: 0.046}
    - wipe: {x_m: [0.40, 0.60], y_m: [-0.06, 0.06], height_m: 0.03, speed_mps: 0.15}
    - selector:
        name: hold cup_b
        on_failure: [NOT_HELD]
        children:
          - object_in_gripper: {object: cup_b}
          - pick: {object: cup_b, lift_m: 0.15}
success:
  - object_lifted: {object: cup_b, min_height_m: 0.12}
  - object_at: {object: cup_a, position_m: [0.50, 0.22], tolerance_m: 0.02}

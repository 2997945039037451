# yaml-language-server: $schema=../task.schema.json
task: pick_mug
description: See the mug, grasp it by its handle from above, lift it 10 cm and hold it.
scene: ../sim/table_mug.yaml
safety: {max_force_n: 40}
tree:
  sequence:
    - detect_object: {target: mug, output: "{mug}"}
    - plan_grasp:    {object: "{mug}", output: "{grasps}", grip_force_n: 40, mass_kg: 1.0}
    - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.08}
    - close_gripper: {max_force_n: 40}
    - lift:          {height_m: 0.10, speed_mps: 0.05}
success:
  - object_lifted: {object: mug, min_height_m: 0.08}

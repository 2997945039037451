# yaml-language-server: $schema=../task.schema.json
task: pick_cup
description: Find the cup, grasp it from the top with a 20 N force limit, and lift it 15 cm.
scene: ../sim/table_cup.yaml
safety: {max_force_n: 40}
tree:
  sequence:
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp:    {object: "{cup}", output: "{grasps}"}
    - approach:      {grasp: "{grasps}", standoff_m: 0.10}
    - close_gripper: {max_force_n: 20}
    - lift:          {height_m: 0.15}
success:
  - object_lifted: {object: cup, min_height_m: 0.10}

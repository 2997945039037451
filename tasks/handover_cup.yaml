# yaml-language-server: $schema=../task.schema.json
task: handover_cup
description: Pick up the cup, hold it out to the person, let go when they pull, and go home.
scene: ../sim/table_cup_handover.yaml
safety: {max_force_n: 40}
tree:
  sequence:
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp:    {object: "{cup}", output: "{grasps}"}
    - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.10}
    - close_gripper: {max_force_n: 20}
    - lift:          {height_m: 0.10}
    - handover:      {grasp: "{grasp}", position_m: [0.45, -0.28, 0.84], pull_direction: [0, -1, 0], timeout_s: 20}
    - move_home
success:
  - handed_over: {object: cup}

# yaml-language-server: $schema=../task.schema.json
task: handover_mug
description: Pick up the mug by its handle, hold it out to the person, let go when they pull, and go home.
scene: ../sim/table_mug_handover.yaml
safety: {max_force_n: 40}
tree:
  sequence:
    - detect_object: {target: mug, output: "{mug}"}
    - plan_grasp:    {object: "{mug}", output: "{grasps}", grip_force_n: 40, mass_kg: 1.0}
    - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.08}
    - close_gripper: {max_force_n: 40}
    - lift:          {height_m: 0.10, speed_mps: 0.05}
    - handover:      {grasp: "{grasp}", position_m: [0.45, -0.28, 0.84], pull_direction: [0, -1, 0], timeout_s: 20}
    - move_home
success:
  - handed_over: {object: mug}

# yaml-language-server: $schema=../task.schema.json
task: wait_for_person
description: >
  A person stands beside the arm when the run begins. Wait until nobody has been within 0.8 m for
  1 s (at most 30 s), then pick the cup, with the motions under a guard that keeps 0.5 m.
scene: ../sim/table_cup_person_leaves.yaml
safety: {max_force_n: 40}
tree:
  sequence:
    - wait_until:
        name: person gone
        condition: {human_clear: {min_distance_m: 0.8}}
        for_s: 1.0
        timeout_s: 30
        reason: HUMAN_NEAR
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp:    {object: "{cup}", output: "{grasps}"}
    - guard:
        condition: {human_clear: {min_distance_m: 0.5}}
        child:
          sequence:
            - approach:      {grasp: "{grasps}", standoff_m: 0.10}
            - close_gripper: {max_force_n: 20}
            - lift:          {height_m: 0.15}
success:
  - object_lifted: {object: cup, min_height_m: 0.10}

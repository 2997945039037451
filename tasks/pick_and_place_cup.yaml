# yaml-language-server: $schema=../task.schema.json
task: pick_and_place_cup
description: See the cup, grasp it, carry it upright to (0.52, -0.20) and set it down gently; back home.
scene: ../sim/table_cup_place.yaml
safety: {max_force_n: 40}
tree:
  sequence:
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp:    {object: "{cup}", output: "{grasps}"}
    - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.10}
    - close_gripper: {max_force_n: 20}
    - lift:          {height_m: 0.08}
    - transport:     {grasp: "{grasp}", position_m: [0.52, -0.20]}
    - place:         {grasp: "{grasp}"}
    - retreat:       {distance_m: 0.10}
    - move_home
success:
  - object_at: {object: cup, position_m: [0.52, -0.20], tolerance_m: 0.01}

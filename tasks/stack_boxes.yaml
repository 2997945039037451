# yaml-language-server: $schema=../task.schema.json
# Stacking with no positions typed in: the camera finds each box, plan_place puts the next box on
# the top face of the one below (its centre, its top height and its yaw, all from the estimate).
task: stack_boxes
description: Stack the middle box on the base box and the top box on the middle one.
scene: ../sim/table_boxes.yaml
safety: {max_force_n: 40}
max_sim_time_s: 120
subtrees:
  stack_on:
    description: Pick an object and put it on top of another, both found by the camera.
    params:
      object: {type: str, description: The object to move.}
      support: {type: str, description: The object to put it on.}
    tree:
      sequence:
        name: "${object} on ${support}"
        children:
          - move_home
          - detect_object: {target: $object, output: "{obj}"}
          - plan_grasp:    {object: "{obj}", output: "{grasps}", kinds: [top]}
          - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.10}
          - close_gripper: {max_force_n: 20}
          - object_in_gripper: {object: $object}
          - lift:          {height_m: 0.05}
          - plan_place:    {support: $support, object: "{obj}", grasp: "{grasp}", output: "{spot}"}
          - transport:     {grasp: "{grasp}", target: "{spot}", carry_height_m: 0.06}
          - place:         {grasp: "{grasp}", target: "{spot}"}
          - retreat:       {distance_m: 0.10}
tree:
  sequence:
    - stack_on: {object: middle, support: base}
    - stack_on: {object: top, support: middle}
    - move_home
success:
  - object_on: {object: middle, support: base}
  - object_on: {object: top, support: middle}

# yaml-language-server: $schema=../task.schema.json
task: pick_cup_recover
description: >
  pick_cup that rides out an emergency stop: after a stop it waits (up to 60 s) for an operator to
  reset it, which takes effect only once the cause is gone (a person back beyond 0.3 m, the push
  over, the link free), then tries again, at most three times in all. The task cannot reset the
  stop itself: the scene's operator does (sim/table_cup_push.yaml has one who presses reset 2 s
  after a stop), or run.acknowledge_estop() between ticks; with nobody to reset it the run ends
  with exit code 3. Run it with a person in the scene:
  bt-run tasks/pick_cup_recover.yaml --scene sim/table_cup_push.yaml
scene: ../sim/table_cup.yaml
safety: {max_force_n: 40}
tree:
  retry:
    attempts: 3
    child:
      selector:
        on_failure: [ESTOP]
        children:
          - sequence:
              - detect_object: {target: cup, output: "{cup}"}
              - plan_grasp:    {object: "{cup}", output: "{grasps}"}
              - approach:      {grasp: "{grasps}", standoff_m: 0.10}
              - close_gripper: {max_force_n: 20}
              - lift:          {height_m: 0.15}
          - sequence:
              - reset_estop: {timeout_s: 60}
              - failure: {}
success:
  - object_lifted: {object: cup, min_height_m: 0.10}

# yaml-language-server: $schema=../task.schema.json
task: pick_cup_guarded
description: >
  Pick the cup as in pick_cup, with the motions under a guard that keeps a person at least 0.5 m
  away, one retry of approach-and-close when the fingers miss, a check of what the fingers hold
  before lifting, and a 40 s budget of active time.
scene: ../sim/table_cup.yaml
safety: {max_force_n: 40, max_grip_force_n: 30}
tree:
  sequence:
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp: {object: "{cup}", output: "{grasps}"}
    - timeout:
        duration_s: 40
        child:
          guard:
            name: nobody near
            condition: {human_clear: {min_distance_m: 0.5}}
            child:
              sequence:
                - retry:
                    attempts: 2
                    child:
                      selector:
                        on_failure: [NO_CONTACT]
                        children:
                          - sequence:
                              - approach: {grasp: "{grasps}", standoff_m: 0.10}
                              - close_gripper: {max_force_n: 20}
                          # open and back off before the next attempt, then report the miss
                          - sequence:
                              - open_gripper: {}
                              - retreat: {distance_m: 0.08}
                              - failure: {reason: NO_CONTACT}
                - object_in_gripper: {object: cup}
                - lift: {height_m: 0.15}
success:
  - object_lifted: {object: cup, min_height_m: 0.12}

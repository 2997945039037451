# yaml-language-server: $schema=../task.schema.json
# Clear the table: as long as the camera sees an object outside the tray, pick the one it sees best,
# find a free spot in the tray and put it there. The loop is a retry around one round: go home (a
# clear view), then either put one object away and fail with NEXT_OBJECT to go round again, or, when
# detect_object finds nothing left (NO_OBJECT), succeed. A round that fails for any other reason
# (a slip, an uncertain estimate) is simply tried again on fresh estimates.
task: clear_table
description: Put every object on the table into the tray, one at a time, until the camera sees none left.
scene: ../sim/table_clear.yaml
safety: {max_force_n: 40}
max_sim_time_s: 400
tree:
  retry:
    attempts: 10
    child:
      sequence:
        name: one round
        children:
          - move_home
          - selector:
              on_failure: [NO_OBJECT]
              children:
                - sequence:
                    name: put one away
                    children:
                      - detect_object: {object_class: any, output: "{obj}"}
                      - plan_grasp:    {object: "{obj}", output: "{grasps}", grip_force_n: 20}
                      - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.10}
                      - close_gripper: {max_force_n: 20}
                      - lift:          {height_m: 0.05}
                      - plan_place:    {container: tray, object: "{obj}", grasp: "{grasp}", output: "{spot}"}
                      - transport:     {grasp: "{grasp}", target: "{spot}", carry_height_m: 0.10}
                      - place:         {grasp: "{grasp}", target: "{spot}"}
                      - retreat:       {distance_m: 0.10}
                      - failure:       {reason: NEXT_OBJECT}
                - success: {name: table clear}
success:
  - all_in_container: {container: tray}

# yaml-language-server: $schema=../task.schema.json
# for_each over what the camera sees: detect_objects lists the cup and the box (nearest first), and
# the child puts each away. Inside the child, detect_object re-detects the item by the name on the
# item key ("{item}" holds an ObjectEstimate), so each pick starts from a fresh estimate.
task: tray_cup_and_box
description: Put the cup and the box into the tray, one after the other, found by one camera frame.
scene: ../sim/table_clear.yaml
safety: {max_force_n: 40}
max_sim_time_s: 200
tree:
  sequence:
    - move_home
    - detect_objects: {categories: [cup, box], output: "{objects}", min_count: 2}
    - for_each:
        items: "{objects}"
        item: "{item}"
        child:
          sequence:
            name: put one away
            children:
              - move_home
              - detect_object: {target: "{item}", output: "{obj}"}
              - plan_grasp:    {object: "{obj}", output: "{grasps}", grip_force_n: 20}
              - approach:      {grasp: "{grasps}", chosen: "{grasp}", standoff_m: 0.10}
              - close_gripper: {max_force_n: 20}
              - object_in_gripper: {object: "{item}"}
              - lift:          {height_m: 0.05}
              - plan_place:    {container: tray, object: "{obj}", grasp: "{grasp}", output: "{spot}"}
              - transport:     {grasp: "{grasp}", target: "{spot}", carry_height_m: 0.10}
              - place:         {grasp: "{grasp}", target: "{spot}"}
              - retreat:       {distance_m: 0.10}
success:
  - all_in_container: {container: tray, objects: [cup, box]}

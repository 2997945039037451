# yaml-language-server: $schema=../task.schema.json
task: wipe_between_cups
description: >
  Wipe the free strip between two cups with the wipe plugin, twice, as long as nobody comes within
  0.6 m of the robot (re-checked every tick; the wipe is halted if someone does), and within 60 s
  of active time.
scene: ../sim/table_two_cups.yaml
plugins: [../plugins/wipe.py]
safety: {max_tcp_speed_mps: 0.5}
tree:
  timeout:
    duration_s: 60
    child:
      guard:
        condition: {human_clear: {min_distance_m: 0.6}}
        child:
          repeat:
            count: 2
            child:
              wipe: {x_m: [0.40, 0.60], y_m: [-0.07, 0.07], height_m: 0.03, spacing_m: 0.035, speed_mps: 0.2}
success:
  - object_at: {object: cup_a, position_m: [0.50, 0.22], tolerance_m: 0.005}

# yaml-language-server: $schema=../task.schema.json
task: pick_cup_twice
description: >
  Lift the cup and set it back down twice (a subtree of this file, used under a repeat), then
  lift it and hold it. The subtree itself uses the included pick and put_back.
scene: ../sim/table_cup.yaml
include: [lib/pick_place.yaml]
safety: {max_force_n: 40}
subtrees:
  lift_and_return:
    description: Pick an object, lift it by lift_m and set it back down.
    params:
      object: str
      lift_m: {type: float, default: 0.06}
    tree:
      sequence:
        - pick: {object: $object, lift_m: $lift_m}
        - put_back: {lower_m: 0.056}
tree:
  sequence:
    - repeat: {count: 2, child: {lift_and_return: {object: cup}}}
    - pick: {object: cup, lift_m: 0.15}
success:
  - object_lifted: {object: cup, min_height_m: 0.12}

# yaml-language-server: $schema=../../task.schema.json
description: >
  Subtrees for picking an object from the top and setting it back down, with the built-in skills.
  Include with 'include: [lib/pick_place.yaml]' from a task in tasks/.
subtrees:
  pick:
    description: Find an object, grasp it from the top, check that the fingers hold it, and lift it.
    params:
      object: {type: str, description: Name of the object in the scene.}
      lift_m: {type: float, default: 0.10, description: Height to lift by (m).}
      force_n: {type: float, default: 20.0, description: Finger force limit (N).}
      grasps: {type: key, default: "{grasps}", description: Blackboard key that receives the grasp candidates.}
      grasp: {type: key, default: "{grasp}", description: "Blackboard key that receives the grasp taken (approach's chosen one): pass it out for transport, place or handover."}
    tree:
      sequence:
        name: "pick ${object}"
        children:
          - detect_object: {target: $object, output: "{estimate}"}
          - plan_grasp: {object: "{estimate}", output: $grasps}
          # One more try from a fresh estimate when the fingers close on nothing or the object slips;
          # any other failure (unreachable, emergency stop) ends the pick at once.
          - selector:
              on_failure: [NO_CONTACT, NOT_HELD, SLIPPED]
              children:
                - grasp_and_lift: {object: $object, grasps: $grasps, grasp: $grasp, lift_m: $lift_m, force_n: $force_n}
                - sequence:
                    name: "re-detect ${object} and try again"
                    children:
                      - open_gripper: {}
                      - retreat: {distance_m: 0.10}
                      - detect_object: {target: $object, output: "{estimate}"}
                      - plan_grasp: {object: "{estimate}", output: "{grasps_again}"}
                      - grasp_and_lift: {object: $object, grasps: "{grasps_again}", grasp: $grasp, lift_m: $lift_m,
                                         force_n: $force_n}

  grasp_and_lift:
    description: Approach the best reachable grasp, close with a force limit, confirm the grasp, lift.
    params:
      object: str
      grasps: key
      grasp: {type: key, default: "{grasp}"}
      lift_m: {default: 0.10}
      force_n: {default: 20.0}
    tree:
      sequence:
        - approach: {grasp: $grasps, chosen: $grasp, standoff_m: 0.10}
        - close_gripper: {max_force_n: $force_n}
        - object_in_gripper: {object: $object}
        - lift: {height_m: $lift_m}

  put_back:
    description: >
      Lower a lifted object by lower_m (a few millimetres less than it was lifted, so that it is
      set down rather than pushed into the table), open the fingers and move up and away.
    params:
      lower_m: {type: float, default: 0.095, description: How far to lower the object (m).}
    tree:
      sequence:
        - retreat: {direction: [0, 0, -1], distance_m: $lower_m, speed_mps: 0.05, name: lower}
        - open_gripper: {}
        - retreat: {distance_m: 0.12}

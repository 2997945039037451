# yaml-language-server: $schema=../task.schema.json
task: checklist
description: >
  No robot: the control-flow nodes on blackboard values. Every reading must be below the limit,
  the mode must be one of the allowed ones, a step that fails with SKIPPED is allowed to fail, and
  a counter is set once the list is done.
blackboard:
  readings: [0.21, 0.35, 0.18]
  mode: auto
tree:
  sequence:
    - for_each:
        items: "{readings}"
        item: "{reading}"
        child: {check: {key: "{reading}", op: lt, value: 0.5, reason: OVER_LIMIT}}
    - check: {key: "{mode}", op: in, value: [auto, manual]}
    - selector:
        on_failure: [SKIPPED]
        children:
          - failure: {reason: SKIPPED}
          - success
    - parallel:
        policy: success_on_all
        children:
          - set_value: {key: "{done}", value: 3}
          - inverter: {child: {check: {key: "{mode}", op: eq, value: manual}}}
    - repeat: {count: 2, child: {check: {key: "{done}", op: ge, value: 3}}}

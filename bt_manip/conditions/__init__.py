"""Condition leaves: they look (at the gripper, the safety monitor, the blackboard), never move.

Each is SUCCESS or FAILURE within one tick, never RUNNING; use them in a ``guard``, a reactive
``sequence``/``selector`` (``memory: false``), or before a step that needs them.
"""

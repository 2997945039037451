"""Grasp planning from perceived geometry: candidates, force-closure quality, planners.

``candidates`` makes antipodal two-finger grasps for the shape models perception fits (top and side
grasps of cylinders, top grasps across a box's sides, a mug's handle); ``gripper`` is the Panda
hand's collision model for the table and point-cloud checks; ``quality`` scores a grasp by its
friction cones (antipodal angle margin, Ferrari-Canny epsilon of the grasp wrench space, and the
grip force needed to carry the object's weight); ``planners`` ranks candidates (``force_closure``)
or picks by the simple rule of the shortest graspable dimension (``heuristic``).
"""

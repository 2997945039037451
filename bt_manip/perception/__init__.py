"""Perception from the RGB-D camera: points from depth, primitive fits, object estimates.

The pipeline (``detector.detect``): take the instance mask of a segmented object, back-project its
depth pixels to world points (``points``), estimate the supporting surface from the table's points
around it, fit the shape model of the object's category (``fit``: an upright cylinder, an oriented
box, a mug's body and handle, a tray), and report pose, size and an uncertainty. Nothing here reads
the simulator's state: the input is a :class:`bt_manip.plant.camera.Frame`.
"""

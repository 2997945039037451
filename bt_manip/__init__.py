"""bt_manip: declarative behaviour-tree tasks for robot manipulation, on a pybullet plant.

Python API::

    import bt_manip
    spec = bt_manip.load_task("tasks/pick_cup.yaml")      # validated, or TaskError
    tree = bt_manip.build_tree(spec, plant=None)           # a py_trees BehaviourTree
    report = bt_manip.run_task(spec, seed=3)               # one episode on the plant
"""

from .builder import build_tree
from .errors import TaskError
from .registry import Registry, default_registry
from .runner import run_task
from .spec.base import BBRead, BBWrite, NodeSpec, Spec
from .spec.loader import load_task

__all__ = [
    "load_task", "build_tree", "run_task", "Registry", "default_registry", "TaskError",
    "NodeSpec", "Spec", "BBRead", "BBWrite",
]
__version__ = "0.1.0"

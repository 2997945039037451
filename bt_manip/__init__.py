"""bt_manip: declarative behaviour-tree tasks for robot manipulation, on a pybullet plant.

Python API::

    import bt_manip
    spec = bt_manip.load_task("tasks/pick_cup.yaml")      # validated, or TaskError
    tree = bt_manip.build_tree(spec, plant=None)           # a py_trees BehaviourTree
    report = bt_manip.run_task(spec, seed=3)               # one episode on the plant
"""

import os as _os
import sys as _sys


def _import_pybullet_quietly() -> None:
    """Import pybullet once with its C-level "pybullet build time" banner kept off stderr, so that
    ``bt validate`` and friends print only what they mean. Later ``import pybullet`` is cached."""
    try:
        fd = _sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # stderr replaced by an object without a file
        import pybullet  # noqa: F401
        return
    _sys.stderr.flush()
    saved = _os.dup(fd)
    devnull = _os.open(_os.devnull, _os.O_WRONLY)
    try:
        _os.dup2(devnull, fd)
        import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, fd)
        _os.close(saved)
        _os.close(devnull)


_import_pybullet_quietly()

from .builder import build_tree  # noqa: E402
from .errors import TaskError  # noqa: E402
from .registry import Registry, default_registry  # noqa: E402
from .runner import run_task  # noqa: E402
from .spec.base import BBRead, BBWrite, NodeSpec, Spec  # noqa: E402
from .spec.loader import load_task  # noqa: E402

__all__ = [
    "load_task", "build_tree", "run_task", "Registry", "default_registry", "TaskError",
    "NodeSpec", "Spec", "BBRead", "BBWrite",
]
__version__ = "0.1.0"

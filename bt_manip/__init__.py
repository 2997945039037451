"""bt_manip: declarative behaviour-tree tasks for robot manipulation, on a pybullet plant.

Python API::

    import bt_manip
    spec = bt_manip.load_task("tasks/pick_cup.yaml")      # validated, or TaskError
    tree = bt_manip.build_tree(spec, plant=None)           # a py_trees BehaviourTree
    report = bt_manip.run_task(spec, seed=3)               # one episode on the plant
"""

import os as _os
import sys as _sys

# One BLAS thread unless the user chose otherwise: the plant's matrices are tiny (a 6x7 Jacobian),
# OpenBLAS's thread pool only costs its start-up (~0.1 s of CPU per process), and evaluation
# workers are already one per core. (Read when numpy is first imported, so set before it is.)
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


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

from .errors import TaskError  # noqa: E402

#: The public names and the modules they live in, imported on first use (PEP 562): ``bt validate``
#: never imports the runner, nor ``bt run`` the schema tools, for a name it does not use.
_LAZY = {
    "load_task": ".spec.loader", "build_tree": ".builder", "run_task": ".runner", "Registry": ".registry",
    "default_registry": ".builtin", "NodeSpec": ".spec.base", "Spec": ".spec.base", "BBRead": ".spec.base",
    "BBWrite": ".spec.base",
}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "load_task", "build_tree", "run_task", "Registry", "default_registry", "TaskError",
    "NodeSpec", "Spec", "BBRead", "BBWrite",
]
__version__ = "0.1.0"

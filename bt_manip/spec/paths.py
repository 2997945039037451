"""Where the paths written in task, library and scene files may point.

A task names other files: a scene, includes, plugins; a scene names URDF files. Each must stay
inside an *allowed tree*, so that a task from elsewhere cannot make the loader read (or, for a
plugin, import) any file on the disk:

* the task's project: the nearest directory above the file that holds ``pyproject.toml`` or
  ``.git`` (the task file's own directory when there is none);
* the project of the current directory (found the same way), where the command is run;
* bt_manip's own project (found the same way from the package): its stock scenes (``sim/``), its
  subtree library (``tasks/lib``) and its example plugins;
* every directory listed in the environment variable :data:`ALLOW_ENV` (separated by ``:``), and
  every ``--allow-path DIR`` given to ``bt validate`` / ``bt schema``;
* for URDF files only: pybullet_data, where the stock models live.

Paths are compared after resolving symbolic links: a link inside the tree to a file outside it is
outside. A file named on the command line (``--scene``) is the user's own choice and not limited.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

#: Environment variable: more directories that files may name (``os.pathsep``-separated).
ALLOW_ENV = "BT_MANIP_ALLOW_PATHS"
#: Files that mark a project's top directory.
PROJECT_MARKERS = ("pyproject.toml", ".git")

#: Directories added for this process by ``--allow-path`` (the command line sets them).
_extra: list[Path] = []


def project_root(start: Path) -> Path:
    """The nearest directory from ``start`` up that holds a project marker; ``start`` without one."""
    start = start.resolve()
    for d in (start, *start.parents):
        if any((d / m).exists() for m in PROJECT_MARKERS):
            return d
    return start


def allow(dirs: Iterable[str | Path]) -> None:
    """Add directories to the allowed trees of this process (``--allow-path``)."""
    for d in dirs:
        _extra.append(Path(d).resolve())


def allowed_roots(file: Path) -> list[Path]:
    """The trees the paths written in ``file`` may point into."""
    roots = [project_root(file.parent), project_root(Path.cwd()), project_root(Path(__file__).parent.parent)]
    roots += [Path(d).resolve() for d in os.environ.get(ALLOW_ENV, "").split(os.pathsep) if d]
    roots += _extra
    out: list[Path] = []
    for r in roots:
        if r not in out:
            out.append(r)
    return out


def inside(target: Path, roots: Iterable[Path]) -> bool:
    real = target.resolve()
    return any(real == r or r in real.parents for r in roots)


def escape_problem(target: Path, file: Path, what: str) -> str | None:
    """Why ``target`` (named in ``file``) may not be read, or None when it is inside an allowed tree."""
    roots = allowed_roots(file)
    if inside(target, roots):
        return None
    shown = ", ".join(str(r) for r in roots)
    return (f"{what} {target.resolve()} is outside the allowed directories ({shown}); files may only name "
            f"files of their own project: allow another directory with --allow-path DIR or {ALLOW_ENV}")

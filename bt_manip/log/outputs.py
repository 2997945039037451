"""Output files of a run held by one run at a time: advisory locks (``fcntl.flock``).

A recording, a trace and an MCAP bag are written as the run goes, so they cannot be written to a
temporary file and renamed at the end (a run cut short would leave nothing at the path asked
for). Instead a run takes an exclusive lock on each of them before it starts, and holds it until
the process exits; a second run given the same path is refused (exit 2) instead of the two
writing through each other. Reports are written whole and atomically
(:func:`bt_manip.runner.write_report`) and need no lock. Locks are advisory: they keep bt_manip
runs apart, not other programs.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import TaskError

try:
    import fcntl
except ImportError:  # not on POSIX: no locks
    fcntl = None  # type: ignore[assignment]

#: Held locks: resolved path -> (fd, whether this process created the file).
_HELD: dict[str, tuple[int, bool]] = {}


def lock_output(flag: str, path: str | Path, *, directory: bool = False) -> None:
    """Take the lock on ``path`` (a file, created empty if missing; or a directory), or raise
    :class:`TaskError` naming ``flag`` when another process holds it."""
    if fcntl is None:
        return
    p = Path(path)
    key = str(p.resolve())
    if key in _HELD:
        return
    if directory:
        p.mkdir(parents=True, exist_ok=True)
        fd, created = os.open(p, os.O_RDONLY), False
    else:
        p.parent.mkdir(parents=True, exist_ok=True)
        created = not p.exists()
        fd = os.open(p, os.O_WRONLY | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise TaskError.at(None, flag, f"{path} is being written by another run (it holds the lock on it); "
                                       "give this run another path") from None
    os.set_inheritable(fd, False)
    _HELD[key] = (fd, created)


def release_outputs(remove_unwritten: bool = False) -> None:
    """Release every lock. With ``remove_unwritten`` (the run never started, e.g. its task did
    not fit the scene), a file this process created for the lock and that is still empty is
    removed again."""
    for key, (fd, created) in list(_HELD.items()):
        try:
            if remove_unwritten and created and os.path.isfile(key) and os.path.getsize(key) == 0:
                os.unlink(key)
        except OSError:
            pass
        os.close(fd)
        del _HELD[key]

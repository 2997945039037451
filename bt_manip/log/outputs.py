"""Output files of a run held by one run at a time: advisory locks (``fcntl.flock``).

A recording, a trace and an MCAP bag are written as the run goes, so they cannot be written to a
temporary file and renamed at the end (a run cut short would leave nothing at the path asked
for). Instead a run takes an exclusive lock on each of them before it starts, and holds it until
the process exits; a second run given the same path is refused (exit 2) instead of the two
writing through each other. Reports are written whole and atomically
(:func:`bt_manip.runner.write_report`) and need no lock. Locks are advisory: they keep bt_manip
runs apart, not other programs. :func:`check_output` checks before a run that a path can be
written at all.
"""

from __future__ import annotations

import errno
import os
import tempfile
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


def check_output(flag: str, path: str | Path, directory: bool = False) -> None:
    """Raise :class:`TaskError` (exit 2) unless ``path`` can be written: a file (or, with
    ``directory``, a directory to put files in), creating the missing parent directories.

    Nothing is left behind: an existing file is opened for appending and closed unchanged; a new
    one is tried as a temporary file in the deepest directory that exists.
    """
    p = Path(path)

    def fail(reason: str) -> TaskError:
        return TaskError.at(None, flag, f"cannot write {path}: {reason}")

    if str(path) == "":
        raise fail("the path is empty")
    if p.exists():
        if directory and not p.is_dir():
            raise fail("it exists and is not a directory")
        if not directory and p.is_dir():
            raise fail("it is a directory")
    anc = p if directory else p.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise fail(f"{anc} is not a directory")
    try:
        if p.exists() and not directory:
            open(p, "ab").close()
        else:
            with tempfile.NamedTemporaryFile(dir=anc, prefix=".bt-write-check-"):
                pass
    except OSError as exc:
        if exc.errno == errno.ENOENT:  # e.g. /proc: the directory exists but takes no new files
            raise fail(f"cannot create files in {anc}") from None
        where = "" if p.exists() or anc == (p if directory else p.parent) else f" (in {anc})"
        raise fail(f"{exc.strerror or exc}{where}") from None

"""Entry points. Exit codes: 0 success, 1 task failed, 2 invalid input, 3 emergency stop, 4 an
output (report, recording, trace, MCAP) could not be written completely, 70 internal error (a bug
in bt_manip), 130 / 143 interrupted by SIGINT / SIGTERM (README, "Exit codes")."""

from __future__ import annotations

import argparse
import os
import sys
import traceback

from ..errors import TaskError
from ..runner import EXIT_INTERNAL, EXIT_OUTPUT, EXIT_SIGINT, EXIT_SIGTERM, OutputError
from . import eval_cmd, run_cmd, schema_cmd, show_cmd, skills_cmd, validate_cmd
from .common import print_error

COMMANDS = {
    "run": run_cmd,
    "validate": validate_cmd,
    "show": show_cmd,
    "skills": skills_cmd,
    "schema": schema_cmd,
    "eval": eval_cmd,
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bt", description="Behaviour-tree manipulation tasks on a pybullet plant.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.commands = {name: mod.add_parser(sub, name) for name, mod in COMMANDS.items()}  # type: ignore[attr-defined]
    return parser


def version() -> str:
    """The installed distribution's version (the source tree's when it is not installed)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("bt_manip")
    except PackageNotFoundError:
        from .. import __version__

        return __version__


def _dispatch(argv: list[str] | None, prog_prefix: list[str] | None = None) -> int:
    parser = build_parser()
    args_in = list(sys.argv[1:] if argv is None else argv)
    if prog_prefix and args_in[:1] in (["--version"], ["-V"]):
        print(f"bt-run {version()}")
        return 0
    args, extra = parser.parse_known_args((prog_prefix or []) + args_in)
    if extra:  # reported by the command's own parser, so its usage is shown (not the top-level one)
        sub = parser.commands[args.command]
        if prog_prefix:
            sub.prog = "bt-run"
        sub.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return int(COMMANDS[args.command].main(args) or 0)
    except TaskError as exc:
        print_error(exc)
        return 2
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_OUTPUT
    except KeyboardInterrupt as exc:
        name = exc.args[0] if exc.args else "SIGINT"
        print(f"interrupted ({name})", file=sys.stderr)
        return EXIT_SIGTERM if name == "SIGTERM" else EXIT_SIGINT
    except BrokenPipeError:
        return 0
    except Exception as exc:  # an internal error: say so plainly; the trace only on request
        print(f"internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("BT_MANIP_DEBUG"):
            traceback.print_exc()
        else:
            print("(set BT_MANIP_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


def main(argv: list[str] | None = None) -> int:
    """``bt COMMAND ...``"""
    return _dispatch(argv)


def run_main(argv: list[str] | None = None) -> int:
    """``bt-run TASK ...``, the same as ``bt run TASK ...``."""
    return _dispatch(argv, ["run"])


def _exit(code: int) -> None:
    """Exit with ``code``. After a signal the process ends at once, once its output is flushed:
    the report and logs are written and closed by then, and the interpreter's teardown (threads of
    native libraries, module cleanup) can take most of a second on a loaded machine."""
    if code in (EXIT_SIGINT, EXIT_SIGTERM):
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    sys.exit(code)


def console_main() -> None:
    _exit(main())


def console_run_main() -> None:
    _exit(run_main())

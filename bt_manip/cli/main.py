"""Entry points. Exit codes: 0 success, 1 task failed, 2 invalid input, 3 emergency stop."""

from __future__ import annotations

import argparse
import os
import sys
import traceback

from ..errors import TaskError
from . import run_cmd, schema_cmd, show_cmd, skills_cmd, validate_cmd
from . import eval_cmd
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
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.commands = {name: mod.add_parser(sub, name) for name, mod in COMMANDS.items()}  # type: ignore[attr-defined]
    return parser


def _dispatch(argv: list[str] | None, prog_prefix: list[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args((prog_prefix or []) + list(sys.argv[1:] if argv is None else argv))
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
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # an internal error: say so plainly; the trace only on request
        print(f"internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("BT_MANIP_DEBUG"):
            traceback.print_exc()
        else:
            print("(set BT_MANIP_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    """``bt COMMAND ...``"""
    return _dispatch(argv)


def run_main(argv: list[str] | None = None) -> int:
    """``bt-run TASK ...``, the same as ``bt run TASK ...``."""
    return _dispatch(argv, ["run"])


def console_main() -> None:
    sys.exit(main())


def console_run_main() -> None:
    sys.exit(run_main())

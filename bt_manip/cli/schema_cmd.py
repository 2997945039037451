"""``bt schema [-o FILE] [--task T ...] [--scene]``: the JSON schema of task files (generated from the
registry and the subtrees of the files given) or of scene files."""

from __future__ import annotations

import json
from pathlib import Path

from ..log.outputs import check_output
from ..plugins import base_registry
from ..schema import task_schema


def add_parser(sub, name):
    p = sub.add_parser(name, help="write the JSON schema of task files (for editors)")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    p.add_argument("--task", metavar="TASK", action="append",
                   help="include the plugins and subtrees of this task or library file, or of every one under "
                        "this directory; repeatable (plugins are read without running them unless "
                        "--trust-plugins). task.schema.json is made with --task tasks")
    p.add_argument("--scene", action="store_true", help="the schema of scene files instead (scene.schema.json)")
    from .validate_cmd import add_trust_flags

    add_trust_flags(p)
    return p


def _files(task: str) -> list[Path]:
    """``task`` itself, or the task and library files under a directory (scene files left out)."""
    from .validate_cmd import is_scene

    p = Path(task)
    if not p.is_dir():
        return [p]
    return [f for f in sorted(p.rglob("*.yaml")) if not is_scene(f)]


def registry_and_subtrees(task: str | list[str] | None, *, trust_plugins: bool = True):
    """The registry (with the plugins of the tasks) and the subtree parameters, by name, of the task
    and library files given (a directory: every one under it)."""
    if task is None:
        return base_registry(), None
    from ..spec.loader import is_library, load_library, load_task_library

    tasks = [task] if isinstance(task, str) else list(task)
    registry, subtrees = None, {}
    for t in tasks:
        for f in _files(t):
            if is_library(f):
                reg, subs = base_registry(), load_library(f).described
            else:
                reg, subs = load_task_library(f, trust_plugins=trust_plugins)
            if registry is None:
                registry = reg
            else:
                registry.add_missing(reg)
            for name, info in subs.items():
                known = subtrees.setdefault(name, info)
                if known.get("signature") != info.get("signature"):  # two files, two definitions
                    subtrees[name] = dict(known, conflict=True)
    return registry or base_registry(), subtrees


def schema_text(task: str | list[str] | None = None, *, trust_plugins: bool = False) -> str:
    registry, subtrees = registry_and_subtrees(task, trust_plugins=trust_plugins)
    return json.dumps(task_schema(registry, subtrees), indent=2, default=str) + "\n"


def scene_schema_text() -> str:
    from ..schema import scene_schema

    return json.dumps(scene_schema(), indent=2, default=str) + "\n"


def main(args) -> int:
    from .validate_cmd import apply_trust_flags

    apply_trust_flags(args)
    if args.output:
        check_output("-o", args.output)
    text = scene_schema_text() if args.scene else schema_text(args.task, trust_plugins=args.trust_plugins)
    if args.output:
        from ..runner import OutputError, write_atomic

        try:
            write_atomic(args.output, text.encode("utf-8"))  # an editor never reads half a schema
        except OSError as exc:
            raise OutputError(f"-o: cannot write {args.output}: {exc.strerror or exc} (the file is unchanged)") from None
        print(f"wrote {args.output}")
    else:
        print(text, end="")
    return 0

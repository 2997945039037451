"""``bt validate FILE...``: load and check task files, library files and scene files; nothing runs.

A task's plugin files are read without running them (their kinds and literal field types and
ranges are checked, see :mod:`bt_manip.spec.plugin_ast`); ``--trust-plugins`` imports them to
check everything, their own validators too. ``--allow-path DIR`` lets files name files under DIR
(see :mod:`bt_manip.spec.paths`)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import TaskError
from ..spec.loader import is_library, load_library, load_task, top_level_keys
from .common import print_error


def add_parser(sub, name):
    p = sub.add_parser(name, help="check task files (or library files for include:, or scene files) "
                                  "without running them")
    p.add_argument("tasks", nargs="+", metavar="FILE",
                   help="task, library or scene YAML files (a scene file has 'scene' and no 'tree')")
    add_trust_flags(p)
    return p


def add_trust_flags(p) -> None:
    """``--trust-plugins`` and ``--allow-path`` (bt validate, bt schema)."""
    p.add_argument("--trust-plugins", action="store_true",
                   help="import the task's plugin files to check their nodes fully (runs their code); "
                        "without it they are read, not run")
    p.add_argument("--allow-path", action="append", default=[], metavar="DIR",
                   help="let task, library and scene files name files (plugins, includes, scenes, URDFs) "
                        "under DIR as well as in their own project; repeatable")


def apply_trust_flags(args) -> None:
    from ..spec.paths import allow

    allow(getattr(args, "allow_path", []) or [])


def is_scene(path: str | Path) -> bool:
    """True for a scene file: a top-level ``scene`` key and no ``tree`` or ``task``.

    Any problem reading the file gives False: :func:`load_task` then reports it.
    """
    keys = top_level_keys(path)
    return "scene" in keys and not keys & {"task", "tree"}


def scene_summary(path: str) -> str:
    """``ok: FILE (scene NAME: objects ...; camera WxH; humans ...; handover partner ...)``; raises
    :class:`TaskError` when the scene is invalid."""
    from ..plant.scene import load_scene

    try:
        spec = load_scene(path).spec
    except TaskError as exc:  # every problem, in file order
        raise TaskError(sorted(exc.diagnostics, key=lambda d: (d.pos.line, d.pos.col) if d.pos else (0, 0))) from None
    objs = ", ".join(o.name if o.perceived else f"{o.name} (not perceived)" for o in spec.objects) or "-"
    parts = [f"objects {objs}", f"camera {spec.camera.width_px}x{spec.camera.height_px}",
             f"humans {', '.join(h.name for h in spec.humans) or '-'}",
             f"handover partner {spec.handover_partner.behaviour if spec.handover_partner else '-'}"]
    if spec.obstacles:
        parts.append(f"obstacles {', '.join(o.name for o in spec.obstacles)}")
    return f"ok: {path} (scene {spec.scene}: {'; '.join(parts)})"


def main(args) -> int:
    apply_trust_flags(args)
    trust = bool(getattr(args, "trust_plugins", False))
    bad = 0
    for path in args.tasks:
        try:
            if is_scene(path):
                print(scene_summary(path))
                continue
            if is_library(path):
                lib = load_library(path)
                names = ", ".join(lib.subtrees.values()) or "none"
                print(f"ok: {path} (library: subtrees {names}; bodies are checked where a task uses them)")
                continue
            spec = load_task(path, trust_plugins=trust)
        except TaskError as exc:
            print_error(exc)
            bad += 1
            continue
        n = sum(1 for _ in spec.tree.walk())
        extra = []
        if spec.subtrees:
            extra.append(f"subtrees {', '.join(spec.subtrees)}")
        if spec.plugins:
            extra.append(f"{len(spec.plugins)} plugin{'s' if len(spec.plugins) > 1 else ''}")
            if not trust:
                from ..spec.plugin_ast import is_static

                static = [n for n in spec.tree.walk() if is_static(type(n))]
                kinds = sorted({n.kind for n in static if getattr(type(n), "static_fields_known", True)})
                opaque = sorted({n.kind for n in static} - set(kinds))
                if kinds:
                    extra.append(f"plugin nodes {', '.join(kinds)} checked from the plugin's source without "
                                 "running it (its own validators not run; --trust-plugins runs them)")
                if opaque:
                    extra.append(f"the fields of plugin nodes {', '.join(opaque)} were NOT checked: they cannot be "
                                 "read from the source (--trust-plugins imports the plugin to check them)")
        print(f"ok: {path} ({spec.task}: {n} nodes{'; ' + '; '.join(extra) if extra else ''})")
    from ..plugins import base_registry

    for d in base_registry().broken:  # left out; only tasks using their kinds fail
        print(f"warning: {d}", file=sys.stderr)
    if bad:
        print(f"{bad} of {len(args.tasks)} files are invalid", file=sys.stderr)
        return 2
    return 0

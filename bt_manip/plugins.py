"""Plugins: Python files (or installed packages) that register node kinds and success criteria.

A plugin is a module with a function ``register(registry)`` that calls the same
:meth:`bt_manip.registry.Registry.register` as :mod:`bt_manip.builtin`::

    def register(registry):
        registry.register("wipe", WipeSpec, Wipe, motion=True)

Two ways to load one, and no other (nothing is ever imported from the current directory):

* a task lists plugin files, relative to the task file: ``plugins: [../plugins/wipe.py]``;
* an installed distribution declares an entry point in the group ``bt_manip.skills``
  (``[project.entry-points."bt_manip.skills"] wipe = "my_pkg.wipe"``, a module with
  ``register``, or ``"my_pkg.wipe:register"``); these are available to every task.

A plugin that cannot be found, fails to import, has no ``register``, raises in it, or registers a
name that is taken is invalid input: exit code 2, with the plugin's file named.

Trust. A task's plugin file must lie inside the task's project (see :mod:`bt_manip.spec.paths`);
``bt validate`` and ``bt schema --task`` read it without running it
(:mod:`bt_manip.spec.plugin_ast`) unless ``--trust-plugins`` is given; ``bt run`` and ``bt eval``
import it. An installed entry point that fails to load does not stop anything that does not use
it: it is recorded in :attr:`Registry.broken` and named in the error of a task that uses a node
kind nobody registered.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from .errors import Diagnostic, SourcePos
from .registry import Registry, RegistryError

ENTRY_POINT_GROUP = "bt_manip.skills"

#: Imported plugin files by (resolved path, mtime, size): loading a task twice imports once.
_modules: dict[tuple[str, int, int], ModuleType] = {}


class PluginProblem(Exception):
    """Why a plugin could not be loaded (turned into a positioned diagnostic by the caller)."""


def _where_in(exc: BaseException, file: str) -> str:
    """' (line N of FILE)' for the deepest traceback frame inside ``file``, or ''."""
    if isinstance(exc, SyntaxError) and exc.filename == file and exc.lineno:
        return f" (line {exc.lineno} of {file})"
    line = None
    for fs in traceback.extract_tb(exc.__traceback__):
        if fs.filename == file:
            line = fs.lineno
    return f" (line {line} of {file})" if line else ""


def import_plugin_file(path: Path) -> ModuleType:
    """Import one plugin file under a private module name; raise :class:`PluginProblem`."""
    real = path.resolve()
    st = real.stat()
    key = (str(real), st.st_mtime_ns, st.st_size)
    if key in _modules:
        return _modules[key]
    digest = hashlib.sha1(str(real).encode()).hexdigest()[:10]
    name = f"bt_manip_plugin_{real.stem}_{digest}"
    spec = importlib.util.spec_from_file_location(name, real)
    if spec is None or spec.loader is None:
        raise PluginProblem("is not an importable Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # pydantic and dataclasses resolve annotations through sys.modules
    try:
        spec.loader.exec_module(module)
    except KeyboardInterrupt:
        sys.modules.pop(name, None)
        raise
    except BaseException as exc:  # noqa: BLE001 - any failure of user code (even sys.exit) is a plugin problem
        sys.modules.pop(name, None)
        raise PluginProblem(f"failed to import: {type(exc).__name__}: {exc}{_where_in(exc, str(real))}") from None
    _modules[key] = module
    return module


def call_register(registry: Registry, register: Callable[..., Any], source: str, file: str | None) -> None:
    """Run a plugin's ``register(registry)`` with registrations attributed to ``source``."""
    if not callable(register):
        raise PluginProblem("has a 'register' that is not a function")
    before = registry.current_source
    registry.current_source = source
    try:
        register(registry)
    except RegistryError as exc:
        raise PluginProblem(f"register() refused: {exc}") from None
    except Exception as exc:  # noqa: BLE001
        where = _where_in(exc, file) if file else ""
        raise PluginProblem(f"register() raised {type(exc).__name__}: {exc}{where}") from None
    finally:
        registry.current_source = before


def load_plugin_file(registry: Registry, path: Path, display: str) -> None:
    """Import ``path`` and call its ``register(registry)``; raise :class:`PluginProblem`."""
    if path.suffix != ".py":
        raise PluginProblem("is not a Python file (.py)")
    module = import_plugin_file(path)
    register = getattr(module, "register", None)
    if register is None:
        raise PluginProblem("defines no function register(registry)")
    call_register(registry, register, display, str(path.resolve()))


def load_task_plugins(
    registry: Registry, items: list[Any], task_file: Path, pos_of: Callable[[int], SourcePos | None],
    *, trust: bool = True,
) -> tuple[list[str], list[Diagnostic]]:
    """Load the plugin files a task lists (``plugins:``), relative to the task file.

    With ``trust`` each is imported and its ``register`` run; without, it is read without running
    it (:func:`bt_manip.spec.plugin_ast.register_static`). Returns the resolved paths loaded and
    one diagnostic per plugin that failed, positioned at the task line that lists it.
    """
    from .spec.paths import escape_problem
    from .spec.plugin_ast import StaticProblem, register_static

    loaded: list[str] = []
    errors: list[Diagnostic] = []
    for i, item in enumerate(items):
        where = f"plugins[{i}]"
        if not isinstance(item, str) or not item:
            errors.append(Diagnostic(pos_of(i), where, f"expected a plugin file path (got {item!r})"))
            continue
        path = task_file.parent / item
        real = path.resolve()
        if not real.is_file():
            errors.append(Diagnostic(pos_of(i), where, f"plugin file not found: {item} (tried {real})"))
            continue
        if str(real) in loaded:
            errors.append(Diagnostic(pos_of(i), where, f"plugin {item} is listed twice"))
            continue
        escape = escape_problem(real, task_file, "plugin file")
        if escape:
            errors.append(Diagnostic(pos_of(i), where, escape))
            continue
        if real.suffix != ".py":
            errors.append(Diagnostic(pos_of(i), where, f"plugin {item} ({real}) is not a Python file (.py)"))
            continue
        try:
            if trust:
                load_plugin_file(registry, path, item)
            else:
                registry.unrun = registry.unrun + (item,)
                register_static(registry, real, item)
        except (PluginProblem, StaticProblem) as exc:
            errors.append(Diagnostic(pos_of(i), where, f"plugin {item} ({real}) {exc}"))
            continue
        loaded.append(str(real))
    return loaded, errors


def load_entry_points(registry: Registry) -> list[Diagnostic]:
    """Register every plugin of the entry-point group ``bt_manip.skills``.

    One that fails (to import, to register) is left out and returned as a diagnostic, also kept
    in ``registry.broken``: only a task that uses a kind it would have registered fails (with the
    plugin's error named), not every command."""
    errors = []
    try:
        eps = sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
    except Exception as exc:  # noqa: BLE001 - broken metadata of some installed distribution
        eps = []
        errors.append(Diagnostic(None, "plugins", f"cannot list the entry points {ENTRY_POINT_GROUP}: "
                                                  f"{type(exc).__name__}: {exc}"))
    for ep in eps:
        dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
        label = f"entry point '{ep.name} = {ep.value}' (group {ENTRY_POINT_GROUP}, distribution {dist})"
        try:
            obj = ep.load()
        except BaseException as exc:  # noqa: BLE001 - even sys.exit in a plugin leaves the others usable
            if isinstance(exc, KeyboardInterrupt):
                raise
            errors.append(Diagnostic(None, "plugins", f"{label} failed to import: {type(exc).__name__}: {exc}"))
            continue
        file = getattr(obj, "__file__", None) or getattr(sys.modules.get(getattr(obj, "__module__", "")), "__file__", None)
        register = getattr(obj, "register", None) if isinstance(obj, ModuleType) else obj
        if register is None:
            errors.append(Diagnostic(None, "plugins", f"{label} ({file}) defines no function register(registry)"))
            continue
        trial = registry.copy()  # a register() that fails part-way leaves none of its kinds
        try:
            call_register(trial, register, f"entry point {ep.name} ({dist})", file)
        except PluginProblem as exc:
            errors.append(Diagnostic(None, "plugins", f"{label} ({file}) {exc}"))
            continue
        registry.adopt(trial)
    registry.broken = registry.broken + tuple(errors)
    return errors


def base_registry() -> Registry:
    """Built-in kinds plus every installed entry-point plugin that loads: what every task starts
    from. Entry points that fail are in ``registry.broken``."""
    from .builtin import default_registry

    reg = default_registry()
    load_entry_points(reg)
    return reg

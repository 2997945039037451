"""The one table of node kinds: kind -> (spec model, behaviour, motion or not).

Built-in kinds are registered by :func:`bt_manip.builtin.register_builtins` through the same
:meth:`Registry.register` that plugins call from their ``register(registry)`` function, and
:func:`bt_manip.builtin.default_registry` is the table holding them. Nothing is registered as an
import side effect, and this module imports no node module.

Behaviour constructors by category (the category comes from the spec model):

* leaf:      ``behaviour(spec, ctx)``
* decorator: ``behaviour(spec, ctx, child)``
* composite: ``behaviour(spec, ctx, children)``

where ``ctx`` is a :class:`bt_manip.context.NodeContext`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from .spec.base import NodeSpec


class RegistryError(ValueError):
    """A registration that cannot be accepted (name taken, wrong types)."""


@dataclass(frozen=True)
class NodeType:
    kind: str
    spec: type[NodeSpec]
    behaviour: Callable[..., Any]
    motion: bool
    source: str
    doc: str

    @property
    def category(self) -> str:
        return self.spec.category


@dataclass(frozen=True)
class CriterionType:
    kind: str
    spec: type[BaseModel]
    evaluate: Callable[..., Any]
    source: str
    doc: str


def _doc(obj: Any) -> str:
    return inspect.cleandoc(obj.__doc__ or "").strip()


class Registry:
    """Node kinds and success-criterion kinds known to one loader/builder."""

    def __init__(self) -> None:
        self._nodes: dict[str, NodeType] = {}
        self._criteria: dict[str, CriterionType] = {}
        #: Where registrations come from right now ('builtin' or a plugin file); set by loaders.
        self.current_source = "builtin"
        #: Installed entry-point plugins that failed to load (diagnostics); tasks that use a kind
        #: nobody registered name them.
        self.broken: tuple = ()
        #: Plugin files read without running them (``bt validate``), for the unknown-kind message.
        self.unrun: tuple[str, ...] = ()

    def copy(self) -> "Registry":
        """A new registry with the same entries (plugins of one task do not leak into another)."""
        out = Registry()
        out._nodes = dict(self._nodes)
        out._criteria = dict(self._criteria)
        out.broken = self.broken
        out.unrun = self.unrun
        return out

    def add_missing(self, other: "Registry") -> None:
        """Take the entries of ``other`` whose names this registry does not have."""
        for kind, nt in other._nodes.items():
            self._nodes.setdefault(kind, nt)
        for kind, ct in other._criteria.items():
            self._criteria.setdefault(kind, ct)

    def adopt(self, other: "Registry") -> None:
        """Take every entry of ``other`` (a copy of this registry that a plugin registered into)."""
        self._nodes = dict(other._nodes)
        self._criteria = dict(other._criteria)

    # -- nodes -----------------------------------------------------------------------------
    def register(
        self,
        kind: str,
        spec: type[NodeSpec],
        behaviour: Callable[..., Any],
        *,
        motion: bool = False,
    ) -> None:
        """Register a node kind. ``motion=True`` makes the builder wrap it in a Safety decorator.

        ``kind`` is the YAML key (``close_gripper``); ``spec`` a :class:`NodeSpec` subclass with
        ``extra="forbid"``; ``behaviour`` the class (or factory) the builder calls.
        """
        if not isinstance(kind, str) or not kind.isidentifier() or kind != kind.lower():
            raise RegistryError(f"node kind {kind!r} must be a lower_snake_case identifier")
        if kind in self._nodes:
            prev = self._nodes[kind].source
            raise RegistryError(f"node kind '{kind}' is already registered (by {prev})")
        if kind in self._criteria:
            raise RegistryError(f"'{kind}' is already a success criterion")
        if not (isinstance(spec, type) and issubclass(spec, NodeSpec)):
            raise RegistryError(f"spec for '{kind}' must be a subclass of bt_manip.NodeSpec")
        if spec.model_config.get("extra") != "forbid":
            raise RegistryError(f"spec for '{kind}' must forbid unknown keys (extra='forbid')")
        if not callable(behaviour):
            raise RegistryError(f"behaviour for '{kind}' must be callable")
        if motion and spec.category != "leaf":
            raise RegistryError(f"'{kind}': only leaves can be motion nodes")
        self._nodes[kind] = NodeType(
            kind, spec, behaviour, bool(motion), self.current_source, _doc(behaviour) or _doc(spec)
        )

    def get(self, kind: str) -> NodeType | None:
        return self._nodes.get(kind)

    def kinds(self) -> list[str]:
        return sorted(self._nodes)

    def nodes(self) -> list[NodeType]:
        return [self._nodes[k] for k in self.kinds()]

    def __contains__(self, kind: str) -> bool:
        return kind in self._nodes

    # -- success criteria ------------------------------------------------------------------
    def register_criterion(
        self, kind: str, spec: type[BaseModel], evaluate: Callable[..., Any]
    ) -> None:
        """Register a success criterion: ``evaluate(spec, plant) -> (ok, measured)``."""
        if kind in self._criteria or kind in self._nodes:
            raise RegistryError(f"'{kind}' is already registered")
        if spec.model_config.get("extra") != "forbid":
            raise RegistryError(f"criterion spec for '{kind}' must forbid unknown keys")
        self._criteria[kind] = CriterionType(kind, spec, evaluate, self.current_source, _doc(evaluate))

    def criterion(self, kind: str) -> CriterionType | None:
        return self._criteria.get(kind)

    def criteria(self) -> list[CriterionType]:
        return [self._criteria[k] for k in sorted(self._criteria)]


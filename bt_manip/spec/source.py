"""Where a value of the task came from: positions through subtree parameters and includes.

A :class:`Src` is a view of one YAML document as the loader sees it while it parses one subtree use
(or the task's own tree). Parameter substitution replaces some values of a subtree body with values
written elsewhere (at the use site, or as a parameter default); a ``Src`` remembers those places, so
that every position it reports is the place where the value was actually written, and every message
says in which subtree use it happened.

Blackboard keys are scoped the same way: a key written literally in a subtree body belongs to that
use (``pick@1/est``); a key that came in through a parameter belongs to the scope it was written in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import Diagnostic, SourcePos
from ..yamlpos import Doc, Path_


@dataclass(frozen=True)
class UseSite:
    """One use of a subtree: its name, where it is written, and its path in the task tree."""

    subtree: str
    pos: SourcePos
    path: str


@dataclass(frozen=True)
class Origin:
    """A substituted value: where it was written, for which parameter, and its key scope."""

    src: "Src"
    path: Path_
    param: str
    scope: str
    #: 'argument' (given at the use site) or 'default' (the parameter's default).
    how: str


@dataclass
class Src:
    """A document as seen from one subtree use (or from the task's own tree)."""

    doc: Doc
    #: Key scope of blackboard keys written literally in this view: '' for the task, 'pick@1/' ...
    scope: str = ""
    #: Document paths whose value was replaced by a parameter's value.
    subst: dict[Path_, Origin] = field(default_factory=dict)
    use: UseSite | None = None

    @property
    def file(self) -> str:
        return self.doc.file

    def origin(self, path: Path_) -> tuple[Origin | None, Path_]:
        """The substitution that ``path`` lies in (longest prefix), and the rest of the path."""
        path = tuple(path)
        for n in range(len(path), 0, -1):
            o = self.subst.get(path[:n])
            if o is not None:
                return o, path[n:]
        return None, path

    def pos(self, path: Path_) -> SourcePos:
        o, rest = self.origin(path)
        if o is not None:
            return o.src.pos(tuple(o.path) + rest)
        return self.doc.pos(path)

    def key_pos(self, path: Path_) -> SourcePos:
        o, rest = self.origin(path)
        if o is not None:
            return o.src.key_pos(tuple(o.path) + rest) if rest else o.src.pos(o.path)
        return self.doc.key_pos(path)

    def scope_at(self, path: Path_) -> str:
        """Key scope of a blackboard reference written at ``path``."""
        o, _ = self.origin(path)
        return o.scope if o is not None else self.scope

    def note(self, path: Path_) -> str:
        """' (in subtree ...)' context for a message about ``path``; '' in the task's own tree."""
        if self.use is None:
            return ""
        o, _ = self.origin(path)
        u = self.use
        if o is None:
            return f" (in subtree '{u.subtree}' used at {u.pos})"
        what = "parameter" if o.how == "argument" else "the default of parameter"
        return (f" (from {what} '{o.param}' of subtree '{u.subtree}' used at {u.pos}; "
                f"the field is at {self.doc.pos(path)})")

    def diag(self, path: Path_, display: str, message: str, *, at_key: bool = False) -> Diagnostic:
        pos = self.key_pos(path) if at_key else self.pos(path)
        return Diagnostic(pos, display, message + self.note(path))

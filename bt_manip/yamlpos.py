"""Safe YAML loading that keeps the line and column of every key and value.

PyYAML's ``compose`` gives a node graph with marks; we turn it into plain Python data ourselves so
that:

* duplicate keys are an error (PyYAML silently keeps the last one): each one is a diagnostic, the
  first value is kept, and the rest of the file is still read, so that its other errors are
  reported with it (``collect=True`` hands them back in :attr:`Doc.errors`);
* only plain data is built: any tag other than str/int/float/bool/null/map/seq is refused, so
  ``!!python/object`` and friends never construct anything;
* aliases are expanded under a node budget, so an alias bomb is refused quickly;
* every number is finite: ``.nan`` and ``.inf`` are refused at their line:col (no task or scene
  field means "unbounded" or "unknown" with them);
* size is bounded before any work: a file over :data:`MAX_FILE_BYTES` is refused unread, and a
  document of more than :data:`MAX_NODES` values is refused as soon as the count passes it (with
  a message that says whether aliases made it that large). Parsing uses libyaml when PyYAML has
  it, so a file just under the limit is read in well under a second;
* every value and key keeps its position, addressed by its path in the document.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.events import (
    AliasEvent,
    CollectionEndEvent,
    CollectionStartEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceStartEvent,
)
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from .errors import Diagnostic, SourcePos, TaskError, format_path

#: Upper bound on the number of nodes built from one file, aliases expanded. A task tree of a few
#: hundred nodes is far below it; a "billion laughs" document is far above.
MAX_NODES = 10_000
#: Upper bound on the YAML events (keys, values, list and mapping starts) read before anything is
#: built: a file with more is refused after reading only that many, so the work done on any file
#: is bounded by this count, not by its size.
MAX_EVENTS = 2 * MAX_NODES
#: Largest task, library or scene file read (bytes). The largest shipped file is under 5 kB; a
#: file of a megabyte holds thousands of nodes, beyond any hand-written task.
MAX_FILE_BYTES = 1_000_000
#: Errors from libyaml are re-read with PyYAML's own parser for its clearer messages (it names the
#: tab in "found character '\t'") when the file is at most this large.
_REPARSE_BYTES = 200_000
#: Deepest nesting of mappings and lists accepted (a task tree a hundred levels deep is far below).
MAX_DEPTH = 200

_ALLOWED_TAGS = {
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:map",
    "tag:yaml.org,2002:seq",
}

Path_ = tuple[str | int, ...]


@dataclass
class Doc:
    """Plain data from one YAML file, with the position of every value and key."""

    file: str
    data: Any
    marks: dict[Path_, SourcePos] = field(default_factory=dict)
    key_marks: dict[Path_, SourcePos] = field(default_factory=dict)
    #: Problems that did not stop the reading (duplicate keys), with ``collect=True``.
    errors: list[Diagnostic] = field(default_factory=list)

    def pos(self, path: Path_) -> SourcePos:
        """Position of the value at ``path``, or of its deepest existing ancestor."""
        path = tuple(path)
        while path and path not in self.marks:
            path = path[:-1]
        return self.marks.get(path, SourcePos(self.file, 1, 1))

    def key_pos(self, path: Path_) -> SourcePos:
        """Position of the key that ends ``path`` (falls back to the value's position)."""
        path = tuple(path)
        if path in self.key_marks:
            return self.key_marks[path]
        return self.pos(path)

    def error(self, path: Path_, message: str, *, at_key: bool = False) -> TaskError:
        pos = self.key_pos(path) if at_key else self.pos(path)
        return TaskError.at(pos, format_path(path), message)


def _pos(file: str, node: Node) -> SourcePos:
    return SourcePos(file, node.start_mark.line + 1, node.start_mark.column + 1)


class _Builder:
    def __init__(self, file: str, max_items: dict[Path_, tuple[int, str]] | None = None):
        self.file = file
        self.doc = Doc(file, None)
        self.count = 0
        #: How many of the nodes built are copies made by expanding an alias.
        self.expanded = 0
        self.constructor = SafeConstructor()
        self.max_items = max_items or {}
        self._seen: set[int] = set()

    def build(self, node: Node, path: Path_) -> Any:
        if len(path) > MAX_DEPTH:
            raise TaskError.at(_pos(self.file, node), format_path(path[:3]) + "...",
                               f"nesting deeper than {MAX_DEPTH} levels; refused")
        self.count += 1
        if id(node) in self._seen:
            self.expanded += 1
        else:
            self._seen.add(id(node))
        if self.count > MAX_NODES:
            if self.expanded * 2 > self.count:
                why = (f"its aliases expand to more than {MAX_NODES} nodes ({self.expanded} of them copies "
                       "made by '*' references: an alias bomb?); refused")
            else:
                why = (f"the document holds more than {MAX_NODES} values; task, library and scene files "
                       f"are limited to {MAX_NODES}: refused")
            raise TaskError.at(_pos(self.file, node), format_path(path), why)
        self.doc.marks[path] = _pos(self.file, node)
        if node.tag not in _ALLOWED_TAGS:
            raise TaskError.at(
                _pos(self.file, node),
                format_path(path),
                f"YAML tag '{node.tag}' is not allowed: task files hold plain data only "
                "(quote the value if you meant a string)",
            )
        if isinstance(node, MappingNode):
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    raise TaskError.at(
                        _pos(self.file, key_node),
                        format_path(path),
                        "YAML merge keys ('<<') are not supported; use a subtree instead",
                    )
                if not isinstance(key_node, ScalarNode):
                    raise TaskError.at(
                        _pos(self.file, key_node), format_path(path), "mapping keys must be plain scalars"
                    )
                key = key_node.value
                if key in out:  # reported; the first value is kept and the rest still read
                    first = self.doc.key_marks[path + (key,)]
                    here = _pos(self.file, key_node)
                    at = f"line {first.line}" + (f", column {first.col}" if first.line == here.line else "")
                    self.doc.errors.append(Diagnostic(here, format_path(path + (key,)),
                                                      f"duplicate key '{key}' (first defined at {at})"))
                    continue
                self.doc.key_marks[path + (key,)] = _pos(self.file, key_node)
                out[key] = self.build(value_node, path + (key,))
            return out
        if isinstance(node, SequenceNode):
            limit = self.max_items.get(path)
            if limit is not None and len(node.value) > limit[0]:
                raise TaskError.at(_pos(self.file, node), format_path(path),
                                   f"{len(node.value)} items; {limit[1]}: refused")
            return [self.build(item, path + (i,)) for i, item in enumerate(node.value)]
        value = self.constructor.construct_object(node, deep=True)
        if isinstance(value, float) and not math.isfinite(value):
            self.doc.errors.append(Diagnostic(
                _pos(self.file, node), format_path(path),
                f"{node.value} is not a finite number: every number in a task or scene file must be "
                "finite (no .nan or .inf)"))
        return value


_FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _compose(text: str) -> list:
    """The YAML node graphs of ``text``: with libyaml, and on an error with PyYAML's parser (its
    messages are clearer) unless the file is large."""
    if _FAST_LOADER is yaml.SafeLoader:
        return list(yaml.compose_all(text, Loader=yaml.SafeLoader))
    try:
        return list(yaml.compose_all(text, Loader=_FAST_LOADER))
    except yaml.YAMLError:
        if len(text) > _REPARSE_BYTES:
            raise
    return list(yaml.compose_all(text, Loader=yaml.SafeLoader))


def _prescan(text: str, file: str, max_items: dict[Path_, tuple[int, str]]) -> None:
    """Count the YAML events of ``text`` and the items of the top-level lists in ``max_items``,
    stopping (with a :class:`TaskError` at the event's position) at the first limit passed. A
    syntax error is left for the full parse to report."""
    depth = 0
    events = 0
    expect_key = True  # at depth 1 (the top mapping): the next event is a key
    key = None
    limited = None  # (limit, message, count) of the top-level list being read
    try:
        for ev in yaml.parse(text, Loader=_FAST_LOADER):
            if not isinstance(ev, (ScalarEvent, AliasEvent, CollectionStartEvent, CollectionEndEvent)):
                continue
            events += 1
            if events > MAX_EVENTS:
                raise TaskError.at(_pos(file, ev), "", f"the document holds more than {MAX_NODES} values; task, "
                                   f"library and scene files are limited to {MAX_NODES}: refused")
            if isinstance(ev, CollectionEndEvent):
                depth -= 1
                if depth == 1:
                    expect_key, limited = True, None
                continue
            if depth == 2 and limited is not None:  # one item of a limited top-level list
                limited[2] += 1
                if limited[2] > limited[0]:
                    raise TaskError.at(_pos(file, ev), format_path((key, limited[2] - 1)),
                                       f"more than {limited[0]} items; {limited[1]}: refused")
            if depth == 1:
                if expect_key:
                    key, expect_key = (ev.value if isinstance(ev, ScalarEvent) else None), False
                    if isinstance(ev, CollectionStartEvent):
                        depth += 1
                    continue
                if isinstance(ev, SequenceStartEvent) and (key,) in max_items:
                    limit, message = max_items[(key,)]
                    limited = [limit, message, 0]
                if not isinstance(ev, CollectionStartEvent):
                    expect_key = True
            if isinstance(ev, (SequenceStartEvent, MappingStartEvent)):
                depth += 1
    except yaml.YAMLError:
        return


def top_keys(path: str | Path) -> set[str]:
    """The top-level keys of a YAML file, read from its first :data:`MAX_EVENTS` events without
    building anything; empty when the file cannot be read or does not start as a mapping."""
    path = Path(path)
    out: set[str] = set()
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            return out
        text = path.read_text(encoding="utf-8")
        depth = 0
        expect_key = True
        for n, ev in enumerate(yaml.parse(text, Loader=_FAST_LOADER)):
            if n > MAX_EVENTS:
                break
            if isinstance(ev, CollectionEndEvent):
                depth -= 1
                if depth == 1:
                    expect_key = True
                continue
            if not isinstance(ev, (ScalarEvent, AliasEvent, CollectionStartEvent)):
                continue
            if depth == 0 and not isinstance(ev, MappingStartEvent):
                return out
            if depth == 1:
                if expect_key and isinstance(ev, ScalarEvent):
                    out.add(ev.value)
                expect_key = not expect_key if not isinstance(ev, CollectionStartEvent) else False
            if isinstance(ev, CollectionStartEvent):
                depth += 1
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        pass
    return out


def loads(text: str, file: str = "<string>", *, collect: bool = False,
          max_items: dict[Path_, tuple[int, str]] | None = None) -> Doc:
    """Parse one YAML document from ``text``; raise :class:`TaskError` on any problem.

    With ``collect``, duplicate keys and numbers that are not finite do not raise: they are in
    :attr:`Doc.errors` (the first value of each key is kept), for the caller to report with the
    file's other errors. ``max_items`` limits the length of lists at given paths:
    ``{("objects",): (200, "a scene holds at most 200 objects")}``.
    """
    if len(text) > MAX_FILE_BYTES:
        raise TaskError.at(SourcePos(file, 1, 1), "", f"file is {len(text)} characters long; task, library "
                                                      f"and scene files are limited to {MAX_FILE_BYTES}: refused")
    _prescan(text, file, max_items or {})
    try:
        nodes = _compose(text)
    except RecursionError:
        raise TaskError.at(SourcePos(file, 1, 1), "", f"nesting too deep to read (more than {MAX_DEPTH} "
                                                      "levels); refused") from None
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow: no mark, a position
        before = text[: exc.position]
        pos = SourcePos(file, before.count("\n") + 1, exc.position - (before.rfind("\n") + 1) + 1)
        ch = exc.character if isinstance(exc.character, int) else ord(exc.character[:1] or "?")
        raise TaskError.at(pos, "", f"character #x{ch:04x} is not allowed in YAML") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        pos = SourcePos(file, mark.line + 1, mark.column + 1) if mark else SourcePos(file, 1, 1)
        problem = exc.problem or exc.context or "invalid YAML"
        if "'\\t'" in problem:
            problem += " (YAML indents with spaces only: replace the tab with spaces)"
        raise TaskError.at(pos, "", f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:  # pragma: no cover - reader errors without marks
        raise TaskError.at(SourcePos(file, 1, 1), "", f"YAML error: {exc}") from None
    nodes = [n for n in nodes if n is not None]
    if not nodes:
        raise TaskError.at(SourcePos(file, 1, 1), "", "file is empty")
    if len(nodes) > 1:
        raise TaskError.at(_pos(file, nodes[1]), "", "file holds more than one YAML document")
    builder = _Builder(file, max_items)
    try:
        builder.doc.data = builder.build(nodes[0], ())
    except TaskError as exc:  # refused: with the duplicate keys found before
        raise TaskError(builder.doc.errors + exc.diagnostics) from None
    if builder.doc.errors and not collect:
        raise TaskError(builder.doc.errors)
    return builder.doc


def load(path: str | Path, *, display: str | None = None, collect: bool = False,
         max_items: dict[Path_, tuple[int, str]] | None = None) -> Doc:
    """Read and parse ``path``. ``display`` is the name used in messages (default: the path);
    ``collect`` and ``max_items`` as for :func:`loads`. A file larger than
    :data:`MAX_FILE_BYTES` is refused before it is read."""
    path = Path(path)
    name = display or str(path)
    try:
        if path.is_dir():
            raise TaskError.at(None, "", f"{path} is a directory, not a file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise TaskError.at(SourcePos(name, 1, 1), "", f"file is {size} bytes; task, library and scene files "
                                                          f"are limited to {MAX_FILE_BYTES} bytes: refused")
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TaskError.at(None, "", f"file not found: {path}") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError, OSError) as exc:
        raise TaskError.at(None, "", f"cannot read {path}: {exc}") from None
    return loads(text, name, collect=collect, max_items=max_items)

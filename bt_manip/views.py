"""Text views of a tree: the spec as built (with Safety wrappers), and the final statuses of a run."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

_MARK = {Status.SUCCESS: "OK ", Status.FAILURE: "FAIL", Status.RUNNING: "RUN ", Status.INVALID: " -  "}


def status_tree(root: py_trees.behaviour.Behaviour) -> str:
    """The tree with each node's final status, feedback, and failure reason.

    A node that its parent's last pass did not reach (the children after the one a finished
    sequence or selector stopped at) keeps, in py_trees, the status of an earlier pass: it is shown
    as not run, with that status as ``(earlier: ...)``, so a retried selector's unused fallback does
    not read as a failure of the successful run.
    """
    lines: list[str] = []

    def visit(node, depth, stale):
        kind = getattr(node, "bt_kind", type(node).__name__)
        label = node.name if node.name == kind else f"{node.name} ({kind})"
        reason = getattr(node, "reason", None)
        parts = []
        if node.status == Status.FAILURE and reason:
            parts.append(f"<- {reason}")
        if node.feedback_message:
            parts.append(f"| {node.feedback_message}")
        if stale and node.status != Status.INVALID:
            was = " ".join([_MARK[node.status].strip(), *parts])
            line = f"[{_MARK[Status.INVALID]}] {'  ' * depth}{label}  (earlier: {was})"
        else:
            line = f"[{_MARK.get(node.status, '?')}] {'  ' * depth}{label}" + "".join(f"  {x}" for x in parts)
        lines.append(line)
        current = getattr(node, "current_child", None)
        reached = len(node.children)
        if (not stale and current in node.children and node.status in (Status.SUCCESS, Status.FAILURE)
                and isinstance(node, (py_trees.composites.Sequence, py_trees.composites.Selector))):
            reached = node.children.index(current) + 1
        for i, c in enumerate(node.children):
            visit(c, depth + 1, stale or i >= reached)

    visit(root, 0, False)
    return "\n".join(lines)


def final_tree_lines(root: py_trees.behaviour.Behaviour, error_node: str | None = None) -> list[str]:
    """:func:`status_tree`'s lines, the node that raised (its tree path) marked ``[EXC ]``: what
    bt-run prints after a run and the run report keeps as ``final_tree``."""
    lines = status_tree(root).split("\n")
    if error_node:  # status_tree prints the nodes depth-first, one line each, like walk()
        from .log.tree_log import walk

        for i, (nid, *_rest) in enumerate(walk(root)):
            if nid == error_node and i < len(lines):
                lines[i] = "[EXC ]" + lines[i][6:].split("  | ")[0] + "  <- EXCEPTION"
    return lines


def tree_dict(node: py_trees.behaviour.Behaviour) -> dict:
    """``{name, kind, motion, path, children}`` for a built tree (Safety wrappers included).

    A subtree use has kind ``subtree`` and also ``subtree`` (its name) and ``args``.
    """
    out = {
        "name": node.name,
        "kind": getattr(node, "bt_kind", type(node).__name__),
        "motion": bool(getattr(node, "bt_motion", False)),
        "path": getattr(node, "bt_path", None),
    }
    if out["kind"] == "subtree":
        out["subtree"] = getattr(node, "bt_subtree", node.name)
        out["args"] = dict(getattr(node, "args", {}))
    spec = getattr(node, "spec", None)
    if spec is not None and hasattr(spec, "bb_reads"):
        # Blackboard keys as they are on the board: scoped per subtree use ('pick@1/estimate').
        out["reads"] = sorted(set(spec.bb_reads().values()))
        out["writes"] = sorted(set(spec.bb_writes().values()))
    out["children"] = [tree_dict(c) for c in node.children]
    return out


def _label(n: dict) -> str:
    if n["kind"] == "subtree":
        args = ", ".join(f"{k}={v}" for k, v in n.get("args", {}).items())
        name = "" if n["name"] == n["subtree"] else f"{n['name']}: "
        return f"{name}{n['subtree']}({args}) (subtree)"
    return n["name"] if n["name"] == n["kind"] else f"{n['name']} ({n['kind']})"


def ascii_tree(d: dict) -> str:
    lines: list[str] = []

    def visit(n, prefix, last, top):
        label = _label(n)
        if n["motion"]:
            label += " *motion*"
        keys = [f"reads {', '.join('{' + k + '}' for k in n['reads'])}" if n.get("reads") else "",
                f"writes {', '.join('{' + k + '}' for k in n['writes'])}" if n.get("writes") else ""]
        if any(keys):
            label += f"  [{'; '.join(k for k in keys if k)}]"
        lines.append(label if top else f"{prefix}{'`-- ' if last else '|-- '}{label}")
        kids = n["children"]
        for i, c in enumerate(kids):
            visit(c, prefix if top else prefix + ("    " if last else "|   "), i == len(kids) - 1, False)

    visit(d, "", True, True)
    return "\n".join(lines)


def dot_tree(d: dict) -> str:
    """Graphviz dot source (no graphviz binary needed to produce it)."""
    shapes = {"sequence": "box", "selector": "diamond", "parallel": "parallelogram", "safety": "octagon",
              "subtree": "folder", "guard": "hexagon"}
    lines = ["digraph bt {", '  rankdir=TB; node [fontname="Helvetica", fontsize=10];']
    counter = [0]

    def visit(n) -> str:
        counter[0] += 1
        nid = f"n{counter[0]}"
        label = _label(n).replace(" (", "\\n(", 1).replace('"', '\\"')
        shape = shapes.get(n["kind"], "ellipse" if not n["children"] else "box")
        style = ', style=filled, fillcolor="#ffe0b0"' if n["kind"] == "safety" else ""
        style = ', style=filled, fillcolor="#d0e8ff"' if n["motion"] else style
        lines.append(f'  {nid} [label="{label}", shape={shape}{style}];')
        for c in n["children"]:
            cid = visit(c)
            lines.append(f"  {nid} -> {cid};")
        return nid

    visit(d)
    lines.append("}")
    return "\n".join(lines)

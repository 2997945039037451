"""Text views of a tree: the spec as built (with Safety wrappers), and the final statuses of a run."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

_MARK = {Status.SUCCESS: "OK ", Status.FAILURE: "FAIL", Status.RUNNING: "RUN ", Status.INVALID: " -  "}


def status_tree(root: py_trees.behaviour.Behaviour) -> str:
    """The tree with each node's final status, feedback, and failure reason."""
    lines: list[str] = []

    def visit(node, depth):
        kind = getattr(node, "bt_kind", type(node).__name__)
        label = node.name if node.name == kind else f"{node.name} ({kind})"
        line = f"[{_MARK.get(node.status, '?')}] {'  ' * depth}{label}"
        reason = getattr(node, "reason", None)
        if node.status == Status.FAILURE and reason:
            line += f"  <- {reason}"
        if node.feedback_message:
            line += f"  | {node.feedback_message}"
        lines.append(line)
        for c in node.children:
            visit(c, depth + 1)

    visit(root, 0)
    return "\n".join(lines)


def tree_dict(node: py_trees.behaviour.Behaviour) -> dict:
    """``{name, kind, motion, path, children}`` for a built tree (Safety wrappers included)."""
    return {
        "name": node.name,
        "kind": getattr(node, "bt_kind", type(node).__name__),
        "motion": bool(getattr(node, "bt_motion", False)),
        "path": getattr(node, "bt_path", None),
        "children": [tree_dict(c) for c in node.children],
    }


def ascii_tree(d: dict) -> str:
    lines: list[str] = []

    def visit(n, prefix, last, top):
        label = n["name"] if n["name"] == n["kind"] else f"{n['name']} ({n['kind']})"
        if n["motion"]:
            label += " *motion*"
        lines.append(label if top else f"{prefix}{'`-- ' if last else '|-- '}{label}")
        kids = n["children"]
        for i, c in enumerate(kids):
            visit(c, prefix if top else prefix + ("    " if last else "|   "), i == len(kids) - 1, False)

    visit(d, "", True, True)
    return "\n".join(lines)


def dot_tree(d: dict) -> str:
    """Graphviz dot source (no graphviz binary needed to produce it)."""
    shapes = {"sequence": "box", "selector": "diamond", "parallel": "parallelogram", "safety": "octagon"}
    lines = ["digraph bt {", '  rankdir=TB; node [fontname="Helvetica", fontsize=10];']
    counter = [0]

    def visit(n) -> str:
        counter[0] += 1
        nid = f"n{counter[0]}"
        label = n["name"] if n["name"] == n["kind"] else f"{n['name']}\\n({n['kind']})"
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

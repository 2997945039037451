"""(a) Tick time of a YAML-built tree against the same shape in bare py_trees (target <= 1.2x).

Shape: a root sequence of sequences of 10 ``success`` leaves (10, 100, 1000 leaves in all); every
tick visits every node. Both trees are ticked through ``py_trees.trees.BehaviourTree.tick()``, as
the runner does, in alternating rounds, in CPU time (``time.process_time``); the figure is the
median of the rounds.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import py_trees
from _util import env_int, machine, table, target_line, verdict

import bt_manip
from bt_manip.builder import setup_tree

TARGET = 1.2


def yaml_task(leaves: int, group: int = 10) -> str:
    groups = [min(group, leaves - i) for i in range(0, leaves, group)]
    lines = ["task: tick_bench", "tree:", "  sequence:"]
    for g in groups:
        lines.append("    - sequence: [" + ", ".join(["success"] * g) + "]")
    return "\n".join(lines) + "\n"


def bare_tree(leaves: int, group: int = 10) -> py_trees.trees.BehaviourTree:
    subs = []
    for i in range(0, leaves, group):
        kids = [py_trees.behaviours.Success(name=f"s{i + k}") for k in range(min(group, leaves - i))]
        subs.append(py_trees.composites.Sequence(name=f"g{i}", memory=True, children=kids))
    return py_trees.trees.BehaviourTree(py_trees.composites.Sequence(name="root", memory=True, children=subs))


def yaml_tree(leaves: int, tmp: Path) -> py_trees.trees.BehaviourTree:
    path = tmp / f"tick_{leaves}.yaml"
    path.write_text(yaml_task(leaves))
    tree = bt_manip.build_tree(bt_manip.load_task(path))
    setup_tree(tree, None)
    return tree


def per_tick_us(tree, ticks: int) -> float:
    t0 = time.process_time()
    for _ in range(ticks):
        tree.tick()
    return (time.process_time() - t0) / ticks * 1e6


def count(tree) -> int:
    return sum(1 for _ in tree.root.iterate())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=env_int("BENCH_TICK_ROUNDS", 7))
    args = ap.parse_args()
    print("== (a) tick time: YAML-built tree vs bare py_trees, same shape ==")
    print(f"machine: {machine()}")
    rows, worst = [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for leaves in (10, 100, 1000):
            ours, bare = yaml_tree(leaves, Path(tmp)), bare_tree(leaves)
            assert count(ours) == count(bare), (count(ours), count(bare))
            ticks = max(20, 20000 // leaves)
            for t in (ours, bare):
                per_tick_us(t, ticks // 4)  # warm up
            a, b = [], []
            for _ in range(args.rounds):
                a.append(per_tick_us(ours, ticks))
                b.append(per_tick_us(bare, ticks))
            ta, tb = statistics.median(a), statistics.median(b)
            assert ours.root.status == bare.root.status == py_trees.common.Status.SUCCESS
            ratio = ta / tb
            worst = max(worst, ratio)
            rows.append([leaves, count(ours), ticks, f"{ta:.1f}", f"{tb:.1f}", f"{ta / count(ours):.2f}",
                         f"{ratio:.2f}x", verdict(ratio <= TARGET)])
    print(table(["leaves", "nodes", "ticks/round", "yaml us/tick", "bare us/tick", "yaml us/node",
                 "ratio", f"<= {TARGET}x"], rows))
    print(target_line("tick time yaml/bare py_trees, worst size", worst, "<=", TARGET, "x"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

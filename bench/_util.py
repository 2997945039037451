"""Shared by the benchmarks: the machine they ran on, tables, and the repository paths."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
sys.path.insert(0, str(ROOT))


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> str:
    return (f"{os.cpu_count()} cores ({cpu_model()}), Python {platform.python_version()}, "
            f"{platform.system()} {platform.machine()}")


def env_int(name: str, default: int) -> int:
    v = os.environ.get(name)
    return int(v) if v else default


def table(headers: list[str], rows: list[list]) -> str:
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def verdict(ok: bool) -> str:
    return "ok" if ok else "MISSED"


def target_line(name: str, value: float, op: str, goal: float, unit: str = "") -> str:
    """One target's line, ``[target] NAME: VALUE OP GOAL: ok|MISSED``; ``run_all.py`` gathers these
    lines from every benchmark into one table."""
    ok = value >= goal if op == ">=" else value <= goal
    return f"[target] {name}: {value:.2f}{unit} (target {op} {goal}{unit}): {verdict(ok)}"


def check_line(name: str, ok: bool, detail: str = "") -> str:
    """A pass/fail target's line in the form of :func:`target_line`."""
    return f"[target] {name}: {detail or ('holds' if ok else 'does not hold')}: {verdict(ok)}"


TARGET_PREFIX = "[target] "

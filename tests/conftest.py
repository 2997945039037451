"""Shared fixtures: paths of the repository, and writing small task files."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "sim"
TASKS = ROOT / "tasks"


@pytest.fixture
def write_task(tmp_path):
    """write_task(text, name='t.yaml') -> Path; ``{SIM}`` in the text becomes the sim/ directory."""

    def _write(text: str, name: str = "t.yaml") -> Path:
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text).replace("{SIM}", str(SIM)), encoding="utf-8")
        return p

    return _write


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m bt_manip.cli`` with ``args``; returns the completed process (text mode)."""
    return subprocess.run(
        [sys.executable, "-m", "bt_manip", *args], capture_output=True, text=True, cwd=cwd or ROOT,
        timeout=600,
    )

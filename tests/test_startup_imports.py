"""Start-up: the commands that run no episode do not import the heavy libraries of the run path.

Each command runs in a fresh interpreter (``bt_manip.cli.main.main``, as ``bt`` and ``bt-run``
call it), which then lists the top-level modules it has imported. What a command must not import
is an outcome, checked here; how long start-up takes is a figure (``bench/bench_startup.py``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from .conftest import ROOT, TASKS

#: Imported only where they are used: the point fit and grasp quality (scipy), recordings (rerun,
#: pyarrow, mcap), the ray backend, the progress bar of ``bt eval``.
HEAVY = ("scipy", "rerun", "pyarrow", "mcap", "mcap_ros2", "ray", "tqdm")

PROBE = """
import json, sys
from bt_manip.cli.main import main, run_main
entry = run_main if sys.argv[1] == "bt-run" else main
try:
    code = entry(sys.argv[2:])
except SystemExit as exc:
    code = exc.code
sys.stdout.flush()
print("MODULES " + json.dumps(sorted({m.split('.')[0] for m in sys.modules})), file=sys.stderr)
sys.exit(code or 0)
"""


def _run(*argv: str) -> tuple[subprocess.CompletedProcess, set[str]]:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=ROOT, capture_output=True, text=True,
                          env=env, timeout=120)
    line = [x for x in proc.stderr.splitlines() if x.startswith("MODULES ")]
    assert line, proc.stderr
    return proc, set(json.loads(line[-1][len("MODULES "):]))


@pytest.mark.parametrize("argv", [
    ("bt", "validate", str(TASKS / "pick_cup.yaml")),
    ("bt", "validate", str(TASKS / "clear_table.yaml"), str(TASKS / "handover_cup.yaml")),
    ("bt-run", "--help"),
    ("bt", "eval", "--help"),
])
def test_commands_without_an_episode_leave_the_heavy_libraries_alone(argv):
    proc, modules = _run(*argv)
    assert proc.returncode == 0, proc.stderr
    if argv[1] == "validate":
        assert proc.stdout.count("ok: ") == len(argv) - 2, proc.stdout
    else:
        assert "usage:" in proc.stdout
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))


def test_a_run_imports_scipy_where_the_fit_needs_it():
    """The other side: the lazy imports are there when used (an episode fits and plans a grasp)."""
    code = ("import sys, bt_manip; r = bt_manip.run_task(bt_manip.load_task(sys.argv[1]), seed=0); "
            "print(r['success'], 'scipy' in sys.modules, 'rerun' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code, str(TASKS / "pick_cup.yaml")], cwd=ROOT, capture_output=True,
                          text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "True", "False"]


def test_the_public_names_resolve():
    import bt_manip

    for name in bt_manip.__all__:
        assert getattr(bt_manip, name) is not None
    with pytest.raises(AttributeError):
        bt_manip.no_such_name  # noqa: B018

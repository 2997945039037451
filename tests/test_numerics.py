"""Outcomes that must not depend on the last bits of a computation.

numpy and OpenBLAS choose their SIMD kernels by CPU (AVX-512, AVX2 with FMA, AVX, SSE, NEON), so
the same run computes trajectories that differ in the last bits from one machine to another. A
skill's decision must then not turn on a threshold that the trajectory crosses by a hair. The
set-down of a heavy box did: when the box touches the table within a physics step (its phase)
decided whether the wrist's filtered force crossed the 50 N force limit (the arm yielded and
lifted the box off before the release) or the e-stop's 75 N. These tests move that phase on
purpose, by fractions of a step (a surface a few hundredths of a millimetre off), which is far
more than a last-bit difference does, and run the same set-down under other BLAS kernels.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import textwrap

import pytest

from bt_manip.runner import run_task

from .conftest import ROOT
from .test_skill_place import BOX, BOX_REST_Z, TABLE_Z, Release, tilt_deg
from .test_skill_reasons import scene, task

#: The descent's step at the contact speed: 10 mm/s x 1/240 s (mm).
STEP_MM = 10.0 / 240.0

PLACE_STEPS = """\
    - detect_object: {target: box, output: "{b}"}
    - plan_grasp:    {object: "{b}", output: "{grasps}"}
    - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
    - close_gripper: {max_force_n: 40}
    - lift:          {height_m: 0.1}
    - place:         {grasp: "{grasp}", surface_z_m: %r}
    """


def set_down(write_task, mass_kg: float, surface_z_m: float) -> tuple[dict, Release]:
    s = scene(write_task, BOX % mass_kg)
    watch = Release("box")
    r = run_task(task(write_task, s, PLACE_STEPS % surface_z_m), observers=[watch])
    return r, watch


def assert_set_down(r: dict, watch: Release) -> None:
    """Placed at the first or a later touch, standing on the table, and the safety layer never
    had to act: no yield to a force, no protective stop, no e-stop."""
    assert r["exit_code"] == 0, r["failure"]
    assert r["safety"]["events"] == [], r["safety"]["events"]
    # Under the 50 N force limit with a margin: what stays is the static press of the hold at the
    # pose where the stop found the table, which varies with the phase (filtered 2-37 N measured).
    assert r["safety"]["peak_force_n"] < 45.0
    m = watch.message
    assert m.startswith("placed [contact at t="), m
    gap_mm = float(m.split(", ")[1].split(" mm from the expected surface")[0])
    assert abs(gap_mm) < 1.0, m
    assert watch.z_release is not None and abs(watch.z_release - BOX_REST_Z) < 0.0005, watch.z_release
    box = r["objects"]["box"]
    assert abs(box["position_m"][2] - BOX_REST_Z) < 0.0005 and tilt_deg(box) < 1


@pytest.mark.parametrize("phase", [0.0, 0.25, 0.5, 0.75])
@pytest.mark.parametrize("mass_kg", [1.5, 3.0])
def test_heavy_set_down_does_not_depend_on_the_contact_phase(write_task, mass_kg, phase):
    """The box meets the table at four phases of a physics step. Waiting for two steps over the
    contact threshold let the servo press for four steps: over eight phases (0.05 mm apart) the
    3 kg box was set down at 2 and e-stopped at 6; a 2.5 kg box was set down at 2, let go after
    a yield at 3 (9-10 mm up) and e-stopped at 3."""
    r, watch = set_down(write_task, mass_kg, TABLE_Z + phase * STEP_MM / 1000.0)
    assert_set_down(r, watch)


SET_DOWN_SCRIPT = textwrap.dedent("""\
    import json, sys, tempfile, pathlib
    sys.path.insert(0, %(root)r)
    import pytest
    from tests import test_numerics as t

    d = pathlib.Path(tempfile.mkdtemp())
    def write_task(text, name="t.yaml"):
        p = d / name
        p.write_text(text)
        return p
    r, watch = t.set_down(write_task, 3.0, %(surface)r)
    print(json.dumps({"r": {k: r[k] for k in ("exit_code", "failure", "safety", "objects")},
                      "message": watch.message, "z_release": watch.z_release}))
    """)


def blas_kernels() -> list[str]:
    """OpenBLAS kernels this CPU can run besides its own: SSE3 (any x86-64) and AVX if present."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return []
    kernels = ["Prescott"]
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        flags = ""
    if " avx " in flags or flags.endswith(" avx"):
        kernels.append("SandyBridge")
    return kernels


@pytest.mark.skipif(not blas_kernels(), reason="OpenBLAS kernel names are x86-64's")
@pytest.mark.parametrize("kernel", ["Prescott", "SandyBridge"])
def test_heavy_set_down_under_other_blas_kernels(kernel):
    """The 3 kg set-down under OpenBLAS kernels older than this CPU's (numpy's linear algebra,
    the IK's posture projection among it, then differs in the last bits): the same outcome."""
    if kernel not in blas_kernels():
        pytest.skip(f"this CPU cannot run OpenBLAS's {kernel} kernels")
    env = dict(os.environ, OPENBLAS_CORETYPE=kernel)
    code = SET_DOWN_SCRIPT % {"root": str(ROOT), "surface": TABLE_Z}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])

    class Watch:
        message = res["message"]
        z_release = res["z_release"]

    assert_set_down(res["r"], Watch)

"""A reused plant world (``Plant.reuse_worlds``, as evaluation workers run) gives every episode the
report a new world in a fresh process gives it, field for field (wall times aside): after a success,
after an e-stop (an unmodelled obstacle, another scene with the same table and arm) and after a
failure that leaves the cup in the gripper. The per-step fast paths give numpy's values."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from bt_manip.plant.panda import _CLIP, _solve

from .conftest import ROOT, SIM, TASKS

PICK_THEN_FAIL = """\
task: pick_then_fail
scene: {SIM}/table_cup.yaml
tree:
  sequence:
    - detect_object: {target: cup, output: "{cup}"}
    - plan_grasp:    {object: "{cup}", output: "{grasps}"}
    - approach:      {grasp: "{grasps}", standoff_m: 0.10}
    - close_gripper: {max_force_n: 20}
    - failure:       {reason: NEXT_OBJECT}
"""

RUNNER = """
import json, sys
import bt_manip
from bt_manip.plant.plant import Plant

def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if "wall" not in k}
    if isinstance(v, (list, tuple)):
        return [strip(x) for x in v]
    return v

class Client:
    def on_start(self, run): self.client = run.plant.client
    def on_tick(self, run): pass
    def on_end(self, run, report): pass

Plant.reuse_worlds = sys.argv[1] == "reuse"
out = []
for task, scene, seed in json.loads(sys.argv[2]):
    ob = Client()
    rep = bt_manip.run_task(bt_manip.load_task(task), seed=seed, scene=scene, observers=[ob])
    out.append({"report": json.loads(json.dumps(strip(rep), default=str)), "client": ob.client})
print("RESULT " + json.dumps(out))
"""


def _run(mode: str, episodes: list) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", RUNNER, mode, json.dumps(episodes)], cwd=ROOT, capture_output=True,
                          text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def test_a_reused_world_reports_what_a_fresh_process_reports(tmp_path):
    fail = tmp_path / "pick_then_fail.yaml"
    fail.write_text(PICK_THEN_FAIL.replace("{SIM}", str(SIM)), encoding="utf-8")
    pick = str(TASKS / "pick_cup.yaml")
    episodes = [
        [pick, None, 0],
        [pick, str(SIM / "table_cup_obstacle.yaml"), 1],  # e-stops on the obstacle
        [str(fail), None, 2],                               # ends with the cup in the gripper
        [pick, None, 3],
        [pick, None, 2],
    ]
    reused = _run("reuse", episodes)
    fresh = [_run("fresh", [e])[0] for e in episodes]
    # The worlds were reused: one physics client for all five episodes.
    assert len({r["client"] for r in reused}) == 1
    codes = [r["report"]["exit_code"] for r in reused]
    assert codes == [0, 3, 1, 0, 0], codes
    assert reused[1]["report"]["failure"]["reason"] == "ESTOP"
    assert reused[2]["report"]["failure"]["reason"] == "NEXT_OBJECT"
    for (task, scene, seed), a, b in zip(episodes, reused, fresh):
        assert a["report"] == b["report"], (task, scene, seed)


def test_the_kinematic_copy_is_the_full_urdf_kinematically():
    import pybullet as p
    import pybullet_data

    from bt_manip.plant.panda import ARM_JOINTS, TCP_LINK, KinematicModel

    kin = KinematicModel("franka_panda/panda.urdf", [0, 0, 0.625], [0, 0, 0, 1])
    c = p.connect(p.DIRECT)
    try:
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        full = p.loadURDF("franka_panda/panda.urdf", [0, 0, 0.625], [0, 0, 0, 1], useFixedBase=True,
                          physicsClientId=c)
        n = p.getNumJoints(full, physicsClientId=c)
        assert p.getNumJoints(kin.body, physicsClientId=kin.client) == n
        rng = np.random.default_rng(3)
        for _ in range(100):
            q = rng.uniform(kin.lower, kin.upper)
            kin.set_q(q)
            p.resetJointStatesMultiDof(full, ARM_JOINTS, [[float(v)] for v in q], physicsClientId=c)
            links = list(range(n))
            assert p.getLinkStates(kin.body, links, computeForwardKinematics=1, physicsClientId=kin.client) == \
                p.getLinkStates(full, links, computeForwardKinematics=1, physicsClientId=c)
            assert [p.getAABB(kin.body, j, physicsClientId=kin.client) for j in range(-1, n)] == \
                [p.getAABB(full, j, physicsClientId=c) for j in range(-1, n)]
            pos = rng.uniform([0.3, -0.3, 0.7], [0.6, 0.3, 1.0]).tolist()
            orn = p.getQuaternionFromEuler([np.pi, 0.0, float(rng.uniform(-1, 1))])
            assert p.calculateInverseKinematics(kin.body, TCP_LINK, pos, orn, physicsClientId=kin.client) == \
                p.calculateInverseKinematics(full, TCP_LINK, pos, orn, physicsClientId=c)
    finally:
        kin.close()
        p.disconnect(c)


def test_solve_and_clip_are_numpys_bit_for_bit():
    rng = np.random.default_rng(5)
    for _ in range(2000):
        J = rng.normal(size=(6, 7)) * rng.uniform(1e-3, 2.0)
        v = rng.normal(size=7) * 1e-3
        a, b = J @ J.T, J @ v
        assert np.array_equal(_solve(a, b), np.linalg.solve(a, b))
        x = rng.normal(size=7) * 3
        assert np.array_equal(_CLIP(x, -np.ones(7) * 2, np.ones(7) * 2), x.clip(-np.ones(7) * 2, np.ones(7) * 2))
    try:
        _solve(np.zeros((6, 6)), np.ones(6))
    except np.linalg.LinAlgError as exc:
        assert "Singular" in str(exc)
    else:
        raise AssertionError("a singular matrix must raise LinAlgError, as np.linalg.solve does")

"""A plain pybullet pick, no bt_manip: the reference process of ``bench_startup.py``.

``python bench/plain_pick.py X Y STEPS`` builds the table_cup scene (floor, table, Panda with its
finger gear, a 70 mm cup at (X, Y)) and runs STEPS physics steps, each with
``calculateInverseKinematics``, ``setJointMotorControlArray`` and ``stepSimulation``: above the
cup, down, close, up; then it holds, still solving IK every step. What a user writes without
bt_manip, from process start to exit.
"""

import sys

import pybullet as p
import pybullet_data

x, y, steps = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
c = p.connect(p.DIRECT)
p.setAdditionalSearchPath(pybullet_data.getDataPath())
p.setGravity(0, 0, -9.81)
p.setTimeStep(1 / 240)
p.loadURDF("plane.urdf")
p.loadURDF("table/table.urdf", [0.5, 0, 0], useFixedBase=True)
robot = p.loadURDF("franka_panda/panda.urdf", [0, 0, 0.625], useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
for j, q in enumerate((0.0, -0.30, 0.0, -2.20, 0.0, 1.90, 0.785)):
    p.resetJointState(robot, j, q)
for j in (9, 10):
    p.resetJointState(robot, j, 0.04)
    p.changeDynamics(robot, j, lateralFriction=1.0)
gear = p.createConstraint(robot, 9, robot, 10, p.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0])
p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50)
col = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.035, height=0.10)
vis = p.createVisualShape(p.GEOM_CYLINDER, radius=0.035, length=0.10)
cup = p.createMultiBody(0.2, col, vis, [x, y, 0.675])
down = p.getQuaternionFromEuler([3.14159265, 0, 0])
start = p.getLinkState(robot, 11, computeForwardKinematics=1)[4]
grasp = (x, y, 0.70)
waypoints = [(start, 0.04, 0), ((x, y, 0.80), 0.04, 300), (grasp, 0.04, 180), (grasp, 0.0, 150), ((x, y, 0.85), 0.0, 250)]
targets = []
for (a, _, _), (b, w, n) in zip(waypoints, waypoints[1:]):
    targets += [([a[k] + (b[k] - a[k]) * i / n for k in range(3)], w) for i in range(1, n + 1)]
forces = [87.0] * 4 + [12.0] * 3
for i in range(steps):
    pos, width = targets[min(i, len(targets) - 1)]
    q = p.calculateInverseKinematics(robot, 11, pos, down)
    p.setJointMotorControlArray(robot, list(range(7)), p.POSITION_CONTROL, targetPositions=q[:7], forces=forces)
    p.setJointMotorControlArray(robot, [9, 10], p.POSITION_CONTROL, targetPositions=[width] * 2, forces=[20, 20])
    p.stepSimulation()
print(f"cup z {p.getBasePositionAndOrientation(cup)[0][2]:.3f} m after {steps} steps")

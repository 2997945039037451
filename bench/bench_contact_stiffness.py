"""Closed fingers driven straight down onto a cup's rim at speed v: peak filtered and raw wrist force."""
import sys, numpy as np, pybullet as p
from bt_manip.plant.plant import Plant
from bt_manip.plant.scene import load_scene
from bt_manip.plant.panda import TCP_LINK
from bt_manip.safety.pfl import effective_mass_kg
from pathlib import Path
from bt_manip.safety.monitor import SafetyMonitor
from bt_manip.safety.limits import SafetySpec
SIM = Path("/work/wt/h13pfl/sim")
rows = []
for v in [float(x) for x in sys.argv[1:]]:
    with Plant(load_scene(SIM / "table_cup.yaml"), seed=0) as plant:
        arm = plant.arm
        mon = SafetyMonitor(SafetySpec(max_force_n=float(__import__('os').environ.get('FMAX', '50')))).attach(plant)
        scope = mon.motion_scope('measure'); scope.__enter__(); mon.set_grasp_targets(['cup'])
        cup = plant.objects["cup"].body
        cpos = np.array(p.getBasePositionAndOrientation(cup, physicsClientId=plant.client)[0])
        top = plant.table_top_z + 0.10
        _, orn = arm.tcp_pose()
        arm.set_gripper(0.0, 20.0)
        # one finger pad over the rim: TCP at the rim (radius 35 mm), 4 cm above
        tgt = cpos.copy(); tgt[0] -= 0.035; tgt[2] = top + 0.04
        m = arm.move_to(tgt, orn, 0.2)
        for _ in range(1500):
            plant.step()
            if m.at_end and np.linalg.norm(arm.tcp_velocity()) < 1e-3: break
        plant.settle(0.3)
        plant.wrist.set_tare()
        js = p.getJointStates(arm.body, list(range(p.getNumJoints(arm.body, physicsClientId=plant.client))), physicsClientId=plant.client)
        qa = [s[0] for j, s in enumerate(js) if p.getJointInfo(arm.body, j, physicsClientId=plant.client)[2] != p.JOINT_FIXED]
        mR = effective_mass_kg(arm.body, TCP_LINK, qa, np.array([0, 0, -1.0]), plant.client)
        dn = tgt.copy(); dn[2] = top - 0.02
        m = arm.move_to(dn, orn, v, accel_mps2=2.0)
        pk = pkr = 0.0; vmax = 0.0; touched = False; trace = []
        for _ in range(int((0.1 / v + 0.5) / plant.dt)):
            plant.step()
            f = mon.force_n; fr = np.linalg.norm(plant.wrist.raw[:3] - plant.wrist.tare[:3])
            pk = max(pk, f); pkr = max(pkr, fr)
            touched = touched or f >= 2 or fr >= 20
            if not touched: vmax = max(vmax, np.linalg.norm(arm.tcp_velocity()))
            if touched and len(trace) < 14: trace.append(f'{f:.0f}/{fr:.0f}/{np.linalg.norm(arm.tcp_velocity())*1000:.0f}')
            if f > 300: break
        k = (pk / vmax) ** 2 / mR if vmax > 0 else float('nan')
        rows.append((v, vmax, mR, pk, pkr, k))
        print(f"estop {mon.estop} v_cmd {v:.3f} v_contact {vmax:.3f} m/s  m_R {mR:.2f} kg  peak filtered {pk:.1f} N raw {pkr:.1f} N  k=(F/v)^2/m {k:.3g} N/m", flush=True)

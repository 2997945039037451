"""Safety limits at load time, the speed & separation law, and the Safety wrapper on every motion.

No physics here, except a plant built (not stepped) to check the law's numbers on a real monitor.
"""

from __future__ import annotations

import pytest

import bt_manip
from bt_manip.errors import TaskError
from bt_manip.safety.decorator import Safety
from bt_manip.safety.limits import SafetySpec
from bt_manip.safety.monitor import REACTION_TIME_S, SafetyMonitor

from .conftest import TASKS, run_cli


def messages(path) -> list[str]:
    with pytest.raises(TaskError) as ei:
        bt_manip.load_task(path)
    return [str(d) for d in ei.value.diagnostics]


@pytest.mark.parametrize("block, field, bound", [
    ("{max_tcp_speed_mps: 1.5}", "max_tcp_speed_mps", "the largest value allowed is 1.0 m/s"),
    ("{collaborative_speed_mps: 0.5}", "collaborative_speed_mps", "the largest value allowed is 0.25 m/s"),
    ("{protective_stop_distance_m: 0.2}", "protective_stop_distance_m", "the smallest value allowed is 0.3 m"),
    ("{estop_distance_m: 0.05}", "estop_distance_m", "the smallest value allowed is 0.1 m"),
    ("{human_speed_mps: 1.0}", "human_speed_mps", "the smallest value allowed is 1.6 m/s"),
    ("{max_grip_force_n: 45}", "max_grip_force_n", "the largest value allowed is 40.0 N"),
])
def test_a_task_cannot_loosen_a_limit(write_task, block, field, bound):
    p = write_task(f"task: t\nsafety: {block}\ntree: success\n")
    (msg,) = messages(p)
    assert msg.startswith(f"{p}:2:") and f"safety.{field}: " in msg and "loosens the safety limit" in msg
    assert msg.endswith(bound)


def test_loosening_is_exit_2_with_position_and_no_traceback(write_task):
    p = write_task("task: t\nsafety:\n  max_force_n: 65\ntree: success\n")
    r = run_cli("validate", str(p))
    assert r.returncode == 2
    assert (f"{p}:3:16: safety.max_force_n: 65.0 loosens the safety limit max_force_n; "
            "the largest value allowed is 50.0 N") in r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr


def test_tightening_is_accepted_and_derived_limits_follow(write_task):
    p = write_task("""\
        task: t
        safety: {max_force_n: 30, full_speed_distance_m: 2.5, separation: iso_ts_15066,
                 impedance: stiff, human_patience_s: 5}
        tree: success
        """)
    s = bt_manip.load_task(p).safety
    assert s.max_force_n == 30 and s.compliance_force_n == 30 and s.estop_force_n == 45
    assert s.full_speed_distance_m == 2.5 and s.separation == "iso_ts_15066" and s.impedance == "stiff"
    assert SafetySpec().estop_force_n == 75.0  # 1.5 x 50 N, under the 150 N transient ceiling


def test_stiffness_outside_the_clamp_and_disordered_distances_are_rejected(write_task):
    p = write_task("task: t\nsafety: {impedance_stiffness_npm: [100, 5, 3000]}\ntree: success\n")
    (msg,) = messages(p)
    assert "stiffness out of range along y 5 N/m, z 3000 N/m; each must be within 10..2000 N/m" in msg
    p = write_task("task: t\nsafety: {estop_distance_m: 0.4}\ntree: success\n", name="u.yaml")
    (msg,) = messages(p)
    assert "estop_distance_m < protective_stop_distance_m < full_speed_distance_m (got 0.4 < 0.3 < 2.0)" in msg


def test_unknown_safety_key_is_an_error(write_task):
    p = write_task("task: t\nsafety: {max_forc_n: 20}\ntree: success\n")
    (msg,) = messages(p)
    assert "safety.max_forc_n" in msg and "max_force_n" in msg


def test_every_motion_leaf_of_every_task_sits_under_a_safety_decorator():
    tasks = sorted(TASKS.glob("*.yaml"))
    assert tasks, "no task files"
    checked = 0
    for path in tasks:
        spec = bt_manip.load_task(path)
        tree = bt_manip.build_tree(spec)
        for node in tree.root.iterate():
            if getattr(node, "bt_motion", False):
                assert isinstance(node.parent, Safety), f"{path.name}: {node.bt_path} is not wrapped"
                assert node.parent.decorated is node
                checked += 1
            if isinstance(node, Safety):
                assert getattr(node.decorated, "bt_motion", False)
    assert checked >= 5


def _monitor(**limits) -> SafetyMonitor:
    return SafetyMonitor(SafetySpec(**limits))


def test_linear_law_numbers():
    m = _monitor()
    law = m.linear_speed_limit
    assert law(None) == 1.0 and law(2.5) == 1.0 and law(2.0) == 1.0
    assert law(1.999) == pytest.approx(0.25)  # capped by the collaborative 0.25 m/s
    assert law(1.15) == pytest.approx(0.25)  # 0.5 (1.15 - 0.3) / 1.7 = 0.25
    assert law(0.65) == pytest.approx(0.5 * 0.35 / 1.7)
    assert law(0.3) == pytest.approx(0.0) and law(0.29) == 0.0 and law(0.05) == 0.0
    # A task that lowers the robot's limit lowers the whole law.
    assert _monitor(max_tcp_speed_mps=0.2).linear_speed_limit(1.5) == pytest.approx(0.2)


def test_iso_separation_distance_and_strict_mode_is_never_looser():
    m = _monitor(separation="iso_ts_15066")
    # S_p(0) = v_h T_r + C + Z_d + Z_r
    assert m.iso_separation_m(0.0) == pytest.approx(1.6 * REACTION_TIME_S + 0.208 + 0.10 + 0.02)
    # S_p(0.25): + v_h T_s + v_r T_r + v_r^2 / 2a with T_s = v_r / 2 m/s^2
    assert m.iso_separation_m(0.25) == pytest.approx(
        1.6 * (REACTION_TIME_S + 0.125) + 0.25 * REACTION_TIME_S + 0.25 ** 2 / 4 + 0.328)
    lin = _monitor()
    for d in [0.2, 0.3, 0.31, 0.34, 0.4, 0.6, 1.0, 1.9, 2.5]:
        v = m.iso_speed_limit(d)
        assert v == 0.0 or m.iso_separation_m(v) == pytest.approx(d)  # the largest speed that fits
        assert m.speed_limit(d) <= lin.speed_limit(d) + 1e-12
    assert m.speed_limit(0.32) == 0.0 < lin.speed_limit(0.32)  # S_p(0) = 0.34 m > 0.32 m

"""``place`` on the real plant: heavy loads set down where the wrist feels the surface, and the
arm failing to follow the lowering.

The held object's height is read from the plant's ground truth, at every physics step, by an
observer of the test; the skill itself knows only the wrist force and its own arm."""

from __future__ import annotations

import math

import pybullet as p
import pytest

from bt_manip.runner import run_task
from bt_manip.skills.place import Place

from .test_skill_reasons import scene, task


TABLE_Z = 0.625
#: A box 5 x 8 x 8 cm; plan_grasp takes it from the top across its 5 cm.
BOX = ("{name: box, category: box, shape: box, size_m: [0.05, 0.08, 0.08], mass_kg: %s, friction: 1.0, "
       "position_m: [0.5, 0.0]}")
BOX_REST_Z = TABLE_Z + 0.04  # its centre when it stands on the table


def tilt_deg(obj) -> float:
    x, y, _, _ = obj["orientation_xyzw"]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))


class Release:
    """Observer: the held object's height (ground truth) at the first physics step the fingers no
    longer hold it, and the place node's last message."""

    def __init__(self, name: str):
        self.name = name
        self.z_release: float | None = None

    def on_start(self, run):
        self.place = next(n for n in run.tree.root.iterate() if isinstance(n, Place))
        pl = run.plant
        body = pl.objects[self.name].body
        self.was_held = False

        def hook(plant):
            held = plant.grasped_body() == body
            if self.was_held and not held and self.z_release is None:
                self.z_release = p.getBasePositionAndOrientation(body, physicsClientId=plant.client)[0][2]
            self.was_held = self.was_held or held

        pl.step_hooks.append(hook)

    def on_tick(self, run):
        pass

    def on_end(self, run, report):
        self.message = self.place.feedback_message


@pytest.mark.parametrize("mass_kg", [1.5, 2.5, 3.0])
def test_heavy_box_is_set_down_not_dropped(write_task, mass_kg):
    """Boxes of 1.5, 2.5 and 3 kg (3 kg: the Panda's rated payload) are lowered onto the table and
    let go once they stand on it.

    Starting the slow last centimetre accelerates the box and the hand down: the wrist then carries
    less, (m + 1 kg) x the servo's 0.5-0.7 m/s^2, and the stop of the fast phase still rang in the
    baseline taken at its end (1.4 N off with 1.5 kg). Against that baseline the 2 N contact rise
    was "felt" 1 cm above the table: the boxes were released in the air and fell 8.4, 9.1 and
    9.1 mm ("contact ... +10.9 / +10.9 / +11.0 mm from the expected surface"). With the baseline
    taken at constant speed, the 2.5 kg box was felt at the table but only through the wrist
    signal's running median, two steps late: pressed with ~97 N, the safety layer yielded and
    lifted it, and it fell 4.1 mm. The watch now reads the sensor's own step."""
    s = scene(write_task, BOX % mass_kg)
    watch = Release("box")
    r = run_task(task(write_task, s, """\
        - detect_object: {target: box, output: "{b}"}
        - plan_grasp:    {object: "{b}", output: "{grasps}"}
        - approach:      {grasp: "{grasps}", chosen: "{grasp}"}
        - close_gripper: {max_force_n: 40}
        - lift:          {height_m: 0.1}
        - place:         {grasp: "{grasp}"}
        """), observers=[watch])
    assert r["exit_code"] == 0, r["failure"]
    assert r["failures"] == [] and not r["safety"]["estop"]
    m = watch.message
    assert m.startswith("placed [contact at t="), m
    gap_mm = float(m.split(", ")[1].split(" mm from the expected surface")[0])
    assert abs(gap_mm) < 2.0, m  # felt at the table, not 1 cm above it
    # Let go standing on the table: it did not fall.
    assert watch.z_release is not None and abs(watch.z_release - BOX_REST_Z) < 0.001, watch.z_release
    box = r["objects"]["box"]
    assert abs(box["position_m"][2] - BOX_REST_Z) < 0.0005
    assert tilt_deg(box) < 1

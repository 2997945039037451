"""Pick-and-lift of objects no shape model describes: camera estimate vs the true bounding box.

Each episode puts one object on the table (a random yaw and spot in reach), then runs
``detect_object -> plan_grasp -> approach -> close_gripper -> lift`` and succeeds when the object
is lifted 8 cm and held. Two sets:

* ``random_urdfs``: pybullet_data's ``random_urdfs/NNN`` objects whose number does not end in 0
  (those ending in 0 are kept out for a later check on objects not tuned on), category
  ``object`` (no shape model), each scaled so the narrowest side of its bounding box as loaded is
  at most 60 mm;
* named: duck, teddy, lego, jenga, cube_small (category ``object``), sphere_small and a 60 mm
  soccerball (category ``ball``: the sphere model).

Beside each, the ablation: the same scenes, planner, approach and grip with the estimate replaced
by the object's true axis-aligned bounding box (``bench/gt_box.py``, which reads the simulator:
a bench may, a skill may not). Rates come with a 95 % Wilson interval and the failures by reason.

    .venv/bin/python bench/bench_objects.py [--objects N] [--start K] [--seeds S] [--workers K] [--sets random,named]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from collections import Counter
from pathlib import Path

from _util import ROOT, machine, table

from bt_manip.eval import default_workers, evaluate, wilson

#: Narrowest width (m) the random_urdfs objects are scaled down to, at most.
MAX_WIDTH_M = 0.06

NAMED = [  # (name, urdf, category, scale or None: fit to MAX_WIDTH_M)
    ("duck", "duck_vhacd.urdf", "object", None),
    ("teddy", "teddy_vhacd.urdf", "object", None),
    ("lego", "lego/lego.urdf", "object", 1.0),
    ("jenga", "jenga/jenga.urdf", "object", 1.0),
    ("cube_small", "cube_small.urdf", "object", 1.0),
    ("sphere_small", "sphere_small.urdf", "ball", 1.0),
    ("soccerball", "soccerball.urdf", "ball", 0.06),
]

SCENE = """\
scene: bench_objects_{name}
objects:
  - name: {name}
    category: {category}
    shape: urdf
    urdf: {urdf}
    scale: {scale:.5f}
    footprint_m: {footprint:.4f}
    mass_kg: 0.1
    friction: 1.0
    yaw_rad: [-3.14159, 3.14159]
    region: {{x_m: [0.45, 0.62], y_m: [-0.15, 0.15]}}
"""

TASK = """\
task: bench_objects_{pipeline}_{name}
scene: {scene}
{plugins}safety: {{max_force_n: 40}}
tree:
  sequence:
    - {estimate}
    - plan_grasp:    {{object: "{{obj}}", output: "{{grasps}}"}}
    - approach:      {{grasp: "{{grasps}}", standoff_m: 0.10}}
    - close_gripper: {{max_force_n: 20}}
    - lift:          {{height_m: 0.10}}
success:
  - object_lifted: {{object: {name}, min_height_m: 0.08}}
"""

PIPELINES = {
    "camera": ("", 'detect_object: {{target: {name}, output: "{{obj}}"}}'),
    "true_box": (f"plugins: [{ROOT / 'bench' / 'gt_box.py'}]\n", 'ground_truth_box: {{target: {name}, output: "{{obj}}"}}'),
}


def extent(urdf: str) -> tuple[float, float, float]:
    """Bounding-box extents (m) of a URDF as loaded at scale 1."""
    import pybullet as p
    import pybullet_data

    c = p.connect(p.DIRECT)
    try:
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        b = p.loadURDF(urdf, physicsClientId=c)
        boxes = [p.getAABB(b, j, physicsClientId=c) for j in range(-1, p.getNumJoints(b, physicsClientId=c))]
        return tuple(max(bb[1][k] for bb in boxes) - min(bb[0][k] for bb in boxes) for k in range(3))
    finally:
        p.disconnect(c)


def objects(sets: list[str], n_random: int, start: int = 0) -> list[tuple[str, str, str, str, float, float]]:
    """(set, name, urdf, category, scale, footprint radius m) of every object benched."""
    import pybullet_data

    out = []
    if "random" in sets:
        root = Path(pybullet_data.getDataPath()) / "random_urdfs"
        nums = sorted(d.name for d in root.iterdir() if d.is_dir() and d.name.isdigit() and not d.name.endswith("0"))
        for num in nums[start:start + n_random]:
            urdf = f"random_urdfs/{num}/{num}.urdf"
            dx, dy, _ = extent(urdf)
            s = min(1.0, MAX_WIDTH_M / min(dx, dy))
            out.append(("random_urdfs", f"r{num}", urdf, "object", s, 0.5 * s * math.hypot(dx, dy)))
    if "named" in sets:
        for name, urdf, cat, scale in NAMED:
            dx, dy, _ = extent(urdf)
            s = scale if scale is not None else min(1.0, MAX_WIDTH_M / min(dx, dy))
            out.append(("named", name, urdf, cat, s, 0.5 * s * math.hypot(dx, dy)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=60, help="random_urdfs objects (N numbers from --start)")
    ap.add_argument("--start", type=int, default=0, help="skip the first K random_urdfs numbers")
    ap.add_argument("--seeds", type=int, default=3, help="episodes (seeds 0..S-1) per object and pipeline")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--sets", default="random,named", help="comma-separated: random, named")
    ap.add_argument("--pipelines", default="camera,true_box", help="comma-separated: camera, true_box")
    args = ap.parse_args()
    sets = args.sets.split(",")
    pipes = args.pipelines.split(",")
    objs = objects(sets, args.objects, args.start)
    print(f"== bench_objects: {len(objs)} objects x {args.seeds} seeds, pipelines {', '.join(pipes)}, "
          f"{args.workers} workers ==")
    print(f"machine: {machine()}")
    tally: dict[tuple[str, str], list] = {}
    per_object = []
    with tempfile.TemporaryDirectory() as tmp:
        for set_name, name, urdf, cat, scale, fp in objs:
            scene = Path(tmp) / f"{name}.scene.yaml"
            scene.write_text(SCENE.format(name=name, urdf=urdf, category=cat, scale=scale, footprint=fp))
            row = [set_name, name, f"{scale:.2f}"]
            for pipe in pipes:
                plugins, est = PIPELINES[pipe]
                task = Path(tmp) / f"{pipe}_{name}.yaml"
                task.write_text(TASK.format(pipeline=pipe, name=name, scene=scene, plugins=plugins,
                                            estimate=est.format(name=name)))
                rep = evaluate(task, args.seeds, workers=args.workers)
                t = tally.setdefault((set_name, pipe), [0, 0, Counter()])
                t[0] += rep["successes"]
                t[1] += rep["episodes"]
                t[2].update(rep["failures_by_reason"])
                row.append(f"{rep['successes']}/{rep['episodes']}")
                row.append(", ".join(f"{k} {v}" for k, v in rep["failures_by_reason"].items()) or "-")
            per_object.append(row)
            print("  " + "  ".join(row), flush=True)
    heads = ["set", "object", "scale"]
    for pipe in pipes:
        heads += [pipe, f"{pipe} failures"]
    print()
    print(table(heads, per_object))
    print()
    rows = []
    for (set_name, pipe), (k, n, why) in sorted(tally.items()):
        lo, hi = wilson(k, n)
        rows.append([set_name, pipe, f"{k}/{n}", f"{100 * k / max(n, 1):.1f}%", f"[{100 * lo:.1f}, {100 * hi:.1f}]",
                     ", ".join(f"{r} {c}" for r, c in why.most_common()) or "-"])
    print(table(["set", "pipeline", "lifted", "rate", "Wilson 95%", "failures"], rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

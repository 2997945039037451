"""Grasp planners compared: force_closure vs the heuristic baseline, success rates side by side.

Each episode picks one object (the box, then the bottle) out of clutter (``sim/table_clutter.yaml``:
three cans packed a centimetre or two around them; masses 0.2-0.9 kg, friction 0.5-1.0, the box
turned at random) and lifts it 10 cm. Both planners get the same seeds, the same perception, the
same approach (best reachable grasp first, falling back to the next) and the same grip (20 N).
An episode succeeds when the object is lifted and held, with no emergency stop (a finger or the
hand touching a neighbour is a collision stop).

    .venv/bin/python bench/bench_grasp.py [--episodes N] [--workers K]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from _util import ROOT, env_int, machine, table

from bt_manip.eval import default_workers, evaluate

TASK = """\
task: bench_grasp_{planner}_{target}
scene: {scene}
safety: {{max_force_n: 40}}
tree:
  sequence:
    - detect_object: {{target: {target}, output: "{{obj}}", max_uncertainty_m: 0.05}}
    - plan_grasp:    {{object: "{{obj}}", output: "{{grasps}}", planner: {planner}}}
    - approach:      {{grasp: "{{grasps}}", standoff_m: 0.10}}
    - close_gripper: {{max_force_n: 20}}
    - lift:          {{height_m: 0.10}}
success:
  - object_lifted: {{object: {target}, min_height_m: 0.08}}
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=env_int("BENCH_GRASP_EPISODES", 30))
    ap.add_argument("--workers", type=int, default=default_workers())
    args = ap.parse_args()
    scene = ROOT / "sim" / "table_clutter.yaml"
    print(f"== grasp planners: {args.episodes} episodes per object and planner (seeds 0-{args.episodes - 1}), "
          f"{args.workers} workers ==")
    print(f"machine: {machine()}")
    rows = []
    totals = {"heuristic": [0, 0], "force_closure": [0, 0]}
    with tempfile.TemporaryDirectory() as tmp:
        for target in ("box", "bottle"):
            row = [target]
            for planner in ("heuristic", "force_closure"):
                f = Path(tmp) / f"{planner}_{target}.yaml"
                f.write_text(TASK.format(planner=planner, target=target, scene=scene))
                rep = evaluate(f, args.episodes, workers=args.workers)
                why = ", ".join(f"{k} {v}" for k, v in rep["failures_by_reason"].items()) or "-"
                lo, hi = rep["wilson95"]
                row += [f"{rep['successes']}/{rep['episodes']} ({100 * rep['success_rate']:.0f}%, "
                        f"[{100 * lo:.0f}, {100 * hi:.0f}])", why]
                totals[planner][0] += rep["successes"]
                totals[planner][1] += rep["episodes"]
            rows.append(row)
    rows.append(["all"] + sum(([f"{s}/{n} ({100 * s / n:.0f}%)", ""] for s, n in totals.values()), []))
    print(table(["object", "heuristic", "failures", "force_closure", "failures"], rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

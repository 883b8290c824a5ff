"""Stance slip and landing error of a recorded walk, split into feet on inclined faces and feet on treads:

    .venv/bin/python benchmarks/face_slip.py runs/bench_walk/stairs_faces_active

A stance counts as on a face when the ground-truth foot at its start touches an inclined face
(fcp_common.terrain.Terrain.inclined_contact, the rule of metrics.json's feet.steps_on_faces); a landing when its
planned CP lies on a face. Prints JSON (count, mean, 90th percentile, max in mm).
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from fcp_bringup.analysis.feet import FACE_TOL, foot_events, resolve_control_dt  # noqa: E402
from fcp_bringup.analysis.series import WalkSeries  # noqa: E402
from fcp_common.robot import load_robot  # noqa: E402


def stats(a):
    if not a:
        return None
    return {"n": len(a), "mean_mm": round(1000 * float(np.mean(a)), 1),
            "p90_mm": round(1000 * float(np.percentile(a, 90)), 1), "max_mm": round(1000 * float(np.max(a)), 1)}


def run_series(argv, usage: str):
    """The WalkSeries of the one recording argv names (sys.argv without the script when None); None, with the
    usage on stderr, for any other argv."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print(usage, file=sys.stderr)
        return None
    return WalkSeries.from_bag(argv[0])


def main(argv=None) -> int:
    s = run_series(argv, __doc__)
    if s is None:
        return 2
    argv = sys.argv[1:] if argv is None else argv
    if s.terrain is None:
        print(f"face_slip: {argv[0]} has no /plan/terrain", file=sys.stderr)
        return 2
    dt = resolve_control_dt(s, s.meta)
    ev = foot_events(s, dt)
    r = load_robot().leg.foot_radius
    t = s.terrain
    slip = {"face": [], "tread": []}
    land = {"face": [], "tread": []}
    for e in ev.stances:
        if e["slip_m"] is None:
            continue
        i = int(np.argmin(np.abs(s.feet_t - e["tick"] * dt)))
        x, _, z = s.feet_pos[i, 2 * (e["segment"] - 1) + (0 if e["side"] == "R" else 1)]
        slip["face" if t.inclined_contact(x, z, r, FACE_TOL) is not None else "tread"].append(e["slip_m"])
    for e in ev.touchdowns:
        if e["error_m"] is not None:
            cp = s.cp_pos[e["cp"] - 1]
            land["face" if t.inclined_contact(cp[0], cp[2], r) is not None else "tread"].append(e["error_m"])
    print(json.dumps({"slip_on_face": stats(slip["face"]), "slip_on_tread": stats(slip["tread"]),
                      "landing_face_cp": stats(land["face"]), "landing_tread_cp": stats(land["tread"])}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

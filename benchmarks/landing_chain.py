"""Where a recorded walk's CP landing errors come from, along the chain of feet that follow each other:

    .venv/bin/python benchmarks/landing_chain.py runs/bench_walk/stairs_faces_active

For every touch-down of segment s >= 2 on C_i (metrics.json's steps, fcp_bringup.analysis.feet.foot_events) its
forward foot - segment s - 1's foot of the same side, whose stance on C_i the FCP rule follows - is looked up at
the last tick of that stance (its lift-off). The landing error against the planned CP, e = |touch-down - C_i|,
then splits into
  inherited  |forward foot at its lift-off - C_i|: where the forward foot left the CP (its own landing error and
             its slip in stance);
  follow     |touch-down - forward foot at its lift-off|: how closely the foot stepped where the forward foot
             had been (also given horizontally).
Also, per segment: the mean displacement of its stance feet from touch-down to lift-off, along f's tangent,
across it and up (a foot creeping the same way in every stance is pushed, not jostled). And the WORST landings
of the walk, each with its chain of feet on the same CP back to the head: (segment, touch-down tick, landing
error, that stance's slip), so that one sees where along the chain the error was born. On a terrain with an
obstacle, also the landings on CPs beyond its end (x > Terrain.end_x) against those before and on it, and the
head's stance creep along f in each part (`beyond_obstacle`). Prints JSON (mm).
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from face_slip import run_series, stats  # noqa: E402  (this directory; stats: count, mean, p90, max in mm)

from fcp_bringup.analysis.feet import foot_events, resolve_control_dt  # noqa: E402
from fcp_bringup.analysis.geometry import along_across_up, resolve_u_end, trajectory  # noqa: E402

WORST = 5                     # landings listed with their chains


def chains(ev, n: int = WORST) -> list:
    """The n largest landing errors, each with the stances on its CP from its own segment forward to the head."""
    on = {(t["segment"], t["side"], t["cp"]): t for t in ev.touchdowns}
    slip = {(x["segment"], x["side"], x["tick"]): x["slip_m"] for x in ev.stances}

    def mm(v):
        return None if v is None else round(1000 * float(v), 1)

    out = []
    for t in sorted((t for t in ev.touchdowns if t["error_m"] is not None), key=lambda t: -t["error_m"])[:n]:
        links = []
        for seg in range(t["segment"], 0, -1):
            x = on.get((seg, t["side"], t["cp"]))
            if x is None:
                break
            links.append({"segment": seg, "tick": x["tick"], "landing_mm": mm(x["error_m"]),
                          "slip_mm": mm(slip.get((seg, t["side"], x["tick"])))})
        out.append({"segment": t["segment"], "side": t["side"], "cp": t["cp"], "landing_mm": mm(t["error_m"]),
                    "chain": links})
    return out


def beyond(end_x: float, ev, cp_pos, head_creep, head_starts) -> dict:
    """Landing errors on CPs before and on the obstacle (x <= end_x) and beyond it, and the head's mean stance
    creep along f for stances that began in each part (mm)."""
    land = {"before_and_on": [], "beyond": []}
    for t in ev.touchdowns:
        if t["error_m"] is not None:
            land["beyond" if cp_pos[t["cp"] - 1][0] > end_x else "before_and_on"].append(t["error_m"])
    creep = {"before_and_on": [], "beyond": []}
    for c, x0 in zip(head_creep, head_starts):
        creep["beyond" if x0 > end_x else "before_and_on"].append(c[0])
    return {"end_x_m": round(float(end_x), 3),
            **{k: {"landing": stats(v), "head_creep_along_f_mean_mm":
                   round(1000 * float(np.mean(creep[k])), 1) if creep[k] else None} for k, v in land.items()}}


def main(argv=None) -> int:
    s = run_series(argv, __doc__)
    if s is None:
        return 2
    argv = sys.argv[1:] if argv is None else argv
    dt = resolve_control_dt(s, s.meta)
    if dt is None or not len(s.feet_t):
        print(f"landing_chain: {argv[0]} has no ground-truth feet or control period", file=sys.stderr)
        return 2
    ev = foot_events(s, dt)
    f = trajectory(s, resolve_u_end(s, s.meta))

    def sample(tick):
        i = int(np.argmin(np.abs(s.feet_t - tick * dt)))
        return i if abs(s.feet_t[i] - tick * dt) <= 0.5 * dt + 1e-9 else None

    def foot(seg, side):
        return 2 * (seg - 1) + (0 if side == "R" else 1)

    end_of = {(x["segment"], x["side"], x["tick"]): x["end_tick"] for x in ev.stances}
    stance_on = {(t["segment"], t["side"], t["cp"]): t["tick"] for t in ev.touchdowns}
    e, inherited, follow, follow_xy = [], [], [], []
    per_seg = {}
    for t in ev.touchdowns:
        seg, side, cp = t["segment"], t["side"], t["cp"]
        if t["error_m"] is None:
            continue
        row = per_seg.setdefault(seg, {"e": [], "inherited": [], "follow_xy": []})
        row["e"].append(t["error_m"])
        if seg < 2:
            continue
        start = stance_on.get((seg - 1, side, cp))
        end = end_of.get((seg - 1, side, start)) if start is not None else None
        i, j = sample(t["tick"]), (sample(end - 1) if end is not None else None)
        if i is None or j is None:
            continue
        p_td, p_fwd = s.feet_pos[i, foot(seg, side)], s.feet_pos[j, foot(seg - 1, side)]
        e.append(t["error_m"])
        inherited.append(float(np.linalg.norm(p_fwd - s.cp_pos[cp - 1])))
        follow.append(float(np.linalg.norm(p_td - p_fwd)))
        follow_xy.append(float(np.linalg.norm((p_td - p_fwd)[:2])))
        row["inherited"].append(inherited[-1])
        row["follow_xy"].append(follow_xy[-1])
    creep, starts = {}, {}
    for x in ev.stances:
        i, j = sample(x["tick"]), sample(x["end_tick"] - 1)
        if i is None or j is None or j <= i:
            continue
        k = foot(x["segment"], x["side"])
        p0, p1 = s.feet_pos[i, k], s.feet_pos[j, k]
        creep.setdefault(x["segment"], []).append(along_across_up(f, p0, p1 - p0))
        starts.setdefault(x["segment"], []).append(float(p0[0]))
    out = {"landing_s>=2": stats(e), "inherited": stats(inherited), "follow": stats(follow),
           "follow_horizontal": stats(follow_xy),
           "per_segment": {str(k): {"landing_mean_mm": round(1000 * float(np.mean(v["e"])), 1),
                                    "inherited_mean_mm": (round(1000 * float(np.mean(v["inherited"])), 1)
                                                          if v["inherited"] else None),
                                    "follow_horizontal_mean_mm": (round(1000 * float(np.mean(v["follow_xy"])), 1)
                                                                  if v["follow_xy"] else None),
                                    "stance_creep_mean_mm": dict(zip(("along_f", "across", "up"), (
                                        round(1000 * float(c), 1) for c in np.mean(creep[k], axis=0))))
                                    if k in creep else None}
                           for k, v in sorted(per_seg.items())},
           "worst": chains(ev)}
    if s.terrain is not None and s.terrain.end_x > s.terrain.start_x:
        out["beyond_obstacle"] = beyond(s.terrain.end_x, ev, s.cp_pos, creep.get(1, []), starts.get(1, []))
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

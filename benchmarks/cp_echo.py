"""Where a follower's foot lands and what it is then sent to do: an in-process walk (fcp_bringup.inprocess.TwinWalk)
probed at every touch-down. Only this probe reads ground truth; the controllers get what they always get.

    PYTHONPATH=. .venv/bin/python benchmarks/cp_echo.py --scenario flat_curve --segments 10 [--duration T] \
        [--bridge-param NAME=VALUE ...] [--out FILE.json]

At every touch-down (mode 3 -> 4) of segment s on C_j:
- landing against the forward foot: the landed foot against where segment s-1's foot on C_j stood last (the head:
  against the plan's C_j), in the ground's plane; and against the plan's C_j (metrics.json's CP landing error);
- the commanded jump: the stance target x_4* of eq. 18 minus the landed foot, in the plane of Sigma_{B_s} (the
  whole jump, not the first share gait.stance_ramp sends at once).
And where on f: every touch-down's kappa' (d kappa / du of f's plan-view curvature, over the pitch around the CP's
nearest point), and for the followers (s >= 3) the correlation of the jump across the body (y of Sigma_{B_s}) with
it, and the mean jump where |kappa'| > CHANGING (the clothoids) against elsewhere.
Then the echo: for two segments s, s+1 (s >= 2) that touched down on the same CP, how alike their jumps are
(cosine, and the size of their difference against their size), and per CP the mean jump of segments 3 .. S and
how far each of them is from it. A jump that belongs to the CP and not to the segment is the same for every
follower landing there.
"""
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import walk_probe_cli  # noqa: E402

import fcp_bringup.inprocess as inprocess  # noqa: E402
from fcp_common import names  # noqa: E402
from fcp_common.kinematics import leg_fk  # noqa: E402
from fcp_planner.node import load_plan  # noqa: E402
from fcp_segment.gait import DESCEND, STANCE  # noqa: E402

SIDES = names.LEGS                 # ("R", "L")
ECHO_MIN_MM = 3.0                  # pairs of jumps both at least this large enter the cosine statistic
CP_MIN_FOLLOWERS = 6               # a CP enters the per-CP statistic with at least this many of segments 3 .. S
CHANGING = 0.3                     # [1/m^2] |kappa'| above this: where f's curvature changes


def kappa_prime(traj, u: float, span: float, h: float = 0.01) -> float:
    """d kappa / du of f's plan-view curvature at u, as the difference of kappa over `span` around u (numerical)."""
    def heading(v):
        t = traj.tangent(v)
        return float(np.arctan2(t[1], t[0]))

    def kappa(v):
        return math.remainder(heading(v + h) - heading(v - h), 2 * math.pi) / (2 * h)   # across +-pi too
    return (kappa(u + 0.5 * span) - kappa(u - 0.5 * span)) / span


def _stats(v) -> dict:
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "mean": round(float(np.mean(v)), 3), "p90": round(float(np.percentile(v, 90)), 3),
            "max": round(float(np.max(v)), 3)}


def probe(scenario: str, segments: int, duration=None, bridge_params=None) -> dict:
    """Run the walk; returns the touch-downs and their statistics (module docstring)."""
    plan = load_plan(scenario, segments)
    if duration is None:
        duration = plan.tail_time()
    tw = inprocess.TwinWalk(plan, duration=duration, bridge_params=bridge_params)
    w = tw.world
    stood = {}                     # (s, j) -> world position of segment s's foot on C_j, its last stance tick
    rows = []
    for s, c in tw.ctrl.items():
        def wrap(inp, s=s, c=c, step=c.step):
            before = {side: c.legs[side].mode for side in SIDES}
            out = step(inp)        # the segments answer before the tick's physics: w holds the sensed state
            for side in SIDES:
                leg = c.legs[side]
                if leg.mode != STANCE:
                    continue
                foot_w = np.asarray(w.foot_position(s, side), dtype=float)
                if before[side] == DESCEND:
                    j = leg.cp
                    cp = np.asarray(plan.cps[j - 1], dtype=float)
                    fwd = cp if s == 1 else stood.get((s - 1, j))
                    jump = c._last_x4[side] - leg_fk(c.robot, side, c._split(inp.q)[2][side])
                    rows.append({"segment": s, "side": side, "cp": int(j), "tick": int(w.tick),
                                 "landing_vs_forward_mm": None if fwd is None else
                                 round(1e3 * float(np.linalg.norm((foot_w - fwd)[:2])), 3),
                                 "landing_vs_plan_mm": round(1e3 * float(np.linalg.norm((foot_w - cp)[:2])), 3),
                                 "jump_mm": [round(1e3 * float(v), 3) for v in jump[:2]],
                                 "kappa_prime": round(kappa_prime(plan.trajectory, plan.trajectory.nearest(cp)[0],
                                                                  plan.robot.segment_pitch), 4)})
                stood[(s, leg.cp)] = foot_w
            return out
        c.step = wrap
    tw.start()
    while not tw.done():
        tw.tick()
    tw.close()
    return summarise(rows, segments, scenario, duration)


def summarise(rows, segments: int, scenario: str = "", duration: float = 0.0) -> dict:
    """The statistics of the touch-down rows of probe() (pure)."""
    per = {}
    for s in range(1, segments + 1):
        r = [x for x in rows if x["segment"] == s]
        per[str(s)] = {"landing_vs_forward_mm": _stats([x["landing_vs_forward_mm"] for x in r
                                                         if x["landing_vs_forward_mm"] is not None]),
                       "landing_vs_plan_mm": _stats([x["landing_vs_plan_mm"] for x in r]),
                       "jump_mm": _stats([float(np.hypot(*x["jump_mm"])) for x in r])}
    jump = {(x["segment"], x["cp"]): np.array(x["jump_mm"], dtype=float) for x in rows}
    pairs = [(v, jump[(s + 1, j)]) for (s, j), v in jump.items() if s >= 2 and (s + 1, j) in jump]
    cos, diff, size = [], [], []
    for a, b in pairs:
        na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
        diff.append(float(np.linalg.norm(b - a)))
        size.append(nb)
        if na >= ECHO_MIN_MM and nb >= ECHO_MIN_MM:
            cos.append(float(a @ b) / (na * nb))
    per_cp = []
    for j in sorted({j for (_, j) in jump}):
        v = np.array([jump[(s, j)] for s in range(3, segments + 1) if (s, j) in jump])
        if len(v) >= CP_MIN_FOLLOWERS:
            m = v.mean(axis=0)
            per_cp.append({"cp": int(j), "followers": int(len(v)), "mean_jump_mm": round(float(np.linalg.norm(m)), 3),
                           "spread_mm": round(float(np.mean(np.linalg.norm(v - m, axis=1))), 3)})
    echo = {"pairs": len(pairs), "pairs_both_over_min": len(cos), "min_mm": ECHO_MIN_MM,
            "cosine_median": round(float(np.median(cos)), 4) if cos else None,
            "share_cosine_over_0_8": round(float(np.mean(np.array(cos) > 0.8)), 3) if cos else None,
            "difference_mean_mm": round(float(np.mean(diff)), 3) if diff else None,
            "jump_mean_mm": round(float(np.mean(size)), 3) if size else None}
    cps = {"n": len(per_cp), "min_followers": CP_MIN_FOLLOWERS,
           "mean_jump_median_mm": round(float(np.median([c["mean_jump_mm"] for c in per_cp])), 3) if per_cp else None,
           "spread_median_mm": round(float(np.median([c["spread_mm"] for c in per_cp])), 3) if per_cp else None,
           "largest": sorted(per_cp, key=lambda c: -c["mean_jump_mm"])[:8]}
    return {"scenario": scenario, "segments": segments, "duration_s": round(float(duration), 3),
            "touchdowns": len(rows), "per_segment": per, "echo": echo, "per_cp": cps,
            "curvature": _curvature(rows), "rows": rows}


def _curvature(rows) -> dict:
    """The followers' (s >= 3) jumps against kappa' at their CPs (rows with "kappa_prime")."""
    r = [x for x in rows if x["segment"] >= 3 and "kappa_prime" in x]
    if len(r) < 3:
        return {"followers": len(r)}
    kp = np.array([x["kappa_prime"] for x in r], dtype=float)
    across = np.array([x["jump_mm"][1] for x in r], dtype=float)
    size = np.array([float(np.hypot(*x["jump_mm"])) for x in r])
    changing = np.abs(kp) > CHANGING
    corr = float(np.corrcoef(across, kp)[0, 1]) if np.std(kp) > 0 and np.std(across) > 0 else None
    return {"followers": len(r), "changing_min": CHANGING,
            "corr_jump_across_kappa_prime": None if corr is None else round(corr, 3),
            "where_changing": {"n": int(changing.sum()),
                               "jump_mean_mm": round(float(size[changing].mean()), 3) if changing.any() else None},
            "elsewhere": {"n": int((~changing).sum()),
                          "jump_mean_mm": round(float(size[~changing].mean()), 3) if (~changing).any() else None}}


def main(argv=None) -> int:
    got = walk_probe_cli.run(argv, __doc__.splitlines()[0], "cp_echo", probe)
    if got is None:
        return 2
    a, out = got
    print(f"{out['touchdowns']} touch-downs of {a.segments} segments ({a.scenario}, {out['duration_s']} s)")
    print("segment: landing against the forward foot | against the plan | commanded jump (mean / p90 / max, mm)")
    for s, p in out["per_segment"].items():
        f, pl, j = p["landing_vs_forward_mm"], p["landing_vs_plan_mm"], p["jump_mm"]
        if not j["n"]:
            continue
        print(f"  {int(s):2d}: {f.get('mean', 0):6.2f} / {f.get('p90', 0):6.2f} / {f.get('max', 0):6.2f} | "
              f"{pl['mean']:6.2f} / {pl['p90']:6.2f} / {pl['max']:6.2f} | {j['mean']:6.2f} / {j['p90']:6.2f} / "
              f"{j['max']:6.2f}")
    print(f"echo: {out['echo']}")
    print(f"per CP (segments 3 .. S): {({k: v for k, v in out['per_cp'].items() if k != 'largest'})}")
    print(f"where f's curvature changes (segments 3 .. S): {out['curvature']}")
    for c in out["per_cp"]["largest"]:
        print(f"  {c}")
    walk_probe_cli.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""When stance feet slide, and what sends them: an in-process walk (fcp_bringup.inprocess.TwinWalk, the distributed
run's exact twin) probed tick by tick. Only this probe reads ground truth; the controllers get what they always get.

    PYTHONPATH=. .venv/bin/python benchmarks/touchdown_jump.py --scenario flat_curve --segments 10 [--duration T] \
        [--bridge-param NAME=VALUE ...] [--out FILE.json]

For every stance phase that began with a touch-down (mode 3 -> 4):
- the commanded jump: how far the first stance target x_4* (eq. 18) lies from the landed foot, |x_4* - foot| in
  the plane of the body (Sigma_{B_s} x, y; the foot by the segment's own kinematics, as the controller sees it);
  with gait.stance_ramp > 0 it is the first tick's command, the ramp's first share of that jump;
- the foot's true move in the ground's plane over that first tick (ground truth);
- the foot's sliding (in the ground's plane, from its touch-down point) at the end of the first tick, of the third
  and over the whole stance (the last is metrics.json's stance slip).
Prints the summary (how much of all sliding happens in a stance's first tick and first three ticks; how closely the
first tick's move follows the commanded jump) and the stances that slid most; --out writes it all as JSON.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import walk_probe_cli  # noqa: E402

import fcp_bringup.inprocess as inprocess  # noqa: E402
from fcp_bringup.analysis.feet import stance_displacement  # noqa: E402
from fcp_common import names  # noqa: E402
from fcp_common.kinematics import leg_fk  # noqa: E402
from fcp_planner.node import load_plan  # noqa: E402
from fcp_segment.gait import DESCEND, STANCE  # noqa: E402

SIDES = names.LEGS                 # ("R", "L")


def probe(scenario: str, segments: int, duration=None, sink=None, bridge_params=None) -> dict:
    """Run the walk; returns the summary and the stances (module docstring). sink: gets every message the walk
    publishes (publish(topic, msg)), as TwinWalk's; bridge_params: more fcp-sim-bridge parameters (TwinWalk's)."""
    plan = load_plan(scenario, segments)
    if duration is None:
        duration = plan.tail_time()
    tw = inprocess.TwinWalk(plan, duration=duration, sink=sink, bridge_params=bridge_params)
    w = tw.world
    terrain = plan.scenario.terrain
    open_st, done = {}, []
    for s, c in tw.ctrl.items():
        def wrap(inp, s=s, c=c, step=c.step):
            before = {side: c.legs[side].mode for side in SIDES}
            out = step(inp)            # the segments answer before the tick's physics: w holds the sensed state
            for side in SIDES:
                key = (s, side)
                if before[side] == DESCEND and c.legs[side].mode == STANCE:
                    d = out.diagnostics.x_target[side] - leg_fk(c.robot, side, c._split(inp.q)[2][side])
                    p0 = np.asarray(w.foot_position(s, side), dtype=float)
                    open_st[key] = {"segment": s, "side": side, "tick": w.tick,
                                    "commanded_jump_m": float(np.linalg.norm(d[:2])),
                                    "touch_force_n": float(inp.foot_force[SIDES.index(side)]),
                                    "feet": [p0], "closed": False}
                elif before[side] == STANCE and c.legs[side].mode != STANCE and key in open_st:
                    st = open_st.pop(key)
                    st["feet"].pop()   # the sample of the lift-off tick is not the stance's (metrics' convention)
                    st["closed"] = True
                    done.append(st)
            return out
        c.step = wrap
    tw.start()
    while not tw.done():
        tw.tick()
        for (s, side), st in open_st.items():
            st["feet"].append(np.asarray(w.foot_position(s, side), dtype=float))
    tw.close()
    done.extend(open_st.values())
    rows = []
    for st in done:
        if len(st["feet"]) < 2:
            continue
        d = stance_displacement(terrain, st["feet"][0], st["feet"])[0]
        rows.append({"segment": st["segment"], "side": st["side"], "tick": st["tick"],
                     "commanded_jump_mm": round(1e3 * st["commanded_jump_m"], 2),
                     "touch_force_n": round(st["touch_force_n"], 1),
                     "first_tick_mm": round(1e3 * float(d[1]), 2),
                     "first_3_ticks_mm": round(1e3 * float(np.max(d[:4])), 2),
                     "slip_mm": round(1e3 * float(np.max(d)), 2), "slip_m": float(np.max(d)), "ticks": int(len(d)),
                     "closed": st["closed"]})
    cmd = np.array([r["commanded_jump_mm"] for r in rows])
    one = np.array([r["first_tick_mm"] for r in rows])
    three = np.array([r["first_3_ticks_mm"] for r in rows])
    slip = np.array([r["slip_mm"] for r in rows])

    def stats(v):
        return {"mean": round(float(np.mean(v)), 2), "p90": round(float(np.percentile(v, 90)), 2),
                "max": round(float(np.max(v)), 2)}
    out = {"scenario": scenario, "segments": segments, "duration_s": round(float(duration), 3), "stances": len(rows),
           "commanded_jump_mm": stats(cmd), "first_tick_mm": stats(one), "first_3_ticks_mm": stats(three),
           "slip_mm": stats(slip),
           "share_of_slip_in_first_tick": round(float(one.sum() / slip.sum()), 3),
           "share_of_slip_in_first_3_ticks": round(float(three.sum() / slip.sum()), 3),
           "corr_first_tick_vs_commanded": round(float(np.corrcoef(cmd, one)[0, 1]), 3),
           "first_tick_over_commanded_plus_5mm": [r for r in rows if r["first_tick_mm"] > r["commanded_jump_mm"] + 5],
           "worst": sorted(rows, key=lambda r: -r["slip_mm"])[:12], "rows": rows}
    return out


def main(argv=None) -> int:
    got = walk_probe_cli.run(argv, __doc__.splitlines()[0], "touchdown_jump", probe)
    if got is None:
        return 2
    a, out = got
    for k in ("stances", "commanded_jump_mm", "first_tick_mm", "first_3_ticks_mm", "slip_mm",
              "share_of_slip_in_first_tick", "share_of_slip_in_first_3_ticks", "corr_first_tick_vs_commanded"):
        print(f"{k}: {out[k]}")
    print("first tick more than 5 mm beyond the commanded jump:")
    for r in out["first_tick_over_commanded_plus_5mm"]:
        print(f"  {r}")
    print("the stances that slid most:")
    for r in out["worst"]:
        print(f"  {r}")
    walk_probe_cli.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

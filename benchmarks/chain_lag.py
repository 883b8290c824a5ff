"""How far the chain lags its plan, and how the head's stance feet leave their CPs, sampled through an in-process
walk (fcp_bringup.inprocess.TwinWalk, the distributed run's exact twin). Only this probe reads ground truth; the
controllers get what they always get.

    PYTHONPATH=. .venv/bin/python benchmarks/chain_lag.py --scenario stairs_faces --segments 10 --every 0.5 \
        [--duration 200] [--out FILE.json]

Every --every seconds of sim time:
- each segment's lag along f: u(s, t) minus the u of the body's nearest point on f (the `lag` of metrics.json),
  and its rise: its height above f(u(s, t));
- for each leg of the head in stance: how far its foot stands from the planned CP it holds, along f (negative:
  behind it) and across it, the normal force on it (the tick's mean, what the controller's force sensor reads), and
  whether the bridge's virtual spring (Sec. 4.1) still holds it: the spring acts only
  while the foot is within `virtual_spring.distance` of its anchor (config/robot.yaml), so a foot that was pulled
  further has no spring any more.

Prints a table and a summary, the head's "jumps": a stance foot's along-f offset changing by more than --jump within
one second, with the spring's state before and after. With --out, writes it all as JSON.
"""
import argparse
import json
import os
import sys
from typing import Dict, List

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import walk_probe_cli  # noqa: E402

from fcp_bringup.analysis.geometry import along_across_up  # noqa: E402
from fcp_bringup.inprocess import TwinWalk  # noqa: E402
from fcp_common import names  # noqa: E402


def offset_from_cp(f, foot, cp) -> tuple:
    """(along, across) [m] of a foot (3,) from a CP (3,): the horizontal difference foot - cp on the unit tangent of
    f at the CP's nearest point, and on the horizontal normal to its left."""
    along, across, _ = along_across_up(f, cp, np.asarray(foot, dtype=float) - np.asarray(cp, dtype=float))
    return along, across


def jumps(samples: List[dict], jump: float, window: float = 1.0) -> List[dict]:
    """The stance phases' jumps: wherever one leg's along-f offset on one CP changes by more than `jump` [m] between
    samples at most `window` [s] apart. samples: [{"t", "side", "cp", "along", "spring"}] of one leg's stance
    samples in time order (any mix of legs and CPs). Returns [{"side", "cp", "t", "from", "to", "spring_before",
    "spring_after"}], each the first pair of samples that exceeds `jump` in that leg's stance on that CP."""
    out, seen = [], set()
    last: Dict[tuple, dict] = {}
    for x in samples:
        key = (x["side"], x["cp"])
        prev = last.get(key)
        last[key] = x
        if prev is None or key in seen or x["t"] - prev["t"] > window:
            continue
        if abs(x["along"] - prev["along"]) > jump:
            seen.add(key)
            out.append({"side": x["side"], "cp": x["cp"], "t": x["t"], "from": prev["along"], "to": x["along"],
                        "spring_before": prev["spring"], "spring_after": x["spring"]})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="stairs_faces")
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--duration", type=float, default=None,
                    help="sim seconds (default: until the tail reaches u_end)")
    ap.add_argument("--every", type=float, default=0.5, help="sample period [s] of sim time")
    ap.add_argument("--jump", type=float, default=0.02, help="a jump: along-f change [m] within 1 s")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    if a.every <= 0:
        print(f"chain_lag: --every = {a.every} must be > 0", file=sys.stderr)
        return 2
    plan = walk_probe_cli.checked_plan(a.scenario, a.segments, "chain_lag")
    if plan is None:
        return 2
    duration = a.duration
    if duration is None:
        duration = plan.tail_time()          # the walk's end: the tail reaches u_end
    tw = TwinWalk(plan, duration=duration)
    every = max(1, int(round(a.every / tw.control_dt)))
    rows, head = [], []
    try:
        while not tw.done():
            k = tw.world.tick
            tw.tick()
            if k % every:
                continue
            t = tw.world.tick * tw.control_dt
            lag, rise = [], []
            for s in range(1, a.segments + 1):
                c = tw.ctrl[s]
                p = tw.world.body_pose(s)[:3, 3]
                u = float(c.us_at(t)[s - 1])
                lag.append(u - plan.trajectory.nearest(p)[0])
                rise.append(float(p[2] - plan.trajectory.position(u)[2]))
            springs = tw.world.spring_anchors()
            legs = {}
            force = dict(zip(names.LEGS, tw.world.foot_contact_forces(1)))
            for side in names.LEGS:
                leg = tw.ctrl[1].legs[side]
                if leg.mode != names.STANCE:
                    continue
                foot = tw.world.foot_position(1, side)
                along, across = offset_from_cp(plan.trajectory, foot, plan.cps[leg.cp - 1])
                anchor = springs.get((1, side))
                held = anchor is not None and np.linalg.norm(foot - anchor) <= tw.world.robot.spring_distance
                legs[side] = {"cp": int(leg.cp), "along": along, "across": across, "force": force[side],
                              "spring": bool(held)}
                head.append({"t": t, "side": side, **legs[side]})
            rows.append({"t": t, "lag": lag, "rise": rise, "head": legs})
            cells = " ".join(f"{1e3 * v:+5.0f}" for v in lag)
            cells += f"  rise [mm] head {1e3 * rise[0]:+4.0f} seg 2 {1e3 * rise[1]:+4.0f}"
            feet = "  ".join(f"{sd} C{v['cp']} {1e3 * v['along']:+5.0f}/{1e3 * v['across']:+4.0f} {v['force']:5.0f} N"
                             f"{'' if v['spring'] else ' no spring'}" for sd, v in legs.items())
            print(f"{t:7.2f}  lag [mm] {cells}  | head {feet}", flush=True)
    except KeyboardInterrupt:
        print("chain_lag: interrupted; the summary covers what was sampled", file=sys.stderr)
    finally:
        tw.close()
    found = jumps(head, a.jump)
    print(f"\nhead stance jumps (> {1e3 * a.jump:.0f} mm along f within 1 s): {len(found)}")
    for j in found:
        print(f"  {j['side']} C{j['cp']} at {j['t']:.2f} s: {1e3 * j['from']:+.0f} -> {1e3 * j['to']:+.0f} mm, spring "
              f"{'held' if j['spring_before'] else 'none'} -> {'held' if j['spring_after'] else 'none'}")
    if rows:
        last = rows[-1]["lag"]
        print(f"lag at {rows[-1]['t']:.1f} s [mm]: " + " ".join(f"{1e3 * v:+.0f}" for v in last))
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"scenario": a.scenario, "segments": a.segments, "every": a.every, "rows": rows,
                       "jumps": found}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What the controllers command, tick by tick, in a window of an in-process walk (the bit-exact twin of fcp-walk
--inprocess): per segment and leg the mode, CP, IK reach and foot target ^{B_s}x*, and for stance legs the vertical
^{B_s}e_G of their CP frame (tilt and pitch), (alpha, beta*, gamma*) of eq. 21-23 / 27-28 and the roll of
^{B_s}T_{B_s*} and its position; the joint target sent; each foot's normal force (the tick's mean, as sensed)
and how far it moved in the ground's plane during the tick (ground truth, for the probe only). Used for the S = 10
stairs_faces failure and for a touch-down the solver flings (README).

    PYTHONPATH=. .venv/bin/python benchmarks/trace_stance.py --scenario stairs_faces --segments 10 \
        --from 86 --to 93.2 --seg 1,2,3,4 --every 10 [--bridge-param NAME=VALUE ...]
"""
import argparse
import sys

import numpy as np

from fcp_bringup.analysis.feet import stance_displacement
from fcp_bringup.inprocess import TwinWalk
from fcp_bringup.launch.bridge_params import read_bridge_params
from fcp_common.errors import ConfigError
from fcp_planner.node import load_plan


def roll_deg(R) -> float:
    return float(np.degrees(np.arctan2(R[2, 1], R[2, 2])))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="stairs_faces")
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--from", dest="t0", type=float, default=0.0)
    ap.add_argument("--to", dest="t1", type=float, required=True)
    ap.add_argument("--seg", default="1,2")
    ap.add_argument("--every", type=int, default=10, help="print every N ticks")
    ap.add_argument("--bridge-param", action="append", metavar="NAME=VALUE",
                    help="an fcp-sim-bridge parameter for the walk (repeatable), e.g. constraint_solver=dantzig")
    a = ap.parse_args(argv)
    segs = [int(v) for v in a.seg.split(",")]
    try:
        bridge_params = read_bridge_params(a.bridge_param)
        plan = load_plan(a.scenario, a.segments)
    except ConfigError as e:          # a PlanError too
        print(f"trace_stance: {e}", file=sys.stderr)
        return 2
    tw = TwinWalk(plan, duration=a.t1, bridge_params=bridge_params)
    terrain = plan.scenario.terrain
    out = {}
    for s, c in tw.ctrl.items():
        def wrap(inp, s=s, step=c.step):
            out[s] = step(inp)
            return out[s]
        c.step = wrap
    tw.start()
    feet = {(s, side): tw.world.foot_position(s, side) for s in segs for side in ("R", "L")}
    while not tw.done():
        k = tw.world.tick
        t = k * tw.control_dt
        tw.tick()
        moved = {}
        for key, before in feet.items():
            now = tw.world.foot_position(*key)
            moved[key] = float(stance_displacement(terrain, before, [before, now])[0][1])
            feet[key] = now
        if t < a.t0 or k % a.every:
            continue
        for s in segs:
            d = out[s].diagnostics
            parts = [f"t {t:6.2f} s{s}"]
            forces = tw.world.foot_contact_forces(s)             # (R, L)
            for side, force in zip(("R", "L"), forces):
                leg = tw.ctrl[s].legs[side]
                parts.append(f"{side} m{leg.mode} cp{leg.cp} reach{int(d.reachable[side])} "
                             f"x*={np.round(d.x_target[side], 3)} F {force:5.0f} N "
                             f"moved {1e3 * moved[(s, side)]:5.1f} mm")
                st = d.stance.get(side)
                if st is not None:
                    e = st.e_G / np.linalg.norm(st.e_G)
                    parts.append(f"  eG_tilt {np.degrees(np.arctan2(-e[1], e[2])):6.2f} "
                                 f"eG_pitch {np.degrees(np.arcsin(np.clip(e[0], -1, 1))):6.2f} "
                                 f"ang {np.round(np.degrees(st.angles), 2)} "
                                 f"Tbb*_roll {roll_deg(st.T_b_bstar[:3, :3]):6.2f} "
                                 f"Tbb*_p {np.round(st.T_b_bstar[:3, 3], 3)}")
            if d.intersegment_target is not None:
                parts.append(f"joint* {np.round(np.degrees(d.intersegment_target), 2)}")
            print(" | ".join(parts), flush=True)
    tw.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

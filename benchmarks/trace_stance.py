"""What the controllers command, tick by tick, in a window of an in-process walk (the bit-exact twin of fcp-walk
--inprocess): per segment and leg the mode, CP, IK reach and foot target ^{B_s}x*, and for stance legs the vertical
^{B_s}e_G of their CP frame (tilt and pitch), (alpha, beta*, gamma*) of eq. 21-23 / 27-28 and the roll of
^{B_s}T_{B_s*} and its position; the joint target sent. Used for the S = 10 stairs_faces failure (README).

    PYTHONPATH=. .venv/bin/python benchmarks/trace_stance.py --scenario stairs_faces --segments 10 \
        --from 86 --to 93.2 --seg 1,2,3,4 --every 10
"""
import argparse

import numpy as np

from fcp_bringup.inprocess import TwinWalk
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
    a = ap.parse_args(argv)
    segs = [int(v) for v in a.seg.split(",")]
    tw = TwinWalk(load_plan(a.scenario, a.segments), duration=a.t1)
    out = {}
    for s, c in tw.ctrl.items():
        def wrap(inp, s=s, step=c.step):
            out[s] = step(inp)
            return out[s]
        c.step = wrap
    tw.start()
    while not tw.done():
        k = tw.world.tick
        t = k * tw.control_dt
        tw.tick()
        if t < a.t0 or k % a.every:
            continue
        for s in segs:
            d = out[s].diagnostics
            parts = [f"t {t:6.2f} s{s}"]
            for side in ("R", "L"):
                leg = tw.ctrl[s].legs[side]
                parts.append(f"{side} m{leg.mode} cp{leg.cp} reach{int(d.reachable[side])} "
                             f"x*={np.round(d.x_target[side], 3)}")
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

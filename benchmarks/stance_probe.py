"""Where and when stance feet slide: an in-process walk (fcp_bringup.inprocess.TwinWalk, the distributed run's exact
twin) probed tick by tick. Only this probe reads ground truth; the controllers get what they always get.

    PYTHONPATH=. .venv/bin/python benchmarks/stance_probe.py --scenario flat_curve --segments 5 --duration 60 \
        [--pad K D | --rigid] [--out FILE.json]

Per stance phase (mode 3 -> 4 to lift-off; the initial stance is not counted): its slip, the largest horizontal
displacement of the foot from its touch-down point (flat scenes), and the share of its ticks whose tick-mean normal
force is below 1 N ("unloaded": the foot carries nothing, so its leg's target moves it freely). --pad K D replaces
config/robot.yaml's foot pad (stiffness K [N/m], damping D [N s/m]) in the physics; --rigid removes it (the feet's
contacts rigid, as the default solver had them before fcp_sim_bridge.world set the pad globally). Prints a summary
and, with --out, writes it as JSON.
"""
import argparse
import dataclasses
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import fcp_bringup.inprocess as inprocess  # noqa: E402
from fcp_planner.node import load_plan  # noqa: E402

UNLOADED_N = 1.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="flat_curve")
    ap.add_argument("--segments", type=int, default=5)
    ap.add_argument("--duration", type=float, default=60.0)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--pad", nargs=2, type=float, metavar=("K", "D"))
    g.add_argument("--rigid", action="store_true")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    if a.pad is not None or a.rigid:
        k, d = a.pad if a.pad is not None else (0.0, 0.0)
        load = inprocess.load_robot
        inprocess.load_robot = lambda *x, **kw: dataclasses.replace(load(*x, **kw), foot_pad_stiffness=k,
                                                                    foot_pad_damping=d)
    tw = inprocess.TwinWalk(load_plan(a.scenario, a.segments), duration=a.duration)
    w, S = tw.world, tw.S
    tw.start()
    P, F, M = [], [], []
    while not tw.done():
        tw.tick()
        fp, _ = w.foot_positions_quaternions()
        P.append(fp)
        F.append([w.foot_contact_forces(s) for s in range(1, S + 1)])
        M.append([[tw.ctrl[s].legs[side].mode for side in ("R", "L")] for s in range(1, S + 1)])
    tw.close()
    P, F, M = np.array(P), np.array(F), np.array(M)
    stances = []
    for s in range(S):
        for leg in range(2):
            m = M[:, s, leg]
            k = 1
            while k < len(m):
                if m[k] == 4 and m[k - 1] == 3:
                    k0 = k
                    while k < len(m) and m[k] == 4:
                        k += 1
                    xy = P[k0:k, s, leg, :2]
                    stances.append({"segment": s + 1, "side": "RL"[leg], "tick": k0,
                                    "slip_m": float(np.max(np.linalg.norm(xy - xy[0], axis=1))),
                                    "unloaded": float(np.mean(F[k0:k, s, leg] < UNLOADED_N))})
                else:
                    k += 1
    slip = np.array([e["slip_m"] for e in stances])
    st = M == 4
    def summary(sl):
        return {"slip_max_mm": round(1e3 * float(np.max(sl)), 1), "slip_mean_mm": round(1e3 * float(np.mean(sl)), 1),
                "slip_p90_mm": round(1e3 * float(np.percentile(sl, 90)), 1),
                "over_5mm": round(float(np.mean(np.asarray(sl) > 0.005)), 2)}
    out = {"scenario": a.scenario, "segments": S, "duration_s": a.duration,
           "pad": None if a.rigid else (a.pad or [w.robot.foot_pad_stiffness, w.robot.foot_pad_damping]),
           "stances": len(stances), **summary(slip),
           "unloaded_stance_ticks": round(float(np.mean(F[st] < UNLOADED_N)), 4),
           "per_segment": {str(s): summary([e["slip_m"] for e in stances if e["segment"] == s])
                           for s in range(1, S + 1)},
           "worst": sorted(stances, key=lambda e: -e["slip_m"])[:5]}
    print(json.dumps({k: v for k, v in out.items() if k != "worst"}))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

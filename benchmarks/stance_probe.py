"""Where and when stance feet slide: an in-process walk (fcp_bringup.inprocess.TwinWalk, the distributed run's exact
twin) probed tick by tick. Only this probe reads ground truth; the controllers get what they always get.

    PYTHONPATH=. .venv/bin/python benchmarks/stance_probe.py --scenario flat_curve --segments 5 --duration 60 \
        [--pad K D | --rigid] [--out FILE.json]

Per stance phase that began with a touch-down (mode 3 -> 4; the initial stance is not counted) its slip, as
metrics.json measures it (fcp_bringup.analysis.feet: the largest displacement of the foot from its touch-down point
in the plane of the contact), and the share of the stance ticks whose tick-mean normal force is below 1 N
("unloaded": the foot carries nothing, so its leg's target moves it freely). --pad K D replaces config/robot.yaml's
foot pad (stiffness K [N/m], damping D [N s/m]) in the physics; --rigid removes it (the feet's contacts rigid, as
the default solver had them before fcp_sim_bridge.world set the pad globally). Prints a summary and, with --out,
writes it as JSON.
"""
import argparse
import dataclasses
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import fcp_bringup.inprocess as inprocess  # noqa: E402
from fcp_bringup.analysis.feet import foot_events  # noqa: E402
from fcp_bringup.analysis.series import SeriesBuilder  # noqa: E402
from fcp_bringup.analysis.topics import is_metric_topic  # noqa: E402
from fcp_planner.node import load_plan  # noqa: E402

UNLOADED_N = 1.0


class _Series:
    """The walk's metric topics into a SeriesBuilder, as fcp-walk's collector takes them."""

    def __init__(self):
        self.builder = SeriesBuilder()

    def publish(self, topic: str, msg) -> None:
        if is_metric_topic(topic):
            self.builder.add(topic, msg)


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
    sink = _Series()
    tw = inprocess.TwinWalk(load_plan(a.scenario, a.segments), duration=a.duration, sink=sink)
    w, S = tw.world, tw.S
    tw.start()
    F, M = [], []
    while not tw.done():
        tw.tick()
        F.append([w.foot_contact_forces(s) for s in range(1, S + 1)])
        M.append([[tw.ctrl[s].legs[side].mode for side in ("R", "L")] for s in range(1, S + 1)])
    tw.close()
    F, M = np.array(F), np.array(M)
    stances = [{k: e[k] for k in ("segment", "side", "tick", "end_tick", "slip_m")}
               for e in foot_events(sink.builder.build(), tw.control_dt).stances
               if e["tick"] > 0 and e["slip_m"] is not None]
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

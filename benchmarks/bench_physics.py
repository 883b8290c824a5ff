#!/usr/bin/env python3
"""Physics cost and accuracy of the two robot models (fcp_sim_bridge.world), measured in the same run.

For S in --segments (default 5 10 20 40) and each model (per_segment; single where the stock pybullet wheel
loads it, S <= 16), three phases of --seconds sim time each (default 2 s):
  stand     the robot standing still;
  wave      a travelling wave of leg lifts (every third segment lifts one foot 5 cm at a time): loads move
            between the feet and through the constraints;
  yaw       the issue's stress case: every foot planted and the middle segment's yaw commanded to 0.3 rad
            (ramped over 0.5 s): stiff joints fight the ground.
Reported per phase: ms per physics step (wall time of World.step_control_tick / substeps, sensors not read),
real-time factor of the physics alone (sim time / wall time), the per_segment glue constraints' largest
position [mm] and angle [deg] error, the largest horizontal slip of a planted foot [mm], and for `yaw` the
angle reached. Prints a table and writes DIR/bench_physics.json (--out DIR).
"""
import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from fcp_common import names
from fcp_common.kinematics import leg_fk, leg_ik
from fcp_common.robot import load_robot
from fcp_sim_bridge import urdf
from fcp_sim_bridge.world import CONSTRAINT_SOLVERS, DEFAULT_SOLVER_ITERATIONS, World, standing_configuration


def _wave_commands(robot, S, j0, t):
    """Leg lifts travelling from head to tail (period 1.2 s, 6 phases: segment s lifts its R leg in phase
    (s mod 3) and its L leg in phase (s mod 3) + 3, 5 cm high, sine-shaped). The lifts are kinematically
    consistent (the planted legs keep their angles), so a planted foot has no reason to move."""
    cmd = {}
    phase = (t % 1.2) / 0.2
    for s in range(1, S + 1):
        for side, ph in (("R", s % 3), ("L", s % 3 + 3)):
            x = phase - ph
            dz = 0.05 * np.sin(np.pi * x) if 0.0 <= x <= 1.0 else 0.0
            jn = names.leg_joint_names(s, side)
            p = leg_fk(robot, side, [j0[n] for n in jn]) + np.array([0.0, 0.0, dz])
            cmd.update(zip(jn, leg_ik(robot, side, p).q))
    return cmd


def _planted(S, t, phase_kind):
    """Boolean (S, 2): feet that the script keeps on the ground at time t."""
    out = np.ones((S, 2), dtype=bool)
    if phase_kind == "wave":
        phase = (t % 1.2) / 0.2
        for s in range(1, S + 1):
            for col, ph in ((0, s % 3), (1, s % 3 + 3)):
                if 0.0 < phase - ph < 1.0:
                    out[s - 1, col] = False
    return out


SETTLE_TICKS = 3      # a foot counts as standing 3 ticks after the script puts it down


def run_phase(robot, S, model, kind, seconds, iterations, constraint_solver="mlcp_pgs"):
    with World(robot, S, model=model, solver_iterations=iterations, constraint_solver=constraint_solver) as w:
        _, j0 = standing_configuration(robot, S)
        for _ in range(12):                 # settle 0.25 s
            w.step_control_tick()
        ticks = int(round(seconds / w.control_dt))
        wall = 0.0
        pe_max = ae_max = slip_max = 0.0
        mid = (S + 1) // 2 + 1
        ref = w.foot_poses()[:, :, :3, 3]
        held = np.full((S, 2), SETTLE_TICKS)      # ticks each foot has been planted (script)
        for k in range(ticks):
            t = k * w.control_dt
            if kind == "wave":
                w.apply_commands(_wave_commands(robot, S, j0, t))
            elif kind == "yaw":
                w.apply_commands({f"seg{mid}_yaw": 0.3 * min(1.0, t / 0.5)})
            t0 = time.perf_counter()
            w.step_control_tick()
            wall += time.perf_counter() - t0
            pe, ae = w.constraint_errors()
            if len(pe):
                pe_max, ae_max = max(pe_max, pe.max()), max(ae_max, ae.max())
            # stance slip: horizontal drift of a planted foot from where it stood SETTLE_TICKS after touch-down
            F = w.foot_poses()[:, :, :3, 3]
            planted = _planted(S, t + w.control_dt, kind)
            held = np.where(planted, held + 1, 0)
            ref = np.where((held == SETTLE_TICKS)[..., None], F, ref)
            steady = held >= SETTLE_TICKS
            if steady.any():
                slip_max = max(slip_max, np.linalg.norm((F - ref)[..., :2], axis=2)[steady].max())
        out = {"ms_per_step": 1e3 * wall / (ticks * w.substeps), "real_time_factor": ticks * w.control_dt / wall,
               "constraint_pos_err_mm": 1e3 * pe_max, "constraint_ang_err_deg": float(np.degrees(ae_max)),
               "slip_max_mm": 1e3 * slip_max, "falls": len(w.body_ground_contacts())}
        if kind == "yaw":
            out["yaw_reached_rad"] = float(w.read_joint_states(mid)[1][0])
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--segments", type=int, nargs="+", default=[5, 10, 20, 40])
    ap.add_argument("--models", nargs="+", default=list(urdf.MODELS), choices=urdf.MODELS)
    ap.add_argument("--phases", nargs="+", default=["stand", "wave", "yaw"], choices=["stand", "wave", "yaw"])
    ap.add_argument("--seconds", type=float, default=2.0, help="sim time per phase [s]")
    ap.add_argument("--iterations", type=int, default=DEFAULT_SOLVER_ITERATIONS, help="solver iterations")
    ap.add_argument("--constraint-solver", default="mlcp_pgs", choices=sorted(CONSTRAINT_SOLVERS),
                    help="pybullet constraint solver (fcp_sim_bridge.world)")
    ap.add_argument("--out", default="", help="directory for bench_physics.json")
    args = ap.parse_args(argv)
    robot = load_robot()
    results = []
    print(f"{'S':>3} {'model':<12} {'phase':<6} {'ms/step':>8} {'RTF':>7} {'c.err mm':>9} {'c.err deg':>9} "
          f"{'slip mm':>8}  extra", flush=True)
    for S in args.segments:
        for model in args.models:
            links = urdf.model_links(S, model)
            if links > urdf.MAX_LINKS:
                results.append({"segments": S, "model": model, "loaded": False,
                                "reason": f"{links} links > {urdf.MAX_LINKS} (stock pybullet wheel)"})
                print(f"{S:>3} {model:<12} refused: {links} links > {urdf.MAX_LINKS}", flush=True)
                continue
            for kind in args.phases:
                r = run_phase(robot, S, model, kind, args.seconds, args.iterations, args.constraint_solver)
                results.append({"segments": S, "model": model, "loaded": True, "phase": kind, **r})
                extra = f"yaw {r['yaw_reached_rad']:.3f} rad" if "yaw_reached_rad" in r else ""
                print(f"{S:>3} {model:<12} {kind:<6} {r['ms_per_step']:>8.2f} {r['real_time_factor']:>7.2f} "
                      f"{r['constraint_pos_err_mm']:>9.3f} {r['constraint_ang_err_deg']:>9.3f} "
                      f"{r['slip_max_mm']:>8.2f}  {extra}", flush=True)
    doc = {"benchmark": "bench_physics", "physics_dt": 1.0 / 240.0, "solver_iterations": args.iterations,
           "constraint_solver": args.constraint_solver,
           "seconds_per_phase": args.seconds, "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                                                         "platform": platform.platform()},
           "load_average": os.getloadavg(), "results": results}
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        path = os.path.join(args.out, "bench_physics.json")
        with open(path, "w") as f:
            json.dump(doc, f, indent=1)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

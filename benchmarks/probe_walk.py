"""In-process walk probe: runs fcp_bringup.inprocess.InProcessWalk and prints the accuracy measures of the walk
benchmark (worst segment's position error mean / max in % of L, orientation mean, head tilt max, CP landing error
mean / max, stance slip max) plus what the slip study needs: slip per segment, the share of stance ticks with an
unloaded foot, and the posture consistency of legs and joints (leg targets' desired body of eq. 18 vs the body
the joint targets reach from the forward body's desired posture).

    PYTHONPATH=. .venv/bin/python benchmarks/probe_walk.py --scenario flat_curve --segments 5 [--duration T]
        [--set gait.KEY=V ...] [--out X.json]

Only the probe reads ground truth (the world); the controllers get exactly what InProcessWalk gives them.
"""
import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from fcp_bringup.inprocess import InProcessWalk
from fcp_common.kinematics import intersegment_rotation
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_planner.plan import make_plan

SIDES = ("R", "L")


def _set(robot, spec):
    """KEY=V or GROUP.KEY=V on the (frozen) robot description."""
    key, val = spec.split("=")
    parts = key.split(".")
    obj = getattr(robot, parts[0]) if len(parts) == 2 else robot
    old = getattr(obj, parts[-1])
    val = (val in ("1", "true", "True")) if isinstance(old, bool) else type(old)(val)
    new = dataclasses.replace(obj, **{parts[-1]: val})
    return dataclasses.replace(robot, **{parts[0]: new}) if len(parts) == 2 else new


def angle(R):
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="flat_curve")
    ap.add_argument("--segments", type=int, default=5)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--world", nargs="*", default=[], help="World keyword=value")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    robot = load_robot(segments=a.segments)
    for spec in a.set:
        robot = _set(robot, spec)
    plan = make_plan(robot, load_scenario(a.scenario))
    wkw = {}
    for spec in a.world:
        k, v = spec.split("=")
        wkw[k] = v in ("1", "true", "True") if v in ("0", "1", "true", "false", "True", "False") else float(v)
    walk = InProcessWalk(robot, plan, **wkw)
    S, L, dt = robot.segments, robot.segment_pitch, walk.world.control_dt
    t_end = a.duration if a.duration else plan.max_sim_time()
    tr = plan.trajectory
    pos_err = {s: [] for s in range(1, S + 1)}
    ori_err = {s: [] for s in range(1, S + 1)}
    tilt = {s: [] for s in range(1, S + 1)}
    u_guess = {}
    stance_start = {}
    slips, landings = [], []
    unloaded = [0, 0]
    consist = {s: [] for s in range(2, S + 1)}
    consist_present = {s: [] for s in range(2, S + 1)}
    consist_level = {s: [] for s in range(2, S + 1)}
    falls, touching = 0, set()
    wall0 = time.monotonic()
    while walk.world.tick * dt < t_end:
        k = walk.world.tick
        feet = {(s, side): walk.world.foot_position(s, side) for s in range(1, S + 1) for side in SIDES}
        forces = {s: walk.world.foot_contact_forces(s) for s in range(1, S + 1)}
        body_R = {s: walk.world.body_pose(s)[:3, :3] for s in range(1, S + 1)}
        joint = {}
        for s in range(2, S + 1):
            jn, pos, _, _ = walk.world.read_joint_states(s)
            jp = dict(zip(jn, pos))
            joint[s] = (jp[f"seg{s}_pitch"], jp[f"seg{s}_yaw"])
        outs = walk.tick()
        # consistency (all in Sigma_{B_s}): the forward body's desired posture (its legs, eq. 18) seen through the
        # present joint, ^{B_s}_{B_{s-1}*}R = J(beta, gamma) ^{B_{s-1}}_{B_{s-1}*}R, against the own desired body
        # turned by the joint target, ^{B_s}_{B_s*}R J(beta*, gamma*) (J = ^{B_s}_{B_{s-1}}R, eq. 26); and the
        # paper's reference, the present forward body: J(beta, gamma) against ^{B_s}_{B_s*}R J(beta*, gamma*)
        D = {s: out.diagnostics.stance[max(out.diagnostics.stance, key=lambda q: out.diagnostics.stance[q].cp)]
             .T_b_bstar[:3, :3] for s, out in outs.items() if out.diagnostics.stance}
        for s in range(2, S + 1):
            jt = outs[s].diagnostics.intersegment_target
            if s in D and s - 1 in D and jt is not None and not outs[s].diagnostics.transitions:
                J = intersegment_rotation(*joint[s])
                Jt = intersegment_rotation(*jt)
                consist[s].append(angle((J @ D[s - 1]).T @ D[s] @ Jt))
                consist_present[s].append(angle(J.T @ D[s] @ Jt))
                # the forward body rolled level about its own x axis (true vertical, ground truth)
                e = body_R[s - 1].T @ np.array([0.0, 0.0, 1.0])
                roll_a = -np.arctan2(e[1], e[2])
                Rx = np.array([[1, 0, 0], [0, np.cos(roll_a), -np.sin(roll_a)], [0, np.sin(roll_a), np.cos(roll_a)]])
                consist_level[s].append(angle((J @ Rx).T @ D[s] @ Jt))
        for s, out in outs.items():
            for i, side in enumerate(SIDES):
                leg = walk.ctrl[s].legs[side]
                key = (s, side)
                if leg.mode == 4:
                    if key not in stance_start:
                        stance_start[key] = [feet[key], 0.0, k]
                        if any(tr_.side == side and tr_.old == 3 for tr_ in out.diagnostics.transitions):
                            landings.append((s, side, float(np.linalg.norm(feet[key] - plan.cps[leg.cp - 1]))))
                    else:
                        stance_start[key][1] = max(stance_start[key][1],
                                                   float(np.linalg.norm(feet[key] - stance_start[key][0])))
                        unloaded[1] += 1
                        unloaded[0] += forces[s][i] < 1.0
                elif key in stance_start:
                    p0, m, k0 = stance_start.pop(key)
                    if k0 > 0:
                        slips.append((s, side, m, k0))
        now = set(walk.world.body_ground_contacts())
        falls += len(now - touching)
        touching = now
        if k % 5 == 0:
            for s in range(1, S + 1):
                T = walk.world.body_pose(s)
                u, _, tg, dist = (tr.nearest(T[:3, 3], u_guess[s], 0.5) if s in u_guess else tr.nearest(T[:3, 3]))
                u_guess[s] = u
                if 0 <= u <= tr.u_end:
                    pos_err[s].append(dist)
                    ori_err[s].append(np.degrees(np.arccos(np.clip(np.dot(T[:3, 0], tg), -1, 1))))
                    ey = T[:3, 1]
                    tilt[s].append(np.degrees(np.arctan2(abs(ey[2]), np.hypot(ey[0], ey[1]))))
        u_tail = plan.u0[-1] + plan.scenario.du * walk.world.tick * dt
        if walk.world.tick % 1000 == 0:
            print(f"t {walk.world.tick * dt:.1f} falls {falls}", file=sys.stderr, flush=True)
        if u_tail >= plan.scenario.u_end:
            break
    sl = np.array([x[2] for x in slips]) if slips else np.zeros(1)
    la = np.array([x[2] for x in landings]) if landings else np.zeros(1)
    res = {
        "scenario": a.scenario, "segments": S, "set": a.set, "world": a.world,
        "sim_time": walk.world.tick * dt, "wall": time.monotonic() - wall0, "falls": falls,
        "completed": bool(plan.u0[-1] + plan.scenario.du * walk.world.tick * dt >= plan.scenario.u_end),
        "pos_mean_pct": {s: 100 * float(np.mean(v)) / L for s, v in pos_err.items() if v},
        "pos_max_pct": {s: 100 * float(np.max(v)) / L for s, v in pos_err.items() if v},
        "ori_mean_deg": max(float(np.mean(v)) for v in ori_err.values() if v),
        "head_tilt_max_deg": float(np.max(tilt[1])) if tilt[1] else None,
        "tilt_max_deg": {s: float(np.max(v)) for s, v in tilt.items() if v},
        "landing_mean_mm": 1e3 * float(np.mean(la)), "landing_max_mm": 1e3 * float(np.max(la)),
        "slip_max_mm": 1e3 * float(np.max(sl)), "slip_mean_mm": 1e3 * float(np.mean(sl)),
        "slip_max_per_segment_mm": {s: 1e3 * max([x[2] for x in slips if x[0] == s] or [0]) for s in range(1, S + 1)},
        "worst_slips": sorted(((round(1e3 * x[2], 1), x[0], x[1], x[3]) for x in slips), reverse=True)[:8],
        "unloaded_stance_frac": unloaded[0] / max(1, unloaded[1]),
        "consistency_deg_max": {s: float(np.max(v)) for s, v in consist.items() if v},
        "consistency_deg_mean": {s: float(np.mean(v)) for s, v in consist.items() if v},
        "consistency_present_deg_max": {s: float(np.max(v)) for s, v in consist_present.items() if v},
        "consistency_present_deg_mean": {s: float(np.mean(v)) for s, v in consist_present.items() if v},
        "consistency_level_deg_max": {s: float(np.max(v)) for s, v in consist_level.items() if v},
        "consistency_level_deg_mean": {s: float(np.mean(v)) for s, v in consist_level.items() if v},
    }
    res["worst_pos_mean_pct"] = max(res["pos_mean_pct"].values())
    res["worst_pos_max_pct"] = max(res["pos_max_pct"].values())
    txt = json.dumps(res, indent=1)
    print(txt)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(txt)


if __name__ == "__main__":
    main()

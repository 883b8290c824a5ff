"""The walk in one process: the pybullet World and S SegmentControllers, exchanging exactly what the nodes
exchange in lockstep (own sensors of tick k, neighbours' frames and gait of tick k-1), without ROS.

sensors -> control -> step, in one loop: the reference the distributed run must reproduce, and a fast way to
study the physics (`python -m fcp_bringup.inprocess --scenario straight --segments 3`).
"""
import argparse
import json
import sys
import time

import numpy as np

from fcp_common import names
from fcp_common.perception import PerceptionSensor, held_at_start
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_planner.plan import make_plan
from fcp_segment.controller import NeighbourMsg, SegmentController, SegmentInputs
from fcp_sim_bridge.anchors import GaitAnchors
from fcp_sim_bridge.world import World


class InProcessWalk:
    def __init__(self, robot, plan, model="per_segment", intersegment="active", virtual_spring=True,
                 perception_noise=0.0, perception_seed=0, **world_kw):
        self.robot, self.plan = robot, plan
        S = robot.segments
        self.S = S
        self.world = World(robot, S, model=model, terrain=plan.scenario.terrain, intersegment=intersegment,
                           virtual_spring=virtual_spring, **world_kw)
        self.world.set_initial_configuration(plan.initial_body_poses(), plan.initial_joint_positions())
        dt = self.world.control_dt
        self.ctrl = {s: SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1],
                                          plan.scenario.du, plan.initial_cp[s - 1], intersegment=intersegment,
                                          u0_all=plan.u0, control_dt=dt) for s in range(1, S + 1)}
        self.anchors = GaitAnchors(self.world, len(plan.cps))
        pp = robot.perception
        self.perception = PerceptionSensor(plan.cps, held_at_start(plan.initial_cp[0]), pp.cps_per_leg, pp.range,
                                           perception_noise, perception_seed)
        self.anchors.listeners.append(lambda s, gait: self.perception.head_gait(gait) if s == 1 else None)
        self.msgs = {}
        self.names = {s: names.segment_joint_names(s) for s in range(1, S + 1)}
        self.log = []        # per tick: body positions (S, 3)
        self.events = []

    def _perceive(self, s: int) -> dict:
        """As the bridge: segment s (1 or 2) sees the CPs ahead of the head's legs, in its body frame."""
        idx, pos = self.perception.observe(self.world.body_pose(s))
        return dict(zip(idx.tolist(), pos))

    def tick(self):
        w = self.world
        k = w.tick
        t = k * w.control_dt
        outs = {}
        for s in range(1, self.S + 1):
            jn, pos, _, _ = w.read_joint_states(s)
            order = {n: i for i, n in enumerate(jn)}
            q = np.array([pos[order[n]] for n in self.names[s]])
            inp = SegmentInputs(t=t, q=q, foot_force=np.array(w.foot_contact_forces(s)),
                                imu_orientation=np.asarray(w.imu()[0]) if s == 1 else None,
                                perception=self._perceive(s) if s <= 2 else None,
                                neighbours={n: self.msgs[n] for n in (s - 2, s - 1, s + 1) if n in self.msgs})
            outs[s] = self.ctrl[s].step(inp)
        for s, out in outs.items():
            w.apply_commands(dict(zip(self.names[s], out.q_target)))
            self.anchors.push(k, s, out.gait)
            for tr in out.diagnostics.transitions:
                self.events.append((k, s) + tuple(tr))
        # as the bridge: the gait of tick k sets spring anchors from tick k + 1 on
        self.anchors.apply(before_tick=k)
        self.msgs = {s: NeighbourMsg(t, outs[s].frames, outs[s].gait) for s in outs}
        w.step_control_tick()
        return outs

    def run(self, duration=None, progress=True):
        plan = self.plan
        dt = self.world.control_dt
        t_end = duration if duration else plan.max_sim_time()
        wall0 = time.monotonic()
        falls = 0
        touching = set()
        next_print = 0.0
        while self.world.tick * dt < t_end:
            self.tick()
            now = set(self.world.body_ground_contacts())
            falls += len(now - touching)
            touching = now
            self.log.append(self.world.body_poses())
            t = self.world.tick * dt
            u_tail = plan.u0[-1] + plan.scenario.du * t
            if progress and t >= next_print:
                print(f"t {t:7.2f} s  u_tail {u_tail:6.3f} / {plan.scenario.u_end}  falls {falls}  "
                      f"RTF {t / (time.monotonic() - wall0):.2f}", file=sys.stderr, flush=True)
                next_print += 5.0
            if u_tail >= plan.scenario.u_end:
                break
        return {"sim_time": self.world.tick * dt, "wall": time.monotonic() - wall0, "falls": falls}

    def errors(self):
        """Per segment: max/mean distance of the body centre to f and orientation error [deg], over the walk."""
        tr = self.plan.trajectory
        out = {}
        poses = np.array(self.log)
        for s in range(1, self.S + 1):
            d, o = [], []
            u_guess = None
            for T in poses[::10, s - 1]:
                u, _, tg, dist = tr.nearest(T[:3, 3], u_guess, 0.5) if u_guess is not None else tr.nearest(T[:3, 3])
                u_guess = u
                if 0 <= u <= tr.u_end:
                    d.append(dist)
                    o.append(np.degrees(np.arccos(np.clip(np.dot(T[:3, 0], tg), -1, 1))))
            out[s] = {"pos_mean": float(np.mean(d)) if d else None, "pos_max": float(np.max(d)) if d else None,
                      "ori_mean": float(np.mean(o)) if o else None, "ori_max": float(np.max(o)) if o else None}
        return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="straight")
    ap.add_argument("--segments", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--intersegment", default="active", choices=("active", "passive"))
    ap.add_argument("--model", default="per_segment")
    ap.add_argument("--no-spring", action="store_true")
    a = ap.parse_args(argv)
    robot = load_robot(segments=a.segments)
    plan = make_plan(robot, load_scenario(a.scenario))
    walk = InProcessWalk(robot, plan, model=a.model, intersegment=a.intersegment, virtual_spring=not a.no_spring)
    res = walk.run(a.duration)
    res["errors"] = walk.errors()
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()

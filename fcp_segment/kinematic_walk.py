"""The kinematic walk: S controllers in one process, no physics (the in-process mode).

Each tick every body is put at the desired pose B_s* its controller computed (a perfect-tracking stand-in for
the robot), stance feet stay where they touched down (assumption 1), swing feet go exactly to their targets,
and a foot touches down where the straight piece from its last position to its target meets the ground (within a
tick: the tick's target clamped to the ground instead put a foot descending on the stairs up to 1 mm off its CP).
Controllers exchange frames and gait states exactly
as the nodes do: what a neighbour published at the previous tick. It checks the mathematics before physics and
is the reference the physics benchmarks compare against.
"""
from dataclasses import dataclass, field

import numpy as np

from fcp_common import names
from fcp_common.kinematics import leg_fk, leg_ik
from fcp_common.perception import PerceptionSensor, held_at_start
from fcp_common.transforms import apply, homogeneous, invert, matrix_to_quat

from .controller import NeighbourMsg, SegmentController, SegmentInputs
from .gait import DESCEND, STANCE, SWING_UP

CONTACT_FORCE = 100.0      # [N] reported for a foot on the ground


@dataclass
class KinematicWalkResult:
    completed: bool
    ticks: int
    sim_time: float
    u_tail: float
    min_feet_on_ground: int           # over all segments and ticks (assumption 2: >= 1)
    landing_errors: list               # [m] foot to planned CP at every touch-down
    unreachable_targets: int           # IK targets flagged unreachable
    consistency_deg: float             # max |commanded intersegment angle - relative posture of desired bodies|
    steps: int
    missing_cp_lookups: int
    body_position_error_max: float     # [m] body centre to the nearest point of f, over the walk
    events: list = field(default_factory=list)


def relative_joint_angles(T_fwd: np.ndarray, T_rear: np.ndarray):
    """(beta, gamma) that best explain the rear body's orientation relative to the forward one:
    ^{B_{s-1}}e_{B_s x} = [cb cg, sg, -sb cg]."""
    w = T_fwd[:3, :3].T @ T_rear[:3, 0]
    return float(np.arctan2(-w[2], w[0])), float(np.arcsin(np.clip(w[1], -1.0, 1.0)))


class KinematicWalk:
    def __init__(self, plan, control_dt: float = names.CONTROL_DT):
        self.plan = plan
        self.robot = plan.robot
        self.dt = control_dt
        S = self.robot.segments
        self.S = S
        self.bodies = plan.initial_body_poses()
        q0 = plan.initial_joint_positions()
        self.q = {s: np.array([q0[n] for n in names.segment_joint_names(s)]) for s in range(1, S + 1)}
        self.ctrl = {s: SegmentController(self.robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1],
                                          plan.scenario.du, plan.initial_cp[s - 1], u0_all=plan.u0,
                                          control_dt=control_dt)
                     for s in range(1, S + 1)}
        # stance feet pinned at their CPs (world)
        self._swing_w = {}            # (s, side) -> the swinging foot's world position at the last tick
        self.pinned = {(s, side): plan.cps[plan.initial_cp[s - 1][k] - 1].copy()
                       for s in range(1, S + 1) for k, side in enumerate(names.LEGS)}
        self.msgs = {}
        self.desired = self.bodies.copy()     # the controllers' desired poses B_s* (world)
        self.tick = 0
        pp = self.robot.perception
        self.perception = PerceptionSensor(plan.cps, held_at_start(plan.initial_cp[0]), pp.cps_per_leg, pp.range)

    def _perceive(self, s: int) -> dict:
        """What segment s (1 or 2) sees of the CPs ahead of the head's legs (assumption 5), in its own frame."""
        idx, pos = self.perception.observe(self.bodies[s - 1])
        return dict(zip(idx.tolist(), pos))

    def _leg_q(self, s, side):
        q = self.q[s]
        off = 2 if s >= 2 else 0
        k = names.LEGS.index(side)
        return q[off + 3 * k: off + 3 * k + 3]

    def _set_leg_q(self, s, side, qq):
        off = 2 if s >= 2 else 0
        k = names.LEGS.index(side)
        self.q[s][off + 3 * k: off + 3 * k + 3] = qq

    def run(self, max_time: float = None) -> KinematicWalkResult:
        plan, r, S = self.plan, self.robot, self.S
        max_time = max_time or plan.max_sim_time()
        landing, unreachable, consistency, steps, min_feet = [], 0, 0.0, 0, 2
        pos_err = 0.0
        events = []
        completed = False
        while self.tick * self.dt <= max_time:
            t = self.tick * self.dt
            outs = {}
            for s in range(1, S + 1):
                T_b_g = invert(self.bodies[s - 1])
                force = np.array([CONTACT_FORCE if (s, side) in self.pinned else 0.0 for side in names.LEGS])
                inp = SegmentInputs(
                    t=t, q=self.q[s].copy(), foot_force=force,
                    imu_orientation=matrix_to_quat(self.bodies[0][:3, :3]) if s == 1 else None,
                    perception=self._perceive(s) if s <= 2 else None,
                    neighbours={n: self.msgs[n] for n in (s - 2, s - 1, s + 1) if n in self.msgs})
                outs[s] = self.ctrl[s].step(inp)
            # move the world to the controllers' answers: every body takes the orientation of its desired
            # pose B_s*; the head also its position, and each following body hangs from the one in front
            # through the intersegment joint (the robot stays one rigid chain, so the transforms that the
            # segments chain through their joint angles are exactly those of the world)
            new_bodies = self.bodies.copy()
            half = self.robot.segment_pitch / 2.0
            for s in range(1, S + 1):
                st = outs[s].diagnostics.stance
                if st:
                    side = max(st, key=lambda k: st[k].cp)
                    i = st[side].cp
                    T_bstar_c = homogeneous(st[side].R_bstar_c, st[side].x4)
                    T_star = plan.cp_frames[i - 1] @ invert(T_bstar_c)
                    self.desired[s - 1] = T_star
                    new_bodies[s - 1][:3, :3] = T_star[:3, :3]
                    if s == 1:
                        new_bodies[0][:3, 3] = T_star[:3, 3]
                if s >= 2:
                    fwd = new_bodies[s - 2]
                    new_bodies[s - 1][:3, 3] = (fwd[:3, 3] - half * fwd[:3, 0] - half * new_bodies[s - 1][:3, 0])
                u = outs[s].diagnostics.u
                # distance to f across its tangent at u (first order in the along-track offset)
                d = new_bodies[s - 1][:3, 3] - plan.trajectory.position(u)
                tg = plan.trajectory.tangent(u)
                pos_err = max(pos_err, float(np.linalg.norm(d - np.dot(d, tg) * tg)))
            self.bodies = new_bodies
            for s in range(1, S + 1):
                out = outs[s]
                unreachable += sum(1 for v in out.diagnostics.reachable.values() if not v)
                for (side, old, new, cp) in out.diagnostics.transitions:
                    if new == SWING_UP:
                        self.pinned.pop((s, side), None)
                    events.append((self.tick, s, side, old, new, cp))
                off = 2 if s >= 2 else 0
                T_b_g = invert(self.bodies[s - 1])
                for k, side in enumerate(names.LEGS):
                    q_cmd = out.q_target[off + 3 * k: off + 3 * k + 3]
                    if (s, side) in self.pinned:
                        ik = leg_ik(r, side, apply(T_b_g, self.pinned[(s, side)]))
                        if not ik.reachable:
                            unreachable += 1
                        self._set_leg_q(s, side, ik.q)
                    else:
                        self._set_leg_q(s, side, q_cmd)
                        foot_w = apply(self.bodies[s - 1], leg_fk(r, side, q_cmd))
                        ground = float(plan.scenario.terrain.height(foot_w[0], foot_w[1])) + r.leg.foot_radius
                        leg = self.ctrl[s].legs[side]
                        before = self._swing_w.get((s, side))
                        self._swing_w[(s, side)] = foot_w
                        if leg.mode == DESCEND and foot_w[2] <= ground + 1e-9:
                            # the ground stops the foot where the target path meets it: on the straight piece
                            # from the foot's last position (above the ground) to this tick's target
                            if before is not None and before[2] > ground:
                                a = (before[2] - ground) / (before[2] - foot_w[2])
                                foot_w = before + a * (foot_w - before)
                            foot_w[2] = ground
                            self._swing_w.pop((s, side), None)
                            self.pinned[(s, side)] = foot_w
                            landing.append(float(np.linalg.norm(foot_w - plan.cps[leg.cp - 1])))
                            steps += 1
                            self._set_leg_q(s, side, leg_ik(r, side, apply(T_b_g, foot_w)).q)
                if s >= 2:
                    # the joint angles of the world (the chain) ...
                    b_meas, g_meas = relative_joint_angles(self.bodies[s - 2], self.bodies[s - 1])
                    self.q[s][0], self.q[s][1] = g_meas, b_meas
                    # ... and the consistency claim: commanded angles vs the relative posture of B*_{s-1}, B*_s
                    b_des, g_des = relative_joint_angles(self.desired[s - 2], self.desired[s - 1])
                    b_cmd, g_cmd = out.diagnostics.intersegment_target
                    consistency = max(consistency, abs(np.degrees(b_cmd - b_des)), abs(np.degrees(g_cmd - g_des)))
                n_st = sum(1 for side in names.LEGS if self.ctrl[s].legs[side].mode == STANCE)
                min_feet = min(min_feet, n_st)
            self.msgs = {s: NeighbourMsg(t, outs[s].frames, outs[s].gait) for s in range(1, S + 1)}
            self.perception.head_gait(outs[1].gait)
            self.tick += 1
            u_tail = plan.u0[-1] + plan.scenario.du * t
            if u_tail >= plan.scenario.u_end:
                completed = True
                break
        return KinematicWalkResult(
            completed=completed, ticks=self.tick, sim_time=self.tick * self.dt,
            u_tail=plan.u0[-1] + plan.scenario.du * (self.tick - 1) * self.dt, min_feet_on_ground=min_feet,
            landing_errors=landing, unreachable_targets=unreachable, consistency_deg=consistency, steps=steps,
            missing_cp_lookups=sum(c.missing_cp_lookups for c in self.ctrl.values()),
            body_position_error_max=pos_err, events=events)

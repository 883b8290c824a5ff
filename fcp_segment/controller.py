"""SegmentController: the whole per-segment control law (Sec. 2.2 and 3), one object per segment.

`step(inputs) -> outputs` uses exactly what docs/DESIGN.md section 2 allows: the segment's own joint angles and
foot contact forces, the head's gyro (orientation), the plan (CP frames ^G T_{C_i}, f(u), u(s, 0), delta_u), for
segments 1 and 2 the perception of the CPs ahead of the head's legs (assumption 5), and the previous tick's
messages of the neighbours s-2 .. s+1 (their feet and forward body in their own frames, and their gait states).
"""
from dataclasses import dataclass, field
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from fcp_common import names
from fcp_common.cp_frames import CollinearCPError, cp_frame
from fcp_common.kinematics import in_reachable_area, intersegment_rotation, leg_fk, leg_ik, rear_to_forward
from fcp_common.robot import Robot
from fcp_common.schedule import body_us, spacing_for
from fcp_common.trajectory import Trajectory
from fcp_common.transforms import apply, homogeneous, invert, quat_to_matrix

from .desired_direction import desired_direction
from .gait import (
    DESCEND,
    STANCE,
    SWING_UP,
    WAIT,
    LegEvents,
    LegState,
    descend_distance,
    descend_path,
    point_along,
    stance_foot_command,
    step_automaton,
    swing_up_path,
)
from .posture import (
    desired_body_in_body,
    head_desired_posture,
    intersegment_targets,
    rear_desired_posture,
    roll_rotation,
    solve_intersegment_head,
    stance_foot_target,
    tilt_angle,
    vertical_in_body,
)
from .pure_fcp import pure_fcp_posture

SIDES = names.LEGS                 # ("R", "L")
# SegmentController.state(): [version, s] then per leg (R, L) [mode, cp, last_cp, t_mode, start x y z,
# has_x4, x4 x y z, has_cp_pos, cp_pos x y z] (the held stance target and descend CP; has_* = 0: none yet), then
# [has_joint, beta*, gamma*] (the held intersegment target) and [missing_cp_lookups]
STATE_VERSION = 1
STATE_FIELDS = (("version", 1), ("segment", 1),
                *[(f"{side}_{f}", n) for side in ("R", "L") for f, n in
                  (("mode", 1), ("cp", 1), ("last_cp", 1), ("t_mode", 1), ("start", 3), ("has_x4", 1), ("x4", 3),
                   ("has_cp_pos", 1), ("cp_pos", 3))],
                ("has_joint", 1), ("joint", 2), ("missing_cp_lookups", 1))
STATE_SIZE = sum(n for _, n in STATE_FIELDS)
GAIT_COL = {"R": (0, 1), "L": (2, 3)}    # (mode, cp) columns of the gait (on /segN/frames)
FRAME_ROW = {"R": names.FRAME_RIGHT_FOOT, "L": names.FRAME_LEFT_FOOT}


@dataclass
class NeighbourMsg:
    """What a neighbour n published at the previous tick: its sim time t [s], frames (3, 4, 4) [right foot,
    left foot, forward body] in Sigma_{B_n}, and gait (4,) [mode_R, cp_R, mode_L, cp_L]."""
    t: float
    frames: np.ndarray
    gait: np.ndarray


@dataclass
class SegmentInputs:
    t: float                                   # sim time [s] of this tick
    q: np.ndarray                              # own joint positions, names.segment_joint_names order
    foot_force: np.ndarray                     # (2,) normal contact force [N], [right, left]
    imu_orientation: Optional[np.ndarray] = None    # head only: ^G_{B_1} quaternion (x, y, z, w)
    perception: Optional[Dict[int, np.ndarray]] = None   # segments 1, 2: {i: (3,) C_i in Sigma_{B_s}} seen ahead
    neighbours: Dict[int, NeighbourMsg] = field(default_factory=dict)


class Transition(NamedTuple):
    """A transition of one leg's automaton this tick: the CP it holds (mode 4) or last held."""
    side: str
    old: int
    new: int
    cp: int


@dataclass
class StanceFrame:
    """What eq. 8-29 gave for one stance leg on C_i this tick (all in the leg's CP frame Sigma_{C_i} or Sigma_{B_s}):
    p_i = ^{B_s}P_{C_i}; R_b_c = ^{B_s}_{C_i}R (eq. 8-13); R_bstar_c = ^{B_s*}_{C_i}R (eq. 20-25 head, 29 rear);
    p_c_bstar = ^{C_i}P_{B_s*} (eq. 17); angles = (alpha, beta*, gamma*) (eq. 21-23 head, 27-28 rear); x4 = the
    stance foot target ^{B_s}x_4* (eq. 18); T_b_bstar = ^{B_s}T_{B_s*}, the desired body seen from the present one;
    e_G = ^{B_s}e_G, the vertical in Sigma_{B_s} (the head: its gyro, eq. 20; s >= 2: through the CP frame,
    ^{B_s}_{C_i}R ^{C_i}_G R e_z, the plan's ^{C_i}T_G that eq. 17 uses)."""
    cp: int
    p_i: np.ndarray
    R_b_c: np.ndarray
    R_bstar_c: np.ndarray
    p_c_bstar: np.ndarray
    angles: Tuple[float, float, float]
    x4: np.ndarray
    T_b_bstar: np.ndarray
    e_G: np.ndarray


@dataclass
class Sensed:
    """One tick's own state: the intersegment angles (beta_s, gamma_s), the feet by forward kinematics in Sigma_{B_s},
    ^{B_s}T_{B_{s-1}} through the own joint, ^{B_s}T_{B_n} of the neighbours (Sec. 3.1), u(s, t) (eq. 15-16,
    fcp_common.schedule) and, for the head, the vertical in Sigma_{B_1} from the gyro (eq. 20)."""
    t: float
    beta: float
    gamma: float
    feet: Dict[str, np.ndarray]
    T_self_fwd: np.ndarray
    T_nb: Dict[int, np.ndarray]
    u: float
    e_G: Optional[np.ndarray]


@dataclass
class Diagnostics:
    """What the step decided besides its outputs (for logs, the kinematic walk and the tests)."""
    u: float
    transitions: List[Transition]
    x_target: Dict[str, np.ndarray]            # foot targets in Sigma_{B_s}, by side
    reachable: Dict[str, bool]                 # the IK reached them
    stance: Dict[str, StanceFrame]             # the stance legs' frames, by side
    intersegment_target: Optional[Tuple[float, float]] = None     # (beta_s*, gamma_s*) sent, s >= 2


@dataclass
class SegmentOutputs:
    q_target: np.ndarray                       # joint targets, names.segment_joint_names order
    frames: np.ndarray                         # (3, 4, 4) for /segN/frames
    gait: np.ndarray                           # (4,) int, the gait of /segN/frames
    diagnostics: Diagnostics


class SegmentController:
    """The controller of segment s (1 = head .. S = tail)."""

    def __init__(self, robot: Robot, s: int, trajectory: Trajectory, cp_frames_world: np.ndarray, u0: float,
                 du: float, initial_cp, intersegment: str = "active", u0_all=None, latency_compensation=True,
                 control_dt: float = names.CONTROL_DT):
        if not (1 <= s <= robot.segments):
            raise ValueError(f"segment_index = {s} is out of range 1 .. {robot.segments}")
        if intersegment not in ("active", "passive"):
            raise ValueError(f"intersegment = {intersegment!r}: allowed 'active' or 'passive'")
        self.robot, self.s, self.S = robot, s, robot.segments
        self.traj = trajectory
        self.cp_frames = np.asarray(cp_frames_world, dtype=float)
        self.cp_frames_inv = np.array([invert(T) for T in self.cp_frames])
        self.u0, self.du = float(u0), float(du)
        # u(n, 0) of every segment (plan data): the head's for eq. 31, the neighbours' for latency compensation
        if u0_all is None:
            u0_all = [float(u0) + (s - n) * robot.segment_pitch for n in range(1, robot.segments + 1)]
        self.u0_all = np.asarray(u0_all, dtype=float)
        self.u0_head = float(self.u0_all[0])
        self.latency_compensation = bool(latency_compensation)
        self.control_dt = float(control_dt)
        self.intersegment = intersegment
        self.legs = {side: LegState(mode=STANCE, cp=int(c), last_cp=int(c))
                     for side, c in zip(SIDES, initial_cp)}
        self.n_joints = len(names.segment_joint_names(s))
        self._last_x4 = {side: None for side in SIDES}
        self._last_cp_pos = {side: None for side in SIDES}
        self._last_joint = None
        self._direction_cache = None       # ((u, s), ^G d) of _direction's last call
        self._us_cache: Dict[float, np.ndarray] = {}    # t -> u(n, t) of every segment (us_at)
        self.missing_cp_lookups = 0

    # -- checkpoint: everything the controller carries from tick to tick --------------------------------------
    def state(self) -> np.ndarray:
        """The controller's whole tick-to-tick state as a flat float64 vector (layout STATE_FIELDS, STATE_SIZE
        values; pure, exact: restore(state()) gives a controller whose steps are bit-identical to this one's).
        Everything else it holds (robot, plan, u(n, 0), du, options) is configuration from the parameters and the
        plan."""
        v = [float(STATE_VERSION), float(self.s)]
        for side in SIDES:
            leg = self.legs[side]
            v += [float(leg.mode), float(leg.cp), float(leg.last_cp), float(leg.t_mode)]
            v += [float(x) for x in np.asarray(leg.start, dtype=float).reshape(3)]
            for held in (self._last_x4[side], self._last_cp_pos[side]):
                v += [0.0, 0.0, 0.0, 0.0] if held is None else [1.0] + [float(x) for x in np.reshape(held, 3)]
        j = self._last_joint
        v += [0.0, 0.0, 0.0] if j is None else [1.0, float(j[0]), float(j[1])]
        v.append(float(self.missing_cp_lookups))
        return np.array(v, dtype=np.float64)

    def restore(self, state) -> None:
        """Set the tick-to-tick state from a vector of state() (of a controller of the same segment). ValueError
        for a vector of another size, version or segment."""
        v = np.asarray(state, dtype=np.float64).reshape(-1)
        if v.size != STATE_SIZE or int(v[0]) != STATE_VERSION:
            raise ValueError(f"controller state: {v.size} values (version {v[0] if v.size else '?'}); expected "
                             f"{STATE_SIZE} (version {STATE_VERSION})")
        if int(v[1]) != self.s:
            raise ValueError(f"controller state of segment {int(v[1])} given to segment {self.s}")
        if not np.all(np.isfinite(v)):
            raise ValueError("controller state has non-finite values")
        i = 2
        for side in SIDES:
            self.legs[side] = LegState(mode=int(v[i]), cp=int(v[i + 1]), last_cp=int(v[i + 2]), t_mode=float(v[i + 3]),
                                       start=v[i + 4:i + 7].copy())
            i += 7
            held = []
            for _ in range(2):
                held.append(v[i + 1:i + 4].copy() if v[i] else None)
                i += 4
            self._last_x4[side], self._last_cp_pos[side] = held
        self._last_joint = (float(v[i + 1]), float(v[i + 2])) if v[i] else None
        i += 3
        self.missing_cp_lookups = int(v[i])

    # -- helpers -------------------------------------------------------------------------------------------
    def _split(self, q):
        q = np.asarray(q, dtype=float)
        if self.s >= 2:
            return float(q[1]), float(q[0]), {"R": q[2:5], "L": q[5:8]}    # beta (pitch), gamma (yaw)
        return 0.0, 0.0, {"R": q[0:3], "L": q[3:6]}

    def _moved(self, n: int, t_from: float, t_to: float) -> np.ndarray:
        """^{B_n(t_to)}T_{B_n(t_from)}: the desired motion of body n along f between the poses it has at the
        ticks t_from and t_to (plan only). A body measured at tick t stands where the command of the tick
        before sent it, B_n*(u(n, t - dt))."""
        if not self.latency_compensation or t_to == t_from:
            return np.eye(4)
        dt = self.control_dt
        return self.traj.body_motion(float(self.us_at(t_from - dt)[n - 1]), float(self.us_at(t_to - dt)[n - 1]))

    def _neighbour_transforms(self, T_self_fwd, nb: Dict[int, NeighbourMsg], t: float):
        """^{B_s}T_{B_n} for the neighbours reached through the chain of transforms (Sec. 3.1), applied to
        what they published at the previous tick. The published frames are one tick old: with latency
        compensation the stale chain is carried from B_{s-1}(t_prev) to B_{s-1}(t) (resp. B_s for the rear
        neighbour) by the desired motion along f, so that world-fixed stance feet land where they are now."""
        T = {self.s: np.eye(4)}
        if self.s >= 2:
            T[self.s - 1] = T_self_fwd
            fwd = nb.get(self.s - 1)
            if fwd is not None:
                D = self._moved(self.s - 1, fwd.t, t)
                T[self.s - 1] = T_self_fwd @ D
                if self.s >= 3:
                    T[self.s - 2] = T_self_fwd @ D @ fwd.frames[names.FRAME_FORWARD_BODY]
        rear = nb.get(self.s + 1)
        if rear is not None:
            T[self.s + 1] = self._moved(self.s, rear.t, t) @ invert(rear.frames[names.FRAME_FORWARD_BODY])
        return T

    def _stance_side_on(self, j: int) -> Optional[str]:
        """The side of the own leg in stance on C_j, or None."""
        for side in SIDES:
            leg = self.legs[side]
            if leg.mode == STANCE and leg.cp == j:
                return side
        return None

    def _loaded(self, side: str, inp: SegmentInputs) -> bool:
        """The foot on `side` carries at least touch_force (assumption 1: a stance foot that does stands on its CP)."""
        return float(inp.foot_force[SIDES.index(side)]) >= self.robot.gait.touch_force

    def _cp_position(self, j, feet, T_nb, inp: SegmentInputs, shift: Optional[np.ndarray] = None):
        """^{B_s}P_{C_j} (3,) or None: from the segment's own stance foot on C_j, else from the stance foot of a
        neighbour standing on C_j through the chain of transforms (Sec. 3.1), else, for segments 1 and 2, from
        their perception of the CPs ahead of the head's legs (assumption 5). `shift` (3,) is added to a position
        that came from perception (_perception_shift)."""
        side = self._stance_side_on(j)
        if side is not None:
            if not self._loaded(side, inp):
                # the foot carries nothing: it is not standing on C_j (assumption 1 fails), and a CP frame
                # (eq. 8-13) through it would turn with the leg's own target, a runaway (S = 3 flat_curve:
                # the head's unloaded stance foot rose 0.3 m). Segments 1 and 2 see C_j through their perception
                p = self._perceived_cp(j, inp)
                if p is not None:
                    return p if shift is None else p + shift
            return feet[side]
        for n in (self.s - 1, self.s - 2, self.s + 1):
            if n not in T_nb:
                continue
            for side in SIDES:
                if self._neighbour_stands_on(n, side, j, inp):
                    return apply(T_nb[n], inp.neighbours[n].frames[FRAME_ROW[side]][:3, 3])
        if inp.perception is not None and j in inp.perception:
            p = np.asarray(inp.perception[j], dtype=float)
            return p if shift is None else p + shift
        return None

    def _perception_shift(self, i: int, x: Sensed, inp: SegmentInputs) -> Optional[np.ndarray]:
        """The head's perceived CPs registered to its own foothold (3,) or None: ^{B_1}P of its loaded stance foot
        on C_i minus where the perception (and the plan) put C_i. Added to the perceived C_{i+1}, C_{i+2} of the CP
        frame of that leg (eq. 8-13), it makes the frame the plan's shape anchored on the foot, as every other
        segment's frame is anchored on feet: a head foot that slid in stance no longer tilts its frame towards
        the perceived CPs and so turns B_1* against the chain behind (README, "The head's frame")."""
        if self.s != 1 or self.robot.gait.head_perception != "registered" or not inp.perception:
            return None
        side = self._stance_side_on(i)
        if side is None or not self._loaded(side, inp):
            return None
        seen = self._perceived_cp(i, inp)
        return None if seen is None else x.feet[side] - seen

    # -- the control law: one tick, as a pipeline -----------------------------------------------------------
    def step(self, inp: SegmentInputs) -> SegmentOutputs:
        x = self._sense(inp)                                    # own kinematics, neighbour chain, u, gyro
        transitions = self._advance_automata(x, inp)            # events -> Fig. 4
        stance = self._stance_targets(x, inp)                   # mode 4: eq. 8-29, eq. 18
        x_t = self._foot_targets(x, inp, stance)                # modes 1-3: Fig. 5
        q_legs, reachable = self._leg_joints(x_t)               # eq. 3 (IK)
        joint = self._joint_target(x, inp, stance)              # eq. 27-31
        diag = Diagnostics(u=x.u, transitions=transitions, x_target=x_t, reachable=reachable, stance=stance)
        return self._outputs(x, q_legs, joint, diag)

    def _sense(self, inp: SegmentInputs) -> Sensed:
        beta, gamma, q_legs = self._split(inp.q)
        feet = {side: leg_fk(self.robot, side, q_legs[side]) for side in SIDES}
        T_self_fwd = rear_to_forward(self.robot, beta, gamma) if self.s >= 2 else np.eye(4)
        T_nb = self._neighbour_transforms(T_self_fwd, inp.neighbours, inp.t)
        u = float(self.us_at(inp.t)[self.s - 1])                          # eq. 15-16 (fcp_common.schedule)
        e_G = None
        if self.s == 1:
            if inp.imu_orientation is None:
                raise ValueError("segment 1 needs the head gyro (imu_orientation)")
            e_G = vertical_in_body(quat_to_matrix(inp.imu_orientation))   # eq. 20
        return Sensed(inp.t, beta, gamma, feet, T_self_fwd, T_nb, u, e_G)

    def _leg_events(self, side: str, x: Sensed, inp: SegmentInputs) -> LegEvents:
        """The events of Fig. 4 for one leg, from its own sensors and the neighbours' messages."""
        r = self.robot
        leg = self.legs[side]
        other = self.legs["L" if side == "R" else "R"]
        ev = LegEvents(contralateral_stance=other.mode == STANCE)
        foot = x.feet[side]
        if leg.mode == SWING_UP:
            ev.reached_p_up = np.linalg.norm(foot - r.p_up(side)) < r.gait.p_up_tolerance
        elif leg.mode == WAIT:
            j = leg.last_cp + 2
            if self.s >= 2:
                ready = self._neighbour_stands_on(self.s - 1, side, j, inp)
            else:
                ready = j <= len(self.cp_frames)
            if ready:
                p = self._cp_position(j, x.feet, x.T_nb, inp)
                if p is not None and in_reachable_area(r, side, p):
                    ev.new_cp = j
        elif leg.mode == DESCEND:
            ev.touched = float(inp.foot_force[SIDES.index(side)]) > r.gait.touch_force
        elif leg.mode == STANCE:
            if self.s < self.S:
                ev.rear_on_my_cp = self._neighbour_stands_on(self.s + 1, side, leg.cp, inp)
            else:
                # the tail: a virtual rear foot one pitch behind would now reach this CP
                ev.rear_on_my_cp = in_reachable_area(r, side, foot + np.array([r.segment_pitch, 0.0, 0.0]))
        return ev

    def _neighbour_stands_on(self, n: int, side: str, j: int, inp: SegmentInputs) -> bool:
        """Neighbour n's leg on `side` is in stance on C_j (its gait message of the previous tick)."""
        msg = inp.neighbours.get(n)
        mc, cc = GAIT_COL[side]
        return msg is not None and int(msg.gait[mc]) == STANCE and int(msg.gait[cc]) == j

    def _advance_automata(self, x: Sensed, inp: SegmentInputs) -> List[Transition]:
        """Each leg's events, then its automaton (right leg first: the left leg sees the right leg's new mode)."""
        out = []
        for side in SIDES:
            leg = self.legs[side]
            tr = step_automaton(leg, self._leg_events(side, x, inp), inp.t, x.feet[side])
            if tr is not None:
                out.append(Transition(side, tr[0], tr[1], leg.cp if leg.mode == STANCE else leg.last_cp))
        return out

    def _stance_targets(self, x: Sensed, inp: SegmentInputs) -> Dict[str, StanceFrame]:
        """Eq. 18 for each stance leg in its own CP frame (the desired body B_s* computed in Sigma_{C_i}, eq. 17-29).
        When C_{i+1}, C_{i+2} are not known this tick the leg holds its last target (self._last_x4)."""
        stance = {}
        for side in SIDES:
            if self.legs[side].mode != STANCE:
                continue
            st = self._stance_target(side, self.legs[side].cp, x, inp)
            if st is not None:
                stance[side] = st
                self._last_x4[side] = st.x4
            elif self._last_x4[side] is None:
                self._last_x4[side] = x.feet[side]
        return stance

    def _foot_targets(self, x: Sensed, inp: SegmentInputs, stance: Dict[str, StanceFrame]) -> Dict[str, np.ndarray]:
        """Every foot's target in Sigma_{B_s}: x_4* in stance (reached over gait.stance_ramp after the touch-down,
        stance_foot_command); the Fig. 5 paths in modes 1-3."""
        r = self.robot
        g = r.gait
        # The mode-3 target is a world-fixed point seen in the present body frame; the command acts while the
        # body moves on by one tick, so (latency compensation) it is carried along the body's desired motion
        # over the tick, like the neighbours' stale frames.
        T_ahead = self._moved(self.s, inp.t, inp.t + self.control_dt)
        x_t = {}
        for side in SIDES:
            leg = self.legs[side]
            if leg.mode == STANCE:
                x_t[side] = stance_foot_command(x.feet[side], self._last_x4[side], inp.t - leg.t_mode,
                                                g.stance_ramp, self.control_dt)
            elif leg.mode == SWING_UP:
                path = swing_up_path(leg.start, r.p_up(side), g.clearance)
                x_t[side] = point_along(path, g.swing_speed * (inp.t - leg.t_mode))
            elif leg.mode == WAIT:
                x_t[side] = r.p_up(side)
            elif leg.mode == DESCEND:
                p = self._cp_position(leg.cp, x.feet, x.T_nb, inp)
                if p is None:
                    p = self._last_cp_pos[side]
                    self.missing_cp_lookups += 1
                self._last_cp_pos[side] = p
                path = descend_path(leg.start, p, g.clearance, g.press_depth, g.landing_zone)
                along = point_along(path, descend_distance(path, inp.t - leg.t_mode, g.swing_speed, g.landing_speed))
                x_t[side] = apply(T_ahead, along)
        return x_t

    def _leg_joints(self, x_t: Dict[str, np.ndarray]):
        """({side: (3,) joint targets}, {side: reachable}) by the leg IK (eq. 3)."""
        q, ok = {}, {}
        for side in SIDES:
            ik = leg_ik(self.robot, side, x_t[side])
            q[side], ok[side] = ik.q, ik.reachable
        return q, ok

    def _joint_target(self, x: Sensed, inp: SegmentInputs, stance: Dict[str, StanceFrame]):
        """(beta_s*, gamma_s*) clipped to the joint's range, holding the last target when none is computed this
        tick; None for the head (it has no joint of its own)."""
        if self.s == 1:
            return None
        joint = self._intersegment_command(stance, inp)
        if joint is not None:
            self._last_joint = joint
        b, g = self._last_joint if self._last_joint is not None else (x.beta, x.gamma)
        r = self.robot
        return (float(np.clip(b, -r.pitch_limit, r.pitch_limit)), float(np.clip(g, -r.yaw_limit, r.yaw_limit)))

    def _outputs(self, x: Sensed, q_legs, joint, diag: Diagnostics) -> SegmentOutputs:
        """Joint targets, /segN/frames (feet and ^{B_s}T_{B_{s-1}}) with the gait, of this tick."""
        if joint is not None:
            b_t, g_t = joint
            q_t = np.concatenate([[g_t, b_t], q_legs["R"], q_legs["L"]])
            diag.intersegment_target = (b_t, g_t)
        else:
            q_t = np.concatenate([q_legs["R"], q_legs["L"]])
        frames = np.array([homogeneous(np.eye(3), x.feet["R"]), homogeneous(np.eye(3), x.feet["L"]), x.T_self_fwd])
        gait = np.array([self.legs["R"].mode, self.legs["R"].published_cp(),
                         self.legs["L"].mode, self.legs["L"].published_cp()], dtype=np.int32)
        return SegmentOutputs(q_target=q_t, frames=frames, gait=gait, diagnostics=diag)

    def us_at(self, t: float) -> np.ndarray:
        """(S,) u(n, t) of every segment n at time t (eq. 15-16): gait.body_spacing, eq. 16 with passive joints
        (pure FCP). Kept for the last few t (a tick asks for t, and for t - dt and the tick before for the
        neighbours' motion)."""
        us = self._us_cache.get(t)
        if us is None:
            us = body_us(self.traj, self.u0_all, self.du, t, self.robot.segment_pitch,
                         spacing_for(self.robot.gait.body_spacing, self.intersegment))
            if len(self._us_cache) >= 4:
                del self._us_cache[min(self._us_cache)]
            self._us_cache[t] = us
        return us

    def _direction(self, u: float, s: int, t: float) -> np.ndarray:
        """^G d of eq. 19 for segment s at u: f's tangent, or the direction of a chain whose joints meet
        (gait.desired_direction, fcp_segment.desired_direction). Both stance legs ask for the same u in a tick:
        the last answer is kept (0.1-0.26 ms a call with `chain`: the chain's closure over up to 25 bodies)."""
        key = (u, s)
        if self._direction_cache is None or self._direction_cache[0] != key:
            self._direction_cache = (key, desired_direction(self.robot.gait.desired_direction, self.traj, u,
                                                            self.robot.segment_pitch, s, self.S,
                                                            self.robot.gait.chain_turn_weight, self.us_at(t)))
        return self._direction_cache[1]

    def _stance_target(self, side: str, i: int, x: Sensed, inp: SegmentInputs) -> Optional[StanceFrame]:
        """Mode 4 for the leg standing on C_i: its CP frame (eq. 8-13), the desired body in it (eq. 17-29) and the
        foot target x_4* (eq. 18); None when C_{i+1}, C_{i+2} are not known this tick."""
        shift = self._perception_shift(i, x, inp)
        p1 = self._cp_position(i + 1, x.feet, x.T_nb, inp, shift)
        p2 = self._cp_position(i + 2, x.feet, x.T_nb, inp, shift)
        if p1 is None or p2 is None or not (1 <= i <= len(self.cp_frames)):
            self.missing_cp_lookups += 1
            return None
        p0 = self._cp_position(i, x.feet, x.T_nb, inp)
        try:
            T_b_c = cp_frame(p0, p1, p2, index=i)                             # ^{B_s}T_{C_i}, eq. 8-13
        except CollinearCPError:
            self.missing_cp_lookups += 1
            return None
        R_b_c = T_b_c[:3, :3]                                             # ^{B_s}_{C_i}R
        T_c_g = self.cp_frames_inv[i - 1]                                 # ^{C_i}T_G (plan)
        p_c_bstar = T_c_g[:3, :3] @ self.traj.position(x.u) + T_c_g[:3, 3]  # eq. 17
        d_c = T_c_g[:3, :3] @ self._direction(x.u, self.s, x.t)               # eq. 19
        e_G = None
        if self.intersegment == "passive":
            # the baseline of ref. [6]: the body posed along f, no consistency with the joint (fcp_segment.pure_fcp)
            R_bstar_c, angles = pure_fcp_posture(T_c_g[:3, :3], self.traj.tangent(x.u)), (0.0, x.beta, x.gamma)
        elif self.s == 1:
            e_G = x.e_G
            R_bstar_c, angles = head_desired_posture(R_b_c, d_c, e_G)     # eq. 20-25
        else:
            e_G = R_b_c @ (T_c_g[:3, :3] @ np.array([0.0, 0.0, 1.0]))    # ^{B_s}e_G = ^{B_s}_{C_i}R ^{C_i}_G R e_z
            R_fs = self._forward_reference(x, e_G)                         # ^{B_{s-1}}_{B_ref}R or None
            bt, gt = intersegment_targets(R_b_c.T, d_c, x.beta, x.gamma, R_fs)    # eq. 27-28
            R_bstar_c = rear_desired_posture(R_b_c, x.beta, x.gamma, bt, gt, R_fs)  # eq. 29
            angles = (0.0, bt, gt)
        x4 = stance_foot_target(R_bstar_c, p_c_bstar)                     # eq. 18
        return StanceFrame(cp=i, p_i=p0, R_b_c=R_b_c, R_bstar_c=R_bstar_c, p_c_bstar=p_c_bstar, angles=angles, x4=x4,
                           T_b_bstar=desired_body_in_body(R_b_c, p0, R_bstar_c, x4), e_G=e_G)

    def _forward_reference(self, x: Sensed, e_G: np.ndarray) -> Optional[np.ndarray]:
        """^{B_{s-1}}_{B_ref}R: the posture at which eq. 27-29 hold the forward body still. With
        gait.forward_reference = level, the present B_{s-1} rolled level about its own x axis, R_x(theta_tilt of
        B_{s-1}) (eq. 21 with the forward body's vertical ^{B_{s-1}}e_G = ^{B_{s-1}}_{B_s}R ^{B_s}e_G through the own
        joint), so that every segment's legs aim for the same levelled roll (the joints have none) and the joint
        targets are computed from that same posture; pitch and yaw stay those of the present body, which is what
        the joint turns. None (the present B_{s-1}, the paper's literal reading) with `present`."""
        if self.robot.gait.forward_reference != "level":
            return None
        e_fwd = intersegment_rotation(x.beta, x.gamma).T @ e_G
        return roll_rotation(tilt_angle(e_fwd))

    def _intersegment_command(self, stance: Dict[str, StanceFrame], inp: SegmentInputs):
        """(beta_s*, gamma_s*) of the own intersegment joint, or None to hold the previous target.
        s >= 3: eq. 27-28 on the stance leg with the foremost CP. s = 2: eq. 30-31, the head's desired forward
        direction (the tangent of f at u(1, t)) brought into Sigma_{B_2} through a CP frame of segment 2."""
        if self.s == 1 or not stance or self.intersegment == "passive":
            return None          # passive: the joint has no motor (ref. [6]), the targets hold the measured angles
        st = stance[max(stance, key=lambda k: stance[k].cp)]
        if self.s >= 3:
            _, bt, gt = st.angles
            return bt, gt
        u1 = float(self.us_at(inp.t)[0])
        j, R_b_c = self._perceived_frame(inp)
        if R_b_c is None:
            j, R_b_c = st.cp, st.R_b_c
        R_c_g = self.cp_frames_inv[j - 1][:3, :3]                         # ^{C_j}_G R
        w = R_b_c @ (R_c_g @ self._direction(u1, 1, inp.t))                      # ^{B_2} e_{B_1* x}
        if self.robot.gait.forward_reference == "level":
            # B_2 "held still" (eq. 30) rolled level like every body (see _forward_reference): the direction seen
            # from that body, R_x(theta_tilt)^T ^{B_2}e, so that the joint target and the legs' B_2* (eq. 29 from
            # the levelled head) describe one posture
            w = roll_rotation(tilt_angle(st.e_G)).T @ w
        return solve_intersegment_head(w)                                  # eq. 30-31

    def _perceived_cp(self, j: int, inp: SegmentInputs) -> Optional[np.ndarray]:
        """^{B_s}P_{C_j} (3,) from a CP frame the perception gives (assumption 5, _perceived_frame) and the plan's
        ^G T_{C_k}: ^{B_s}T_{C_k} ^{C_k}T_G ^G P_{C_j}; None without perception."""
        k, T = self._perceived_frame(inp, full=True)
        if T is None:
            return None
        return apply(T @ self.cp_frames_inv[k - 1], self.cp_frames[j - 1][:3, 3])

    def _perceived_frame(self, inp: SegmentInputs, full: bool = False):
        """(j, ^{B_s}_{C_j}R) of the first CP frame whose three CPs C_j, C_{j+1}, C_{j+2} (eq. 8-10) are all seen by
        the perception (assumption 5), or (None, None).

        Segment 2 brings the head's desired direction into Sigma_{B_2} (eq. 30-31) through such a frame, not
        through its own stance frame: C_{i+1}, C_{i+2} of that frame are the head's feet, which segment 2 sees
        through its own intersegment joint (Sec. 3.1). When the head's feet are not loaded (they do not stand
        still, assumption 1 fails) the frame turns with the joint, and so does the command: measured
        d beta_2* / d beta_2 = 1.2 with segment 2's and the head's feet in the air (README, "Segment 2's desired
        posture"), a runaway of the joint. The perceived CPs are measured from B_2 itself, independent of the joint."""
        if not inp.perception:
            return None, None
        seen = inp.perception
        for j in sorted(seen):
            if j + 1 in seen and j + 2 in seen and 1 <= j <= len(self.cp_frames):
                try:
                    T = cp_frame(seen[j], seen[j + 1], seen[j + 2], index=j)
                except CollinearCPError:
                    continue
                return j, (T if full else T[:3, :3])
        return None, None

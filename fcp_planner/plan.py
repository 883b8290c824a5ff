"""The planner's work: the desired trajectory f(u) and the CP plan, made from the scenario and the robot.

Instead of the paper's trial and error, CPs are placed on stations of f: C_i at
    u_i = u(S, 0) + a_L + (i - 1) L / 2,      i = 1, 2, ...   (L = segment pitch, a_L = -L/4)
odd i on the left of f, even i on the right, at the distance `cp_lateral` from f (its horizontal normal), on the
terrain surface (the CP is the foot-sphere centre: surface height + foot radius). On stairs a CP that would fall
on an inclined face is moved along f onto the nearest tread. At t = 0 the feet of segment s (k = S - s from the
tail) stand on C_{2k+1} (left) and C_{2k+2} (right), so the plan holds the robot's initial stance too.

The plan is checked against assumption 4 (no three consecutive CPs on a line) and against the reachable area:
every CP must stay inside its leg's reachable area over at least L + `handover_margin` of body travel along f,
which FCP needs to hold it from touch-down until the rear foot takes it over (assumptions 1 and 3). A plan that
breaks one is refused with the CP indices and the assumption named.

The speed is bounded by the FCP wave (`fcp_wave_du_max`): a foot may lift only when the rear foot stands on its CP
(assumption 1), so the lift-offs travel from the tail to the head one swing time T_sw per segment, and the head's
feet must wait (S - 1) T_sw in stance while the body advances by delta_u a second. They start L/4 behind the hip
(the initial stance), so they stay inside the reachable area only if L/4 + (S - 1) T_sw delta_u <= reach_x. A
scenario's delta_u above that bound is lowered to it for this S (with a warning); below it, nothing changes.
"""
import warnings
from dataclasses import dataclass, replace

import numpy as np

from fcp_common import names
from fcp_common.cp_frames import CollinearCPError, cp_axes
from fcp_common.errors import ConfigError
from fcp_common.kinematics import forward_to_rear, in_reachable_area, leg_ik
from fcp_common.robot import Robot, side_sign
from fcp_common.scenario import Scenario
from fcp_common.trajectory import Trajectory, body_rotation, curvature_profile, planar_path
from fcp_common.transforms import homogeneous, invert

HANDOVER_MARGIN = 0.04     # [m] of body travel beyond L that a CP must stay reachable


class PlanError(ConfigError):
    """The plan breaks an assumption of the paper; the message names the CPs and the assumption."""


def desired_body_pose(traj: Trajectory, u: float) -> np.ndarray:
    """(4, 4) ^G T_{B*} of a body on f at u: centre f(u), x along the tangent, y horizontal."""
    return traj.body_pose(u)


def swing_time(robot: Robot, x_lift: float) -> float:
    """Estimated T_sw [s] of one FCP step (lift-off to touch-down, Fig. 5) for a foot lifting at x_lift in Sigma_B
    and landing on the CP one pitch ahead: up by the clearance, to P_up, over the CP, down at swing_speed, the
    landing zone at landing_speed, plus three control ticks (the rear's touch-down seen a tick late, the touch
    force averaged over a tick, the lift-off command)."""
    g = robot.gait
    z = -robot.body_height + robot.leg.foot_radius
    y = robot.foot_lateral
    lift = np.array([x_lift, y, z + g.clearance])
    p_up = np.array([g.p_up[0], abs(g.p_up[1]), g.p_up[2]])
    over = np.array([x_lift + robot.segment_pitch, y, z + g.clearance])
    fast = g.clearance + np.linalg.norm(p_up - lift) + np.linalg.norm(over - p_up) + g.clearance - g.landing_zone
    return float(fast / g.swing_speed + g.landing_zone / g.landing_speed + 3 * names.CONTROL_DT)


def fcp_wave_du_max(robot: Robot, S: int = None) -> float:
    """The largest delta_u [m/s] for which the FCP wave of lift-offs reaches the head before the head's feet leave
    their reachable area (module docstring): (reach_x - L/4) / ((S - 1) T_sw), T_sw averaged over the lift-off
    points of that wave (from L/4 behind the hip at the tail to reach_x behind it at the head). inf for S < 2."""
    S = robot.segments if S is None else S
    if S < 2:
        return float("inf")
    L, rx = robot.segment_pitch, robot.reach.reach_x
    t_sw = float(np.mean([swing_time(robot, x) for x in np.linspace(-L / 4, -rx, 16)]))
    return (rx - L / 4) / ((S - 1) * t_sw)


def build_trajectory(robot: Robot, scn: Scenario) -> Trajectory:
    """f(u) of the scenario: the planar path of its pieces at height terrain + body_height, the terrain height
    averaged over one segment pitch (so bodies climb the stairs along their mean slope), and that average averaged
    again over one pitch (so the slope is continuous: no kink where a climb begins or ends)."""
    h = scn.trajectory_spacing
    length, kappa = curvature_profile(scn.path, h)
    if scn.u_end > length + 1e-6 + h:
        raise ConfigError(f"scenario {scn.source}: u_end = {scn.u_end} is longer than its path ({length:.3f} m)")
    xy, theta = planar_path(kappa, h)
    n = int(round(scn.u_end / h)) + 1
    u = np.linspace(0.0, scn.u_end, n)
    x = np.interp(u, np.arange(len(xy)) * h, xy[:, 0])
    y = np.interp(u, np.arange(len(xy)) * h, xy[:, 1])
    th = np.interp(u, np.arange(len(xy)) * h, theta)
    # terrain height under f, smoothed with a moving average of width L (lead-in/out continue flat) ...
    half = robot.segment_pitch / 2.0
    offsets = np.linspace(-half, half, 41)
    ext_u = u[:, None] + offsets[None, :]
    ex = np.where(ext_u < 0, x[0] + np.cos(th[0]) * ext_u,
                  np.where(ext_u > scn.u_end, x[-1] + np.cos(th[-1]) * (ext_u - scn.u_end),
                           np.interp(ext_u, u, x)))
    ey = np.where(ext_u < 0, y[0] + np.sin(th[0]) * ext_u,
                  np.where(ext_u > scn.u_end, y[-1] + np.sin(th[-1]) * (ext_u - scn.u_end),
                           np.interp(ext_u, u, y)))
    ground = scn.terrain.height(ex, ey).mean(axis=1)
    # ... and once more: the slope of f is then continuous (the terrain under a triangle kernel of width 2 L). With
    # one average the stairs' steps become ramps of the mean slope whose ends are kinks, and bodies chained through
    # their joints cannot follow a kink: segment 2's joint points the head along the tangent past it (eq. 30-31)
    # and lifts it off its feet (README "f without kinks")
    n_half = int(round(half / h))
    if n_half > 0:
        k = np.ones(2 * n_half + 1) / (2 * n_half + 1)
        ground = np.convolve(np.pad(ground, n_half, mode="edge"), k, mode="valid")
    z = robot.body_height + ground
    dz = np.gradient(z, h)
    dz[0] = dz[-1] = 0.0
    pos = np.column_stack([x, y, z])
    tan = np.column_stack([np.cos(th), np.sin(th), dz])
    return Trajectory(scn.u_end, pos, tan)


@dataclass
class Plan:
    robot: Robot
    scenario: Scenario
    trajectory: Trajectory
    cps: np.ndarray            # (N, 3) world positions, row i-1 = C_i
    cp_frames: np.ndarray      # (N, 4, 4) ^G T_{C_i} (eq. 8-10 on the planned positions)
    cp_u: np.ndarray           # (N,) station of C_i on f
    u0: np.ndarray             # (S,) u(s, 0), row s-1
    initial_cp: np.ndarray     # (S, 2) 1-based CP index under the [right, left] foot of segment s at t = 0

    @property
    def segments(self) -> int:
        return self.robot.segments

    @staticmethod
    def side_of(i: int) -> str:
        """Side of C_i: odd i left, even i right ("alternately from left to right")."""
        return "L" if i % 2 == 1 else "R"

    def initial_body_poses(self) -> np.ndarray:
        """(S, 4, 4) world poses of the bodies at t = 0: the head on f at u(1, 0), each following body hung from
        the forward one through the intersegment joint, with the joint angles that point it along f."""
        S = self.segments
        poses = np.empty((S, 4, 4))
        poses[0] = desired_body_pose(self.trajectory, self.u0[0])
        for s in range(2, S + 1):
            beta, gamma = self.initial_intersegment(s)
            poses[s - 1] = poses[s - 2] @ forward_to_rear(self.robot, beta, gamma)
        return poses

    def initial_intersegment(self, s: int):
        """(beta_s, gamma_s) at t = 0 from the tangents of f at u(s-1, 0) and u(s, 0)."""
        R_prev = body_rotation(self.trajectory.tangent(self.u0[s - 2]))
        w = R_prev.T @ self.trajectory.tangent(self.u0[s - 1])   # ^{B_{s-1}} e_{B_s x} = [cb cg, sg, -sb cg]
        gamma = float(np.arcsin(np.clip(w[1], -1.0, 1.0)))
        beta = float(np.arctan2(-w[2], w[0]))
        return beta, gamma

    def initial_joint_positions(self) -> dict:
        """{joint name: angle [rad]} at t = 0: intersegment joints from initial_intersegment, legs by IK to
        the initial CPs. Raises PlanError if an initial foothold is out of reach."""
        out = {}
        poses = self.initial_body_poses()
        for s in range(1, self.segments + 1):
            if s >= 2:
                beta, gamma = self.initial_intersegment(s)
                yaw, pitch = names.intersegment_joint_names(s)
                out[yaw], out[pitch] = gamma, beta
            T_b_g = invert(poses[s - 1])
            for col, side in enumerate(names.LEGS):
                i = int(self.initial_cp[s - 1, col])
                p = T_b_g[:3, :3] @ self.cps[i - 1] + T_b_g[:3, 3]
                ik = leg_ik(self.robot, side, p)
                if not ik.reachable:
                    raise PlanError(f"initial foothold C_{i} of segment {s} ({side}) is out of reach")
                for name, q in zip(names.leg_joint_names(s, side), ik.q):
                    out[name] = float(q)
        return out

    def tail_time(self) -> float:
        """Sim time [s] for the tail's u(S, t) to reach u_end (eq. 16)."""
        return (self.scenario.u_end - self.u0[-1]) / self.scenario.du

    def max_sim_time(self) -> float:
        return self.scenario.max_sim_time or 1.3 * self.tail_time() + 10.0


def make_plan(robot: Robot, scn: Scenario) -> Plan:
    """Trajectory + CP plan + initial state for `robot` on scenario `scn`; checked (see the module docstring)."""
    S = robot.segments
    L = robot.segment_pitch
    du_max = fcp_wave_du_max(robot, S)
    if scn.du > du_max:
        warnings.warn(f"scenario {scn.name}: delta_u = {scn.du} m/s is too fast for the FCP wave of S = {S} segments "
                      f"(its bound is {du_max:.4f} m/s, fcp_planner.plan.fcp_wave_du_max): walking at {du_max:.4f}",
                      stacklevel=2)
        scn = replace(scn, du=round(du_max, 6))
    traj = build_trajectory(robot, scn)
    u0 = scn.head_u0 - L * np.arange(S)
    lateral = scn.cp_lateral if scn.cp_lateral is not None else robot.foot_lateral
    u_last = scn.u_end + u0[0] - u0[-1] + 3 * L      # the head must find CPs until the tail is done
    if scn.contact_points == "auto":
        n = int(np.ceil((u_last - (u0[-1] - L / 4)) / (L / 2))) + 1
        cp_u = u0[-1] - L / 4 + (L / 2) * np.arange(n)
        cps = np.array([_station(traj, scn, robot, u, Plan.side_of(i + 1), lateral) for i, u in enumerate(cp_u)])
        on_face = _onto_faces(traj, scn, robot, cp_u, lateral) if scn.cp_faces == "centre" else {}
        for i in range(len(cps)):
            if i in on_face:
                cp_u[i] = on_face[i]
                cps[i] = _station(traj, scn, robot, cp_u[i], Plan.side_of(i + 1), lateral)
            else:
                cp_u[i], cps[i] = _off_faces(traj, scn, robot, cp_u[i], Plan.side_of(i + 1), lateral)
    else:
        pts = np.array([list(p) + [None] * (3 - len(p)) for p in scn.contact_points], dtype=object)
        cps = np.empty((len(pts), 3))
        for i, p in enumerate(pts):
            x, y = float(p[0]), float(p[1])
            z = (float(p[2]) if p[2] is not None else float(scn.terrain.height(x, y))) + robot.leg.foot_radius
            cps[i] = [x, y, z]
        cp_u = traj.nearest_points(cps)[0]
        if len(cps) < 2 * S + 2:
            raise PlanError(f"contact_points: {len(cps)} CPs listed, the robot needs at least 2S + 2 = {2 * S + 2}")
    frames = cp_frames_of(cps)
    initial = np.array([[2 * (S - s) + 2, 2 * (S - s) + 1] for s in range(1, S + 1)], dtype=int)
    plan = Plan(robot=robot, scenario=scn, trajectory=traj, cps=cps, cp_frames=frames, cp_u=cp_u, u0=u0,
                initial_cp=initial)
    check_plan(plan)
    return plan


def _station(traj, scn, robot, u, side, lateral):
    p = traj.position(u)
    t = traj.tangent(u)
    n = np.cross([0.0, 0.0, 1.0], t)
    n /= np.linalg.norm(n)
    xy = p[:2] + side_sign(side) * lateral * n[:2]
    z = scn.terrain.rest_height(xy[0], xy[1], robot.leg.foot_radius)
    return np.array([xy[0], xy[1], z])


def _onto_faces(traj, scn, robot, cp_u, lateral) -> dict:
    """{CP row: new u} for `cp_faces: centre`: for every inclined face, the station whose CP lies nearest the face's
    middle (at most L/4 away along f) moves so that its CP is at the middle. Faces run across world y (the
    terrain is a function of x), so the CP's x is matched."""
    out = {}
    quarter = robot.segment_pitch / 4
    for x0, x1, _ in scn.terrain.faces():
        xm = 0.5 * (x0 + x1)
        xs = np.array([_station(traj, scn, robot, u, Plan.side_of(i + 1), lateral)[0] for i, u in enumerate(cp_u)])
        k = int(np.argmin(np.abs(xs - xm)))
        if abs(xs[k] - xm) > quarter + 1e-9 or k in out:
            continue
        # solve x(u) = xm near the station (x changes with u at the rate of the tangent's x component)
        u = float(cp_u[k])
        for _ in range(20):
            x = _station(traj, scn, robot, u, Plan.side_of(k + 1), lateral)[0]
            tx = traj.tangent(u)[0]
            if abs(x - xm) < 1e-9 or abs(tx) < 1e-6:
                break
            u += (xm - x) / tx
        out[k] = u
    return out


def _off_faces(traj, scn, robot, u, side, lateral, max_shift: float = 0.12):
    """Move a CP along f off any inclined step face (plus a foot-radius margin), by the smallest shift."""
    p = _station(traj, scn, robot, u, side, lateral)
    if scn.terrain.kind == "flat":
        return u, p
    margin = robot.leg.foot_radius + 0.01
    if not scn.terrain.on_face(p[0], margin):
        return u, p
    for shift in np.arange(0.005, max_shift + 1e-9, 0.005):
        for sgn in (1.0, -1.0):
            q = _station(traj, scn, robot, u + sgn * shift, side, lateral)
            if not scn.terrain.on_face(q[0], margin):
                return u + sgn * shift, q
    raise PlanError(f"C at u = {u:.3f}: no tread within {max_shift} m to place a CP off the step faces")


def cp_frames_of(cps: np.ndarray) -> np.ndarray:
    """(N, 4, 4) ^G T_{C_i} from eq. 8-10 on consecutive planned CPs; the last two, which have no C_{i+2},
    take the orientation of the last full frame. Raises PlanError on assumption 4."""
    n = len(cps)
    frames = np.empty((n, 4, 4))
    for i in range(n):
        j = min(i, n - 3)
        try:
            ex, ey, ez = cp_axes(cps[j], cps[j + 1], cps[j + 2], index=j + 1)
        except CollinearCPError as e:
            raise PlanError(f"{e}: the plan breaks assumption 4") from None
        frames[i] = homogeneous(np.column_stack([ex, ey, ez]), cps[i])
    return frames


def reachable_travel(plan: Plan, i: int, step: float = 0.01) -> float:
    """Length [m] of the interval of u over which C_i lies in the reachable area of its leg, for a body on f
    at u (the desired pose, eq. 17-19). 0 if never."""
    side = Plan.side_of(i)
    uc = plan.cp_u[i - 1]
    us = np.arange(uc - 1.0, uc + 1.0, step)
    inside = []
    for u in us:
        T_b_g = invert(desired_body_pose(plan.trajectory, u))
        p = T_b_g[:3, :3] @ plan.cps[i - 1] + T_b_g[:3, 3]
        inside.append(in_reachable_area(plan.robot, side, p))
    inside = np.array(inside)
    if not inside.any():
        return 0.0
    # the longest run of True
    best = run = 0
    for v in inside:
        run = run + 1 if v else 0
        best = max(best, run)
    return best * step


def check_plan(plan: Plan) -> None:
    """Refuse a plan that breaks assumption 3/4 or the FCP reach (see the module docstring)."""
    L = plan.robot.segment_pitch
    need = L + HANDOVER_MARGIN
    for i in range(1, len(plan.cps) + 1):
        travel = reachable_travel(plan, i)
        if travel < need:
            raise PlanError(
                f"C_{i} (side {Plan.side_of(i)}) stays in its leg's reachable area over {travel:.2f} m of body "
                f"travel, less than L + {HANDOVER_MARGIN} = {need:.2f} m: the rear foot could not take it over "
                "(assumptions 1 and 3)")
    for i in range(1, len(plan.cps) - 1):
        same_side = plan.cps[i + 1] - plan.cps[i - 1]
        if np.linalg.norm(same_side[:2]) > 2 * plan.robot.reach.reach_x:
            raise PlanError(f"C_{i} and C_{i + 2} are {np.linalg.norm(same_side[:2]):.2f} m apart, more than one "
                            "leg's reachable area (assumption 3)")

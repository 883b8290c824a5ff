"""The simulated world: the robot (fcp_sim_bridge.urdf) on a terrain in pybullet DIRECT. Pure Python, no rclpy.

Frames and units: SI, REP-103. `world` is z up; the body frame Sigma_{B_s} is at the centre of body s (x forward,
y left, z up). Poses are (4, 4) homogeneous transforms ^W T_{B_s}; foot points are the foot sphere centres.
Segment indices are 1-based (1 = head); legs are ordered (R, L) as in fcp_common.names.

Time: one control tick = `substeps` physics steps of `physics_dt` (default 1/240 s x 5 = 1/48 s). Sensors are read
between ticks; commands given with apply_commands() act from the next step on.

Servos (Table 1): every revolute joint is a pybullet POSITION_CONTROL motor with force = servo.max_torque (500 N m),
maxVelocity = servo.max_velocity, positionGain = servo.position_gain (P = 1.0) and velocityGain = 1 + D, D =
servo.velocity_gain (Table 1's derivative gain, 0): see servo_gains(). intersegment='passive' turns the yaw/pitch
motors off (force 0): the pure-FCP robot of Sec. 4.2; passive_stiffness k [N m/rad] and passive_damping c
[N m s/rad] (default 0: limp) then give each passive joint the torque -k q - c dq/dt, applied at every physics
step (explicit: c is bounded by PASSIVE_DAMPING_MAX for stability at 1/240 s).

Contact solver: pybullet's default sequential-impulse solver lets a standing robot chatter and creep (measured
here: feet slip 35 mm in 2 s at S = 3, joints vibrate at ~0.7 rad/s); the MLCP solver with projected Gauss-Seidel
(CONSTRAINT_SOLVER_LCP_PGS) and a friction anchor on each foot stands still (slip < 0.1 mm) and keeps Coulomb's
law (a block with mu = 2 holds at 62 deg and slides at 66 deg with either solver). It is the default
(constraint_solver='mlcp_pgs'); 'si' and 'dantzig' are there for comparison.

Foot pad: the feet sit on a compliant pad, a spring k = foot_pad.stiffness and damper d = foot_pad.damping along
the contact normal (robot.yaml). pybullet's per-contact stiffness/damping (changeDynamics contactStiffness /
contactDamping) acts under the 'si' solver only: the MLCP solvers read the global CFM and nothing of a contact's
own (measured: a 30 kg body on one 3 mm foot sphere, k = 3e4 N/m, sank 9.85 mm = m g / k with 'si', 0.01 mm with
'mlcp_pgs' and 'dantzig', whatever k). With an MLCP solver the pad is therefore set globally, as the contact
ERP and the global CFM Bullet derives from k and d (pad_erp_cfm: the same 9.85 mm); the global CFM also softens
the non-contact constraints (the per_segment glue welds; with the k = 3e4 pad 1.6 mm at S = 5 standing with the
default ERP 0.2), so the global ERP of those is 1 (0.32 mm; with robot.yaml's pad 0.09 mm). The servos still
reach a commanded angle within 1 mrad (test_robot_model.py).

Virtual spring (Sec. 4.1, the anti-slip countermeasure): see spring_force().
"""
import contextlib
import ctypes
import functools
import math
import os
import sys
import tempfile
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pybullet  # prints its build time on stderr

from fcp_common import names
from fcp_common.kinematics import forward_to_rear, leg_ik
from fcp_common.robot import Robot, side_sign
from fcp_common.terrain import Terrain, stairs_profile
from fcp_common.transforms import (
    homogeneous,
    matrix_to_quat,
    point_in_frame,
    pose_to_matrix,
    quat_to_matrix,
    quats_to_matrices,
    rot_x,
    rot_y,
)

from . import urdf


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level writes to fd 1 (pybullet prints two lines when the constraint solver is switched), so that
    a program's stdout carries only what it means to print."""
    sys.stdout.flush()
    libc = ctypes.CDLL(None)
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)

GRAVITY = 9.81                  # [m/s^2]
ROBOT_GROUP = 2                 # collision filter: robot links collide with the ground only, never with each other
GROUND_GROUP = 1
CONSTRAINT_MAX_FORCE = 1e6      # [N] glue constraint force cap (pybullet's default, 500 N, cannot hold a segment)
TERRAIN_HALF_WIDTH = 50.0       # [m] lateral extent of the stairs pieces
TERRAIN_DEPTH = 0.5             # [m] the pieces reach this far below the lowest surface point
HULL_MARGIN = 0.001             # [m] pybullet's collision margin of a convex hull (measured: rays hit 1 mm high)
DEFAULT_PHYSICS_DT = names.PHYSICS_DT
DEFAULT_SUBSTEPS = 5
DEFAULT_SOLVER_ITERATIONS = 100
INTERSEGMENT_MODES = ("active", "passive")
PASSIVE_STIFFNESS_MAX = urdf.PASSIVE_STIFFNESS_MAX
PASSIVE_DAMPING_MAX = urdf.PASSIVE_DAMPING_MAX
CONSTRAINT_SOLVERS = {"mlcp_pgs": pybullet.CONSTRAINT_SOLVER_LCP_PGS, "si": pybullet.CONSTRAINT_SOLVER_LCP_SI,
                      "dantzig": pybullet.CONSTRAINT_SOLVER_LCP_DANTZIG}


def servo_gains(robot: Robot) -> Tuple[float, float]:
    """(positionGain, velocityGain) of pybullet's POSITION_CONTROL for Table 1's P and D.

    pybullet's joint motor asks the solver for the joint velocity (btMultiBodyJointMotor)
        v_target = kp (q* - q) / dt + v + kd (0 - v) = kp (q* - q) / dt + (1 - kd) v,
    V-REP's position controller (the paper's simulator) asks for v_target = P e / dt + D (e - e_prev) / dt
    = P (q* - q) / dt - D v at a constant target, both within max torque and max velocity. So kp = P and
    kd = 1 + D: with D = 0 the servo corrects the whole error in one step and keeps no memory of the current
    velocity. (kd = 0 would keep it: an undamped servo; the robot then vibrates and walks off while standing.)"""
    return robot.position_gain, 1.0 + robot.velocity_gain



class _Client:
    """pybullet bound to one physics server (every call gets physicsClientId), like pybullet_utils.BulletClient
    but without its console noise."""

    def __init__(self):
        self.id = pybullet.connect(pybullet.DIRECT)

    def __getattr__(self, name):
        # called once per name: the bound function is cached as an attribute (a partial per call cost ~1 us,
        # thousands of calls a tick)
        attr = getattr(pybullet, name)
        if callable(attr):
            attr = functools.partial(attr, physicsClientId=self.id)
            setattr(self, name, attr)
        return attr

    def disconnect(self):
        if self.id is not None and pybullet.isConnected(physicsClientId=self.id):
            pybullet.disconnect(physicsClientId=self.id)
        self.id = None


# --- configurations ---------------------------------------------------------------------------------------------
def tilt_rotation(roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """(3, 3) ^W_G R of a tilted ground plane G: R_y(pitch) R_x(roll)."""
    return rot_y(pitch) @ rot_x(roll)


def standing_configuration(robot: Robot, S: int = None, terrain: Terrain = None, x_head: float = 0.0,
                           tilt: Tuple[float, float] = (0.0, 0.0), foot_dx: float = 0.1):
    """A straight robot along -x of world, standing: body s centre at (x_head - (s-1) L, 0, h + body_height), every
    intersegment angle 0, right feet at (x_hip + foot_dx, -foot_lateral), left feet at (x_hip - foot_dx,
    +foot_lateral), each foot centre foot_radius above the terrain height h there; leg angles by eq. 3 (leg_ik).
    On a tilted flat ground (roll, pitch) [rad] the whole configuration is rotated with the ground about the origin.

    Returns (body_poses (S, 4, 4) ^W T_{B_s}, joint_positions {joint name: rad}). Raises ValueError when a foot is
    out of reach.
    """
    S = S or robot.segments
    terrain = terrain or Terrain()
    R = tilt_rotation(*tilt)
    L = robot.segment_pitch
    poses = np.zeros((S, 4, 4))
    joints: Dict[str, float] = {}
    for s in range(1, S + 1):
        x = x_head - (s - 1) * L
        zb = float(terrain.height(x, 0.0)) + robot.body_height
        poses[s - 1] = homogeneous(R, R @ np.array([x, 0.0, zb]))
        for name in names.intersegment_joint_names(s):
            joints[name] = 0.0
        for side in names.LEGS:
            fx = x + (foot_dx if side == "R" else -foot_dx)
            fy = side_sign(side) * robot.foot_lateral
            fz = float(terrain.height(fx, fy)) + robot.leg.foot_radius
            ik = leg_ik(robot, side, np.array([fx - x, fy, fz - zb]))
            if not ik.reachable:
                raise ValueError(f"standing_configuration: segment {s} leg {side} cannot reach its foot "
                                 f"({fx:.3f}, {fy:.3f}, {fz:.3f})")
            for name, q in zip(names.leg_joint_names(s, side), ik.q):
                joints[name] = float(q)
    return poses, joints


def pad_erp_cfm(k: float, d: float, dt: float) -> Tuple[float, float]:
    """(ERP, CFM) of a contact that acts as a spring k [N/m] and damper d [N s/m] over a step dt (Bullet's own
    mapping for a contact's stiffness/damping: erp = dt k / (dt k + d), cfm = 1 / (dt k + d))."""
    den = dt * k + d
    return dt * k / den, 1.0 / den


def spring_force_xyz(k: float, d_max: float, f_max: float, r_foot: float, foot, anchor) -> Tuple[float, float]:
    """spring_force in plain floats (the physics loop calls it for every anchored leg at every physics step):
    (F_x, F_y) [N] (F_z = 0) for stiffness k, distance d_max, force cap f_max and foot radius r_foot; foot and
    anchor are (x, y, z) sequences. Equal to spring_force within rounding (test_fast_math)."""
    dx, dy, dz = foot[0] - anchor[0], foot[1] - anchor[1], foot[2] - anchor[2]
    if math.sqrt(dx * dx + dy * dy + dz * dz) > d_max or dz < -r_foot:
        return 0.0, 0.0
    fx, fy = -k * dx, -k * dy
    n = math.sqrt(fx * fx + fy * fy)
    if n > f_max:
        fx, fy = fx * (f_max / n), fy * (f_max / n)
    return fx, fy


def spring_force(robot: Robot, foot, anchor) -> np.ndarray:
    """Sec. 4.1 virtual spring between a stance foot and the CP it was handed over at mode 3:
        F = -k (p_foot - p_anchor) projected on the horizontal (world xy) plane, |F| <= F_max,
    acting only while the foot is inside the hemisphere of radius d about the anchor, ||p_foot - p_anchor|| <= d
    and p_foot,z >= p_anchor,z - foot_radius (the half above the ground under the anchor; the anchor is a foot
    centre, foot_radius above the ground). k = 30000 N/m, d = 0.03 m, F_max = 300 N (config virtual_spring).
    foot, anchor: (3,) world points [m]. Returns the world force (3,) [N] on the foot (zero outside)."""
    d = np.asarray(foot, dtype=float) - np.asarray(anchor, dtype=float)
    if np.linalg.norm(d) > robot.spring_distance or d[2] < -robot.leg.foot_radius:
        return np.zeros(3)
    f = np.array([-robot.spring_stiffness * d[0], -robot.spring_stiffness * d[1], 0.0])
    n = np.linalg.norm(f)
    if n > robot.spring_max_force:
        f *= robot.spring_max_force / n
    return f


class World:
    """pybullet simulation of the S-segment robot on a terrain.

    robot: the Robot description; segments: S (default robot.segments); model: 'per_segment' | 'single'
    (fcp_sim_bridge.urdf); terrain: Terrain (default flat); ground_tilt: (roll, pitch) [rad] of the flat ground;
    physics_dt [s]; substeps: physics steps per control tick; solver_iterations; intersegment: 'active' |
    'passive'; virtual_spring: enable the Sec. 4.1 spring (anchors from set_spring_anchor); constraint_solver:
    'mlcp_pgs' (default) | 'si' | 'dantzig' (module docstring); command_interpolation: first-order hold of the
    servo targets over a tick (step_control_tick), else zero-order; passive_stiffness, passive_damping: the
    passive intersegment joints' spring and damper (module docstring; only with intersegment='passive').
    """

    def __init__(self, robot: Robot, segments: int = None, model: str = "per_segment", terrain: Terrain = None,
                 ground_tilt: Tuple[float, float] = (0.0, 0.0), physics_dt: float = DEFAULT_PHYSICS_DT,
                 substeps: int = DEFAULT_SUBSTEPS, solver_iterations: int = DEFAULT_SOLVER_ITERATIONS,
                 intersegment: str = "active", virtual_spring: bool = False, constraint_solver: str = "mlcp_pgs",
                 command_interpolation: bool = True, passive_stiffness: float = 0.0,
                 passive_damping: float = 0.0):
        urdf.check_model(model)
        if constraint_solver not in CONSTRAINT_SOLVERS:
            raise ValueError(f"constraint_solver = {constraint_solver!r}: allowed {' | '.join(CONSTRAINT_SOLVERS)}")
        self.constraint_solver = constraint_solver
        self.command_interpolation = bool(command_interpolation)
        if intersegment not in INTERSEGMENT_MODES:
            raise ValueError(f"intersegment = {intersegment!r}: allowed {' | '.join(INTERSEGMENT_MODES)}")
        self.robot = robot.with_segments(segments) if segments else robot
        self.S = self.robot.segments
        urdf.check_loadable(self.S, model)
        self.model = model
        self.terrain = terrain or Terrain()
        self.ground_tilt = tuple(float(a) for a in ground_tilt)
        if any(self.ground_tilt) and self.terrain.kind != "flat":
            raise ValueError("ground_tilt applies to the flat terrain only")
        self.physics_dt = float(physics_dt)
        self.substeps = int(substeps)
        self.control_dt = self.physics_dt * self.substeps
        self.solver_iterations = int(solver_iterations)
        self.intersegment = intersegment
        self.passive_stiffness, self.passive_damping = float(passive_stiffness), float(passive_damping)
        if not (0.0 <= self.passive_stiffness <= PASSIVE_STIFFNESS_MAX):
            raise ValueError(f"passive_stiffness = {passive_stiffness}: allowed 0 .. {PASSIVE_STIFFNESS_MAX:g} N m/rad")
        if not (0.0 <= self.passive_damping <= PASSIVE_DAMPING_MAX):
            raise ValueError(f"passive_damping = {passive_damping}: allowed 0 .. {PASSIVE_DAMPING_MAX:g} N m s/rad")
        if (self.passive_stiffness or self.passive_damping) and intersegment != "passive":
            raise ValueError("passive_stiffness / passive_damping apply to intersegment='passive' only")
        self.virtual_spring = bool(virtual_spring)
        self.tick = 0
        self._p = _Client()
        p = self._p
        p.setGravity(0.0, 0.0, -GRAVITY)
        with _quiet_stdout():
            p.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt, numSolverIterations=self.solver_iterations,
                                        numSubSteps=0, deterministicOverlappingPairs=1,
                                        constraintSolverType=CONSTRAINT_SOLVERS[constraint_solver])
            if constraint_solver != "si" and robot.foot_pad_stiffness > 0:
                # the MLCP solvers ignore a contact's own stiffness/damping (module docstring, "Foot pad")
                erp, cfm = pad_erp_cfm(robot.foot_pad_stiffness, robot.foot_pad_damping, self.physics_dt)
                p.setPhysicsEngineParameter(globalCFM=cfm, contactERP=erp, erp=1.0)
        self.ground_ids = self._build_terrain()
        self._load_robot()
        self._anchors: Dict[Tuple[int, str], np.ndarray] = {}
        self._anchor_xyz: Dict[Tuple[int, str], Tuple[float, float, float]] = {}     # the same, plain floats
        self._spring_forces: Dict[Tuple[int, str], np.ndarray] = {}
        self._targets: Dict[str, float] = {name: 0.0 for name in self._joint}
        self._imu_velocity = np.zeros(3)
        self._imu_accel = np.array([0.0, 0.0, GRAVITY])
        self.rejected_commands = 0
        self.set_initial_configuration(*standing_configuration(self.robot, self.S, self.terrain,
                                                               tilt=self.ground_tilt))

    # -- construction ----------------------------------------------------------------------------------------
    def _build_terrain(self) -> List[int]:
        """Flat: a (possibly tilted) plane through the origin. Stairs: one static convex prism per straight
        piece of the terrain's x-z profile, extruded over |y| <= TERRAIN_HALF_WIDTH."""
        p = self._p
        ids = []
        if self.terrain.kind == "flat":
            shape = p.createCollisionShape(pybullet.GEOM_PLANE)
            q = matrix_to_quat(tilt_rotation(*self.ground_tilt))
            ids.append(p.createMultiBody(0.0, shape, -1, [0.0, 0.0, 0.0], q.tolist()))
        else:
            prof = stairs_profile(self.terrain)
            zb = float(prof[:, 1].min()) - TERRAIN_DEPTH
            w = TERRAIN_HALF_WIDTH
            for (x0, z0), (x1, z1) in zip(prof[:-1], prof[1:]):
                # pybullet inflates a convex hull by its collision margin: lower the top by the margin along the
                # face normal so that the surface is the profile itself
                dz = HULL_MARGIN * np.hypot(x1 - x0, z1 - z0) / (x1 - x0)
                z0, z1 = z0 - dz, z1 - dz
                # vertices relative to the piece's centre (a convex hull; pybullet centres meshes poorly otherwise)
                c = np.array([(x0 + x1) / 2, 0.0, (zb + max(z0, z1)) / 2])
                verts = [[x0, -w, zb], [x1, -w, zb], [x1, -w, z1], [x0, -w, z0],
                         [x0, w, zb], [x1, w, zb], [x1, w, z1], [x0, w, z0]]
                verts = (np.array(verts) - c).tolist()
                shape = p.createCollisionShape(pybullet.GEOM_MESH, vertices=verts)
                ids.append(p.createMultiBody(0.0, shape, -1, c.tolist(), [0.0, 0.0, 0.0, 1.0]))
        for g in ids:
            p.changeDynamics(g, -1, lateralFriction=self.robot.ground_friction)
            p.setCollisionFilterGroupMask(g, -1, GROUND_GROUP, 0xFFFF)    # rays (group 1) hit it too
        return ids

    def _load_urdf(self, text: str) -> int:
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="fcp_walker_")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
            return self._p.loadURDF(path, [0.0, 0.0, 1.0], flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        finally:
            os.unlink(path)

    def _load_robot(self) -> None:
        p = self._p
        r = self.robot
        self.uids = [self._load_urdf(t) for t in urdf.model_urdfs(r, self.S, self.model)]
        # name -> (uid, index) for joints and links (a link's index is that of the joint leading to it)
        self._joint: Dict[str, Tuple[int, int]] = {}
        self._link: Dict[str, Tuple[int, int]] = {}
        for uid in self.uids:
            base = p.getBodyInfo(uid)[0].decode()
            self._link[base] = (uid, -1)
            for j in range(p.getNumJoints(uid)):
                info = p.getJointInfo(uid, j)
                self._link[info[12].decode()] = (uid, j)
                if info[2] == pybullet.JOINT_REVOLUTE:
                    self._joint[info[1].decode()] = (uid, j)
        # body s: its link (single model: the yaw link, whose centre-of-mass frame is Sigma_{B_s})
        self._body = [self._link[urdf.body_link(s) if (s == 1 or self.model == "per_segment") else urdf.yaw_link(s)]
                      for s in range(1, self.S + 1)]
        self._tibia = {(s, side): self._link[urdf.leg_link(s, side, "tibia")]
                       for s in range(1, self.S + 1) for side in names.LEGS}
        self._foot_offset = {side: urdf.foot_offset(r, side) for side in names.LEGS}
        self._foot_offset_xyz = {side: tuple(float(v) for v in o) for side, o in self._foot_offset.items()}
        self._foot_of = {key: (s - 1, names.LEGS.index(side)) for (s, side), key in self._tibia.items()}
        # what _frames() reads from each multibody: (kind, index, link) with index s-1 or (s-1, col)
        queries: Dict[int, list] = {uid: [] for uid in self.uids}
        for s in range(1, self.S + 1):
            uid, j = self._body[s - 1]
            queries[uid].append(("body", s - 1, j))
            for col, side in enumerate(names.LEGS):
                uid, j = self._tibia[(s, side)]
                queries[uid].append(("foot", (s - 1, col), j))
        self._frame_queries = [(uid, q) for uid, q in queries.items()]
        self._version = 0
        self._frames_cache = None
        self._imu = self._link[urdf.imu_link()]
        self._seg_joints = [[self._joint[n] for n in names.segment_joint_names(s)] for s in range(1, self.S + 1)]
        for s in range(1, self.S + 1):
            for key in [self._body[s - 1]] + [self._tibia[(s, side)] for side in names.LEGS]:
                p.setCollisionFilterGroupMask(key[0], key[1], ROBOT_GROUP, GROUND_GROUP)
            for side in names.LEGS:
                uid, j = self._tibia[(s, side)]
                p.changeDynamics(uid, j, lateralFriction=r.foot_friction, frictionAnchor=1)
                if r.foot_pad_stiffness > 0:
                    p.changeDynamics(uid, j, contactStiffness=r.foot_pad_stiffness,
                                     contactDamping=r.foot_pad_damping)
        for uid in self.uids:
            for j in range(-1, p.getNumJoints(uid)):
                p.changeDynamics(uid, j, jointDamping=0.0)
        self.constraints: List[int] = []
        if self.model == "per_segment":
            for s in range(2, self.S + 1):
                uid, glue = self._link[urdf.glue_link(s)]
                cid = p.createConstraint(uid, glue, self.uids[s - 2], -1, pybullet.JOINT_FIXED, [0.0, 0.0, 0.0],
                                         [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
                p.changeConstraint(cid, maxForce=CONSTRAINT_MAX_FORCE)
                self.constraints.append(cid)
        self._intersegment = {n for s in range(2, self.S + 1) for n in names.intersegment_joint_names(s)}
        self._limits = {}
        for name, (uid, j) in self._joint.items():
            info = p.getJointInfo(uid, j)
            self._limits[name] = (float(info[8]), float(info[9]))
        # joints with a servo, grouped by multibody (for setJointMotorControlArray)
        self._servoed = [n for n in self._joint if not (self.intersegment == "passive" and n in self._intersegment)]
        # passive joints with a spring/damper, grouped by multibody: [(uid, joint indices)]
        groups: Dict[int, list] = {}
        if self.intersegment == "passive" and (self.passive_stiffness or self.passive_damping):
            for n in sorted(self._intersegment):
                uid, j = self._joint[n]
                groups.setdefault(uid, []).append(j)
        self._passive_groups = sorted(groups.items())

    def close(self) -> None:
        """Disconnect the physics server."""
        self._p.disconnect()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- configuration and commands --------------------------------------------------------------------------
    def set_initial_configuration(self, body_poses, joint_positions: Dict[str, float]) -> None:
        """Place the robot at rest: body_poses (S, 4, 4) ^W T_{B_s}, or (positions (S, 3), quaternions (S, 4)) as
        a pose message carries them (then used as given), joint_positions {name: rad} (every joint of the robot;
        intersegment ones must agree with the poses: ^{B_{s-1}}T_{B_s} = forward_to_rear(beta_s, gamma_s) within
        0.1 mm / 1e-4 rad). Servo targets are set to these angles; the tick restarts at 0."""
        p = self._p
        if isinstance(body_poses, tuple):
            pq = [(np.asarray(a, dtype=float), np.asarray(b, dtype=float)) for a, b in zip(*body_poses)]
            poses = np.array([pose_to_matrix(a, b) for a, b in pq]).reshape(-1, 4, 4)
        else:
            poses = np.asarray(body_poses, dtype=float)
            pq = [(T[:3, 3], matrix_to_quat(T[:3, :3])) for T in poses]
        if poses.shape != (self.S, 4, 4):
            raise ValueError(f"body_poses must have shape ({self.S}, 4, 4), got {poses.shape}")
        missing = set(self._joint) - set(joint_positions)
        if missing:
            raise ValueError(f"joint_positions lacks {sorted(missing)[:6]}{' ...' if len(missing) > 6 else ''}")
        for s in range(2, self.S + 1):
            yaw, pitch = names.intersegment_joint_names(s)
            want = poses[s - 2] @ forward_to_rear(self.robot, joint_positions[pitch], joint_positions[yaw])
            err = np.abs(want - poses[s - 1]).max()
            if err > 1e-4:
                raise ValueError(f"body pose of segment {s} disagrees with {pitch}, {yaw} by {err:.2e}")
        if self.model == "per_segment":
            for s in range(1, self.S + 1):
                pos, quat = pq[s - 1]
                p.resetBasePositionAndOrientation(self.uids[s - 1], pos.tolist(), quat.tolist())
                p.resetBaseVelocity(self.uids[s - 1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        else:
            pos, quat = pq[0]
            p.resetBasePositionAndOrientation(self.uids[0], pos.tolist(), quat.tolist())
            p.resetBaseVelocity(self.uids[0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        for name, (uid, j) in self._joint.items():
            p.resetJointState(uid, j, float(joint_positions[name]), 0.0)
        self._targets = {n: float(joint_positions[n]) for n in self._joint}
        self._held = dict(self._targets)
        self.initial_joint_positions = dict(self._targets)
        for name in self._joint:
            self._drive(name)
        self._version += 1
        self._anchors.clear()
        self._spring_forces.clear()
        self._foot_forces = np.zeros((self.S, 2))
        self._force_sum = np.zeros((self.S, 2))
        self._force_steps = 0
        self.tick = 0
        self._imu_velocity = np.zeros(3)
        self._imu_accel = np.array([0.0, 0.0, GRAVITY])

    def _drive(self, name: str) -> None:
        """Motor of joint `name`: POSITION_CONTROL to its target (off for passive intersegment joints)."""
        uid, j = self._joint[name]
        r = self.robot
        kp, kd = servo_gains(r)
        if self.intersegment == "passive" and name in self._intersegment:
            self._p.setJointMotorControl2(uid, j, pybullet.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
            return
        self._p.setJointMotorControl2(uid, j, pybullet.POSITION_CONTROL, targetPosition=self._targets[name],
                                      targetVelocity=0.0, force=r.max_torque, positionGain=kp,
                                      velocityGain=kd, maxVelocity=r.max_velocity)

    def joint_limits(self, name: str) -> Tuple[float, float]:
        """(lower, upper) [rad] of joint `name` (from the URDF)."""
        return self._limits[name]

    def apply_commands(self, targets: Dict[str, float]) -> None:
        """Set servo target positions {joint name: rad}; joints not named keep their target. A target is clipped to
        the joint's limits; a non-finite one is ignored (counted in rejected_commands). Unknown names: KeyError."""
        for name, q in targets.items():
            if name not in self._joint:
                raise KeyError(f"unknown joint {name!r}")
            q = float(q)
            if not np.isfinite(q):
                self.rejected_commands += 1
                continue
            lo, hi = self._limits[name]
            q = min(max(q, lo), hi)
            if q != self._targets[name]:
                self._targets[name] = q
                if not self.command_interpolation:
                    self._drive(name)

    def targets(self) -> Dict[str, float]:
        return dict(self._targets)

    def joint_names(self) -> List[str]:
        return list(self._joint)

    def set_spring_anchor(self, s: int, side: str, point: Optional[Sequence[float]]) -> None:
        """Anchor (3,) world point of the virtual spring of leg (s, side), or None to release it."""
        key = (int(s), side)
        if point is None:
            self._anchors.pop(key, None)
            self._anchor_xyz.pop(key, None)
            self._spring_forces.pop(key, None)
        else:
            self._anchors[key] = np.asarray(point, dtype=float).copy()
            self._anchor_xyz[key] = tuple(float(v) for v in self._anchors[key])

    def spring_anchors(self) -> Dict[Tuple[int, str], np.ndarray]:
        return {k: v.copy() for k, v in self._anchors.items()}

    def spring_count(self) -> int:
        """How many legs' virtual springs are anchored."""
        return len(self._anchors)

    def spring_forces(self) -> Dict[Tuple[int, str], np.ndarray]:
        """The last applied spring force (3,) [N] of each anchored leg."""
        return {k: v.copy() for k, v in self._spring_forces.items()}

    # -- stepping --------------------------------------------------------------------------------------------
    def _apply_springs(self) -> None:
        """spring_force on every anchored foot, in plain floats (every physics step: the hot loop of the bridge)."""
        r = self.robot
        k, d_max, f_max, r_foot = r.spring_stiffness, r.spring_distance, r.spring_max_force, r.leg.foot_radius
        get_state, apply_force = self._p.getLinkState, self._p.applyExternalForce
        fresh = self._frames_cache is not None and self._frames_cache[0] == self._version
        for (s, side), anchor in self._anchor_xyz.items():
            uid, j = self._tibia[(s, side)]
            if fresh:
                foot = self._frames_cache[1]["foot_p"][s - 1, names.LEGS.index(side)].tolist()
            else:
                st = get_state(uid, j, computeForwardKinematics=1)
                foot = point_in_frame(st[4], st[5], self._foot_offset_xyz[side])
            fx, fy = spring_force_xyz(k, d_max, f_max, r_foot, foot, anchor)
            self._spring_forces[(s, side)] = np.array([fx, fy, 0.0])
            if fx or fy:
                apply_force(uid, j, [fx, fy, 0.0], foot, pybullet.WORLD_FRAME)

    def _apply_passive_torques(self) -> None:
        """tau = -k q - c dq/dt on every passive intersegment joint (TORQUE_CONTROL acts for one step)."""
        k, c = self.passive_stiffness, self.passive_damping
        for uid, idx in self._passive_groups:
            st = self._p.getJointStates(uid, idx)
            tau = [-k * q[0] - c * q[1] for q in st]
            self._p.setJointMotorControlArray(uid, idx, pybullet.TORQUE_CONTROL, forces=tau)

    def step_physics(self) -> None:
        """One physics step of physics_dt (virtual springs applied first: pybullet clears external forces); the
        feet's normal forces of the step are added to the tick's sums."""
        if self.virtual_spring and self._anchors:
            self._apply_springs()
        if self._passive_groups:
            self._apply_passive_torques()
        self._p.stepSimulation()
        self._version += 1
        acc = self._force_sum
        for uid in self.uids:
            for c in self._p.getContactPoints(bodyA=uid):
                key = self._foot_of.get((uid, c[3]))
                if key is not None:
                    acc[key] += c[9]
        self._force_steps += 1

    def _interpolated_targets(self):
        """[(uid, joint indices, start targets (m,), end targets (m,))] of the servoed joints whose target changed
        since the last tick."""
        groups: Dict[int, Tuple[list, list, list]] = {}
        for n in self._servoed:
            if self._targets[n] != self._held[n]:
                uid, j = self._joint[n]
                g = groups.setdefault(uid, ([], [], []))
                g[0].append(j)
                g[1].append(self._held[n])
                g[2].append(self._targets[n])
        return [(uid, g[0], np.array(g[1]), np.array(g[2])) for uid, g in sorted(groups.items())]

    def step_control_tick(self) -> None:
        """Advance one control tick: `substeps` physics steps; tick += 1.

        With command_interpolation (default) the servo targets follow a first-order hold of the commands over
        the tick: in physics step i = 1 .. n of the tick, q*_i = q*_{k-1} + (i / n) (q*_k - q*_{k-1}), where
        q*_k is the target commanded for this tick. A zero-order hold (the target jumping once a tick) makes
        the one-step servo (servo_gains) jerk the legs at the tick rate: contact forces then swing between 0 and
        twice the load and planted feet slip (measured at S = 5 under a scripted motion: 4 .. 30 mm with a
        zero-order hold, < 1 mm with the first-order hold)."""
        self._force_sum = np.zeros((self.S, 2))
        self._force_steps = 0
        groups = self._interpolated_targets() if self.command_interpolation else []
        if groups:
            kp, kd = servo_gains(self.robot)
        n = self.substeps
        for i in range(1, n + 1):
            # (setJointMotorControlArray keeps the maxVelocity that _drive set: measured, 1 rad/s cap held)
            for uid, idx, q0, q1 in groups:
                q = q0 + (q1 - q0) * (i / n) if i < n else q1
                m = len(idx)
                self._p.setJointMotorControlArray(uid, idx, pybullet.POSITION_CONTROL, targetPositions=q.tolist(),
                                                  forces=[self.robot.max_torque] * m, positionGains=[kp] * m,
                                                  velocityGains=[kd] * m)
            self.step_physics()
        self._held = dict(self._targets)
        self._foot_forces = self._force_sum / max(1, self._force_steps)
        v = self._imu_link_velocity()
        # proper acceleration of the IMU over the tick: (v_k - v_{k-1}) / dt - g (world)
        self._imu_accel = (v - self._imu_velocity) / self.control_dt + np.array([0.0, 0.0, GRAVITY])
        self._imu_velocity = v
        self.tick += 1

    @property
    def sim_time(self) -> float:
        """Simulation time of the current tick [s] = tick * control_dt."""
        return self.tick * self.control_dt

    # -- sensors ---------------------------------------------------------------------------------------------
    def read_joint_states(self, s: int):
        """Segment s's joints in names.segment_joint_names(s) order: (names, position (n,) [rad], velocity (n,)
        [rad/s], effort (n,) [N m] = the motor torque applied in the last step)."""
        jn = names.segment_joint_names(s)
        pos, vel, eff = np.zeros(len(jn)), np.zeros(len(jn)), np.zeros(len(jn))
        keys = self._seg_joints[s - 1]
        uid = keys[0][0]
        if all(k[0] == uid for k in keys):
            states = self._p.getJointStates(uid, [k[1] for k in keys])
        else:
            states = [self._p.getJointState(*k) for k in keys]
        for i, st in enumerate(states):
            pos[i], vel[i], eff[i] = st[0], st[1], st[3]
        return jn, pos, vel, eff

    def joint_positions(self) -> Dict[str, float]:
        return {n: float(self._p.getJointState(uid, j)[0]) for n, (uid, j) in self._joint.items()}

    def foot_contact_forces(self, s: int) -> Tuple[float, float]:
        """(F_R, F_L) [N]: the normal contact force on the right and left foot spheres of segment s, averaged
        over the physics steps of the last control tick (the impulse over the tick / control_dt: a force sensor
        sampled at the tick; single steps swing between 0 and twice the load as the stiff servos correct).
        Zero before the first tick."""
        f = self._foot_forces[s - 1]
        return float(f[0]), float(f[1])

    def foot_contact_forces_now(self, s: int) -> Tuple[float, float]:
        """(F_R, F_L) [N]: the normal contact forces of the last physics step only."""
        out = {side: 0.0 for side in names.LEGS}
        for side in names.LEGS:
            uid, j = self._tibia[(s, side)]
            for c in self._p.getContactPoints(bodyA=uid, linkIndexA=j):
                out[side] += c[9]
        return out["R"], out["L"]

    def _imu_link_velocity(self) -> np.ndarray:
        uid, j = self._imu
        return np.array(self._p.getLinkState(uid, j, computeLinkVelocity=1)[6])

    def imu(self):
        """Head gyro: (orientation quaternion (x, y, z, w) of Sigma_{B_1} in world, angular velocity (3,) [rad/s]
        in Sigma_{B_1})."""
        uid, j = self._imu
        st = self._p.getLinkState(uid, j, computeLinkVelocity=1, computeForwardKinematics=1)
        q = np.array(st[5])
        w_world = np.array(st[7])
        return q, quat_to_matrix(q).T @ w_world

    def imu_linear_acceleration(self) -> np.ndarray:
        """(3,) proper acceleration [m/s^2] of the IMU in Sigma_{B_1}, averaged over the last tick (+g at rest)."""
        q, _ = self.imu()
        return quat_to_matrix(q).T @ self._imu_accel

    def _link_frame(self, key, com: bool = False) -> np.ndarray:
        """(4, 4) world pose of a link's URDF frame, or (com=True) of its centre-of-mass frame."""
        uid, j = key
        if j == -1:
            pos, q = self._p.getBasePositionAndOrientation(uid)     # the base's COM frame (bodies: origin 0)
        else:
            st = self._p.getLinkState(uid, j, computeForwardKinematics=1)
            pos, q = (st[0], st[1]) if com else (st[4], st[5])
        return pose_to_matrix(pos, q)

    def _frames(self):
        """Cached for the current physics state: body positions (S, 3) and quaternions (S, 4) (x, y, z, w), foot
        points (S, 2, 3) and tibia quaternions (S, 2, 4), read with one getLinkStates call per multibody."""
        if self._frames_cache is not None and self._frames_cache[0] == self._version:
            return self._frames_cache[1]
        S = self.S
        bp, bq = np.zeros((S, 3)), np.zeros((S, 4))
        tp, tq = np.zeros((S, 2, 3)), np.zeros((S, 2, 4))
        for uid, items in self._frame_queries:
            links = [j for _, _, j in items if j >= 0]
            states = iter(self._p.getLinkStates(uid, links, computeForwardKinematics=1) if links else [])
            for kind, idx, j in items:
                if j == -1:
                    pos, q = self._p.getBasePositionAndOrientation(uid)
                else:
                    st = next(states)
                    pos, q = (st[0], st[1]) if kind == "body" else (st[4], st[5])
                if kind == "body":
                    bp[idx], bq[idx] = pos, q
                else:
                    tp[idx], tq[idx] = pos, q
        R = quats_to_matrices(tq.reshape(-1, 4)).reshape(S, 2, 3, 3)
        offsets = np.stack([self._foot_offset[side] for side in names.LEGS])        # (2, 3)
        fp = tp + np.einsum("sjab,jb->sja", R, offsets)
        out = {"body_p": bp, "body_q": bq, "foot_p": fp, "foot_q": tq, "foot_R": R}
        self._frames_cache = (self._version, out)
        return out

    # -- ground truth (metrics and viewers only; never for a controller) ---------------------------------------
    def body_pose(self, s: int) -> np.ndarray:
        """(4, 4) ^W T_{B_s}: the centre-of-mass frame of body s's link (the body centre, body axes)."""
        f = self._frames()
        return pose_to_matrix(f["body_p"][s - 1], f["body_q"][s - 1])

    def body_poses(self) -> np.ndarray:
        """(S, 4, 4) ^W T_{B_s} for s = 1 .. S."""
        f = self._frames()
        T = np.tile(np.eye(4), (self.S, 1, 1))
        T[:, :3, :3] = quats_to_matrices(f["body_q"])
        T[:, :3, 3] = f["body_p"]
        return T

    def body_positions_quaternions(self):
        """(positions (S, 3), quaternions (S, 4) x, y, z, w) of the bodies in world."""
        f = self._frames()
        return f["body_p"].copy(), f["body_q"].copy()

    def foot_positions_quaternions(self):
        """(foot points (S, 2, 3), tibia quaternions (S, 2, 4)) in world; [:, 0] right, [:, 1] left."""
        f = self._frames()
        return f["foot_p"].copy(), f["foot_q"].copy()

    def foot_pose(self, s: int, side: str) -> np.ndarray:
        """(4, 4) world pose of the foot point of leg (s, side), axes of its tibia link."""
        f = self._frames()
        col = names.LEGS.index(side)
        T = np.eye(4)
        T[:3, :3] = f["foot_R"][s - 1, col]
        T[:3, 3] = f["foot_p"][s - 1, col]
        return T

    def foot_position(self, s: int, side: str) -> np.ndarray:
        """(3,) world position of the foot point (sphere centre) of leg (s, side)."""
        if self._frames_cache is not None and self._frames_cache[0] == self._version:
            return self._frames_cache[1]["foot_p"][s - 1, names.LEGS.index(side)].copy()
        uid, j = self._tibia[(s, side)]                       # one leg only
        st = self._p.getLinkState(uid, j, computeForwardKinematics=1)
        return np.array(point_in_frame(st[4], st[5], self._foot_offset_xyz[side]))

    def foot_poses(self) -> np.ndarray:
        """(S, 2, 4, 4) world poses of the feet, [s-1, 0] = right, [s-1, 1] = left."""
        f = self._frames()
        T = np.tile(np.eye(4), (self.S, 2, 1, 1))
        T[..., :3, :3] = f["foot_R"]
        T[..., :3, 3] = f["foot_p"]
        return T

    def body_ground_contacts(self) -> List[int]:
        """Segments whose body box touches the ground now (a fall, in the metrics)."""
        out = []
        for s in range(1, self.S + 1):
            uid, j = self._body[s - 1]
            if self._p.getContactPoints(bodyA=uid, linkIndexA=j):
                out.append(s)
        return out

    def constraint_errors(self) -> Tuple[np.ndarray, np.ndarray]:
        """per_segment: for s = 2 .. S, the glue weld's error between seg s's glue link and body s-1: position [m]
        (S-1,) and angle [rad] (S-1,). Zeros for the single model (no constraints)."""
        if self.model != "per_segment":
            return np.zeros(self.S - 1), np.zeros(self.S - 1)
        pe, ae = np.zeros(self.S - 1), np.zeros(self.S - 1)
        for s in range(2, self.S + 1):
            uid, j = self._link[urdf.glue_link(s)]
            st = self._p.getLinkState(uid, j, computeForwardKinematics=1)
            Tg = pose_to_matrix(st[0], st[1])          # COM frame = where body s-1's centre should be
            Tb = self.body_pose(s - 1)
            pe[s - 2] = np.linalg.norm(Tg[:3, 3] - Tb[:3, 3])
            Rrel = Tg[:3, :3].T @ Tb[:3, :3]
            ae[s - 2] = np.arccos(np.clip((np.trace(Rrel) - 1.0) / 2.0, -1.0, 1.0))
        return pe, ae

    def ray_test(self, starts, ends):
        """Terrain probe for tests: [(hit fraction, hit point (3,), hit normal (3,))] of rays starts -> ends."""
        out = []
        for r in self._p.rayTestBatch([list(a) for a in starts], [list(b) for b in ends]):
            out.append((r[2], np.array(r[3]), np.array(r[4])))
        return out

"""Leg and intersegment kinematics of one segment (pure numpy).

Leg (side sigma = +1 left, -1 right), joints q = (q1 coxa yaw, q2 femur pitch, q3 tibia pitch), in Sigma_{B_s}:
    hip   h = (0, sigma * hip_y, 0)                 q1 about the body z axis
    d     = R_z(q1) (0, sigma, 0)                   outward direction of the leg plane
    knee  = h + coxa d + femur (cos q2 d + sin q2 z)          q2 > 0 lifts the femur
    foot  = knee + tibia (cos(q2+q3) d + sin(q2+q3) z)          q3 < 0: knee above the hip-foot line ("up")
In URDF terms: coxa axis (0,0,1) at h; femur axis (sigma,0,0) at (0, sigma*coxa, 0) of the coxa link; tibia axis
(sigma,0,0) at (0, sigma*femur, 0) of the femur link; the foot (sphere centre) at (0, sigma*tibia, 0) of the tibia.

Intersegment joint of segment s >= 2 (pitch beta_s, yaw gamma_s), half-way between the bodies:
    ^{B_{s-1}}T_{B_s} = Trans(-L/2, 0, 0) R_y(beta_s) R_z(gamma_s) Trans(-L/2, 0, 0)
so that ^{B_s}_{B_{s-1}}R = (R_y(beta) R_z(gamma))^T, which is eq. 26 as printed. Seen from the rear body, the
chain is yaw (axis -z) then pitch (axis -y), both at (L/2, 0, 0) of Sigma_{B_s}.
"""
from dataclasses import dataclass

import numpy as np

from .robot import Robot, side_sign
from .transforms import homogeneous, invert, rot_y, rot_z, translation


@dataclass
class IKResult:
    """Inverse kinematics answer: joint angles (3,), whether the target was reachable, and the foot (3,) that
    the returned angles reach (the target itself when reachable, else the nearest point found)."""
    q: np.ndarray
    reachable: bool
    foot: np.ndarray


def leg_fk(robot: Robot, side: str, q) -> np.ndarray:
    """Forward kinematics: foot centre (3,) in Sigma_{B_s} from the leg's joint angles q (3,)."""
    g = robot.leg
    sg = side_sign(side)
    q1, q2, q3 = q
    d = np.array([-sg * np.sin(q1), sg * np.cos(q1), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    knee = robot.hip(side) + g.coxa * d + g.femur * (np.cos(q2) * d + np.sin(q2) * z)
    return knee + g.tibia * (np.cos(q2 + q3) * d + np.sin(q2 + q3) * z)


def leg_ik(robot: Robot, side: str, foot, margin: float = 0.0) -> IKResult:
    """eq. 3: theta^{d*} = K^{-1}(x*). Analytic IK for a foot target (3,) in Sigma_{B_s}, knee-up branch.

    Never returns NaN: an out-of-workspace target (|cos q3| > 1 - margin) or one beyond a joint limit gives the
    clamped solution with reachable = False and `foot` = where those angles put the foot.
    """
    g = robot.leg
    sg = side_sign(side)
    v = np.asarray(foot, dtype=float) - robot.hip(side)
    ok = True
    q1 = np.arctan2(-sg * v[0], sg * v[1])
    r = np.hypot(v[0], v[1]) - g.coxa
    zz = v[2]
    c3 = (r * r + zz * zz - g.femur ** 2 - g.tibia ** 2) / (2.0 * g.femur * g.tibia)
    lim = 1.0 - margin
    if c3 > lim or c3 < -lim:
        ok = False
        c3 = float(np.clip(c3, -lim, lim))
    q3 = -np.arccos(c3) if g.knee_up else np.arccos(c3)
    q2 = np.arctan2(zz, r) - np.arctan2(g.tibia * np.sin(q3), g.femur + g.tibia * np.cos(q3))
    q = np.array([q1, q2, q3])
    lo = np.array([a for a, _ in g.limits])
    hi = np.array([b for _, b in g.limits])
    clamped = np.clip(q, lo, hi)
    if np.any(np.abs(clamped - q) > 1e-12):
        ok = False
        q = clamped
    fk = leg_fk(robot, side, q)
    if ok and np.linalg.norm(fk - np.asarray(foot, dtype=float)) > 1e-6:
        ok = False
    return IKResult(q=q, reachable=ok, foot=fk)


def in_reachable_area(robot: Robot, side: str, p) -> bool:
    """The reachable area of the foot of leg `side` (mode 2 -> 3 test of the FCP automaton): a box around the
    hip in Sigma_{B_s} (config reach.*) intersected with the leg's workspace (knee margin)."""
    rc = robot.reach
    sg = side_sign(side)
    v = np.asarray(p, dtype=float) - robot.hip(side)
    if abs(v[0]) > rc.reach_x:
        return False
    lateral = sg * v[1]
    if not (rc.lateral_min <= lateral <= rc.lateral_max):
        return False
    if not (rc.z_min <= v[2] <= rc.z_max):
        return False
    return leg_ik(robot, side, p, margin=rc.knee_margin).reachable


def intersegment_rotation(beta: float, gamma: float) -> np.ndarray:
    """eq. 26 (and 30) exactly as printed: ^{B_s*}_{B_{s-1}}R for pitch beta and yaw gamma, (3, 3)."""
    cb, sb, cg, sg = np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    return np.array([
        [cb * cg, sg, -sb * cg],
        [-cb * sg, cg, sb * sg],
        [sb, 0.0, cb],
    ])


def forward_to_rear(robot: Robot, beta: float, gamma: float) -> np.ndarray:
    """(4, 4) ^{B_{s-1}}T_{B_s}: the rear body s in the forward body's frame, from the joint angles of s."""
    h = robot.segment_pitch / 2.0
    T = translation(-h) @ homogeneous(rot_y(beta) @ rot_z(gamma), np.zeros(3)) @ translation(-h)
    return T


def rear_to_forward(robot: Robot, beta: float, gamma: float) -> np.ndarray:
    """(4, 4) ^{B_s}T_{B_{s-1}}: the forward body s-1 in Sigma_{B_s}, from segment s's joint angles."""
    return invert(forward_to_rear(robot, beta, gamma))

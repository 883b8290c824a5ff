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
import math
from dataclasses import dataclass

import numpy as np

from .robot import Robot, side_sign


@dataclass
class IKResult:
    """Inverse kinematics answer: joint angles (3,), whether the target was reachable, and the foot (3,) that
    the returned angles reach (the target itself when reachable, else the nearest point found)."""
    q: np.ndarray
    reachable: bool
    foot: np.ndarray


def leg_fk(robot: Robot, side: str, q) -> np.ndarray:
    """Forward kinematics: foot centre (3,) in Sigma_{B_s} from the leg's joint angles q (3,)."""
    return np.array(_leg_fk(robot, side, *(float(v) for v in q)))


def _leg_fk(robot: Robot, side: str, q1: float, q2: float, q3: float) -> list:
    """leg_fk in plain floats, component by component the operations of the vector formula (hip + coxa d +
    femur (cos q2 d + sin q2 z) + tibia (cos(q2 + q3) d + sin(q2 + q3) z)), so the same bits."""
    g = robot.leg
    sg = side_sign(side)
    d = (-sg * math.sin(q1), sg * math.cos(q1), 0.0)
    z = (0.0, 0.0, 1.0)
    c2, s2, c23, s23 = math.cos(q2), math.sin(q2), math.cos(q2 + q3), math.sin(q2 + q3)
    h = _hip(robot, side)
    return [h[i] + g.coxa * d[i] + g.femur * (c2 * d[i] + s2 * z[i]) + g.tibia * (c23 * d[i] + s23 * z[i])
            for i in range(3)]


def _hip(robot: Robot, side: str) -> tuple:
    """robot.hip(side) as plain floats."""
    return (0.0, robot.leg.hip_y * side_sign(side), 0.0)


def leg_ik(robot: Robot, side: str, foot, margin: float = 0.0) -> IKResult:
    """eq. 3: theta^{d*} = K^{-1}(x*). Analytic IK for a foot target (3,) in Sigma_{B_s}, knee-up branch.

    Never returns NaN: an out-of-workspace target (|cos q3| > 1 - margin) or one beyond a joint limit gives the
    clamped solution with reachable = False and `foot` = where those angles put the foot.
    (Plain floats around numpy's arctan2, hypot and arccos, whose scalar results the tests pin.)
    """
    g = robot.leg
    sg = side_sign(side)
    fx, fy, fz = (float(t) for t in foot)
    h = _hip(robot, side)
    v = (fx - h[0], fy - h[1], fz - h[2])
    ok = True
    q1 = float(np.arctan2(-sg * v[0], sg * v[1]))
    r = float(np.hypot(v[0], v[1])) - g.coxa
    zz = v[2]
    c3 = (r * r + zz * zz - g.femur ** 2 - g.tibia ** 2) / (2.0 * g.femur * g.tibia)
    lim = 1.0 - margin
    if c3 > lim or c3 < -lim:
        ok = False
        c3 = min(max(c3, -lim), lim)
    q3 = -float(np.arccos(c3)) if g.knee_up else float(np.arccos(c3))
    q2 = float(np.arctan2(zz, r)) - float(np.arctan2(g.tibia * math.sin(q3), g.femur + g.tibia * math.cos(q3)))
    q = [q1, q2, q3]
    clamped = [min(max(a, lo), hi) for a, (lo, hi) in zip(q, g.limits)]
    if any(abs(c - a) > 1e-12 for c, a in zip(clamped, q)):
        ok = False
        q = clamped
    fk = _leg_fk(robot, side, *q)
    if ok:
        ex, ey, ez = fk[0] - fx, fk[1] - fy, fk[2] - fz
        if math.sqrt(ex * ex + ey * ey + ez * ez) > 1e-6:
            ok = False
    return IKResult(q=np.array(q), reachable=ok, foot=np.array(fk))


def in_reachable_area(robot: Robot, side: str, p) -> bool:
    """The reachable area of the foot of leg `side` (mode 2 -> 3 test of the FCP automaton): a box around the
    hip in Sigma_{B_s} (config reach.*) intersected with the leg's workspace (knee margin)."""
    rc = robot.reach
    sg = side_sign(side)
    h = _hip(robot, side)
    v = [float(p[0]) - h[0], float(p[1]) - h[1], float(p[2]) - h[2]]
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
    """(4, 4) ^{B_{s-1}}T_{B_s}: the rear body s in the forward body's frame, from the joint angles of s:
    Trans(-L/2) R_y(beta) R_z(gamma) Trans(-L/2) (plain floats: R = R_y R_z, p = -L/2 (e_x + R e_x))."""
    h = robot.segment_pitch / 2.0
    R = _ry_rz(beta, gamma)
    return np.array([[R[0][0], R[0][1], R[0][2], -h - h * R[0][0]], [R[1][0], R[1][1], R[1][2], -h * R[1][0]],
                     [R[2][0], R[2][1], R[2][2], -h * R[2][0]], [0.0, 0.0, 0.0, 1.0]])


def rear_to_forward(robot: Robot, beta: float, gamma: float) -> np.ndarray:
    """(4, 4) ^{B_s}T_{B_{s-1}}: the forward body s-1 in Sigma_{B_s}, from segment s's joint angles (the inverse
    of forward_to_rear: [[R^T, -R^T p]], with R^T p = -L/2 (R^T e_x + e_x))."""
    h = robot.segment_pitch / 2.0
    R = _ry_rz(beta, gamma)
    return np.array([[R[0][0], R[1][0], R[2][0], h * R[0][0] + h], [R[0][1], R[1][1], R[2][1], h * R[0][1]],
                     [R[0][2], R[1][2], R[2][2], h * R[0][2]], [0.0, 0.0, 0.0, 1.0]])


def _ry_rz(beta: float, gamma: float):
    """Rows of R_y(beta) R_z(gamma), plain floats."""
    cb, sb, cg, sg = math.cos(beta), math.sin(beta), math.cos(gamma), math.sin(gamma)
    return ((cb * cg, -cb * sg, sb), (sg, cg, 0.0), (-sb * cg, sb * sg, cb))

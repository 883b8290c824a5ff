"""The robot's link frames for viewers (pure numpy): what /tf and /tf_static of a recording carry and what the
live view poses its primitives with.

Frames are the link names of /robot_description (fcp_sim_bridge.urdf.description_urdf), REP-103, quaternions
(x, y, z, w):

- world -> segN_body: the body's ground-truth pose (/ground_truth/bodies), unchanged;
- segN_body -> segN_{R|L}_coxa_link: Trans(hip) R_z(q1); coxa_link -> femur_link: Trans(0, sigma coxa, 0)
  R_x(sigma q2); femur_link -> tibia_link: Trans(0, sigma femur, 0) R_x(sigma q3) (the URDF joints, with the
  angles of /segN/joint_states; fcp_common.kinematics.leg_fk is the same chain, which the tests check);
- seg{s-1}_body -> seg{s}_link (s >= 2): Trans(-L/2, 0, 0) R_y(beta_s), the intersegment link cube (its
  parent in the URDF; the yaw link and the URDF's fixed joint to body s are not published: body s has the
  ground truth as its parent, a tf tree has one parent per frame);
- static (/tf_static): tibia_link -> segN_{R|L}_foot at (0, sigma tibia, 0), seg1_body -> seg1_imu.
"""
from typing import Dict, List, Sequence, Tuple

import numpy as np

from fcp_common import names
from fcp_common.kinematics import leg_fk
from fcp_common.robot import Robot, side_sign
from fcp_common.transforms import matrix_to_quat, rot_x, rot_y, rot_z

Transform = Tuple[str, str, np.ndarray, np.ndarray]     # parent, child, translation (3,), quaternion (4,)

_IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0])


def leg_link(s: int, side: str, joint: str) -> str:
    """The URDF link of a leg joint (the same name as fcp_sim_bridge.urdf.leg_link)."""
    return f"seg{s}_{side}_{joint}_link"


def intersegment_link(s: int) -> str:
    return f"seg{s}_link"


def leg_transforms(robot: Robot, s: int, side: str, q: Sequence[float]) -> List[Transform]:
    """The three joint transforms of one leg (coxa, femur, tibia) for its angles q (3,)."""
    g = robot.leg
    sg = side_sign(side)
    links = [leg_link(s, side, j) for j in names.LEG_JOINTS]
    parents = [names.body_frame(s), links[0], links[1]]
    origins = [np.asarray(robot.hip(side), float), np.array([0.0, sg * g.coxa, 0.0]),
               np.array([0.0, sg * g.femur, 0.0])]
    rots = [rot_z(q[0]), rot_x(sg * q[1]), rot_x(sg * q[2])]
    return [(parents[k], links[k], origins[k], matrix_to_quat(rots[k])) for k in range(3)]


def body_transforms(body_pos, body_quat) -> List[Transform]:
    """world -> segN_body for every body (positions (S, 3), quaternions (S, 4))."""
    return [(names.WORLD_FRAME, names.body_frame(s), np.asarray(body_pos[s - 1], float),
             np.asarray(body_quat[s - 1], float)) for s in range(1, len(body_pos) + 1)]


def joint_transforms(robot: Robot, S: int, joints: Dict[str, float]) -> List[Transform]:
    """Every leg's and intersegment link's transform from the joint angles {joint name: rad} (joints missing
    from `joints` leave their links out)."""
    out: List[Transform] = []
    h = robot.segment_pitch / 2.0
    for s in range(1, S + 1):
        for side in names.LEGS:
            jn = names.leg_joint_names(s, side)
            if all(j in joints for j in jn):
                out += leg_transforms(robot, s, side, [joints[j] for j in jn])
        if s >= 2:
            _, pitch = names.intersegment_joint_names(s)
            if pitch in joints:
                out.append((names.body_frame(s - 1), intersegment_link(s), np.array([-h, 0.0, 0.0]),
                            matrix_to_quat(rot_y(joints[pitch]))))
    return out


def static_transforms(robot: Robot, S: int) -> List[Transform]:
    """The fixed links: each foot at the end of its tibia, the head's IMU."""
    out: List[Transform] = []
    for s in range(1, S + 1):
        for side in names.LEGS:
            out.append((leg_link(s, side, "tibia"), names.foot_names(s)[names.LEGS.index(side)],
                        np.array([0.0, side_sign(side) * robot.leg.tibia, 0.0]), _IDENTITY_Q.copy()))
    out.append((names.body_frame(1), names.IMU_FRAME, np.asarray(robot.imu_position, float), _IDENTITY_Q.copy()))
    return out


def compose(transforms: Sequence[Transform], frame: str) -> np.ndarray:
    """(4, 4) ^world T_frame by chaining the transforms (a viewer's lookup; for tests and the live view)."""
    from fcp_common.transforms import pose_to_matrix
    by_child = {c: (p, t, q) for p, c, t, q in transforms}
    T = np.eye(4)
    f = frame
    for _ in range(64):
        if f == names.WORLD_FRAME:
            return T
        if f not in by_child:
            raise KeyError(f"frame {frame!r}: no transform to {f!r}'s parent")
        p, t, q = by_child[f]
        T = pose_to_matrix(t, q) @ T
        f = p
    raise KeyError(f"frame {frame!r}: chain longer than 64 (a cycle?)")


def leg_points(robot, side: str, q) -> np.ndarray:
    """(4, 3) hip, end of the coxa, knee and foot of a leg in its body's frame (the kinematics docstring)."""
    g = robot.leg
    sg = side_sign(side)
    q1, q2, _ = q
    d = np.array([-sg * np.sin(q1), sg * np.cos(q1), 0.0])
    hip = np.asarray(robot.hip(side), float)
    coxa = hip + g.coxa * d
    knee = coxa + g.femur * (np.cos(q2) * d + np.sin(q2) * np.array([0.0, 0.0, 1.0]))
    return np.array([hip, coxa, knee, leg_fk(robot, side, q)])

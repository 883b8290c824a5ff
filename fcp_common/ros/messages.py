"""Message <-> data conversions shared by every node: stamps and poses (pure functions, tested)."""
import numpy as np
from geometry_msgs.msg import Pose

from ..transforms import matrix_to_quat_xyzw, quat_rows


def stamp(t_ns: int):
    """(sec, nanosec) of a sim time in integer nanoseconds."""
    return divmod(int(t_ns), 10 ** 9)


def stamp_ns(header) -> int:
    return header.stamp.sec * 10 ** 9 + header.stamp.nanosec


def pose_values(T: np.ndarray) -> list:
    """[x, y, z, qx, qy, qz, qw] of a (4, 4) transform: the floats a geometry_msgs/Pose of it carries."""
    return [float(v) for v in T[:3, 3]] + [float(v) for v in matrix_to_quat_xyzw(T)]


def pose_msg(T: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a (4, 4) transform."""
    v = pose_values(T)
    return pq_msg(v[:3], v[3:])


def pq_msg(pos, quat) -> Pose:
    """geometry_msgs/Pose of a position (3,) and quaternion (x, y, z, w)."""
    p = Pose()
    p.position.x, p.position.y, p.position.z = float(pos[0]), float(pos[1]), float(pos[2])
    p.orientation.x, p.orientation.y = float(quat[0]), float(quat[1])
    p.orientation.z, p.orientation.w = float(quat[2]), float(quat[3])
    return p


def pose_msg_to_matrix(p: Pose) -> np.ndarray:
    """(4, 4) transform of a geometry_msgs/Pose."""
    return pq_to_matrix((p.position.x, p.position.y, p.position.z),
                        (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))


def _pq_rows(p, q) -> list:
    """The (4, 4) rows of a position p (3 floats) and quaternion q (x, y, z, w floats); the all-zero quaternion of a
    default-constructed Pose is the identity."""
    r = quat_rows(q if any(q) else (0.0, 0.0, 0.0, 1.0))
    return [[r[0][0], r[0][1], r[0][2], p[0]], [r[1][0], r[1][1], r[1][2], p[1]],
            [r[2][0], r[2][1], r[2][2], p[2]], [0.0, 0.0, 0.0, 1.0]]


def pq_to_matrix(pos, quat) -> np.ndarray:
    """(4, 4) transform of a position (3,) and quaternion (x, y, z, w) as a Pose carries them (floats); the all-zero
    quaternion of a default-constructed Pose is the identity."""
    return np.array(_pq_rows([float(v) for v in pos], [float(v) for v in quat]))


def pqs_to_matrices(positions, quats) -> np.ndarray:
    """(n, 4, 4): pq_to_matrix of each row of positions (n, 3) and quats (n, 4), the same floats, built in one array
    (a neighbour's frames: three a message, thirty messages a tick at S = 10)."""
    ps = np.asarray(positions, dtype=float).reshape(-1, 3).tolist()
    qs = np.asarray(quats, dtype=float).reshape(-1, 4).tolist()
    return np.array([_pq_rows(p, q) for p, q in zip(ps, qs)])

"""Rotations and homogeneous transforms (eq. 6-7) and quaternion helpers.

Notation of the paper: ^A_B R is the rotation from Sigma_B to Sigma_A (its columns are the unit vectors of
Sigma_B in Sigma_A, eq. 6), so that ^A v = ^A_B R ^B v; ^A T_B = [[^A_B R, ^A P_B], [0 0 0 1]] (eq. 7).
Quaternions are (x, y, z, w), as in geometry_msgs and pybullet.

The helpers the controller and the bridge call every tick compute in plain Python floats (numpy only at the
interfaces): numpy's per-call overhead on 3- and 4-vectors is larger than the arithmetic. They equal the numpy
formulas within rounding (test/test_fast_math.py compares them with the numpy versions at random inputs).
"""
import math

import numpy as np


def rot_x(a: float) -> np.ndarray:
    """(3, 3) rotation about x by a [rad] (active, right-handed)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """(3, 3) rotation about y by a [rad]."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """(3, 3) rotation about z by a [rad]."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_from_axes(ex, ey, ez) -> np.ndarray:
    """eq. 6: ^A_B R = [^A e_Bx  ^A e_By  ^A e_Bz], (3, 3) from three (3,) unit vectors."""
    return np.column_stack([ex, ey, ez])


def homogeneous(R: np.ndarray, p) -> np.ndarray:
    """eq. 7: (4, 4) ^A T_B from ^A_B R (3, 3) and ^A P_B (3,)."""
    T = np.zeros((4, 4))
    T[:3, :3] = R
    T[:3, 3] = p
    T[3, 3] = 1.0
    return T


def _homogeneous_rows(r, p) -> np.ndarray:
    """(4, 4) from the rows r (3 sequences of 3 floats) of R and p (3 floats)."""
    return np.array([[r[0][0], r[0][1], r[0][2], p[0]], [r[1][0], r[1][1], r[1][2], p[1]],
                     [r[2][0], r[2][1], r[2][2], p[2]], [0.0, 0.0, 0.0, 1.0]])


def translation(x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    return homogeneous(np.eye(3), [x, y, z])


def invert(T: np.ndarray) -> np.ndarray:
    """(4, 4) inverse of a homogeneous transform: ^B T_A from ^A T_B (= [[R^T, -R^T p], [0, 1]])."""
    (a, b, c, x), (d, e, f, y), (g, h, i, z) = T[:3].tolist()
    return np.array([[a, d, g, -(a * x + d * y + g * z)], [b, e, h, -(b * x + e * y + h * z)],
                     [c, f, i, -(c * x + f * y + i * z)], [0.0, 0.0, 0.0, 1.0]])


def apply(T: np.ndarray, p) -> np.ndarray:
    """(3,) point p (3,) of Sigma_B expressed in Sigma_A through ^A T_B."""
    (a, b, c, x), (d, e, f, y), (g, h, i, z) = T[:3].tolist()
    u, v, w = (float(t) for t in p)
    return np.array([a * u + b * v + c * w + x, d * u + e * v + f * w + y, g * u + h * v + i * w + z])


def quat_rows(q):
    """The rotation of a quaternion (x, y, z, w) as three row tuples of plain floats (normalised first)."""
    x, y, z, w = (float(t) for t in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


def quat_to_matrix(q) -> np.ndarray:
    """(3, 3) rotation from a quaternion (x, y, z, w)."""
    return np.array(quat_rows(q))


def point_in_frame(position, quat, offset) -> list:
    """[x, y, z] (plain floats) of the point `offset` of a frame at `position` with orientation `quat`
    (x, y, z, w): R(quat) offset + position."""
    r = quat_rows(quat)
    u, v, w = offset
    return [r[0][0] * u + r[0][1] * v + r[0][2] * w + position[0],
            r[1][0] * u + r[1][1] * v + r[1][2] * w + position[1],
            r[2][0] * u + r[2][1] * v + r[2][2] * w + position[2]]


def quats_to_matrices(q) -> np.ndarray:
    """(N, 3, 3) rotations from (N, 4) quaternions (x, y, z, w): quat_to_matrix, vectorised."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(4,) quaternion (x, y, z, w), w >= 0, from a (3, 3) rotation (Shepperd's method)."""
    return np.array(matrix_to_quat_xyzw(R))


def matrix_to_quat_xyzw(R) -> tuple:
    """matrix_to_quat as a tuple of plain floats; R: (3, 3) or (4, 4) (its rotation block)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = (row[:3] for row in np.asarray(R, dtype=float)[:3].tolist())
    tr = r00 + r11 + r22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s)
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = (0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s)
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = ((r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = ((r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s)
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return (x, y, z, w) if w >= 0 else (-x, -y, -z, -w)


def pose_to_matrix(position, quat) -> np.ndarray:
    """(4, 4) from a position (3,) and quaternion (x, y, z, w)."""
    return _homogeneous_rows(quat_rows(quat), [float(v) for v in position])


def matrix_to_pose(T: np.ndarray):
    """(position (3,), quaternion (4,)) from a (4, 4) transform."""
    return T[:3, 3].copy(), matrix_to_quat(T[:3, :3])


def angle_between(a, b) -> float:
    """Angle [rad] between two (3,) vectors."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))

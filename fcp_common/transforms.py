"""Rotations and homogeneous transforms (eq. 6-7) and quaternion helpers.

Notation of the paper: ^A_B R is the rotation from Sigma_B to Sigma_A (its columns are the unit vectors of
Sigma_B in Sigma_A, eq. 6), so that ^A v = ^A_B R ^B v; ^A T_B = [[^A_B R, ^A P_B], [0 0 0 1]] (eq. 7).
Quaternions are (x, y, z, w), as in geometry_msgs and pybullet.
"""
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
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def translation(x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    return homogeneous(np.eye(3), [x, y, z])


def invert(T: np.ndarray) -> np.ndarray:
    """(4, 4) inverse of a homogeneous transform: ^B T_A from ^A T_B."""
    R = T[:3, :3]
    return homogeneous(R.T, -R.T @ T[:3, 3])


def apply(T: np.ndarray, p) -> np.ndarray:
    """(3,) point p (3,) of Sigma_B expressed in Sigma_A through ^A T_B."""
    return T[:3, :3] @ np.asarray(p, dtype=float) + T[:3, 3]


def quat_to_matrix(q) -> np.ndarray:
    """(3, 3) rotation from a quaternion (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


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
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def pose_to_matrix(position, quat) -> np.ndarray:
    """(4, 4) from a position (3,) and quaternion (x, y, z, w)."""
    return homogeneous(quat_to_matrix(quat), position)


def matrix_to_pose(T: np.ndarray):
    """(position (3,), quaternion (4,)) from a (4, 4) transform."""
    return T[:3, 3].copy(), matrix_to_quat(T[:3, :3])


def angle_between(a, b) -> float:
    """Angle [rad] between two (3,) vectors."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.arccos(np.clip(c, -1.0, 1.0)))

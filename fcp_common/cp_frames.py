"""Contact-point coordinate systems Sigma_{C_i} (eq. 8-13) and the chain of transforms of Sec. 3.1.

cp_axes computes in plain floats (numpy at the interfaces; the controller builds several frames a tick): equal to
the numpy formulas within rounding (test/test_fast_math.py)."""
import math

import numpy as np

from .transforms import invert


class CollinearCPError(ValueError):
    """Assumption 4 is violated: three consecutive CPs lie on a line."""


# Below this |e_y| (before normalisation, eq. 9) the three CPs are taken as collinear.
MIN_EY_NORM = 1e-3


def cp_axes(p_i, p_i1, p_i2, index: int = None):
    """eq. 8-10: the unit vectors (e_x, e_y, e_z), each (3,), of Sigma_{C_i} from the positions of C_i,
    C_{i+1}, C_{i+2} (each (3,), any common frame, e.g. Sigma_{B_s} or the world).

    Raises CollinearCPError naming C_i, C_{i+1}, C_{i+2} when e_y vanishes (assumption 4).
    """
    ex, ey, ez = _axes(p_i, p_i1, p_i2, index)
    return np.array(ex), np.array(ey), np.array(ez)


def _floats(p):
    return p.tolist() if isinstance(p, np.ndarray) else [float(v) for v in p]


def _axes(p_i, p_i1, p_i2, index):
    """cp_axes in plain floats: three (x, y, z) tuples."""
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = _floats(p_i), _floats(p_i1), _floats(p_i2)
    ax, ay, az = x2 - x0, y2 - y0, z2 - z0
    bx, by, bz = x1 - x0, y1 - y0, z1 - z0
    na = math.sqrt(ax * ax + ay * ay + az * az)
    nb = math.sqrt(bx * bx + by * by + bz * bz)
    if na < 1e-9 or nb < 1e-9:
        raise CollinearCPError(_name(index, "coincident CPs"))
    ax, ay, az = ax / na, ay / na, az / na
    bx, by, bz = bx / nb, by / nb, bz / nb
    ex = (ax + bx, ay + by, az + bz)                 # eq. 8
    ey = (ax - bx, ay - by, az - bz)                 # eq. 9
    ny = math.sqrt(ey[0] * ey[0] + ey[1] * ey[1] + ey[2] * ey[2])
    nx = math.sqrt(ex[0] * ex[0] + ex[1] * ex[1] + ex[2] * ex[2])
    if ny < MIN_EY_NORM or nx < 1e-9:
        raise CollinearCPError(_name(index, "collinear CPs (assumption 4)"))
    ex = (ex[0] / nx, ex[1] / nx, ex[2] / nx)
    ey = (ey[0] / ny, ey[1] / ny, ey[2] / ny)
    ez = (ex[1] * ey[2] - ex[2] * ey[1], ex[2] * ey[0] - ex[0] * ey[2], ex[0] * ey[1] - ex[1] * ey[0])   # eq. 10
    return ex, ey, ez


def _name(index, what):
    if index is None:
        return what
    return f"{what}: C_{index}, C_{index + 1}, C_{index + 2}"


def cp_frame(p_i, p_i1, p_i2, index: int = None) -> np.ndarray:
    """(4, 4) ^{A}T_{C_i}: Sigma_{C_i} expressed in the frame A in which the three CP positions are given."""
    ex, ey, ez = _axes(p_i, p_i1, p_i2, index)
    x, y, z = _floats(p_i)
    return np.array([[ex[0], ey[0], ez[0], x], [ex[1], ey[1], ez[1], y], [ex[2], ey[2], ez[2], z],
                     [0.0, 0.0, 0.0, 1.0]])


def cp_to_body(p_i, p_i1, p_i2, index: int = None) -> np.ndarray:
    """eq. 11-13: (4, 4) ^{C_i}T_{B_s} from ^{B_s}P_{C_i}, ^{B_s}P_{C_{i+1}}, ^{B_s}P_{C_{i+2}}:
    ^{C_i}_{B_s}R = ^{B_s}_{C_i}R^T (eq. 12), ^{C_i}P_{B_s} = -^{B_s}_{C_i}R^T ^{B_s}P_{C_i} (eq. 13)."""
    ex, ey, ez = _axes(p_i, p_i1, p_i2, index)       # the columns of ^{B_s}_{C_i}R
    x, y, z = _floats(p_i)
    return np.array([[ex[0], ex[1], ex[2], -(ex[0] * x + ex[1] * y + ex[2] * z)],
                     [ey[0], ey[1], ey[2], -(ey[0] * x + ey[1] * y + ey[2] * z)],
                     [ez[0], ez[1], ez[2], -(ez[0] * x + ez[1] * y + ez[2] * z)], [0.0, 0.0, 0.0, 1.0]])


def chain(*transforms) -> np.ndarray:
    """Product of (4, 4) transforms: chain(^{A}T_{B}, ^{B}T_{C}) = ^{A}T_{C} (Sec. 3.1)."""
    T = np.eye(4)
    for X in transforms:
        T = T @ X
    return T


__all__ = ["CollinearCPError", "cp_axes", "cp_frame", "cp_to_body", "chain", "invert"]

"""Contact-point coordinate systems Sigma_{C_i} (eq. 8-13) and the chain of transforms of Sec. 3.1."""
import numpy as np

from .transforms import homogeneous, invert


class CollinearCPError(ValueError):
    """Assumption 4 is violated: three consecutive CPs lie on a line."""


# Below this |e_y| (before normalisation, eq. 9) the three CPs are taken as collinear.
MIN_EY_NORM = 1e-3


def cp_axes(p_i, p_i1, p_i2, index: int = None):
    """eq. 8-10: the unit vectors (e_x, e_y, e_z), each (3,), of Sigma_{C_i} from the positions of C_i,
    C_{i+1}, C_{i+2} (each (3,), any common frame, e.g. Sigma_{B_s} or the world).

    Raises CollinearCPError naming C_i, C_{i+1}, C_{i+2} when e_y vanishes (assumption 4).
    """
    p_i, p_i1, p_i2 = (np.asarray(p, dtype=float) for p in (p_i, p_i1, p_i2))
    a = p_i2 - p_i
    b = p_i1 - p_i
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-9 or nb < 1e-9:
        raise CollinearCPError(_name(index, "coincident CPs"))
    a, b = a / na, b / nb
    ex = a + b                         # eq. 8
    ey = a - b                         # eq. 9
    ny = np.linalg.norm(ey)
    if ny < MIN_EY_NORM or np.linalg.norm(ex) < 1e-9:
        raise CollinearCPError(_name(index, "collinear CPs (assumption 4)"))
    ex = ex / np.linalg.norm(ex)
    ey = ey / ny
    ez = np.cross(ex, ey)              # eq. 10
    return ex, ey, ez


def _name(index, what):
    if index is None:
        return what
    return f"{what}: C_{index}, C_{index + 1}, C_{index + 2}"


def cp_frame(p_i, p_i1, p_i2, index: int = None) -> np.ndarray:
    """(4, 4) ^{A}T_{C_i}: Sigma_{C_i} expressed in the frame A in which the three CP positions are given."""
    ex, ey, ez = cp_axes(p_i, p_i1, p_i2, index)
    return homogeneous(np.column_stack([ex, ey, ez]), p_i)


def cp_to_body(p_i, p_i1, p_i2, index: int = None) -> np.ndarray:
    """eq. 11-13: (4, 4) ^{C_i}T_{B_s} from ^{B_s}P_{C_i}, ^{B_s}P_{C_{i+1}}, ^{B_s}P_{C_{i+2}}:
    ^{C_i}_{B_s}R = ^{B_s}_{C_i}R^T (eq. 12), ^{C_i}P_{B_s} = -^{B_s}_{C_i}R^T ^{B_s}P_{C_i} (eq. 13)."""
    ex, ey, ez = cp_axes(p_i, p_i1, p_i2, index)
    R_b_c = np.column_stack([ex, ey, ez])          # ^{B_s}_{C_i}R
    return homogeneous(R_b_c.T, -R_b_c.T @ np.asarray(p_i, dtype=float))


def chain(*transforms) -> np.ndarray:
    """Product of (4, 4) transforms: chain(^{A}T_{B}, ^{B}T_{C}) = ^{A}T_{C} (Sec. 3.1)."""
    T = np.eye(4)
    for X in transforms:
        T = T @ X
    return T


__all__ = ["CollinearCPError", "cp_axes", "cp_frame", "cp_to_body", "chain", "invert"]

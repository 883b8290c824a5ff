"""The errors of the bodies against the desired trajectory f (the paper's Sec. 4.2), from a WalkSeries.

- f is the trajectory the controllers follow: fcp_common.trajectory.Trajectory from the samples of
  /plan/trajectory (positions, and tangents from their orientations), continued straight beyond both ends. Its
  nearest point to a body centre (Trajectory.nearest_points) gives u and the *position error* (the distance);
  the tangent there is f's.
- *orientation error*: the angle between the body's x axis and that tangent; *tilt*: the inclination of the
  body's y axis to the horizontal plane (asin |e_y . z|).
- A segment is *on f* while its nearest-point u is in [0, u_end].
- *lag* (Fig. 10 invites it): u(s, t) (where the controller wants the body: eq. 16's u(s, 0) + delta_u t, or with
  the bodies spaced to fit the chain, fcp_common.schedule, as the walk's gait.body_spacing says) minus the body's
  nearest-point u; positive when the body is behind its schedule.
"""
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from fcp_common.schedule import body_us
from fcp_common.trajectory import Trajectory
from fcp_common.transforms import quats_to_matrices

from .series import WalkSeries


@dataclass
class SegmentErrors:
    """Per-sample errors of one segment: sim time t [s], u [m], position error [m], orientation error [deg],
    tilt [deg], on_f (bool)."""
    t: np.ndarray
    u: np.ndarray
    position: np.ndarray
    orientation_deg: np.ndarray
    tilt_deg: np.ndarray
    on_f: np.ndarray


def horizontal_length(points) -> float:
    """Horizontal arc length [m] of a polyline (u is horizontal arc length along f)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)))


def rotations(q) -> np.ndarray:
    """(..., 3, 3) rotations of quaternions (..., 4) given as x, y, z, w; an all-zero quaternion is the
    identity."""
    q = np.array(q, dtype=float)
    q[np.linalg.norm(q, axis=-1) == 0] = (0.0, 0.0, 0.0, 1.0)
    return quats_to_matrices(q)


def resolve_u_end(series: WalkSeries, meta: Optional[dict]) -> Optional[float]:
    """u_end [m]: from the run description, else the horizontal length of the trajectory samples."""
    if meta and isinstance(meta.get("u_end"), (int, float)) and meta["u_end"] > 0:
        return float(meta["u_end"])
    L = horizontal_length(series.traj)
    return L if L > 0 else None


def trajectory(series: WalkSeries, u_end: float) -> Trajectory:
    """f of the walk: the trajectory samples of the series on [0, u_end], tangents the x axes of their poses."""
    return Trajectory(u_end, series.traj, rotations(series.traj_quat)[..., :, 0])


def pose_errors(f: Trajectory, pos, quat) -> Tuple[np.ndarray, ...]:
    """Errors of bodies at positions (..., 3) with orientations (..., 4) (x, y, z, w) against f.

    Returns u, position error [m], orientation error [deg], tilt [deg], on_f, each of shape (...)."""
    pos = np.asarray(pos, dtype=float)
    shape = pos.shape[:-1]
    u, dist, tang = f.nearest_points(pos.reshape(-1, 3))
    R = rotations(np.asarray(quat, dtype=float).reshape(-1, 4))
    ex, ey = R[:, :, 0], R[:, :, 1]
    cross = np.linalg.norm(np.cross(ex, tang), axis=-1)
    dot = np.einsum("nj,nj->n", ex, tang)
    ori = np.degrees(np.arctan2(cross, dot))
    tilt = np.degrees(np.arctan2(np.abs(ey[:, 2]), np.hypot(ey[:, 0], ey[:, 1])))
    on = (u >= 0.0) & (u <= f.u_end)
    return tuple(a.reshape(shape) for a in (u, dist, ori, tilt, on))


def resolve_schedule(series: WalkSeries, meta: Optional[dict]) -> Tuple[Optional[np.ndarray], Optional[float]]:
    """(u(s, 0) (S,), delta_u [m/s]) of the walk: from /plan/initial_u and /plan/schedule, else the run
    description's ``u0`` and ``du``; None for what is unknown."""
    u0, du = series.u0, series.du
    meta = meta or {}
    if u0 is None and isinstance(meta.get("u0"), (list, tuple)):
        u0 = np.asarray(meta["u0"], dtype=float)
    if du is None and isinstance(meta.get("du"), (int, float)):
        du = float(meta["du"])
    return u0, du


def along_across_up(f: Trajectory, at, d) -> Tuple[float, float, float]:
    """(along, across, up) [m] of a displacement d (3,) at the world point `at` (3,): its components on the horizontal
    unit tangent of f at at's nearest point, on the horizontal normal to that tangent's left, and on the vertical."""
    tang = f.nearest(at)[2]
    tx = np.array([tang[0], tang[1], 0.0])
    tx /= np.linalg.norm(tx)
    ty = np.array([-tx[1], tx[0], 0.0])
    d = np.asarray(d, dtype=float)
    return float(d @ tx), float(d @ ty), float(d[2])


def scheduled_u(f: Trajectory, u0, du: float, t, pitch: Optional[float], spacing: str) -> np.ndarray:
    """(n, S) u(s, t) of every segment at the sample times t (n,): fcp_common.schedule.body_us (`arc`: eq. 16,
    needs no pitch)."""
    t = np.asarray(t, dtype=float)
    if spacing == "arc" or pitch is None:
        return np.asarray(u0, dtype=float)[None, :] + du * t[:, None]
    return np.array([body_us(f, u0, du, float(tk), pitch, spacing) for tk in t]).reshape(len(t), len(u0))


def lag(errors: SegmentErrors, u_scheduled: np.ndarray) -> np.ndarray:
    """Per-sample lag [m] of one segment: u(s, t) (its column of scheduled_u) - the body's nearest-point u."""
    return u_scheduled - errors.u


def body_errors(series: WalkSeries, u_end: float) -> Dict[int, SegmentErrors]:
    """Per-sample errors of every segment s = 1..S (see the module docstring)."""
    S = series.segments
    out = {}
    if len(series.body_t) == 0 or S == 0:
        return out
    u, dist, ori, tilt, on = pose_errors(trajectory(series, u_end), series.body_pos, series.body_quat)
    for s in range(1, S + 1):
        j = s - 1
        out[s] = SegmentErrors(series.body_t.copy(), u[:, j], dist[:, j], ori[:, j], tilt[:, j], on[:, j])
    return out

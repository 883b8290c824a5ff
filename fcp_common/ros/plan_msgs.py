"""The plan on the wire: encode and decode the planner's latched topics (pure functions, tested).

The planner encodes, the segments and the bridge decode; the numbers survive exactly where it matters: positions
and joint angles are float64 end to end, and a body pose keeps the quaternion the planner computed, so the
bridge places the robot where an in-process run would.
"""
import json
from typing import Dict, Sequence, Tuple

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int32MultiArray, MultiArrayDimension, String

from .. import names
from ..terrain import Terrain, terrain_from_dict, terrain_to_dict
from ..transforms import matrix_to_quat
from .messages import pose_msg, pose_msg_to_matrix, pq_msg

INITIAL_U_LABEL = "segment"


def contact_points_msg(cp_frames: np.ndarray) -> PoseArray:
    """/plan/contact_points: poses[i-1] = ^G T_{C_i} (position C_i, orientation Sigma_{C_i})."""
    msg = PoseArray()
    msg.header.frame_id = names.WORLD_FRAME
    msg.poses = [pose_msg(np.asarray(T, dtype=float)) for T in cp_frames]
    return msg


def contact_points_from_msg(msg: PoseArray) -> np.ndarray:
    """(N, 4, 4) ^G T_{C_i} from /plan/contact_points."""
    return np.array([pose_msg_to_matrix(p) for p in msg.poses]).reshape(-1, 4, 4)


def trajectory_msg(positions: np.ndarray, rotations: Sequence[np.ndarray]) -> Path:
    """/plan/trajectory: one PoseStamped per sample of f, orientation = the body rotation along the tangent."""
    msg = Path()
    msg.header.frame_id = names.WORLD_FRAME
    poses = []
    for p, R in zip(positions, rotations):
        ps = PoseStamped()
        ps.header.frame_id = names.WORLD_FRAME
        ps.pose = pq_msg(p, matrix_to_quat(R))
        poses.append(ps)
    msg.poses = poses
    return msg


def trajectory_from_msg(msg: Path) -> Tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3), tangents (N, 3)) of the samples of f: the tangent is the x axis of each pose."""
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses]).reshape(-1, 3)
    tan = np.array([pose_msg_to_matrix(p.pose)[:3, 0] for p in msg.poses]).reshape(-1, 3)
    return pos, tan


def initial_u_msg(u0: Sequence[float]) -> Float64MultiArray:
    """/plan/initial_u: data[s-1] = u(s, 0)."""
    u0 = [float(u) for u in u0]
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=INITIAL_U_LABEL, size=len(u0), stride=1)]
    msg.data = u0
    return msg


SCHEDULE_FIELDS = ("du", "u_end")


def schedule_msg(du: float, u_end: float) -> Float64MultiArray:
    """/plan/schedule: [delta_u (m of u per s, eq. 16), u_end (m, where f ends)], each labelled in the layout."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1) for label in SCHEDULE_FIELDS]
    msg.data = [float(du), float(u_end)]
    return msg


def schedule_from_msg(msg: Float64MultiArray) -> Tuple[float, float]:
    """(delta_u, u_end) of /plan/schedule; ConfigError for another layout."""
    from ..errors import ConfigError
    labels = tuple(d.label for d in msg.layout.dim)
    if labels != SCHEDULE_FIELDS or len(msg.data) != 2:
        raise ConfigError(f"{names.PLAN_SCHEDULE}: expected data [du, u_end] labelled {SCHEDULE_FIELDS}, got "
                          f"{labels} with {len(msg.data)} values")
    return float(msg.data[0]), float(msg.data[1])


def initial_u_from_msg(msg: Float64MultiArray) -> np.ndarray:
    """u(s, 0) of every segment from /plan/initial_u."""
    return np.array(msg.data, dtype=float)


def terrain_msg(terrain: Terrain) -> String:
    """/plan/terrain: the terrain block of the scenario as JSON ({"type": "flat"} or the stairs' parameters)."""
    return String(data=json.dumps(terrain_to_dict(terrain), sort_keys=True))


def terrain_from_msg(msg: String) -> Terrain:
    """Terrain of /plan/terrain; ConfigError for a malformed one."""
    from ..errors import ConfigError
    try:
        d = json.loads(msg.data)
    except ValueError as e:
        raise ConfigError(f"{names.PLAN_TERRAIN}: not JSON ({e})") from None
    if not isinstance(d, dict):
        raise ConfigError(f"{names.PLAN_TERRAIN}: expected a JSON object, got {msg.data[:60]!r}")
    return terrain_from_dict(d)


def initial_bodies_msg(body_poses: np.ndarray) -> PoseArray:
    """/plan/initial_bodies: poses[s-1] = ^W T_{B_s} at t = 0."""
    msg = PoseArray()
    msg.header.frame_id = names.WORLD_FRAME
    msg.poses = [pose_msg(np.asarray(T, dtype=float)) for T in body_poses]
    return msg


def initial_bodies_from_msg(msg: PoseArray) -> Tuple[np.ndarray, np.ndarray]:
    """(positions (S, 3), quaternions (S, 4) x, y, z, w) of /plan/initial_bodies, exactly as sent."""
    pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses]).reshape(-1, 3)
    quat = np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                     for p in msg.poses]).reshape(-1, 4)
    return pos, quat


def initial_cps_msg(initial_cp) -> Int32MultiArray:
    """/plan/initial_cps: data = [right_1, left_1, right_2, left_2, ...], the CP index under each foot at t = 0."""
    cp = np.asarray(initial_cp, dtype=int).reshape(-1, 2)
    msg = Int32MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=INITIAL_U_LABEL, size=len(cp), stride=2),
                      MultiArrayDimension(label="side", size=2, stride=1)]
    msg.data = [int(v) for v in cp.reshape(-1)]
    return msg


def initial_cps_from_msg(msg: Int32MultiArray) -> np.ndarray:
    """(S, 2) [right, left] CP index of each segment's feet at t = 0."""
    from ..errors import ConfigError
    if len(msg.data) % 2:
        raise ConfigError(f"{names.PLAN_INITIAL_CPS}: {len(msg.data)} values, expected 2 per segment")
    return np.array(msg.data, dtype=int).reshape(-1, 2)


def initial_joints_msg(joint_positions: Dict[str, float]) -> JointState:
    """/plan/initial_joints: every joint's angle at t = 0 [rad]."""
    msg = JointState()
    msg.name = list(joint_positions)
    msg.position = [float(v) for v in joint_positions.values()]
    return msg


def initial_joints_from_msg(msg: JointState) -> Dict[str, float]:
    from ..errors import ConfigError
    if len(msg.name) != len(msg.position):
        raise ConfigError(f"{names.PLAN_INITIAL_JOINTS}: {len(msg.name)} names but {len(msg.position)} positions")
    return {n: float(q) for n, q in zip(msg.name, msg.position)}


def numbers_of(msg) -> np.ndarray:
    """Every number a plan message carries (poses, path, arrays, joint angles), flat: for the finiteness check
    (fcp_common.inputs) before a node takes the plan; a String (the terrain's JSON) carries none here."""
    if isinstance(msg, PoseArray):
        poses = msg.poses
    elif isinstance(msg, Path):
        poses = [p.pose for p in msg.poses]
    elif isinstance(msg, (Float64MultiArray, Int32MultiArray)):
        return np.asarray(msg.data, dtype=float)
    elif isinstance(msg, JointState):
        return np.asarray(list(msg.position), dtype=float)
    else:
        return np.zeros(0)
    return np.array([[p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                      p.orientation.z, p.orientation.w] for p in poses], dtype=float).ravel()

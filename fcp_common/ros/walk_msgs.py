"""The walk's messages and the data they carry: one encode/decode pair per layout of fcp_common.names (pure
functions, tested), used by the bridge and the segment nodes alike.

Lockstep stamps: tick k is stamped k * control_dt of sim time (integer nanoseconds); tick_of inverts it.
"""
import json
from typing import Collection, Dict, Optional, Sequence, Tuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from .. import inputs, names
from .messages import pose_values, pq_msg, pqs_to_matrices, stamp, stamp_ns


class MessageError(ValueError):
    """A message that does not have the layout of its topic; the text says what is wrong."""


def set_header(msg, t_ns: int, frame_id: str):
    """Stamp (sim time t_ns [ns]) and frame of a message with a header; returns the message."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp(t_ns)
    msg.header.frame_id = frame_id
    return msg


def tick_of(header, dt_ns: int) -> int:
    """The lockstep tick a header's stamp stands for."""
    return int(round(stamp_ns(header) / dt_ns))


# --- /segN/checkpoint -----------------------------------------------------------------------------------------
CHECKPOINT_PARTS = ("state", "q_target", "frames", "gait", "pid", "readers")


def checkpoint_msg(tick: int, state, q_target, frames, gait, pid: int = 0, readers=(0, 0)) -> Float64MultiArray:
    """A segment's checkpoint after answering `tick`: the controller's state() (fcp_segment.controller STATE_FIELDS)
    and that tick's answer (joint targets, the (3, 4, 4) frames as 48 row-major values, gait (4,)), and the
    publishing process's pid (so that a launcher tells a restarted process's checkpoints from late ones of the
    process it replaced) and `readers`, the matched readers of its commands and frames (a restarted process
    waits for as many), concatenated in CHECKPOINT_PARTS order. layout.dim[0] = (label "tick", size = tick);
    dim[1..6] = (label = the part, size = its number of values). float64 carries every value exactly (the ints
    too), so a restore is bit-identical."""
    parts = [np.asarray(state, dtype=np.float64).reshape(-1), np.asarray(q_target, dtype=np.float64).reshape(-1),
             np.asarray(frames, dtype=np.float64).reshape(-1), np.asarray(gait, dtype=np.float64).reshape(-1),
             np.array([float(pid)]), np.asarray(readers, dtype=np.float64).reshape(2)]
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=names.GAIT_TICK_LABEL, size=int(tick), stride=0)] + [
        MultiArrayDimension(label=lab, size=int(p.size), stride=int(p.size)) for lab, p in zip(CHECKPOINT_PARTS, parts)]
    msg.data = np.concatenate(parts).tolist()
    return msg


def checkpoint_from_msg(msg: Float64MultiArray):
    """(tick, state, q_target, frames (3, 4, 4), gait (4,) int, pid, readers (2,) int) of a checkpoint
    message; MessageError for another layout."""
    dims = msg.layout.dim
    labels = [d.label for d in dims]
    if labels != [names.GAIT_TICK_LABEL, *CHECKPOINT_PARTS]:
        raise MessageError(f"expected layout dims {[names.GAIT_TICK_LABEL, *CHECKPOINT_PARTS]}, got {labels}")
    sizes = [int(d.size) for d in dims[1:]]
    data = np.asarray(msg.data, dtype=np.float64)
    if sum(sizes) != data.size or sizes[2:] != [48, 4, 1, 2]:
        raise MessageError(f"{data.size} values for parts of sizes {sizes} (frames 48, gait 4, pid 1, readers 2)")
    if not np.all(np.isfinite(data)):
        raise MessageError("non-finite values")
    cut = np.cumsum(sizes)[:-1]
    state, q, frames, gait, pid, readers = np.split(data, cut)
    return (int(dims[0].size), state.copy(), q.copy(), frames.reshape(3, 4, 4).copy(), gait.astype(int), int(pid[0]),
            readers.astype(int))


# --- /segN/frames ---------------------------------------------------------------------------------------------
_POSE_VALUES = 7              # x, y, z, qx, qy, qz, qw


def frames_msg(frames: np.ndarray, gait: Sequence[int], tick: int) -> Float64MultiArray:
    """/segN/frames: a segment's answer of tick `tick` for its neighbours, the bridge and the recording, in one
    flat message: the three poses in Sigma_{B_N} (right foot, left foot, ^{B_N}T_{B_{N-1}}; 7 values each:
    position, quaternion x, y, z, w, exactly the values a geometry_msgs/Pose of them would carry) and its gait
    [mode_R, cp_R, mode_L, cp_L] (mode in names.MODES, cp = -1 when not in stance). layout.dim =
    [(GAIT_TICK_LABEL, size = tick), (FRAMES_LABEL, 3, stride 7), (GAIT_LABEL, 4)]."""
    data = [v for T in frames for v in pose_values(T)] + [float(int(v)) for v in gait]
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=names.GAIT_TICK_LABEL, size=int(tick), stride=0),
                      MultiArrayDimension(label=names.FRAMES_LABEL, size=3, stride=_POSE_VALUES),
                      MultiArrayDimension(label=names.GAIT_LABEL, size=4, stride=1)]
    msg.data = data
    return msg


def frames_arrays_of(msg: Float64MultiArray) -> Tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """(tick, positions (3, 3), quaternions (3, 4) x, y, z, w, gait (4,) float) of a /segN/frames message as they
    are on the wire; MessageError for another layout."""
    dims = msg.layout.dim
    labels = [d.label for d in dims]
    want = [names.GAIT_TICK_LABEL, names.FRAMES_LABEL, names.GAIT_LABEL]
    if labels != want:
        raise MessageError(f"expected layout dims {want}, got {labels}")
    if int(dims[1].size) != 3 or int(dims[2].size) != 4:
        raise MessageError(f"expected 3 poses and 4 gait values, got {int(dims[1].size)} and {int(dims[2].size)}")
    data = np.asarray(msg.data, dtype=np.float64)
    if data.size != 3 * _POSE_VALUES + 4:
        raise MessageError(f"expected {3 * _POSE_VALUES + 4} values (3 poses of 7, gait 4), got {data.size}")
    poses = data[:3 * _POSE_VALUES].reshape(3, _POSE_VALUES)
    return int(dims[0].size), poses[:, :3].copy(), poses[:, 3:].copy(), data[3 * _POSE_VALUES:].copy()


def frames_from_arrays(positions: np.ndarray, quaternions: np.ndarray, gait: np.ndarray
                       ) -> Tuple[np.ndarray, np.ndarray]:
    """(frames (3, 4, 4), gait (4,) int) of frames_arrays_of's arrays: the transforms a Pose of each would give
    (messages.pq_to_matrix); MessageError for a gait value that is not an integer."""
    return pqs_to_matrices(positions, quaternions), _gait_ints(gait)


def _gait_ints(gait: np.ndarray) -> np.ndarray:
    if not (np.all(np.isfinite(gait)) and np.array_equal(gait, np.round(gait))):
        raise MessageError(f"gait values {gait.tolist()} are not integers")
    return gait.astype(int)


def gait_from_frames_msg(msg: Float64MultiArray) -> Tuple[int, np.ndarray]:
    """(tick, gait (4,) int [mode_R, cp_R, mode_L, cp_L]) of a /segN/frames message as its receivers take it (the
    bridge, the metrics, the live view, the in-process twin): MessageError for another layout, inputs.Rejected
    when its poses are unusable (a neighbour rejects the whole message then, so the gait in it does not count
    either)."""
    tick, pos, quat, g = frames_arrays_of(msg)
    inputs.check_frames(pos, quat)
    return tick, _gait_ints(g)


def frames_from_msg(msg: Float64MultiArray) -> Tuple[int, np.ndarray, np.ndarray]:
    """(tick, frames (3, 4, 4), gait (4,) int) of a /segN/frames message."""
    tick, pos, quat, g = frames_arrays_of(msg)
    return (tick, *frames_from_arrays(pos, quat, g))


# --- /segN/joint_states, /segN/joint_commands -----------------------------------------------------------------
def joint_state_msg(joint_names: Sequence[str], position, velocity=None, effort=None, s: int = 1,
                    t_ns: int = 0) -> JointState:
    """A JointState in segN_body: /segN/joint_states (position, velocity, effort) or /segN/joint_commands
    (position = the targets; the stamp is the tick it answers)."""
    msg = set_header(JointState(), t_ns, names.body_frame(s))
    msg.name = list(joint_names)
    msg.position = [float(v) for v in position]
    if velocity is not None:
        msg.velocity = [float(v) for v in velocity]
    if effort is not None:
        msg.effort = [float(v) for v in effort]
    return msg


def positions_by_name(msg: JointState, joint_names: Sequence[str]) -> np.ndarray:
    """The positions of `joint_names`, in that order, from a JointState; MessageError naming a missing joint."""
    if len(msg.position) != len(msg.name):
        raise MessageError(f"{len(msg.name)} names but {len(msg.position)} positions")
    order = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in joint_names if n not in order]
    if missing:
        raise MessageError(f"lacks joint(s) {', '.join(missing)}")
    return np.array([msg.position[order[n]] for n in joint_names])


# --- the foot contacts, on /segN/joint_states ------------------------------------------------------------------
def sensor_joint_states_msg(s: int, joint_names: Sequence[str], position, velocity, effort, forces,
                            t_ns: int) -> JointState:
    """/segN/joint_states as the bridge sends it: the segment's joints (position, velocity, effort), then its two
    feet (names.foot_names(s); position and velocity 0, effort = the normal contact force [N] averaged over the
    tick): one message for all the segment's own sensors but the head's IMU and perception."""
    return joint_state_msg(list(joint_names) + names.foot_names(s), list(position) + [0.0, 0.0],
                           list(velocity) + [0.0, 0.0], list(effort) + [float(f) for f in forces], s=s, t_ns=t_ns)


def foot_forces_from_msg(msg: JointState, s: int) -> np.ndarray:
    """(2,) [right, left] normal forces [N] of a /segN/joint_states message; MessageError when it lacks a foot."""
    if len(msg.effort) != len(msg.name):
        raise MessageError(f"{len(msg.name)} names but {len(msg.effort)} efforts")
    order = {n: i for i, n in enumerate(msg.name)}
    feet = names.foot_names(s)
    missing = [n for n in feet if n not in order]
    if missing:
        raise MessageError(f"lacks foot contact(s) {', '.join(missing)}")
    return np.array([msg.effort[order[n]] for n in feet])


# --- /seg1/imu ------------------------------------------------------------------------------------------------
def imu_msg(orientation, angular_velocity, linear_acceleration, t_ns: int) -> Imu:
    """The head's IMU: orientation ^G_{B_1} (x, y, z, w), angular velocity and proper acceleration in its frame."""
    msg = set_header(Imu(), t_ns, names.IMU_FRAME)
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    o.x, o.y, o.z, o.w = (float(v) for v in orientation)
    w.x, w.y, w.z = (float(v) for v in angular_velocity)
    a.x, a.y, a.z = (float(v) for v in linear_acceleration)
    return msg


def imu_orientation_from_msg(msg: Imu) -> np.ndarray:
    o = msg.orientation
    return np.array([o.x, o.y, o.z, o.w])


# --- /seg1|2/perception -------------------------------------------------------------------------------------
_CLOUD_FIELDS = (("x", 0, PointField.FLOAT64), ("y", 8, PointField.FLOAT64), ("z", 16, PointField.FLOAT64),
                 ("index", 24, PointField.INT32))
_CLOUD_DTYPE = np.dtype({"names": ["x", "y", "z", "index"], "formats": ["<f8", "<f8", "<f8", "<i4"],
                         "offsets": [0, 8, 16, 24], "itemsize": 28})


def perception_msg(s: int, indices, positions, t_ns: int) -> PointCloud2:
    """sensor_msgs/PointCloud2 in segN_body: one point per seen CP, fields x, y, z (float64, [m]) and index (int32,
    the plan's CP index i of C_i). Empty when nothing is seen."""
    pts = np.zeros(len(indices), dtype=_CLOUD_DTYPE)
    if len(indices):
        p = np.asarray(positions, dtype=float).reshape(-1, 3)
        pts["x"], pts["y"], pts["z"] = p[:, 0], p[:, 1], p[:, 2]
        pts["index"] = np.asarray(indices, dtype=np.int32)
    msg = set_header(PointCloud2(), t_ns, names.body_frame(s))
    msg.height, msg.width = 1, len(pts)
    msg.fields = [PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in _CLOUD_FIELDS]
    msg.is_bigendian = False
    msg.point_step = _CLOUD_DTYPE.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.data = pts.tobytes()
    msg.is_dense = True
    return msg


def perception_from_msg(msg: PointCloud2) -> Dict[int, np.ndarray]:
    """{CP index i: (3,) position of C_i in Sigma_{B_s}} of a /segN/perception message; MessageError for another
    layout."""
    got = [(f.name, f.offset, f.datatype) for f in msg.fields]
    if got != list(_CLOUD_FIELDS) or msg.point_step != _CLOUD_DTYPE.itemsize or msg.is_bigendian:
        raise MessageError(f"expected little-endian points (x, y, z float64, index int32), got fields {got}")
    n = msg.width * msg.height
    if len(msg.data) != n * msg.point_step:
        raise MessageError(f"{len(msg.data)} bytes for {n} points of {msg.point_step} bytes")
    pts = np.frombuffer(bytes(msg.data), dtype=_CLOUD_DTYPE, count=n)
    return {int(i): np.array([x, y, z]) for x, y, z, i in zip(pts["x"], pts["y"], pts["z"], pts["index"])}


# --- /ground_truth/bodies, /ground_truth/feet -----------------------------------------------------------------
def poses_msg(positions, quaternions, t_ns: int, frame_id: str = names.WORLD_FRAME) -> PoseArray:
    """A PoseArray of positions (N, 3) and quaternions (N, 4) x, y, z, w."""
    msg = set_header(PoseArray(), t_ns, frame_id)
    msg.poses = [pq_msg(p, q) for p, q in zip(np.reshape(positions, (-1, 3)), np.reshape(quaternions, (-1, 4)))]
    return msg


def command_msg(s: int, joint_names: Sequence[str], targets, gait: Sequence[int], t_ns: int) -> JointState:
    """/segN/joint_commands as a segment sends it: the joint targets by name, then its gait [mode_R, cp_R, mode_L,
    cp_L] (the gait of its /segN/frames) as the positions of names.gait_names(s); stamp = the tick it answers."""
    return joint_state_msg(list(joint_names) + names.gait_names(s),
                           [float(v) for v in targets] + [float(int(v)) for v in gait], s=s, t_ns=t_ns)


def joint_targets(msg: JointState, allowed: Collection[str], gait_names: Sequence[str] = ()
                  ) -> Tuple[Dict[str, float], Optional[Tuple[int, ...]], list]:
    """({joint: target} for the names in `allowed`, the gait (4 ints, in gait_names' order) or None when the message
    has none of `gait_names`, [names neither allowed nor of the gait]) of a /segN/joint_commands message;
    MessageError when names and positions differ in length, when only some of the gait is there, or for a gait
    value that is not an integer."""
    if len(msg.position) != len(msg.name):
        raise MessageError(f"{len(msg.name)} names but {len(msg.position)} positions")
    targets, foreign, gait = {}, [], {}
    want = set(gait_names)
    for n, q in zip(msg.name, msg.position):
        if n in allowed:
            targets[n] = float(q)
        elif n in want:
            gait[n] = float(q)
        else:
            foreign.append(n)
    if not gait:
        return targets, None, foreign
    missing = [n for n in gait_names if n not in gait]
    if missing:
        raise MessageError(f"a gait without {', '.join(missing)}")
    return targets, tuple(int(v) for v in _gait_ints(np.array([gait[n] for n in gait_names]))), foreign


# --- /rejected_messages ---------------------------------------------------------------------------------------
def rejections_msg(node: str, counts: Dict[str, int]) -> DiagnosticStatus:
    """diagnostic_msgs/DiagnosticStatus of one node: name = the node, values = {topic: messages it rejected}
    (fcp_common.inputs), level WARN when there are any."""
    total = sum(int(n) for n in counts.values())
    msg = DiagnosticStatus(name=node, hardware_id="", message=f"{total} message(s) rejected")
    msg.level = DiagnosticStatus.WARN if total else DiagnosticStatus.OK
    msg.values = [KeyValue(key=t, value=str(int(n))) for t, n in sorted(counts.items())]
    return msg


def rejections_from_msg(msg: DiagnosticStatus) -> Tuple[str, Dict[str, int]]:
    """(node, {topic: count}) of a /rejected_messages message; MessageError for a count that is not an integer."""
    out = {}
    for kv in msg.values:
        try:
            out[kv.key] = int(kv.value)
        except ValueError:
            raise MessageError(f"count {kv.value!r} of {kv.key} is not an integer") from None
    return msg.name, out


# --- the bridge's status: diagnostic_msgs/DiagnosticArray on names.DIAGNOSTICS ---------------------------------
def bridge_status_msg(status: dict, t_ns: int) -> DiagnosticArray:
    """The bridge's status (a dict: state, tick, sim_time, falls, error, ...) as a DiagnosticArray stamped t_ns
    (sim time) with one DiagnosticStatus named names.BRIDGE_DIAGNOSTIC: level ERROR when state is "error" (else
    OK), message = the error text or the state, one KeyValue per key with the value as JSON (lossless)."""
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp(int(t_ns))
    st = DiagnosticStatus()
    st.name = names.BRIDGE_DIAGNOSTIC
    st.hardware_id = "pybullet"
    error = status.get("state") == "error"
    st.level = DiagnosticStatus.ERROR if error else DiagnosticStatus.OK
    st.message = str(status.get("error") or status.get("state", "")) if error else str(status.get("state", ""))
    st.values = [KeyValue(key=str(k), value=json.dumps(v)) for k, v in status.items()]
    msg.status = [st]
    return msg


def bridge_status(msg) -> Optional[dict]:
    """The status dict of a DiagnosticArray from the bridge (inverse of bridge_status_msg); None when it holds
    no status named names.BRIDGE_DIAGNOSTIC (other nodes may publish on /diagnostics too)."""
    for st in getattr(msg, "status", ()):
        if st.name != names.BRIDGE_DIAGNOSTIC:
            continue
        out = {}
        for kv in st.values:
            try:
                out[kv.key] = json.loads(kv.value)
            except ValueError:
                out[kv.key] = kv.value
        return out
    return None

"""A walk's ground-truth time series (:class:`WalkSeries`), decoded from metric-topic messages by
:class:`SeriesBuilder`, either live (fcp_bringup.recording.collector.LiveCollector) or from a recording
(:meth:`WalkSeries.from_bag`). The same bytes give the same series on both paths: the builder keys everything on
message content (header stamps, gait ticks), never on arrival times.

- ``/ground_truth/bodies`` PoseArray: poses[s-1] = body s in world (sim-time header stamp);
- ``/ground_truth/feet`` PoseArray: poses[2(s-1)] right foot of s, poses[2(s-1)+1] left foot;
- ``/segN/frames`` Float64MultiArray: its gait [mode_R, cp_R, mode_L, cp_L] (modes 1..4, cp 1-based or -1,
  walk_msgs.gait_from_frames_msg), layout.dim[0].size = the tick it answers;
- ``/plan/contact_points`` PoseArray: poses[i-1] = C_i; ``/plan/trajectory`` Path: f(u) sampled uniformly in u
  from 0 to u_end, the x axis of each pose along the tangent;
- ``/diagnostics`` DiagnosticArray (the bridge's status, walk_msgs.bridge_status):
  key ``falls`` = bodies that touched the ground so far (default 0);
- ``/rejected_messages`` DiagnosticStatus: the latest counts of each node (fcp_common.ros.walk_msgs).
- ``/plan/terrain`` String (JSON, the terrain block), ``/plan/initial_u`` (u(s, 0)), ``/plan/schedule`` ([delta_u,
  u_end]): the terrain under the feet (steps on faces) and u(s, t) of eq. 15-16 (the lag, fcp_common.schedule).
"""
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from fcp_common import inputs, names
from fcp_common.errors import ConfigError
from fcp_common.ros import plan_msgs, walk_msgs
from fcp_common.terrain import Terrain

from ..recording.bag import BagReader
from ..rosutil import deserialize
from .topics import gait_segment, is_metric_topic, metric_topic_type


def pose_arrays(msg) -> Tuple[np.ndarray, np.ndarray]:
    """Positions (n, 3) and quaternions (n, 4) (x, y, z, w) of a geometry_msgs/PoseArray."""
    pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses], float).reshape(-1, 3)
    quat = np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                     for p in msg.poses], float).reshape(-1, 4)
    return pos, quat


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


# --- the series ----------------------------------------------------------------------------------------------
@dataclass
class WalkSeries:
    """Ground-truth time series of one walk (arrays sorted by sim time; see the module docstring)."""
    body_t: np.ndarray                     # (N,) s
    body_pos: np.ndarray                   # (N, S, 3) m, world
    body_quat: np.ndarray                  # (N, S, 4) x, y, z, w
    feet_t: np.ndarray                     # (M,) s
    feet_pos: np.ndarray                   # (M, 2S, 3) m, world
    gait: Dict[int, Tuple[np.ndarray, np.ndarray]]   # s -> (ticks (K,), data (K, 4))
    cp_pos: np.ndarray                     # (C, 3) m, world
    traj: np.ndarray                       # (P, 3) m, world: the samples of f
    traj_quat: np.ndarray                  # (P, 4) x, y, z, w of the samples (x axis along the tangent of f)
    falls: int = 0
    status_ticks: List[Tuple[int, float]] = field(default_factory=list)   # (tick, sim time s) from status
    status_control_dt: Optional[float] = None  # s, "control_dt" of the bridge's status
    clock_range: Optional[Tuple[float, float]] = None
    terrain: Optional[Terrain] = None      # /plan/terrain
    u0: Optional[np.ndarray] = None        # (S,) u(s, 0) of /plan/initial_u
    du: Optional[float] = None             # delta_u of /plan/schedule [m/s]
    meta: Optional[dict] = None            # the run description stored in a recording, if any
    note: str = ""                         # e.g. what recovery of a truncated bag found
    rejected: Dict[str, Dict[str, int]] = field(default_factory=dict)   # node -> {topic: messages rejected}

    @property
    def segments(self) -> int:
        if self.body_pos.ndim == 3 and self.body_pos.shape[1]:
            return int(self.body_pos.shape[1])
        return len(self.gait)

    @classmethod
    def from_bag(cls, path: str, recover: bool = False) -> "WalkSeries":
        """The series of a recording (bag directory or .mcap); `recover` reads a truncated file's chunks."""
        reader = BagReader(path, recover=recover)
        b = SeriesBuilder()
        topics = [t for t in reader.topics if is_metric_topic(t)]
        for m in reader.messages(topics=topics):
            b.add_raw(m.topic, m.data)
        s = b.build()
        s.meta = reader.fcp_meta()
        s.note = reader.note
        return s


class SeriesBuilder:
    """Accumulates metric-topic messages (in any interleaving) and builds a WalkSeries."""

    def __init__(self):
        self._bodies: List[Tuple[float, np.ndarray, np.ndarray]] = []
        self._feet: List[Tuple[float, np.ndarray]] = []
        self._gait: Dict[int, List[Tuple[int, List[int]]]] = {}
        self._cps = None
        self._traj = None
        self._traj_quat = None
        self._falls = 0
        self._status_ticks: List[Tuple[int, float]] = []
        self._clock: Optional[List[float]] = None
        self._status_dt: Optional[float] = None
        self._rejected: Dict[str, Dict[str, int]] = {}
        self._terrain: Optional[Terrain] = None
        self._u0: Optional[np.ndarray] = None
        self._du: Optional[float] = None
        self.count = 0

    def add_raw(self, topic: str, data: bytes) -> None:
        """Add one serialized message of a metric topic (others are ignored)."""
        type_name = metric_topic_type(topic)
        if type_name is None:
            return
        self.add(topic, deserialize(data, type_name))

    def add(self, topic: str, msg) -> None:
        """Add one message object of a metric topic (others are ignored)."""
        if topic == names.GROUND_TRUTH_BODIES:
            self._bodies.append((_stamp(msg.header),) + pose_arrays(msg))
        elif topic == names.GROUND_TRUTH_FEET:
            pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses], float).reshape(-1, 3)
            self._feet.append((_stamp(msg.header), pos))
        elif topic == names.PLAN_CONTACT_POINTS:
            self._cps = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses],
                                 float).reshape(-1, 3)
        elif topic == names.PLAN_TRAJECTORY:
            self._traj = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses],
                                  float).reshape(-1, 3)
            self._traj_quat = np.array([[p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
                                         p.pose.orientation.w] for p in msg.poses], float).reshape(-1, 4)
        elif topic == names.BRIDGE_STATUS:
            self._add_status(walk_msgs.bridge_status(msg))
        elif topic == names.REJECTED_MESSAGES:
            try:
                node, counts = walk_msgs.rejections_from_msg(msg)
            except walk_msgs.MessageError:
                return
            old = self._rejected.get(node, {})           # counts only grow: keep the larger (any arrival order)
            self._rejected[node] = {t: max(n, old.get(t, 0)) for t, n in {**old, **counts}.items()}
        elif topic == names.PLAN_TERRAIN:
            try:
                self._terrain = plan_msgs.terrain_from_msg(msg)
            except ConfigError:
                self._terrain = None
        elif topic == names.PLAN_INITIAL_U:
            self._u0 = plan_msgs.initial_u_from_msg(msg)
        elif topic == names.PLAN_SCHEDULE:
            try:
                self._du = plan_msgs.schedule_from_msg(msg)[0]
            except ConfigError:
                self._du = None
        elif topic == names.CLOCK:
            t = msg.clock.sec + msg.clock.nanosec * 1e-9
            if self._clock is None:
                self._clock = [t, t]
            else:
                self._clock = [min(self._clock[0], t), max(self._clock[1], t)]
        else:
            s = gait_segment(topic)
            if s is None:
                return
            try:                             # what the bridge and the neighbours accept, and nothing else: a
                tick, gait = walk_msgs.gait_from_frames_msg(msg)           # foreign node's junk on the topic is
                inputs.check_gait(gait)                                    # no gait row
            except ValueError:               # walk_msgs.MessageError, inputs.Rejected
                return
            self._gait.setdefault(s, []).append((tick, [int(v) for v in gait]))
        self.count += 1

    def _add_status(self, d: Optional[dict]) -> None:
        if not isinstance(d, dict):
            return
        try:
            self._falls = max(self._falls, int(d.get("falls", 0) or 0))
        except (TypeError, ValueError):
            pass
        cdt = d.get("control_dt")
        if isinstance(cdt, (int, float)) and cdt > 0:
            self._status_dt = float(cdt)
        tick = d.get("tick")
        st = next((d[k] for k in ("sim_time", "sim_time_s", "t") if isinstance(d.get(k), (int, float))), None)
        if isinstance(tick, int) and st is not None and tick > 0:
            self._status_ticks.append((tick, float(st)))

    def build(self) -> WalkSeries:
        """The WalkSeries of everything added so far (samples sorted by stamp, stable)."""
        if self._bodies:
            n_b = max(len(b[1]) for b in self._bodies)
            bodies = [b for b in self._bodies if len(b[1]) == n_b]
            order = np.argsort(np.array([b[0] for b in bodies]), kind="stable")
            body_t = np.array([bodies[i][0] for i in order])
            body_pos = np.array([bodies[i][1] for i in order])
            body_quat = np.array([bodies[i][2] for i in order])
        else:
            body_t, body_pos, body_quat = np.zeros(0), np.zeros((0, 0, 3)), np.zeros((0, 0, 4))
        if self._feet:
            n_f = max(len(f[1]) for f in self._feet)
            feet = [f for f in self._feet if len(f[1]) == n_f]
            order = np.argsort(np.array([f[0] for f in feet]), kind="stable")
            feet_t = np.array([feet[i][0] for i in order])
            feet_pos = np.array([feet[i][1] for i in order])
        else:
            feet_t, feet_pos = np.zeros(0), np.zeros((0, 0, 3))
        gait = {}
        for s, rows in sorted(self._gait.items()):
            ticks = np.array([r[0] for r in rows], dtype=np.int64)
            data = np.array([r[1] for r in rows], dtype=np.int64).reshape(-1, 4)
            order = np.argsort(ticks, kind="stable")
            ticks, data = ticks[order], data[order]
            # one row per tick: a segment restarted from its checkpoint publishes that tick's answer again
            keep = np.concatenate([[True], ticks[1:] != ticks[:-1]]) if len(ticks) else np.zeros(0, dtype=bool)
            gait[s] = (ticks[keep], data[keep])
        return WalkSeries(
            body_t=body_t, body_pos=body_pos, body_quat=body_quat, feet_t=feet_t, feet_pos=feet_pos,
            gait=gait,
            cp_pos=self._cps if self._cps is not None else np.zeros((0, 3)),
            traj=self._traj if self._traj is not None else np.zeros((0, 3)),
            traj_quat=self._traj_quat if self._traj_quat is not None else np.zeros((0, 4)),
            falls=int(self._falls), status_ticks=list(self._status_ticks), status_control_dt=self._status_dt,
            clock_range=tuple(self._clock) if self._clock is not None else None, terrain=self._terrain,
            u0=None if self._u0 is None else self._u0.copy(), du=self._du,
            rejected={k: dict(v) for k, v in self._rejected.items()})

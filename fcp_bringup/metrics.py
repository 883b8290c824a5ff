"""The walk's metrics (DESIGN.md section 6, the paper's Sec. 4.2) from ground truth, as pure functions.

Input is a :class:`WalkSeries`: the time series of the topics below, built by :class:`SeriesBuilder` from
messages, either live (``fcp_bringup.collector.LiveCollector``) or from a recording (:meth:`WalkSeries.from_bag`).
The same bytes give the same JSON on both paths: the builder keys everything on message content (header stamps,
gait ticks), never on arrival times.

- ``/ground_truth/bodies`` PoseArray: poses[s-1] = body s in world (sim-time header stamp);
- ``/ground_truth/feet`` PoseArray: poses[2(s-1)] right foot of s, poses[2(s-1)+1] left foot;
- ``/segN/gait`` Int32MultiArray: data = [mode_R, cp_R, mode_L, cp_L] (modes 1..4, cp 1-based or -1),
  layout.dim[0].size = the tick it answers;
- ``/plan/contact_points`` PoseArray: poses[i-1] = C_i; ``/plan/trajectory`` Path: f(u) sampled uniformly in u
  from 0 to u_end;
- ``/bridge/status`` String (JSON): key ``falls`` = bodies that touched the ground so far (default 0).

Definitions (SI units; angles reported in degrees):

- f is the polyline through the trajectory samples, extended straight beyond both ends. The nearest point of f
  to a body centre gives u (sample k at u = k * u_end / (n - 1), linear in between and beyond the ends) and the
  *position error* (the distance). The tangent there is the linear interpolation of the vertex tangents (central
  differences of the samples), so the chord direction's error (kappa * du / 2) does not enter.
- *orientation error*: the angle between the body's x axis and that tangent; *tilt*: the inclination of the
  body's y axis to the horizontal plane (asin |e_y . z|).
- A segment is *on f* while its nearest-point u is in [0, u_end]; per-segment mean and max count only those
  samples (null when a segment was never on f).
- u_reached head/tail: nearest-point u of body 1 / body S at the last sample.
- feet: a *step* is a mode 3 -> 4 transition of a leg in /segN/gait; its *landing error* is the distance between
  the ground-truth foot at the touch-down tick (stamp = tick * control_dt) and its planned CP; *stance slip* is
  the largest displacement of a foot from where its stance phase began (touch-down, or the first sample for a
  leg that starts in stance), over every stance phase.
"""
import json
import math
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from fcp_common import names

FLOAT_DIGITS = 6            # metrics.json floats are rounded to 1e-6 (m, deg, s)

_GAIT_PREFIX, _GAIT_SUFFIX = names.gait(123456789).split("123456789")
_GAIT_RE = re.compile("^" + re.escape(_GAIT_PREFIX) + r"(\d+)" + re.escape(_GAIT_SUFFIX) + "$")

#: topics the metrics read (gait topics match names.gait(s) for any s)
METRIC_TOPICS = (names.GROUND_TRUTH_BODIES, names.GROUND_TRUTH_FEET, names.PLAN_CONTACT_POINTS,
                 names.PLAN_TRAJECTORY, names.BRIDGE_STATUS, names.CLOCK)


def gait_segment(topic: str) -> Optional[int]:
    """s if `topic` is names.gait(s), else None."""
    m = _GAIT_RE.match(topic)
    return int(m.group(1)) if m else None


def is_metric_topic(topic: str) -> bool:
    """True for the topics a WalkSeries is built from."""
    return topic in METRIC_TOPICS or gait_segment(topic) is not None


def metric_topic_type(topic: str) -> Optional[str]:
    """The message type of a metric topic ('pkg/msg/Type'), None for other topics."""
    if topic in (names.GROUND_TRUTH_BODIES, names.GROUND_TRUTH_FEET, names.PLAN_CONTACT_POINTS):
        return "geometry_msgs/msg/PoseArray"
    if topic == names.PLAN_TRAJECTORY:
        return "nav_msgs/msg/Path"
    if topic == names.BRIDGE_STATUS:
        return "std_msgs/msg/String"
    if topic == names.CLOCK:
        return "rosgraph_msgs/msg/Clock"
    if gait_segment(topic) is not None:
        return "std_msgs/msg/Int32MultiArray"
    return None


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
    traj: np.ndarray                       # (P, 3) m, world
    falls: int = 0
    status_ticks: List[Tuple[int, float]] = field(default_factory=list)   # (tick, sim time s) from status
    status_control_dt: Optional[float] = None  # s, "control_dt" of /bridge/status
    clock_range: Optional[Tuple[float, float]] = None
    meta: Optional[dict] = None            # the run description stored in a recording, if any
    note: str = ""                         # e.g. what recovery of a truncated bag found

    @property
    def segments(self) -> int:
        if self.body_pos.ndim == 3 and self.body_pos.shape[1]:
            return int(self.body_pos.shape[1])
        return len(self.gait)

    @classmethod
    def from_bag(cls, path: str, recover: bool = False) -> "WalkSeries":
        """The series of a recording (bag directory or .mcap); `recover` reads a truncated file's chunks."""
        from .bag import BagReader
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
        self._falls = 0
        self._status_ticks: List[Tuple[int, float]] = []
        self._clock: Optional[List[float]] = None
        self._status_dt: Optional[float] = None
        self.count = 0

    def add_raw(self, topic: str, data: bytes) -> None:
        """Add one serialized message of a metric topic (others are ignored)."""
        type_name = metric_topic_type(topic)
        if type_name is None:
            return
        from rclpy.serialization import deserialize_message

        from .rosutil import message_class
        self.add(topic, deserialize_message(data, message_class(type_name)))

    def add(self, topic: str, msg) -> None:
        """Add one message object of a metric topic (others are ignored)."""
        if topic == names.GROUND_TRUTH_BODIES:
            pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses], float).reshape(-1, 3)
            quat = np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                             for p in msg.poses], float).reshape(-1, 4)
            self._bodies.append((_stamp(msg.header), pos, quat))
        elif topic == names.GROUND_TRUTH_FEET:
            pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses], float).reshape(-1, 3)
            self._feet.append((_stamp(msg.header), pos))
        elif topic == names.PLAN_CONTACT_POINTS:
            self._cps = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses],
                                 float).reshape(-1, 3)
        elif topic == names.PLAN_TRAJECTORY:
            self._traj = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses],
                                  float).reshape(-1, 3)
        elif topic == names.BRIDGE_STATUS:
            self._add_status(msg.data)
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
            dims = msg.layout.dim
            tick = int(dims[0].size) if len(dims) else -1
            data = list(msg.data)[:4]
            if len(data) < 4:
                data += [0] * (4 - len(data))
            self._gait.setdefault(s, []).append((tick, [int(v) for v in data]))
        self.count += 1

    def _add_status(self, text: str) -> None:
        try:
            d = json.loads(text)
        except (ValueError, TypeError):
            return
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
            gait[s] = (ticks[order], data[order])
        return WalkSeries(
            body_t=body_t, body_pos=body_pos, body_quat=body_quat, feet_t=feet_t, feet_pos=feet_pos,
            gait=gait,
            cp_pos=self._cps if self._cps is not None else np.zeros((0, 3)),
            traj=self._traj if self._traj is not None else np.zeros((0, 3)),
            falls=int(self._falls), status_ticks=list(self._status_ticks), status_control_dt=self._status_dt,
            clock_range=tuple(self._clock) if self._clock is not None else None)


# --- geometry -----------------------------------------------------------------------------------------------
class Polyline:
    """f as the polyline through samples (n, 3) uniform in u on [0, u_end], extended straight at both ends."""

    def __init__(self, points, u_end: float):
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if len(p) < 2:
            raise ValueError(f"the trajectory needs >= 2 samples, got {len(p)}")
        if not u_end > 0:
            raise ValueError(f"u_end = {u_end} must be > 0 m")
        self.points = p
        self.u_end = float(u_end)
        self.du = self.u_end / (len(p) - 1)
        self.a = p[:-1]
        self.d = p[1:] - p[:-1]
        l2 = np.einsum("ij,ij->i", self.d, self.d)
        self.len2 = np.where(l2 > 0, l2, 1.0)
        self.lo = np.zeros(len(self.d))
        self.hi = np.ones(len(self.d))
        self.lo[0] = -np.inf
        self.hi[-1] = np.inf
        t = np.empty_like(p)
        t[0] = p[1] - p[0]
        t[-1] = p[-1] - p[-2]
        if len(p) > 2:
            t[1:-1] = p[2:] - p[:-2]
        nrm = np.linalg.norm(t, axis=1, keepdims=True)
        self.vertex_tangents = t / np.where(nrm > 0, nrm, 1.0)

    def nearest(self, pts) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points (m, 3): u (m,), distance (m,), unit tangent (m, 3) at the nearest point of f."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 3)
        m = len(pts)
        u = np.empty(m)
        dist = np.empty(m)
        tang = np.empty((m, 3))
        nseg = len(self.d)
        step = max(1, int(500_000 // max(nseg, 1)))     # ~50 MB of temporaries at most
        for i0 in range(0, m, step):
            p = pts[i0:i0 + step]
            rel = p[:, None, :] - self.a[None, :, :]                       # (b, nseg, 3)
            t = np.einsum("bkj,kj->bk", rel, self.d) / self.len2[None, :]
            t = np.clip(t, self.lo[None, :], self.hi[None, :])
            q = self.a[None, :, :] + t[:, :, None] * self.d[None, :, :]
            d2 = np.einsum("bkj,bkj->bk", p[:, None, :] - q, p[:, None, :] - q)
            k = np.argmin(d2, axis=1)
            rows = np.arange(len(p))
            tk = t[rows, k]
            u[i0:i0 + step] = (k + tk) * self.du
            dist[i0:i0 + step] = np.sqrt(d2[rows, k])
            w = np.clip(tk, 0.0, 1.0)[:, None]
            tv = (1 - w) * self.vertex_tangents[k] + w * self.vertex_tangents[k + 1]
            tang[i0:i0 + step] = tv / np.maximum(np.linalg.norm(tv, axis=1, keepdims=True), 1e-300)
        return u, dist, tang


def horizontal_length(points) -> float:
    """Horizontal arc length [m] of a polyline (u is horizontal arc length along f)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)))


def quat_axes(q) -> Tuple[np.ndarray, np.ndarray]:
    """Body x and y axes (..., 3) in world of quaternions (..., 4) given as x, y, z, w (normalised here)."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = q / np.where(n > 0, n, 1.0)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    ex = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)], axis=-1)
    ey = np.stack([2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)], axis=-1)
    return ex, ey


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


def resolve_u_end(series: WalkSeries, meta: Optional[dict]) -> Optional[float]:
    """u_end [m]: from the run description, else the horizontal length of the trajectory samples."""
    if meta and isinstance(meta.get("u_end"), (int, float)) and meta["u_end"] > 0:
        return float(meta["u_end"])
    L = horizontal_length(series.traj)
    return L if L > 0 else None


def pose_errors(f: Polyline, pos, quat):
    """Errors of bodies at positions (..., 3) with orientations (..., 4) (x, y, z, w) against f.

    Returns u, position error [m], orientation error [deg], tilt [deg], on_f, each of shape (...)."""
    pos = np.asarray(pos, dtype=float)
    shape = pos.shape[:-1]
    u, dist, tang = f.nearest(pos.reshape(-1, 3))
    ex, ey = quat_axes(np.asarray(quat, dtype=float).reshape(-1, 4))
    cross = np.linalg.norm(np.cross(ex, tang), axis=-1)
    dot = np.einsum("nj,nj->n", ex, tang)
    ori = np.degrees(np.arctan2(cross, dot))
    tilt = np.degrees(np.arctan2(np.abs(ey[:, 2]), np.hypot(ey[:, 0], ey[:, 1])))
    on = (u >= 0.0) & (u <= f.u_end)
    return tuple(a.reshape(shape) for a in (u, dist, ori, tilt, on))


def body_errors(series: WalkSeries, u_end: float) -> Dict[int, SegmentErrors]:
    """Per-sample errors of every segment s = 1..S (see the module docstring)."""
    S = series.segments
    out = {}
    if len(series.body_t) == 0 or S == 0:
        return out
    u, dist, ori, tilt, on = pose_errors(Polyline(series.traj, u_end), series.body_pos, series.body_quat)
    for s in range(1, S + 1):
        j = s - 1
        out[s] = SegmentErrors(series.body_t.copy(), u[:, j], dist[:, j], ori[:, j], tilt[:, j], on[:, j])
    return out


def resolve_control_dt(series: WalkSeries, meta: Optional[dict]) -> Optional[float]:
    """The control period [s] mapping gait ticks to ground-truth stamps (stamp = tick * control_dt).

    From the run description (``control_dt``), else from /bridge/status (its ``control_dt``, else sim time /
    tick), else the median spacing of the ground-truth feet stamps (right when ground truth comes every tick)."""
    if meta and isinstance(meta.get("control_dt"), (int, float)) and meta["control_dt"] > 0:
        return float(meta["control_dt"])
    if series.status_control_dt:
        return series.status_control_dt
    if series.status_ticks:
        ratios = [t / k for k, t in series.status_ticks if k > 0 and t > 0]
        if ratios:
            return float(np.median(ratios))
    if len(series.feet_t) >= 2:
        d = np.diff(series.feet_t)
        d = d[d > 0]
        if len(d):
            return float(np.median(d))
    return None


@dataclass
class FootEvents:
    """Touch-downs and stance phases of all legs: lists of dicts (segment, side, tick, cp, error_m / slip_m)."""
    touchdowns: List[dict]
    stances: List[dict]


def foot_events(series: WalkSeries, control_dt: Optional[float]) -> FootEvents:
    """Touch-downs (mode 3 -> 4) with their CP landing errors, and every stance phase's slip."""
    touch, stances = [], []
    M = len(series.feet_t)

    def feet_index(tick: int) -> Optional[int]:
        if control_dt is None or M == 0:
            return None
        t = tick * control_dt
        i = int(np.searchsorted(series.feet_t, t))
        best = None
        for j in (i - 1, i):
            if 0 <= j < M and (best is None or abs(series.feet_t[j] - t) < abs(series.feet_t[best] - t)):
                best = j
        if best is None or abs(series.feet_t[best] - t) > 0.5 * control_dt + 1e-9:
            return None
        return best

    for s, (ticks, data) in sorted(series.gait.items()):
        for side, (mi, ci, foot) in (("R", (0, 1, 2 * (s - 1))), ("L", (2, 3, 2 * (s - 1) + 1))):
            modes = data[:, mi]
            cps = data[:, ci]
            start = None           # (tick, feet index) where the open stance phase began
            for k in range(len(ticks)):
                mode, prev = int(modes[k]), (int(modes[k - 1]) if k else None)
                if mode == 4 and prev != 4:
                    tick = int(ticks[k])
                    fi = feet_index(tick)
                    start = (tick, fi)
                    if prev == 3:
                        cp = int(cps[k])
                        ev = {"segment": s, "side": side, "tick": tick, "cp": cp, "error_m": None}
                        if fi is not None and 1 <= cp <= len(series.cp_pos) and foot < series.feet_pos.shape[1]:
                            ev["error_m"] = float(np.linalg.norm(series.feet_pos[fi, foot] - series.cp_pos[cp - 1]))
                        touch.append(ev)
                elif mode != 4 and start is not None:
                    stances.append(_stance(series, s, side, foot, start, int(ticks[k]), control_dt))
                    start = None
            if start is not None:
                stances.append(_stance(series, s, side, foot, start, int(ticks[-1]) + 1, control_dt))
    return FootEvents(touch, stances)


def _stance(series, s, side, foot, start, end_tick, control_dt) -> dict:
    tick0, fi0 = start
    out = {"segment": s, "side": side, "tick": tick0, "end_tick": end_tick, "slip_m": None}
    if fi0 is None or control_dt is None or foot >= series.feet_pos.shape[1]:
        return out
    t_end = end_tick * control_dt - 0.5 * control_dt
    j1 = int(np.searchsorted(series.feet_t, t_end, side="left"))
    seg = series.feet_pos[fi0:max(j1, fi0 + 1), foot]
    out["slip_m"] = float(np.max(np.linalg.norm(seg - series.feet_pos[fi0, foot], axis=1)))
    return out


# --- metrics.json --------------------------------------------------------------------------------------------
def _r(x) -> Optional[float]:
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, FLOAT_DIGITS)


def _stats(values: np.ndarray) -> Tuple[Optional[float], Optional[float]]:
    if len(values) == 0:
        return None, None
    return _r(np.mean(values)), _r(np.max(values))


def _segment_pitch(meta: dict) -> Optional[float]:
    for k in ("segment_pitch_m", "segment_pitch"):
        if isinstance(meta.get(k), (int, float)):
            return float(meta[k])
    try:
        from fcp_common.robot import load_robot
        return float(load_robot().segment_pitch)
    except Exception:  # noqa: BLE001 - no robot description available: leave it out
        return None


def compute_metrics(series: WalkSeries, meta: Optional[dict] = None) -> dict:
    """The metrics.json dict of DESIGN.md section 6 (plus ``recorder`` when the run description has it).

    meta: the run description from the launcher (scenario, segments, intersegment, mode, completed, reason,
    u_end, sim_time_s, wall_time_s, real_time_factor, segment_pitch_m, control_dt, recorder {dropped, ...}).
    Missing keys get neutral defaults; values computed from the series are never taken from meta except u_end,
    control_dt and segment_pitch_m.
    """
    meta = dict(meta or {})
    S = int(meta.get("segments") or series.segments)
    u_end = resolve_u_end(series, meta)
    per_segment = {}
    u_reached = {"head": None, "tail": None}
    if u_end is not None and len(series.traj) >= 2 and len(series.body_t):
        errs = body_errors(series, u_end)
        for s in range(1, S + 1):
            e = errs.get(s)
            if e is None:
                per_segment[str(s)] = _empty_segment()
                continue
            on = e.on_f
            pm, px = _stats(e.position[on])
            om, ox = _stats(e.orientation_deg[on])
            tm, tx = _stats(e.tilt_deg[on])
            per_segment[str(s)] = {"position_error_mean_m": pm, "position_error_max_m": px,
                                   "orientation_error_mean_deg": om, "orientation_error_max_deg": ox,
                                   "tilt_mean_deg": tm, "tilt_max_deg": tx}
        if errs:
            u_reached = {"head": _r(errs[1].u[-1]), "tail": _r(errs[max(errs)].u[-1])}
    else:
        per_segment = {str(s): _empty_segment() for s in range(1, S + 1)}

    dt = resolve_control_dt(series, meta)
    ev = foot_events(series, dt)
    land = np.array([e["error_m"] for e in ev.touchdowns if e["error_m"] is not None])
    slip = np.array([e["slip_m"] for e in ev.stances if e["slip_m"] is not None])
    lm, lx = _stats(land)

    sim_time = meta.get("sim_time_s")
    if sim_time is None:
        if series.clock_range is not None:
            sim_time = series.clock_range[1]
        elif len(series.body_t):
            sim_time = float(series.body_t[-1])
    wall = meta.get("wall_time_s")
    rtf = meta.get("real_time_factor")
    if rtf is None and sim_time is not None and wall:
        rtf = float(sim_time) / float(wall)

    out = {
        "scenario": str(meta.get("scenario", "")),
        "segments": S,
        "intersegment": str(meta.get("intersegment", "active")),
        "mode": str(meta.get("mode", "lockstep")),
        "completed": bool(meta.get("completed", False)),
        "reason": str(meta.get("reason", "")),
        "u_end": _r(u_end),
        "u_reached": u_reached,
        "sim_time_s": _r(sim_time),
        "wall_time_s": _r(wall),
        "real_time_factor": _r(rtf),
        "falls": int(series.falls),
        "segment_pitch_m": _r(_segment_pitch(meta)),
        "per_segment": per_segment,
        "feet": {"steps": len(ev.touchdowns), "cp_landing_error_mean_m": lm, "cp_landing_error_max_m": lx,
                 "stance_slip_max_m": _r(np.max(slip)) if len(slip) else None},
    }
    rec = meta.get("recorder")
    if isinstance(rec, dict):
        out["recorder"] = rec
    return out


def _empty_segment() -> dict:
    return {"position_error_mean_m": None, "position_error_max_m": None, "orientation_error_mean_deg": None,
            "orientation_error_max_deg": None, "tilt_mean_deg": None, "tilt_max_deg": None}


def metrics_json(metrics: dict) -> str:
    """metrics.json text (2-space indent, keys in contract order, trailing newline)."""
    return json.dumps(metrics, indent=2) + "\n"


def write_outputs(series: WalkSeries, meta: Optional[dict], out_dir: str, plots: bool = True) -> dict:
    """Write out_dir/metrics.json (and errors.png, path.png) — the same code for fcp-walk and fcp-metrics.
    Returns the metrics dict."""
    import os
    os.makedirs(out_dir, exist_ok=True)
    m = compute_metrics(series, meta)
    tmp = os.path.join(out_dir, "metrics.json.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(metrics_json(m))
    os.replace(tmp, os.path.join(out_dir, "metrics.json"))
    if plots:
        from .plots import plot_errors, plot_path
        u_end = resolve_u_end(series, meta)
        plot_errors(series, u_end, os.path.join(out_dir, "errors.png"), title=_title(m))
        plot_path(series, u_end, os.path.join(out_dir, "path.png"), title=_title(m))
    return m


def _title(m: dict) -> str:
    parts = [m.get("scenario") or "walk", f"S = {m['segments']}", m.get("intersegment", "")]
    return ", ".join(p for p in parts if p)

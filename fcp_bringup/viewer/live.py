"""The live view: a walk (or a replay) served over the Foxglove WebSocket protocol (``foxglove-sdk``).

``fcp-walk --view [PORT]`` and ``fcp-replay BAG --view [PORT]`` start a :class:`LiveView`; a user opens the
Foxglove app, connects to ``ws://localhost:PORT`` and loads ``config/foxglove_layout.json``. Channels (names in
fcp_common.names):

- ``VIEW_SCENE`` (foxglove.SceneUpdate): every body as a box posed from ground truth (/ground_truth/bodies),
  each leg as three cylinders and a foot sphere from its joint angles (/segN/joint_states, leg FK of
  fcp_common.kinematics through fcp_bringup.viewer.frames), each foot's target as a green sphere (the leg FK of
  the angles commanded on /segN/joint_commands, i.e. the controller's x* of eq. 3);
- ``VIEW_PLAN`` (foxglove.SceneUpdate): the CPs C_i coloured by state - planned (orange), in stance (a foot holds
  it now, from the gait of /segN/frames: green), done (held before, released since: grey) - and f as a line strip;
- ``VIEW_TF`` (foxglove.FrameTransforms): the frames of /tf (a 3D panel can draw /robot_description with them);
- ``metrics_errors(s)`` and ``METRICS_TAIL_ERRORS`` (JSON in the layout of the recording's sensor_msgs/JointState:
  ``header.stamp`` = the sample's sim time, ``name`` = names.METRICS_ERRORS_FIELDS, ``position`` = u, position
  error, orientation error, tilt, on_f), so that config/foxglove_layout.json plots the live walk and a recording
  alike, for any S (head = segment 1, tail = METRICS_TAIL_ERRORS);
- raw channels (cdr / ros2msg) of the topics given to :meth:`LiveView.forward` (fcp-replay forwards every
  recorded topic, /tf included; fcp-walk forwards /robot_description).

Time is sim time: messages are logged with log time = the sample's stamp and the server broadcasts it (the
``Time`` capability), so a client's timeline and plots run in sim time.

Cost and safety: :meth:`LiveView.feed` only keeps the latest bytes of each topic (a dict assignment, called by
the recorder's or the replayer's message callback: no subscription is added to the graph); a daemon thread
builds and sends the scene at most ``rate`` times a second of wall time. The view reads what is published and
publishes nothing into ROS, so a lockstep walk's results cannot depend on it.
"""
import json
import threading
import time
from typing import Dict, List, Optional

import numpy as np

from fcp_common import names
from fcp_common.kinematics import leg_fk
from fcp_common.ros import walk_msgs
from fcp_common.transforms import matrix_to_quat, quat_to_matrix

from .frames import body_transforms, joint_transforms, leg_points, static_transforms

DEFAULT_PORT = 8765
DEFAULT_RATE = 20.0              # [1/s wall] scene updates at most this often
PLAN_PERIOD = 1.0                # [s wall] the plan (CPs, f) is sent again this often (late clients get it)
FORWARD_PERIOD = 2.0             # [s wall] latched forwarded topics are sent again this often

BODY_RGBA = (0.55, 0.57, 0.6, 1.0)
HEAD_RGBA = (0.85, 0.35, 0.2, 1.0)
LEG_RGBA = (0.2, 0.3, 0.5, 1.0)
FOOT_RGBA = (0.9, 0.8, 0.2, 1.0)
TARGET_RGBA = (0.1, 0.85, 0.2, 0.6)
CP_RGBA = {"planned": (0.95, 0.45, 0.1, 1.0), "stance": (0.1, 0.8, 0.2, 1.0), "done": (0.5, 0.5, 0.5, 0.8)}
F_RGBA = (0.1, 0.6, 1.0, 1.0)
LEG_DIAMETER = 0.03              # [m]
FOOT_DIAMETER = 0.03             # [m] drawn larger than the 3 mm foot so that it shows
CP_DIAMETER = 0.05               # [m]
F_WIDTH = 0.01                   # [m]

_SEG = {names.joint_states(s): ("js", s) for s in range(1, names.MAX_SEGMENTS + 1)}
_SEG.update({names.joint_commands(s): ("cmd", s) for s in range(1, names.MAX_SEGMENTS + 1)})
_SEG.update({names.frames(s): ("gait", s) for s in range(1, names.MAX_SEGMENTS + 1)})   # the gait rides on them
_PLAN = (names.PLAN_TRAJECTORY, names.PLAN_CONTACT_POINTS, names.PLAN_SCHEDULE)


def errors_schema() -> dict:
    """JSON schema of a metrics_errors(s) message of the live view (a sensor_msgs/JointState's fields)."""
    stamp = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
    return {"type": "object", "properties": {
        "header": {"type": "object", "properties": {"stamp": stamp, "frame_id": {"type": "string"}}},
        "name": {"type": "array", "items": {"type": "string"}},
        "position": {"type": "array", "items": {"type": "number"}}}}


def cp_states(n_cp: int, stance: set, used: set) -> List[str]:
    """State of C_1 .. C_n: 'stance' (a foot holds it now), 'done' (held before, not now), else 'planned'."""
    return ["stance" if i in stance else ("done" if i in used else "planned") for i in range(1, n_cp + 1)]


def _segment_pose(a: np.ndarray, b: np.ndarray):
    """Centre, quaternion (z axis along a -> b) and length of the cylinder from a to b."""
    d = b - a
    length = float(np.linalg.norm(d))
    z = d / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return (a + b) / 2.0, matrix_to_quat(np.column_stack([x, y, z])), length


class LiveView:
    """The Foxglove WebSocket server of one walk. feed(topic, data, log_time_ns) with every message (CDR bytes);
    close() stops it. Parameters: port (0: any free port, see .port), host, rate [1/s], robot (fcp_common.robot
    Robot; default config/robot.yaml with the number of bodies seen); errors (serve the JSON error channels
    metrics_errors(s); False where the messages fed already hold them, as a recording played with fcp-replay does:
    a client would otherwise see two channels of one name)."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", rate: float = DEFAULT_RATE, robot=None,
                 name: str = "fcp_walker", segments: Optional[int] = None, errors: bool = True):
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
        if not rate > 0:
            raise ValueError(f"rate = {rate}: must be > 0 updates a second")
        self._fg = foxglove
        self.ctx = foxglove.Context()
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self.ctx,
                                            capabilities=[foxglove.Capability.Time])
        self.port = self.server.port
        self.rate = float(rate)
        self.robot = robot
        self._scene = SceneUpdateChannel(names.VIEW_SCENE, context=self.ctx)
        self._plan_ch = SceneUpdateChannel(names.VIEW_PLAN, context=self.ctx)
        self._tf = FrameTransformsChannel(names.VIEW_TF, context=self.ctx)
        self._errors: Dict[int, object] = {}
        self.errors = bool(errors)
        if segments and self.errors:                   # before any client connects (see _error_channel)
            for s in range(0, segments + 1):
                self._error_channel(s)
        self._lock = threading.Lock()
        self._latest: Dict[str, tuple] = {}           # topic -> (data, log_time_ns)
        self._plan_raw: Dict[str, bytes] = {}
        self._forward: Dict[str, tuple] = {}          # topic -> (channel, latched)
        self._forward_latched: Dict[str, tuple] = {}  # topic -> (data, log_time_ns)
        self._used: set = set()
        self._f = None                                 # (Trajectory, points (P, 3)) once the plan is in
        self._cps = None                               # (C, 3)
        self._last_body_stamp = None
        self._last_plan = 0.0
        self._sent_stance: Optional[set] = None
        self._last_forward = 0.0
        self.updates = 0                               # scene messages sent
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="fcp_live_view", daemon=True)
        self._thread.start()

    # -- input ---------------------------------------------------------------------------------------------
    def forward(self, topic: str, type_name: str, definition: str, latched: bool = False) -> None:
        """Serve `topic` raw (cdr, schema ros2msg `definition`) under its recorded (canonical) name: feed() then
        logs its messages as they come. `topic` may be relative or canonical."""
        schema = self._fg.Schema(name=type_name, encoding="ros2msg", data=definition.encode("utf-8"))
        ch = self._fg.Channel(names.canonical(topic), schema=schema, message_encoding="cdr", context=self.ctx)
        with self._lock:
            self._forward[names.relative(topic)] = (ch, latched)

    def feed(self, topic: str, data, log_time_ns: int) -> None:
        """One message (CDR bytes) of the run (`topic`: its relative name, as the recorder and the bag reader give
        it); cheap: keeps the latest per topic for the view's thread."""
        topic = names.relative(topic)
        fwd = self._forward.get(topic)
        if fwd is not None:
            fwd[0].log(bytes(data), log_time=int(log_time_ns))
            if fwd[1]:
                self._forward_latched[topic] = (bytes(data), int(log_time_ns))
        if topic == names.GROUND_TRUTH_BODIES or topic in _SEG:
            self._latest[topic] = (data, log_time_ns)
        elif topic in _PLAN:
            self._plan_raw[topic] = bytes(data)
            self._f = None

    # -- the view's thread -----------------------------------------------------------------------------------
    def _loop(self) -> None:
        period = 1.0 / self.rate
        while not self._stop.wait(period):
            try:
                self.update()
            except Exception:  # noqa: BLE001 - the view must never stop a walk; the next tick tries again
                pass

    def _plan_ready(self) -> bool:
        if self._f is not None:
            return True
        traj = self._plan_raw.get(names.PLAN_TRAJECTORY)
        if traj is None:
            return False
        from ..analysis.geometry import horizontal_length, trajectory
        from ..analysis.series import SeriesBuilder
        b = SeriesBuilder()
        b.add_raw(names.PLAN_TRAJECTORY, traj)
        if names.PLAN_CONTACT_POINTS in self._plan_raw:
            b.add_raw(names.PLAN_CONTACT_POINTS, self._plan_raw[names.PLAN_CONTACT_POINTS])
        series = b.build()
        u_end = None
        sched = self._plan_raw.get(names.PLAN_SCHEDULE)
        if sched is not None:
            from ..rosutil import deserialize
            d = list(deserialize(sched, "std_msgs/msg/Float64MultiArray").data)
            u_end = float(d[1]) if len(d) >= 2 else None
        u_end = u_end or horizontal_length(series.traj)
        if len(series.traj) < 2 or not u_end:
            return False
        self._f = (trajectory(series, u_end), np.asarray(series.traj, float))
        self._cps = np.asarray(series.cp_pos, float).reshape(-1, 3)
        return True

    def update(self) -> bool:
        """Build and send the scene from the latest messages (the thread calls it; tests may too). True when
        something was sent."""
        from ..analysis.series import pose_arrays
        from ..rosutil import deserialize
        now = time.monotonic()
        if now - self._last_forward > FORWARD_PERIOD:
            self._last_forward = now
            for topic, (data, lt) in list(self._forward_latched.items()):
                self._forward[topic][0].log(data, log_time=lt)
        latest = dict(self._latest)
        bodies = latest.get(names.GROUND_TRUTH_BODIES)
        if bodies is None:
            return False
        msg = deserialize(bodies[0], "geometry_msgs/msg/PoseArray")
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp_ns == self._last_body_stamp:
            return False
        self._last_body_stamp = stamp_ns
        pos, quat = pose_arrays(msg)
        S = len(pos)
        if S < 1:
            return False
        if self.robot is None or self.robot.segments != S:
            from fcp_common.robot import load_robot
            self.robot = load_robot(segments=max(S, names.MIN_SEGMENTS))
        joints: Dict[int, Dict[str, float]] = {}
        cmds: Dict[int, Dict[str, float]] = {}
        stance: set = set()
        for topic, (data, _lt) in latest.items():
            kind_s = _SEG.get(topic)
            if kind_s is None:
                continue
            kind, s = kind_s
            if kind == "gait":
                try:
                    _, g = walk_msgs.gait_from_frames_msg(deserialize(data, "std_msgs/msg/Float64MultiArray"))
                except walk_msgs.MessageError:
                    continue
                stance.update(int(c) for c in (g[1], g[3]) if int(c) > 0)
            else:
                m = deserialize(data, "sensor_msgs/msg/JointState")
                (joints if kind == "js" else cmds)[s] = dict(zip(m.name, (float(v) for v in m.position)))
        self._used |= stance
        fg = self._fg
        self.server.broadcast_time(stamp_ns)
        self._scene.log(self._robot_scene(pos, quat, joints, cmds, stamp_ns), log_time=stamp_ns)
        alljoints = {k: v for d in joints.values() for k, v in d.items()}
        tfs = (body_transforms(pos, quat) + joint_transforms(self.robot, S, alljoints)
               + static_transforms(self.robot, S))
        M = fg.messages
        ts = M.Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        self._tf.log(M.FrameTransforms(transforms=[
            M.FrameTransform(timestamp=ts, parent_frame_id=p, child_frame_id=c,
                             translation=M.Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                             rotation=M.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))
            for p, c, t, q in tfs]), log_time=stamp_ns)
        if self._plan_ready():
            if self.errors:
                self._send_errors(pos, quat, S, stamp_ns)
            if now - self._last_plan > PLAN_PERIOD or stance != self._sent_stance:
                self._last_plan = now
                self._sent_stance = set(stance)
                self._plan_ch.log(self._plan_scene(stance, stamp_ns), log_time=stamp_ns)
        self.updates += 1
        return True

    def _send_errors(self, pos, quat, S: int, stamp_ns: int) -> None:
        from ..analysis.geometry import pose_errors
        f, _ = self._f
        u, dist, ori, tilt, on = pose_errors(f, pos, quat)
        header = {"stamp": {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000},
                  "frame_id": names.WORLD_FRAME}
        for s in range(1, S + 1):
            j = s - 1
            vals = [float(u[j]), float(dist[j]), float(ori[j]), float(tilt[j]), 1.0 if on[j] else 0.0]
            text = json.dumps({"header": header, "name": list(names.METRICS_ERRORS_FIELDS), "position": vals})
            self._error_channel(s).log(text, log_time=stamp_ns)
            if s == S:
                self._error_channel(0).log(text, log_time=stamp_ns)

    def _error_channel(self, s: int):
        """The JSON channel of metrics_errors(s) (s = 0: METRICS_TAIL_ERRORS). Made up front when the number of
        segments is known: a channel made while a client connects was seen advertised and then refused ("Unknown
        channel ID") by foxglove-sdk 0.30.3."""
        ch = self._errors.get(s)
        if ch is None:
            topic = names.metrics_errors(s) if s else names.METRICS_TAIL_ERRORS
            ch = self._errors[s] = self._fg.Channel(names.canonical(topic), schema=errors_schema(), context=self.ctx)
        return ch

    def _robot_scene(self, pos, quat, joints, cmds, stamp_ns: int):
        M = self._fg.messages
        robot = self.robot
        ts = M.Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)

        def pose(p, q):
            return M.Pose(position=M.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                          orientation=M.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))

        def colour(c):
            return M.Color(r=c[0], g=c[1], b=c[2], a=c[3])

        a, b, c = (float(v) for v in robot.body_size)
        entities = []
        for s in range(1, len(pos) + 1):
            R = quat_to_matrix(quat[s - 1])
            p0 = np.asarray(pos[s - 1], float)
            cubes = [M.CubePrimitive(pose=pose(p0, quat[s - 1]), size=M.Vector3(x=a, y=b, z=c),
                                     color=colour(HEAD_RGBA if s == 1 else BODY_RGBA))]
            cyl, sph = [], []
            for side in names.LEGS:
                jn = names.leg_joint_names(s, side)
                q = joints.get(s, {})
                if all(j in q for j in jn):
                    pts = p0 + leg_points(robot, side, [q[j] for j in jn]) @ R.T
                    for k in range(3):
                        centre, qq, length = _segment_pose(pts[k], pts[k + 1])
                        cyl.append(M.CylinderPrimitive(pose=pose(centre, qq), bottom_scale=1.0, top_scale=1.0,
                                                       size=M.Vector3(x=LEG_DIAMETER, y=LEG_DIAMETER, z=length),
                                                       color=colour(LEG_RGBA)))
                    sph.append(M.SpherePrimitive(pose=pose(pts[3], (0, 0, 0, 1)), color=colour(FOOT_RGBA),
                                                 size=M.Vector3(x=FOOT_DIAMETER, y=FOOT_DIAMETER, z=FOOT_DIAMETER)))
                qc = cmds.get(s, {})
                if all(j in qc for j in jn):
                    target = p0 + R @ leg_fk(robot, side, [qc[j] for j in jn])
                    sph.append(M.SpherePrimitive(pose=pose(target, (0, 0, 0, 1)), color=colour(TARGET_RGBA),
                                                 size=M.Vector3(x=FOOT_DIAMETER * 1.5, y=FOOT_DIAMETER * 1.5,
                                                                z=FOOT_DIAMETER * 1.5)))
            entities.append(M.SceneEntity(timestamp=ts, frame_id=names.WORLD_FRAME, id=f"seg{s}", cubes=cubes,
                                          cylinders=cyl, spheres=sph))
        return M.SceneUpdate(entities=entities)

    def _plan_scene(self, stance: set, stamp_ns: int):
        M = self._fg.messages
        ts = M.Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        _, pts = self._f
        ents = [M.SceneEntity(timestamp=ts, frame_id=names.WORLD_FRAME, id="f", lines=[M.LinePrimitive(
            type=M.LinePrimitiveLineType.LineStrip, thickness=F_WIDTH, scale_invariant=False,
            points=[M.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts],
            color=M.Color(r=F_RGBA[0], g=F_RGBA[1], b=F_RGBA[2], a=F_RGBA[3]))])]
        if self._cps is not None and len(self._cps):
            sph = []
            for p, st in zip(self._cps, cp_states(len(self._cps), stance, self._used)):
                c = CP_RGBA[st]
                sph.append(M.SpherePrimitive(
                    pose=M.Pose(position=M.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                orientation=M.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                    size=M.Vector3(x=CP_DIAMETER, y=CP_DIAMETER, z=CP_DIAMETER),
                    color=M.Color(r=c[0], g=c[1], b=c[2], a=c[3])))
            ents.append(M.SceneEntity(timestamp=ts, frame_id=names.WORLD_FRAME, id="contact_points", spheres=sph))
        return M.SceneUpdate(entities=ents)

    # -- end -------------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the thread and the server."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        try:
            self.server.stop()
        except Exception:  # noqa: BLE001
            pass


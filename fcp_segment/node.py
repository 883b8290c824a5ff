"""fcp-segment: the rclpy shell around one SegmentController (one OS process per segment).

Subscriptions, and nothing else (docs/DESIGN.md section 2): its own /segN/joint_states (with the foot contacts), the
head's /seg1/imu (s = 1), /seg1|2/perception (s = 1, 2), the plan (/plan/contact_points, /plan/trajectory) and
the neighbours' /segM/frames (their frames and gait in one message) for M in s-2 .. s+1. Publications:
/segN/joint_commands (stamp = the tick it answers; the gait after the joints, for the bridge), /segN/frames (for
the neighbours and the recording). With `checkpoint_dir:=DIR` (fcp-walk sets it) it also writes, after every
tick, its restart checkpoint to DIR/segN.ckpt (the controller's state and the answer of that tick; a local file,
fcp_common.checkpoint_file, not a topic: only the launcher that started the process reads it).

Restart (`restore:=FILE`, the checkpoint that fcp-walk copied out of the segment's file when its process
died): the controller resumes from the checkpoint's state, the node publishes that tick's answer again (receivers
take a repeated answer as the same), then answers the following ticks as usual. The sensors and the neighbours'
messages of those ticks come from the writers' history (LOCKSTEP_QOS, transient local): docs/DESIGN.md, restart
protocol.

Lockstep: the answer to tick k is computed once the segment holds its own sensors of tick k and every existing
neighbour's frames and gait of tick k-1; results are then the same run to run.

Co-location (fcp-walk --segments-per-process K): `-p segment_indices:=[3, 4]` runs one node per index in this
process (each with its own segment_index through a parameter override, its own name, topics and controller), all
on one executor, driven by the first node's loop. The per-tick logic is in pure functions (controller_from_plan,
lockstep_neighbours, answer_tick) that fcp_bringup.inprocess calls too.
"""
import os
import sys
import time
from typing import Dict, Optional

import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from fcp_common import checkpoint_file, inputs, names
from fcp_common.errors import ConfigError
from fcp_common.robot import load_robot
from fcp_common.ros import catalogue, node_main, params, plan_msgs, walk_msgs
from fcp_common.ros.params import Param
from fcp_common.ros.qos import LATCHED_QOS, LOCKSTEP_QOS, LOCKSTEP_READER_QOS
from fcp_common.ros.rejections import RejectionReporter
from fcp_common.ros.tap import open_tap, tapped
from fcp_common.trajectory import Trajectory

from .controller import NeighbourMsg, SegmentController, SegmentInputs

EXIT_OK, EXIT_ERROR, EXIT_CONFIG, EXIT_TIMEOUT = 0, 1, 2, 3
RESUME_MATCH_WAIT = 10.0       # [s wall] a restarted segment waits this long for every reader of its answers
USED_TICKS = 3                 # the neighbours' frames and gait kept this many ticks after use: a restarted neighbour
                               # re-sends its checkpoint's tick c while this segment works on c + 2 at most

PARAMS = (
    Param("segment_index", int, 1, "this segment s (1 = head, num_segments = tail)", (1, names.MAX_SEGMENTS)),
    Param("num_segments", int, 10, "number of segments S", (names.MIN_SEGMENTS, names.MAX_SEGMENTS)),
    Param("segment_indices", tuple, [], "co-location: run the segments of these indices in this process, one "
          "node each on one executor (segment_index is then ignored); [] = segment_index alone",
          (1, names.MAX_SEGMENTS)),
    Param("u0", list, [], "u(n, 0) of every segment n = 1..S (eq. 16); [] = from the planner's /plan/initial_u",
          (-1e4, 1e4)),
    Param("u_end", float, 0.0, "u at the end of f; 0 = from the planner's /plan/schedule", (0.0, 1e4)),
    Param("du", float, 0.0, "delta_u of eq. 16 [m of u per s of sim time]; 0 = from the planner's /plan/schedule",
          (0.0, 0.2)),
    Param("initial_cp", tuple, [0, 0], "1-based CP indices under the [right, left] foot at t = 0; [0, 0] = from "
          "the planner's /plan/initial_cps", (0, 100000)),
    Param("intersegment", str, "active", "intersegment joints 'active' (the paper) or 'passive' (the baseline "
          "of the paper's ref. [6]: pure FCP, bodies posed along f; motors off at the bridge, the targets are "
          "still published)", choices=("active", "passive")),
    Param("control_dt", float, names.CONTROL_DT, "control tick [s] (the bridge's)", (1e-3, 0.2)),
    Param("lockstep", bool, True, "answer tick k only with the neighbours' messages of tick k-1"),
    Param("neighbour_timeout", float, 10.0, "wall time [s] to wait for a neighbour's message of the previous "
          "tick before giving up with an error", (0.01, 3600.0)),
    Param("plan_timeout", float, 60.0, "wall time [s] to wait for the latched plan topics and the neighbours' "
          "connections", (0.1, 3600.0)),
    Param("latency_compensation", bool, True, "carry one-tick-old neighbour frames along the desired motion"),
    Param("robot_file", str, "", "robot description YAML; '' = config/robot.yaml"),
    Param("restore", str, "", "restart from this checkpoint file (a serialized checkpoint message, "
          "fcp_common.ros.walk_msgs.checkpoint_msg, written by fcp-walk); '' = a fresh start at tick 0"),
    Param("checkpoint_dir", str, "", "after every tick write the restart checkpoint to DIR/segS.ckpt "
          "(fcp_common.checkpoint_file; fcp-walk sets its run's logs/); '' = no checkpoints"),
    Param("tap_dir", str, "", "also append the commands and frames this segment publishes to DIR/segS.tap, for "
          "fcp-walk's recorder (fcp_common.tap_file; fcp-walk sets it); '' = none"),
)
SUMMARY = "One segment of the fcp_walker robot: the FCP automaton of its two legs and its intersegment joint."


# --- the node's logic as pure per-tick functions (the node and the in-process twin, fcp_bringup.inprocess,
#     both call these: one code path from messages to messages) ---------------------------------------------
def controller_from_plan(robot, s: int, S: int, pv: dict, m: dict):
    """(SegmentController, log text) of segment s from the parameters `pv` and the latched plan messages `m`
    ({topic: message}); the parameters given override the plan's. ConfigError for a plan that does not fit S."""
    frames = plan_msgs.contact_points_from_msg(m[names.PLAN_CONTACT_POINTS])
    pos, tan = plan_msgs.trajectory_from_msg(m[names.PLAN_TRAJECTORY])
    u0 = pv["u0"] or [float(u) for u in plan_msgs.initial_u_from_msg(m[names.PLAN_INITIAL_U])]
    du, u_end = pv["du"], pv["u_end"]
    if names.PLAN_SCHEDULE in m:
        plan_du, plan_u_end = plan_msgs.schedule_from_msg(m[names.PLAN_SCHEDULE])
        du, u_end = du or plan_du, u_end or plan_u_end
    initial_cp = pv["initial_cp"]
    if initial_cp == [0, 0]:
        cps = plan_msgs.initial_cps_from_msg(m[names.PLAN_INITIAL_CPS])
        if len(cps) != S:
            raise ConfigError(f"{names.PLAN_INITIAL_CPS} has {len(cps)} segments but num_segments = {S}")
        initial_cp = [int(c) for c in cps[s - 1]]
    if len(u0) != S:
        raise ConfigError(f"{names.PLAN_INITIAL_U} has {len(u0)} values but num_segments = {S}")
    traj = Trajectory(u_end, pos, tan)
    ctrl = SegmentController(robot, s, traj, frames, u0[s - 1], du, initial_cp,
                             intersegment=pv["intersegment"], u0_all=u0,
                             latency_compensation=pv["latency_compensation"], control_dt=pv["control_dt"])
    text = (f"plan received: {len(frames)} CPs, f sampled {len(pos)} times, u_end {u_end:.3f} m; u(s,0) = "
            f"{u0[s - 1]:.3f} m, du = {du} m/s, initial CPs R C_{initial_cp[0]} L C_{initial_cp[1]}")
    return ctrl, text


def lockstep_neighbours(k: int, dt_ns: int, frames: Dict[int, Dict[int, np.ndarray]],
                        gait: Dict[int, Dict[int, np.ndarray]]) -> Dict[int, NeighbourMsg]:
    """Lockstep: every neighbour's decoded frames and gait of tick k - 1 (none at tick 0)."""
    if k <= 0:
        return {}
    return {n: NeighbourMsg(t=(k - 1) * dt_ns * 1e-9, frames=frames[n][k - 1], gait=gait[n][k - 1])
            for n in frames}


def answer_tick(ctrl, s: int, joint_names, dt_ns: int, k: int, joints, imu, perception,
                neighbours: Dict[int, NeighbourMsg], warn=None):
    """One control step of segment s from its messages of tick k: (ControllerOutputs, (frames,
    joint_commands) messages, published in that order). ConfigError for joint states without its joints or feet."""
    try:
        q = walk_msgs.positions_by_name(joints, joint_names)
        force = walk_msgs.foot_forces_from_msg(joints, s)
    except walk_msgs.MessageError as e:
        raise ConfigError(f"{names.joint_states(s)}: {e}") from None
    imu_q = walk_msgs.imu_orientation_from_msg(imu) if s == 1 else None
    try:
        seen = walk_msgs.perception_from_msg(perception) if s <= 2 else None
    except walk_msgs.MessageError as e:
        if warn is not None:
            warn(f"{names.perception(s)}: {e}; nothing perceived this tick")
        seen = {}
    inp = SegmentInputs(t=k * dt_ns * 1e-9, q=q, foot_force=force, imu_orientation=imu_q, perception=seen,
                        neighbours=neighbours)
    out = ctrl.step(inp)
    t_ns = k * dt_ns
    return out, (walk_msgs.frames_msg(out.frames, out.gait, k),
                 walk_msgs.command_msg(s, joint_names, out.q_target, out.gait, t_ns))


def param_defaults() -> dict:
    """{name: default} of the node's parameters (what a node started without -p overrides has)."""
    return {p.name: (list(p.default) if isinstance(p.default, (list, tuple)) else p.default) for p in PARAMS}


class NeighbourTimeout(RuntimeError):
    pass


def _index_from_args(argv) -> int:
    """segment_index from `-p segment_index:=N` (to name the node segN before parameters exist); 1 if absent."""
    for a in argv:
        if a.startswith("segment_index:="):
            try:
                return int(a.split(":=", 1)[1])
            except ValueError:
                return 1
    return 1


def _indices_from_args(argv) -> list:
    """segment_indices from `-p segment_indices:=[3, 4]`; [] if absent or malformed (the node's parameter check
    then names it)."""
    for a in argv:
        if a.startswith("segment_indices:="):
            text = a.split(":=", 1)[1].strip()
            try:
                vals = [int(v) for v in text.strip("[]").split(",") if v.strip()]
            except ValueError:
                return []
            return vals if all(1 <= v <= names.MAX_SEGMENTS for v in vals) else []
    return []


def make_segment_nodes(argv) -> "SegmentNode":
    """The node of segment_index, or with segment_indices the node of its first index with the others as its
    co-located peers (each node gets its own segment_index through a parameter override)."""
    from rclpy.parameter import Parameter
    indices = _indices_from_args(argv)
    if not indices:
        return SegmentNode(_index_from_args(argv))
    if len(set(indices)) != len(indices):
        raise ConfigError(f"parameter segment_indices = {indices} repeats an index")
    nodes = []
    try:
        for s in indices:
            nodes.append(SegmentNode(s, parameter_overrides=[Parameter("segment_index", value=s)]))
    except Exception:
        for n in nodes:
            n.destroy_node()
        raise
    nodes[0].peers = nodes[1:]
    return nodes[0]


class SegmentNode(Node):
    """Node `segS`: one SegmentController between its topics. Raises ConfigError naming a bad parameter."""

    @node_main.destroy_on_error
    def __init__(self, s_hint: int = 1, **kwargs):
        super().__init__(names.node_name(max(1, s_hint)), **params.NODE_OPTIONS, **kwargs)
        self.peers: list = []                    # co-located segment nodes this one drives (segment_indices)
        pv = params.declare_all(self, PARAMS)
        self.S, self.s = pv["num_segments"], pv["segment_index"]
        if not (1 <= self.s <= self.S):
            raise ConfigError(f"parameter segment_index = {self.s} is out of range: allowed 1 .. {self.S} "
                              f"(num_segments)")
        if pv["u0"] and len(pv["u0"]) != self.S:
            raise ConfigError(f"parameter u0 has {len(pv['u0'])} values: it needs num_segments = {self.S} "
                              f"(u(n, 0) of every segment), or none (from the planner)")
        if len(pv["initial_cp"]) != 2 or (min(pv["initial_cp"]) < 1 and pv["initial_cp"] != [0, 0]):
            raise ConfigError(f"parameter initial_cp = {pv['initial_cp']}: needs [right, left] CP indices >= 1, or "
                              "[0, 0] (from the planner)")
        self.pv = pv
        self.robot = load_robot(pv["robot_file"] or None, segments=self.S)
        self.dt_ns = int(round(pv["control_dt"] * 1e9))
        self.lockstep = pv["lockstep"]
        self.neighbours = names.frame_neighbours(self.s, self.S)
        self.ctrl: Optional[SegmentController] = None
        self._plan: Dict[str, object] = {}       # the latched /plan/* messages received
        self._plan_needed = self._plan_topics(pv)
        # buffers, by tick
        self._joints: Dict[int, JointState] = {}          # with the foot contacts
        self._imu: Dict[int, Imu] = {}
        self._perception: Dict[int, PointCloud2] = {}
        self._frames: Dict[int, Dict[int, np.ndarray]] = {n: {} for n in self.neighbours}
        self._gait: Dict[int, Dict[int, np.ndarray]] = {n: {} for n in self.neighbours}
        # the neighbours' frames and gait of the last ticks used (forgotten from the buffers): the same message
        # again (a restarted neighbour re-sends its checkpoint's answer) is ignored, not rejected
        self._used: Dict[tuple, Dict[int, np.ndarray]] = {(kind, n): {} for n in self.neighbours
                                                          for kind in ("frames", "gait")}
        self._next_tick = 0
        self._waiting_since: Optional[float] = None
        self._stop_signal = None
        self.error: Optional[str] = None
        self.ticks_done = 0
        self.rejections = RejectionReporter(self)
        self._pid = os.getpid()
        self._ck_writer: Optional[checkpoint_file.CheckpointWriter] = None   # checkpoint_dir set: _make_topics
        self._restore = self._read_checkpoint(pv["restore"]) if pv["restore"] else None
        if self._restore is not None:
            # before the subscriptions exist: the writers' history (LOCKSTEP_QOS) of the ticks after the checkpoint
            # must fall inside the input window (fcp_common.inputs), not be taken for ticks far ahead of tick 0
            self._next_tick = self._restore[0] + 1
        self._resumed = self._restore is None      # the checkpoint's answer published again
        self._resume_wait: Optional[float] = None
        self._make_topics()
        self.get_logger().info(
            f"segment {self.s}/{self.S}: intersegment {pv['intersegment']}, "
            f"{'lockstep' if self.lockstep else 'real time'}, neighbours {self.neighbours}; waiting for "
            f"{', '.join(self._plan_needed)}")

    def _read_checkpoint(self, path: str):
        """(tick, state, q_target, frames, gait) of a checkpoint file; ConfigError naming the parameter."""
        try:
            with open(path, "rb") as f:
                msg = deserialize_message(f.read(), Float64MultiArray)
            cp = walk_msgs.checkpoint_from_msg(msg)
        except (OSError, walk_msgs.MessageError, RuntimeError, ValueError) as e:
            raise ConfigError(f"parameter restore = {path!r}: not a checkpoint of this segment ({e})") from None
        if len(cp[2]) != len(names.segment_joint_names(self.s)):
            raise ConfigError(f"parameter restore = {path!r}: {len(cp[2])} joint targets, segment {self.s} has "
                              f"{len(names.segment_joint_names(self.s))}")
        return cp

    @staticmethod
    def _plan_topics(pv) -> list:
        """The latched plan topics this segment needs: the CPs and f always; u(s, 0), the schedule and the
        initial CPs unless given as parameters."""
        need = [names.PLAN_CONTACT_POINTS, names.PLAN_TRAJECTORY]
        if not pv["u0"]:
            need.append(names.PLAN_INITIAL_U)
        if not (pv["du"] and pv["u_end"]):
            need.append(names.PLAN_SCHEDULE)
        if pv["initial_cp"] == [0, 0]:
            need.append(names.PLAN_INITIAL_CPS)
        return need

    # -- topics ----------------------------------------------------------------------------------------------
    def _make_topics(self):
        s = self.s
        sub = self.create_subscription
        self.subs = [
            *[sub(catalogue.topic(t).type, t, lambda m, t=t: self._on_plan(t, m), LATCHED_QOS)
              for t in self._plan_needed],
        ]
        if s == 1:
            self.subs.append(sub(Imu, names.imu(1), lambda m: self._store(self._imu, m, names.imu(1)),
                                 LOCKSTEP_READER_QOS))
        if s <= 2:
            self.subs.append(sub(PointCloud2, names.perception(s),
                                 lambda m: self._store(self._perception, m, names.perception(s)),
                                 LOCKSTEP_READER_QOS))
        self.sub_frames = {n: sub(Float64MultiArray, names.frames(n), lambda m, n=n: self._on_frames(n, m),
                                  LOCKSTEP_READER_QOS) for n in self.neighbours}
        self.subs += list(self.sub_frames.values())
        self.tap = open_tap(self, self.pv["tap_dir"])
        self.pub_frames = tapped(self.create_publisher(Float64MultiArray, names.frames(s), LOCKSTEP_QOS),
                                 names.frames(s), self.tap, self.get_logger())
        ck_dir = self.pv["checkpoint_dir"]
        if ck_dir:
            try:
                self._ck_writer = checkpoint_file.CheckpointWriter(os.path.join(ck_dir, checkpoint_file.file_name(s)))
            except OSError as e:
                raise ConfigError(f"parameter checkpoint_dir = {ck_dir!r}: cannot write a checkpoint there "
                                  f"({e.strerror})") from None
        self.joint_names = names.segment_joint_names(s)
        # the segments that listen to this one: those that have s among their neighbours s-2 .. s+1
        self.listeners = [n for n in (s + 2, s + 1, s - 1) if 1 <= n <= self.S]
        self.pub_cmd = None        # created once the neighbours are connected: the bridge waits for it

    def _connect(self) -> bool:
        """Before tick 0: once every neighbour link is matched both ways, open the bridge link (the joint
        commands publisher and the joint states subscription) that the bridge waits for."""
        if self.pub_cmd is not None:
            return True
        if self.ctrl is None:
            return False
        nb_ok = all(sub.get_publisher_count() >= 1 for sub in self.sub_frames.values())
        out_ok = self.pub_frames.get_subscription_count() >= len(self.listeners)
        if not (nb_ok and out_ok):
            return False
        self.subs.append(self.create_subscription(JointState, names.joint_states(self.s),
                                                  lambda m: self._store(self._joints, m, names.joint_states(self.s)),
                                                  LOCKSTEP_READER_QOS))
        self.pub_cmd = tapped(self.create_publisher(JointState, names.joint_commands(self.s), LOCKSTEP_QOS),
                              names.joint_commands(self.s), self.tap, self.get_logger())
        self.get_logger().info(f"neighbours {self.neighbours} connected; ready for the bridge")
        return True

    def _fq(self, topic: str) -> str:
        """The graph name of a walk topic for messages (its namespace included)."""
        return self.resolve_topic_name(topic)

    def _tick_of(self, header) -> int:
        return walk_msgs.tick_of(header, self.dt_ns)

    # -- inputs: checked before they reach a buffer (fcp_common.inputs; the first message of a tick wins) -----
    def _is_history(self, tick: int, lowest: int) -> bool:
        """A restored process: a message of a tick up to its checkpoint's and below the input window is the
        writers' history of the ticks before the restart (LOCKSTEP_QOS keeps 100), expected, ignored unreported."""
        return self.lockstep and self._restore is not None and tick < lowest and tick <= self._restore[0]

    def _own_window(self, buf: dict, tick: int) -> None:
        """Own sensors: not a tick already answered, not implausibly far ahead, not a second one of a tick."""
        if self.lockstep:
            inputs.check_tick(tick, self._next_tick, self._next_tick + inputs.MAX_TICKS_AHEAD, buf)
        else:
            inputs.check_tick(tick, None, None, buf)

    def _neighbour_window(self, buf: dict, tick: int) -> None:
        """A neighbour's frames/gait: tick k-1 is the oldest still needed while working on k."""
        if self.lockstep:
            inputs.check_tick(tick, self._next_tick - 1, self._next_tick + inputs.MAX_TICKS_AHEAD, buf)
        else:
            inputs.check_tick(tick, None, None, buf)

    def _n_cps(self) -> Optional[int]:
        return len(self.ctrl.cp_frames) if self.ctrl is not None else None

    def _check_own(self, topic: str, msg) -> None:
        """The content of a sensor message of the bridge; Rejected / MessageError when it is not usable."""
        if topic == names.joint_states(self.s):
            inputs.check_finite(walk_msgs.positions_by_name(msg, self.joint_names), "joint positions")
            inputs.check_forces(walk_msgs.foot_forces_from_msg(msg, self.s), 2)
        elif topic == names.imu(1):
            inputs.check_quaternion(walk_msgs.imu_orientation_from_msg(msg), "orientation")
        else:
            inputs.check_perception(walk_msgs.perception_from_msg(msg), self._n_cps())

    def _store(self, buf: dict, msg, topic: str) -> None:
        try:
            tick = self._tick_of(msg.header)
            if self._is_history(tick, self._next_tick):
                return
            self._own_window(buf, tick)
            self._check_own(topic, msg)
        except ValueError as e:          # inputs.Rejected, walk_msgs.MessageError
            self.rejections.reject(topic, str(e))
            return
        buf[tick] = msg

    def _is_repeat(self, kind: str, n: int, tick: int, value: np.ndarray) -> bool:
        """The neighbour's message of `tick` is the very one held or used for that tick (lockstep)."""
        if not self.lockstep:
            return False
        held = (self._frames if kind == "frames" else self._gait)[n].get(tick)
        if held is None:
            held = self._used[(kind, n)].get(tick)
        return held is not None and np.array_equal(held, value)

    def _on_frames(self, n: int, msg: Float64MultiArray) -> None:
        """A neighbour's frames and gait of one tick (one message)."""
        try:
            tick, pos, quat, g = walk_msgs.frames_arrays_of(msg)
            inputs.check_frames(pos, quat)
            frames, gait = walk_msgs.frames_from_arrays(pos, quat, g)
            if (self._is_repeat("frames", n, tick, frames) and self._is_repeat("gait", n, tick, gait)) \
                    or self._is_history(tick, self._next_tick - 1):
                return
            self._neighbour_window(self._frames[n], tick)
            inputs.check_gait(gait, self._n_cps())
        except ValueError as e:
            self.rejections.reject(names.frames(n), str(e))
            return
        self._frames[n][tick] = frames
        self._gait[n][tick] = gait

    def _on_plan(self, topic: str, msg) -> None:
        if self.rejections.accept_plan(self._plan, topic, msg):
            self._build_controller()

    def _build_controller(self) -> None:
        """The SegmentController, once every plan topic it needs is in (ConfigError for a plan that does not fit
        num_segments)."""
        if self.ctrl is not None or any(t not in self._plan for t in self._plan_needed):
            return
        ctrl, text = controller_from_plan(self.robot, self.s, self.S, self.pv, self._plan)
        if self._restore is not None:
            try:
                ctrl.restore(self._restore[1])
            except ValueError as e:
                raise ConfigError(f"parameter restore = {self.pv['restore']!r}: {e}") from None
            self._next_tick = self._restore[0] + 1
            self.get_logger().info(f"restored from the checkpoint of tick {self._restore[0]}: next tick "
                                   f"{self._next_tick}")
        self.ctrl = ctrl
        self.get_logger().info(text)

    def _resume(self) -> bool:
        """After a restart: once every reader of the commands and frames (the bridge, the neighbours, a
        recorder: as many as the previous process had, and any other the graph lists) is matched - at least the
        bridge, and at most RESUME_MATCH_WAIT s for the others -
        publish the checkpoint's answer again (its frames with the gait, and its command: a receiver that got them
        from the previous process takes them as the same message again, one that did not gets them now). True once
        done."""
        if self._resumed:
            return True
        if self._resume_wait is None:
            self._resume_wait = time.monotonic() + RESUME_MATCH_WAIT
        pubs = ((self.pub_cmd, names.joint_commands(self.s)), (self.pub_frames, names.frames(self.s)))
        had = self._restore[6]
        unmatched = [t for (p, t), n in zip(pubs, had)
                     if p.get_subscription_count() < max(int(n), len(self.get_subscriptions_info_by_topic(t)))]
        if self.pub_cmd.get_subscription_count() < 1 or (unmatched and time.monotonic() < self._resume_wait):
            return False
        if unmatched:
            self.get_logger().warning(f"resuming with readers of {', '.join(unmatched)} not matched after "
                                      f"{RESUME_MATCH_WAIT} s")
        k, _, q, frames, gait = self._restore[:5]
        t_ns = k * self.dt_ns
        self.pub_frames.publish(walk_msgs.frames_msg(frames, gait, k))
        self.pub_cmd.publish(walk_msgs.command_msg(self.s, self.joint_names, q, gait, t_ns))
        self._resumed = True
        self.get_logger().info(f"resumed: the answer of tick {k} published again; answering from tick {k + 1}")
        return True

    # -- the control step ------------------------------------------------------------------------------------
    def _ready(self, k: int) -> bool:
        if self.ctrl is None or k not in self._joints:
            return False
        if self.s == 1 and k not in self._imu:
            return False
        if self.s <= 2 and k not in self._perception:
            return False
        if self.lockstep and k > 0:
            return all((k - 1) in self._frames[n] and (k - 1) in self._gait[n] for n in self.neighbours)
        return True

    def poll(self) -> None:
        """Answer every tick whose inputs are complete (lockstep) or the newest one (real time)."""
        if not self.lockstep and self._joints:
            newest = max(self._joints)
            if newest >= self._next_tick:
                self._next_tick = newest
        while self._ready(self._next_tick):
            self._answer(self._next_tick)
            self._next_tick += 1
            self._waiting_since = None
        if self._joints and max(self._joints) >= self._next_tick and self.lockstep:
            now = time.monotonic()
            if self._waiting_since is None:
                self._waiting_since = now
            elif now - self._waiting_since > self.pv["neighbour_timeout"]:
                k = self._next_tick
                missing = [f"seg{n}" for n in self.neighbours
                           if (k - 1) not in self._frames[n] or (k - 1) not in self._gait[n]]
                what = f"neighbour(s) {', '.join(missing)} sent no frames/gait for tick {k - 1}" if missing else \
                    f"own sensors of tick {k} incomplete"
                raise NeighbourTimeout(f"segment {self.s}: {what} within neighbour_timeout = "
                                       f"{self.pv['neighbour_timeout']} s")

    def _neighbour_inputs(self, k: int) -> Dict[int, NeighbourMsg]:
        if self.lockstep:
            return lockstep_neighbours(k, self.dt_ns, self._frames, self._gait)
        out = {}
        for n in self.neighbours:
            tf = [t for t in self._frames[n] if t < k]
            tg = [t for t in self._gait[n] if t < k]
            if tf and tg:
                t = min(max(tf), max(tg))
                if t in self._frames[n] and t in self._gait[n]:
                    out[n] = NeighbourMsg(t=t * self.dt_ns * 1e-9, frames=self._frames[n][t],
                                          gait=self._gait[n][t])
        return out

    def _answer(self, k: int) -> None:
        def warn(text):
            self.get_logger().warning(text)
        out, (frames, cmd) = answer_tick(
            self.ctrl, self.s, self.joint_names, self.dt_ns, k, self._joints[k],
            self._imu.get(k), self._perception.get(k), self._neighbour_inputs(k), warn)
        for side, old, new, cp in out.diagnostics.transitions:
            self.get_logger().debug(f"tick {k}: leg {side} mode {old} -> {new} (C_{cp})")
        self.pub_frames.publish(frames)
        self.pub_cmd.publish(cmd)
        if self._ck_writer is not None:
            readers = [p.get_subscription_count() for p in (self.pub_cmd, self.pub_frames)]
            msg = walk_msgs.checkpoint_msg(k, self.ctrl.state(), out.q_target, out.frames, out.gait, self._pid, readers)
            self._ck_writer.write(k, self._pid, serialize_message(msg))
        self.ticks_done += 1
        # forget what is no longer needed
        for buf in (self._joints, self._imu, self._perception):
            for t in [t for t in buf if t <= k]:
                del buf[t]
        for n in self.neighbours:
            for kind, buf in (("frames", self._frames[n]), ("gait", self._gait[n])):
                used = self._used[(kind, n)]
                for t in [t for t in buf if t < k]:
                    used[t] = buf.pop(t)
                for t in [t for t in used if t < k - USED_TICKS]:
                    del used[t]

    def request_stop(self, signum) -> None:
        self._stop_signal = signum

    def run(self, executor) -> int:
        """Spin until stopped; with co-located peers (segment_indices) this node drives them too, on the same
        executor (one thread), each still its own node with its own topics."""
        nodes = [self] + self.peers
        for p in self.peers:
            executor.add_node(p)
        try:
            while self._stop_signal is None:
                executor.spin_once(timeout_sec=0.05)
                for n in nodes:
                    n._step_loop()
        except NeighbourTimeout as e:
            for n in nodes:
                if n.error is None and str(e).startswith(f"segment {n.s}:"):
                    n.error = str(e)
                    n.get_logger().error(n.error)
            return EXIT_TIMEOUT
        finally:
            for n in nodes:
                n.rejections.close()
                if n._ck_writer is not None:
                    n._ck_writer.close()
        for n in nodes:
            n.get_logger().info(f"stopped after {n.ticks_done} ticks"
                                + (f" ({n.ctrl.missing_cp_lookups} CP look-ups missed)" if n.ctrl else ""))
        return EXIT_OK

    def _step_loop(self) -> None:
        """One pass of the loop: connect, answer what is complete; NeighbourTimeout when the plan or the
        neighbours do not come."""
        if self._connect() and self._resume():
            self.poll()
        self.rejections.maybe_publish()
        if self.pub_cmd is None and self._plan_wait_expired():
            missing = [self._fq(t) for t in self._plan_needed if t not in self._plan]
            what = (f"no plan: {', '.join(missing)} not received" if self.ctrl is None
                    else f"neighbours {self.neighbours} not connected")
            raise NeighbourTimeout(f"segment {self.s}: {what} within plan_timeout = "
                                   f"{self.pv['plan_timeout']} s")

    def close(self) -> None:
        """Destroy the co-located peers (this node is destroyed by node_main)."""
        for p in self.peers:
            p.destroy_node()
        self.peers = []

    def _plan_wait_expired(self) -> bool:
        if not hasattr(self, "_t_start"):
            self._t_start = time.monotonic()
        return time.monotonic() - self._t_start > self.pv["plan_timeout"]


USAGE = params.usage("fcp-segment", SUMMARY, PARAMS, [
    "  use_sim_time       optional, default false: a segment's time is the tick of its inputs' stamps (true only",
    "                     adds rclpy's /clock subscription, one more message a tick)",
    "Exit codes: 0 stopped, 2 bad parameter, 3 a neighbour or the plan timed out."])


def main(argv=None) -> int:
    return node_main.node_main(argv, "fcp-segment", USAGE, make_segment_nodes,
                                exit_config=EXIT_CONFIG, exit_error=EXIT_ERROR)


if __name__ == "__main__":
    sys.exit(main())

"""The launcher's own node: the bridge's status, the latest ground-truth bodies, the planner's /plan/initial_u,
the segments' latest checkpoints (their files), the idle publishers that announce the walk's topics to the
recorder, and the bridge's start gate."""
import os
import time
from typing import Dict, List, Optional

import numpy as np
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from fcp_common import checkpoint_file, names
from fcp_common.ros import catalogue, walk_msgs

from ..rosutil import make_executor

_STATUS, _BODIES, _INITIAL_U, _START = (catalogue.topic(t) for t in (
    names.BRIDGE_STATUS, names.GROUND_TRUTH_BODIES, names.PLAN_INITIAL_U, names.BRIDGE_START))


class Monitor:
    """The launcher's own node: the bridge status, the latest ground-truth body positions, /plan/initial_u; and the
    idle 'announce' publishers of step 5. Call listen() once the run's sink is known."""

    def __init__(self, context=None, namespace: str = "/"):
        self.node = rclpy.create_node("fcp_walk", namespace=namespace, context=context,
                                      start_parameter_services=False)
        self.executor = make_executor("events", context=context)
        self.executor.add_node(self.node)
        self.final_status: Optional[dict] = None
        self.first_running_wall: Optional[float] = None
        self._status_raw: Optional[tuple] = None    # (bytes, time.monotonic() at arrival) of the latest status
        self._status_parsed = (None, None)           # (the raw tuple parsed last, its dict)
        self._bodies_raw: Optional[bytes] = None     # the latest /ground_truth/bodies, deserialized on demand
        self.initial_u: Optional[List[float]] = None
        self._announce = []
        self._gate = None
        self._ck_paths: Dict[int, str] = {}         # s -> the checkpoint file of segment s (watch_checkpoints)
        self.node.create_subscription(_INITIAL_U.type, _INITIAL_U.name, self._on_initial_u, _INITIAL_U.qos)

    def listen(self, own: bool = True) -> None:
        """Where the status and the ground truth come from: with own, subscriptions of this node; without,
        :meth:`feed` (the recorder's tap: the recorder subscribes to them anyway, and a second subscription in this
        process would cost a second delivery of every message). The checkpoints: watch_checkpoints."""
        if own:
            latest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            for t, qos in ((_STATUS, _STATUS.qos), (_BODIES, latest)):
                self.node.create_subscription(t.type, t.name, lambda data, n=t.name: self.feed(n, data), qos,
                                              raw=True)

    def feed(self, topic: str, data, log_time_ns: int = 0) -> None:
        """One message (CDR bytes) of the run, by its relative or canonical name; keeps the latest of the status
        and the ground-truth bodies (cheap: the parsing happens when they are read)."""
        topic = names.relative(topic)
        if topic == _STATUS.name:
            self._status_raw = (bytes(data), time.monotonic())
        elif topic == _BODIES.name:
            self._bodies_raw = bytes(data)

    @property
    def status(self) -> Optional[dict]:
        """The bridge's latest status (walk_msgs.bridge_status of /diagnostics), or None before the first."""
        raw = self._status_raw
        if raw is None:
            return None
        if self._status_parsed[0] is raw:
            return self._status_parsed[1]
        d = walk_msgs.bridge_status(deserialize_message(raw[0], _STATUS.type))
        if not isinstance(d, dict):
            d = self._status_parsed[1]              # not a status of ours: keep the last good one
        else:
            if d.get("state") == "running" and self.first_running_wall is None:
                self.first_running_wall = raw[1]
            if d.get("state") in ("done", "stopped", "error"):
                self.final_status = d
        self._status_parsed = (raw, d)
        return d

    @property
    def bodies(self):
        """(stamp [s], positions (S, 3)) of the latest /ground_truth/bodies, or None."""
        if self._bodies_raw is None:
            return None
        msg = deserialize_message(self._bodies_raw, _BODIES.type)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        return t, np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses]).reshape(-1, 3)

    def watch_checkpoints(self, S: int, directory: str) -> None:
        """Where the checkpoints of segments s = 1 .. S are: the files DIR/segS.ckpt that the segment processes
        write after every tick (`checkpoint_dir`, fcp_common.checkpoint_file). A file, not a topic: the launcher
        reads it only when it judges or restarts a process, and the newest checkpoint is always the segment's own
        last write (from a topic, 10 deliveries a tick at S = 10, and a lagging subscriber's latest could be ticks
        old)."""
        self._ck_paths = {s: os.path.join(directory, checkpoint_file.file_name(s)) for s in range(1, S + 1)}

    def checkpoint(self, s: int) -> Optional[checkpoint_file.Checkpoint]:
        """Segment s's newest checkpoint (tick, pid of the writing process, the serialized checkpoint message), or
        None before its first."""
        path = self._ck_paths.get(s)
        return checkpoint_file.read(path) if path else None

    def checkpoints(self, s: int) -> List[checkpoint_file.Checkpoint]:
        """Segment s's valid checkpoints (its file's two slots), oldest first; [] before its first."""
        path = self._ck_paths.get(s)
        return checkpoint_file.read_all(path) if path else []

    def checkpoint_source(self, s: int) -> tuple:
        """(tick, pid of the writing process) of segment s's latest checkpoint; (None, None) before its first."""
        c = self.checkpoint(s)
        return (None, None) if c is None else (c.tick, c.pid)

    def _on_initial_u(self, msg) -> None:
        self.initial_u = [float(v) for v in msg.data]

    def spin(self, duration: float = 0.05) -> None:
        """Handle the node's events for `duration` s. (EventsExecutor.spin_once returns after each event; without a
        tap the status and ground truth arrive ~100 times a second at S = 10, and the launcher shares its GIL with
        the recorder: callbacks stay trivial and everything else runs once per slice.)"""
        end = time.monotonic() + duration
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=left)

    def announce(self, topics: Dict[str, tuple]) -> None:
        """Idle publishers {topic: (msg type, qos)}: they make the topics known to the recorder's discovery."""
        for topic, (msg_type, qos) in topics.items():
            self._announce.append(self.node.create_publisher(msg_type, topic, qos))

    def has_publishers(self, topics) -> bool:
        """True when this process knows a publisher (not its own) on every topic."""
        me = self.node.get_name()
        for t in topics:
            if not any(i.node_name != me for i in self.node.get_publishers_info_by_topic(t)):
                return False
        return True

    def open_gate(self) -> None:
        """Latched message on /bridge/start: the bridge starts ticking."""
        self._gate = self.node.create_publisher(_START.type, _START.name, _START.qos)
        self._gate.publish(_START.type())

    def withdraw(self) -> None:
        """Remove the idle publishers of announce()."""
        for pub in self._announce:
            self.node.destroy_publisher(pub)
        self._announce = []

    def close(self) -> None:
        """Shut the executor down and destroy the node."""
        try:
            self.executor.remove_node(self.node)
            self.executor.shutdown()
        except Exception:  # noqa: BLE001 - the context may be shut down already
            pass
        self.node.destroy_node()

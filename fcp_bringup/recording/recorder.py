"""The recorder: every topic of the live graph (or the ones given) into an MCAP file that is a rosbag2 bag.

In-process (the launcher)::

    rec = Recorder(out_dir, context=ctx)      # topics=None: all topics, new ones as they appear
    rec.start()                               # own node + EventsExecutor on a daemon thread
    rec.wait_for_topics([...], timeout=10)    # subscribed and matched before the walk starts
    ...
    stored_meta = rec.close(meta)             # meta + {"recorder": drop report} is stored in the bag

Standalone: ``fcp-record --out DIR [topics ...]``; SIGINT/SIGTERM finish and index the file, ``--meta FILE``
stores a run description (JSON) read at close, ``--report FILE`` writes what was stored (incl. the drop report),
``--reindex BAG`` repairs a file whose recorder was killed.

What is written (see fcp_bringup.recording.bag): DIR/walk.mcap (profile ros2, zstd chunks, summary, indexes, log time =
receive time, publish time = send time; for a tap file's records both the publisher's time) and DIR/metadata.yaml.
The recorder also writes, for viewers,
``names.PLAN_MARKERS`` (the plan as a MarkerArray, whenever the plan arrives) and, at close,
``names.metrics_errors(s)`` (per-sample errors from ground truth, fcp_bringup.analysis.geometry, see names.py),
and the frames a viewer draws the robot with (fcp_bringup.viewer.frames): ``/tf`` (world -> segN_body from
ground truth, body -> leg links from the joint states, at most TF_RATE a second of sim time), ``/tf_static``
(feet, IMU) and one ``/joint_states`` with every joint per tick; their types and QoS are the catalogue's
(fcp_common.ros.catalogue.recorder_topics). ``/robot_description`` is the bridge's, recorded as it came.
Tap files (``add_taps``, fcp_common.tap_file): the processes fcp-walk starts (the bridge, the segments) append what
they publish to their own tap files; the recorder reads those files every TAP_PERIOD s instead of subscribing to
their topics (a DDS delivery costs the recording process ~0.3 ms of CPU, README "Speed"), and writes each record as
it would a received message (log time = publish time = the publisher's wall time when it published). It subscribes
to every other topic as before.
A ``tap`` (callable(topic, data, log_time_ns)) sees every message the recorder receives, before it is written
(and after a write error too): fcp-walk's monitor (the bridge's status, ground truth) and the live view
(fcp_bringup.viewer.live) feed on it, so they add no subscription to the graph.

Drops: every message carries the publisher's sequence number; on a topic with one publisher the recorder counts
the numbers missing up to the last message it got (also those sent before it was subscribed: ``missed_at_start``).
On a latched topic (catalogue QoS depth 1: the bridge's status) a newer message replaces
the one not yet taken by design - only the latest counts - so its gaps are reported as ``superseded_per_topic``,
not as dropped.
``drop_report(published)`` compares instead with the counts a caller knows were published ({topic: n}).
"""
import argparse
import json
import os
import signal
import sys
import threading
import time
from typing import Dict, Iterable, List, Optional

import numpy as np
import rclpy

from fcp_common import names, tap_file
from fcp_common.ros import catalogue, cdr, node_main

from .. import exitcodes
from ..analysis.geometry import pose_errors, resolve_u_end, trajectory
from ..analysis.series import SeriesBuilder, pose_arrays
from ..rosutil import SpinThread, deserialize, make_executor, split_ros_args, wait_until
from ..viewer.frames import body_transforms, joint_transforms, static_transforms
from .bag import DEFAULT_MCAP_FILE, FCP_META_RECORD, BagError, BagWriter, dds_padded, offered_qos_dict, reindex
from .markers import plan_markers_from_bytes
from .tf_msgs import serialize_tf
from .topic_follower import TopicFollower, topic_regex

TF_RATE = 25.0                # [1/s of sim time] /tf samples at most this often (a viewer's frame rate)
TAP_PERIOD = 0.02             # [s wall] the tap files are read this often
_JOINT_STATE_TOPICS = {names.joint_states(s): s for s in range(1, names.MAX_SEGMENTS + 1)}


class _SeqTrack:
    """Publisher sequence numbers seen on one topic."""
    __slots__ = ("first", "last", "n", "consistent")

    def __init__(self):
        self.first = None
        self.last = None
        self.n = 0
        self.consistent = True

    def add(self, seq) -> None:
        if seq is None or seq <= 0:
            self.consistent = False
            return
        if self.first is None:
            self.first = self.last = seq
        elif seq > self.last:
            self.last = seq
        else:
            self.consistent = False          # a second publisher, or a reordering: gaps unknown
        self.n += 1

    def gaps(self) -> Optional[int]:
        if not self.consistent or self.first is None:
            return None
        return (self.last - self.first + 1) - self.n


class Recorder:
    """Records the ROS graph into out_dir (a rosbag2 bag: walk.mcap + metadata.yaml).

    Parameters: out_dir; topics (names or regular expressions; None = every topic); exclude (regular
    expressions); context (rclpy Context; default the global one, which must be initialised); node_name;
    file_name (.mcap); depth (subscription history, >= 1); discovery_period [s] (> 0); markers (write the plan
    as names.PLAN_MARKERS); derived_errors (write names.metrics_errors(s) at close); chunk_size [bytes];
    flush_period [s] (a SIGKILL loses at most this much); overwrite (an existing bag in out_dir); namespace (the
    robot's: only its topics are recorded, under their canonical names, fcp_common.names; None = the node's own
    namespace, "/" unless remapped, which records every topic of the graph).
    """

    def __init__(self, out_dir: str, topics: Optional[Iterable[str]] = None, *, exclude: Iterable[str] = (),
                 context=None, node_name: str = "fcp_recorder", file_name: str = DEFAULT_MCAP_FILE,
                 depth: int = 1000, discovery_period: float = 0.2, markers: bool = True,
                 derived_errors: bool = True, chunk_size: int = 1 << 20, flush_period: float = 1.0,
                 overwrite: bool = False, namespace: Optional[str] = None, frames: bool = True, tap=None):
        self.out_dir = out_dir
        self._include = topic_regex(topics) if topics is not None else None
        excl = list(exclude)
        if frames:
            excl += [names.TF, names.TF_STATIC, names.JOINT_STATES]     # written by the recorder itself
        if markers:
            excl.append(names.PLAN_MARKERS)          # the recorder writes this one itself
        self._exclude = topic_regex(excl)
        self.context = context
        self.node_name = node_name
        self.namespace = namespace
        self.depth = depth
        self.discovery_period = discovery_period
        self.markers = markers
        self.derived_errors = derived_errors
        self.frames = frames
        self.tap = tap
        self.writer = BagWriter(out_dir, file_name, chunk_size=chunk_size, flush_period=flush_period,
                                overwrite=overwrite)
        self.path = self.writer.path
        self.node = None
        self.follower: Optional[TopicFollower] = None
        self._spin: Optional[SpinThread] = None
        self._executor = None
        self._lock = threading.Lock()
        self._counts: Dict[str, int] = {}
        self._seq: Dict[str, _SeqTrack] = {}
        self._plan: Dict[str, bytes] = {}
        self._bodies: List = []                     # (log_time, data) for the derived errors and /tf
        self._joints: List = []                     # (segment, data) of /segN/joint_states for /tf
        self._closed = False
        self._stored_meta = None
        self.failure: Optional[dict] = None         # the first write error (disk full, I/O error): recording stops
        self.wall_start_ns = time.time_ns()
        self.wall_end_ns = None
        self._taps: List[tap_file.TapReader] = []
        self._tapped: set = set()                   # relative names of the topics the taps carry
        self._tap_polls = 0                         # polls of the tap files completed (sync_taps)
        self._tap_topics = catalogue.walk_topics(names.MAX_SEGMENTS)

    def add_taps(self, paths: Iterable[str], topics: Iterable[str]) -> None:
        """Read the tap files `paths` (fcp_common.tap_file; they need not exist yet) instead of subscribing to
        `topics` (walk topics, relative names: what the processes writing those files publish). Before start()."""
        if self.node is not None:
            raise RuntimeError("add_taps() after start()")
        self._taps += [tap_file.TapReader(p) for p in paths]
        self._tapped.update(names.relative(t) for t in topics)

    def _poll_taps(self) -> int:
        """Write what the tap files gained since the last poll; returns the number of messages."""
        n = 0
        for reader in self._taps:
            try:
                records = reader.poll()
            except OSError as exc:
                if self.node is not None:
                    self.node.get_logger().warning(f"tap {reader.path}: {exc}")
                continue
            for r in records:
                entry = self._tap_topics.get(r.topic)
                if entry is None:
                    continue                         # not a walk topic: not written by our processes
                try:
                    data = cdr.canonical(r.data, entry.type)   # the bytes DDS carries for the message
                except cdr.CdrError as exc:
                    if self.node is not None:
                        self.node.get_logger().warning(f"tap {reader.path}: {r.topic} #{r.seq}: {exc}; skipped")
                    continue
                self.write_message(r.topic, entry.type_name, entry.qos, dds_padded(data), r.log_time_ns,
                                   r.log_time_ns, r.seq)
                n += 1
        self._tap_polls += 1
        return n

    def sync_taps(self, timeout: float = 5.0) -> bool:
        """Wait until the spinning recorder has read the tap files once from start to end after this call (what the
        processes wrote before it is then recorded and seen by the `tap` callback: a bridge's final status, which
        no subscriber acknowledges); False after `timeout` s or when nothing polls them."""
        if not self._taps or self._spin is None:
            return False
        return wait_until(lambda n0=self._tap_polls: self._tap_polls >= n0 + 2, timeout, period=0.005)

    # -- life cycle --------------------------------------------------------------------------------------------
    def start(self, spin: bool = True, executor: str = "events") -> "Recorder":
        """Create the node and its subscriptions; with spin, spin it on a daemon thread."""
        if self.node is not None:
            return self
        kw = {"namespace": self.namespace} if self.namespace is not None else {}
        self.node = rclpy.create_node(self.node_name, context=self.context,
                                      start_parameter_services=False, **kw)
        self.follower = TopicFollower(self.node, self.selects, self._on_message, self._on_topic,
                                      depth=self.depth, period=self.discovery_period,
                                      namespace=self.node.get_namespace())
        self.node.create_timer(0.25, self._maybe_flush)
        if self._taps:
            self.node.create_timer(TAP_PERIOD, self._poll_taps)
        if spin:
            self._spin = SpinThread(self.node, executor, context=self.context, name="fcp_recorder")
        else:
            self._executor = make_executor(executor, context=self.context)
            self._executor.add_node(self.node)
        self.node.get_logger().info(f"recording to {self.path}")
        return self

    def _maybe_flush(self) -> None:
        if self.failure is not None:
            return
        try:
            self.writer.maybe_flush()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """A write failed: record nothing more (what is in complete chunks stays readable with recover)."""
        if self.failure is not None:
            return
        self.failure = {"error": f"{exc.strerror or exc}", "errno": exc.errno, "path": self.path,
                        "at_unix_s": round(time.time(), 3), "messages_before": int(sum(self._counts.values()))}
        if self.node is not None:
            self.node.get_logger().error(f"recording failed: {self.path}: {exc}; nothing more is recorded")

    def spin_once(self, timeout_sec: float = 0.1) -> None:
        """One executor step (when started with spin=False)."""
        self._executor.spin_once(timeout_sec=timeout_sec)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # -- selection and callbacks --------------------------------------------------------------------------------
    def selects(self, topic: str, type_name: str = "") -> bool:
        """The recorder takes `topic` (a walk name relative to its namespace, a leading "/" ignored): not excluded,
        and included when `topics` was given."""
        topic = topic[1:] if topic.startswith("/") else topic
        if topic in self._tapped:
            return False                             # read from a tap file (add_taps)
        if self._exclude is not None and self._exclude.match(topic):
            return False
        if self._include is not None:
            return bool(self._include.match(topic))
        return True

    def _on_topic(self, topic, type_name, offered, type_hash) -> None:
        self.writer.add_topic(topic, type_name, offered, type_hash)
        with self._lock:
            self._counts.setdefault(topic, 0)
            self._seq.setdefault(topic, _SeqTrack())

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        if self._closed:
            return
        recv = int(info.get("received_timestamp") or 0) or time.time_ns()
        sent = int(info.get("source_timestamp") or 0) or recv
        seq = info.get("publication_sequence_number")
        if self.tap is not None:
            try:
                self.tap(topic, data, recv)
            except Exception:  # noqa: BLE001 - a viewer must never cost the recording
                pass
        if self.failure is not None:
            return
        try:
            self.writer.write(topic, data, recv, sent, seq or 0)
        except BagError:
            return                                   # closed meanwhile
        except OSError as exc:                       # disk full, I/O error
            self._fail(exc)
            return
        with self._lock:
            self._counts[topic] = self._counts.get(topic, 0) + 1
            self._seq.setdefault(topic, _SeqTrack()).add(seq)
        if topic in (names.PLAN_CONTACT_POINTS, names.PLAN_TRAJECTORY):
            self._plan[topic] = bytes(data)
            if self.markers:
                self._write_markers(recv)
        elif topic == names.GROUND_TRUTH_BODIES and (self.derived_errors or self.frames):
            self._bodies.append((recv, bytes(data)))
        elif self.frames and topic in _JOINT_STATE_TOPICS:
            self._joints.append((_JOINT_STATE_TOPICS[topic], bytes(data)))

    def write_message(self, topic: str, type_name: str, qos, data: bytes, recv_ns: int, sent_ns: int,
                      seq: int) -> None:
        """Record a message that did not come through a subscription (the in-process walk,
        fcp_bringup.inprocess): the topic is announced with its type and QoS on first use, then the message goes
        the way a received one goes (counts, sequence numbers, plan markers, derived errors)."""
        if topic not in self.writer.topics:
            self._on_topic(topic, type_name, [offered_qos_dict(qos)], None)
        self._on_message(topic, data, {"received_timestamp": recv_ns, "source_timestamp": sent_ns,
                                       "publication_sequence_number": seq})

    def _add_derived_topic(self, topic: str, S: int = names.MAX_SEGMENTS):
        """Announce a topic the recorder writes itself, with its catalogue type and QoS; returns the entry."""
        entry = catalogue.topic(topic, S)
        self.writer.add_topic(topic, entry.type_name, [offered_qos_dict(entry.qos)])   # tf2_msgs: bag.py via rosbags
        return entry

    def _write_markers(self, log_time: int) -> None:
        try:
            ma = plan_markers_from_bytes(self._plan.get(names.PLAN_CONTACT_POINTS),
                                         self._plan.get(names.PLAN_TRAJECTORY))
        except Exception as exc:  # noqa: BLE001 - a bad plan message must not stop the recording
            self.node.get_logger().warning(f"could not build {names.PLAN_MARKERS}: {exc}")
            return
        self._add_derived_topic(names.PLAN_MARKERS)
        self.writer.write(names.PLAN_MARKERS, dds_padded(cdr.serialize(ma)), log_time, log_time)

    # -- status ---------------------------------------------------------------------------------------------
    def wait_for_topics(self, topics: Iterable[str], timeout: float = 10.0) -> bool:
        """Wait until every topic in `topics` is subscribed and matched to a publisher; False on timeout."""
        topics = list(topics)
        ok = wait_until(lambda: self.follower.matched(topics), timeout)
        if not ok:
            missing = [t for t in topics if t not in self.follower.subscriptions]
            self.node.get_logger().warning(f"after {timeout} s not subscribed to: {missing}")
        return ok

    def counts(self) -> Dict[str, int]:
        """Messages received (and written) per topic so far."""
        with self._lock:
            return dict(self._counts)

    def drop_report(self, published: Optional[Dict[str, int]] = None) -> dict:
        """What the recorder missed. With `published` ({topic: messages published}), dropped = sum over those
        topics of max(0, published - received); without it, from the publishers' sequence numbers: the gaps
        up to the last message received, i.e. also the messages sent before the first one received (topics
        with more than one publisher cannot be checked that way and are listed as unverified).
        ``missed_at_start`` shows that part per topic: messages published before the recorder was subscribed -
        start the walk only after wait_for_topics()."""
        with self._lock:
            counts = dict(self._counts)
            seqs = {t: (s.gaps(), s.consistent) for t, s in self._seq.items()}
            before = {t: s.first - 1 for t, s in self._seq.items()
                      if s.consistent and s.first is not None and s.first > 1}
        dropped, per, superseded = 0, {}, {}
        unverified = []
        walk = catalogue.walk_topics(names.MAX_SEGMENTS)
        if published is not None:
            method = "published_counts"
            for t, n in sorted(published.items()):
                d = max(0, int(n) - counts.get(t, 0))
                if d:
                    per[t] = d
                dropped += d
        else:
            method = "sequence_numbers"
            for t in sorted(counts):
                g, ok = seqs.get(t, (None, False))
                if g is None:
                    if counts[t] > 1 or not ok:
                        unverified.append(t)
                    continue
                g += before.get(t, 0)
                if g and t in walk and walk[t].latched:
                    superseded[t] = g
                    continue
                if g:
                    per[t] = g
                dropped += g
        return {"dropped": int(dropped), "received": int(sum(counts.values())), "topics": len(counts),
                "method": method, "dropped_per_topic": per, "superseded_per_topic": superseded,
                "unverified_topics": unverified,
                "missed_at_start": {t: int(n) for t, n in sorted(before.items())}}

    def dropped(self, published: Optional[Dict[str, int]] = None) -> int:
        """recorder.dropped of metrics.json (see drop_report)."""
        return self.drop_report(published)["dropped"]

    # -- closing --------------------------------------------------------------------------------------------
    def drain(self, quiet: float = 0.5, timeout: float = 10.0) -> int:
        """Once the publishers are gone: wait until no message has arrived for `quiet` s (at most `timeout` s), so
        that what a lagging recorder still has queued is written before close(). Returns the messages taken
        meanwhile."""
        n0 = last_n = sum(self.counts().values())
        t_last = time.monotonic()
        end = t_last + timeout
        while self.failure is None and time.monotonic() < end:
            time.sleep(0.05)
            n = sum(self.counts().values())
            if n != last_n:
                last_n, t_last = n, time.monotonic()
            elif time.monotonic() - t_last >= quiet:
                break
        return last_n - n0

    def stop(self) -> None:
        """Stop receiving (the subscriptions stay, messages are ignored); the file stays open."""
        if self._spin is not None:
            self._spin.stop()
            self._spin = None
        if not self._closed:
            while self._taps and self._poll_taps():  # what the tap files still hold
                pass
            for reader in self._taps:
                reader.close()
        self._closed = True
        if self.wall_end_ns is None:
            self.wall_end_ns = time.time_ns()

    def close(self, meta: Optional[dict] = None, published: Optional[Dict[str, int]] = None) -> dict:
        """Stop, write the derived viewer topics, the run description (meta + "recorder" drop report, as the MCAP
        metadata record "fcp_walker"), the rosbag2 record, summary and metadata.yaml. Returns the stored meta
        (use it for the live metrics so that fcp-metrics on the bag gives the same JSON). Idempotent."""
        if self._stored_meta is not None:
            return self._stored_meta
        self.stop()
        report = self.drop_report(published)
        report["wall_time_s"] = round((self.wall_end_ns - self.wall_start_ns) * 1e-9, 6)
        stored = dict(meta or {})
        stored.setdefault("recorder", {k: report[k] for k in ("dropped", "received", "topics", "method",
                                                              "dropped_per_topic", "superseded_per_topic",
                                                              "unverified_topics", "missed_at_start")})
        if self.failure is not None:
            stored["recorder_failure"] = dict(self.failure)
            try:
                self.writer.close()
            except Exception:  # noqa: BLE001 - the file cannot be finished: its complete chunks stay readable
                try:
                    self.writer._file.close()
                except Exception:  # noqa: BLE001
                    pass
            self._close_node(report)
            self._stored_meta = stored
            return stored
        if self.derived_errors:
            try:
                self._write_derived_errors(stored)
            except Exception as exc:  # noqa: BLE001 - viewer extras must never cost the recording
                if self.node is not None:
                    self.node.get_logger().warning(f"derived error topics not written: {exc}")
        if self.frames:
            try:
                self._write_frames(stored)
            except Exception as exc:  # noqa: BLE001 - viewer extras must never cost the recording
                if self.node is not None:
                    self.node.get_logger().warning(f"/tf and /joint_states not written: {exc}")
        self.writer.add_metadata(FCP_META_RECORD, {"meta": json.dumps(stored, sort_keys=True),
                                                   "recording": json.dumps(report, sort_keys=True)})
        bag_meta = self.writer.close()
        self._close_node(report, bag_meta)
        self._stored_meta = stored
        return stored

    def _close_node(self, report: dict, bag_meta: Optional[dict] = None) -> None:
        if self.node is not None:
            # the context may already be shut down (the caller's Ctrl-C): the file is closed either way
            try:
                if bag_meta is not None:
                    self.node.get_logger().info(
                        f"closed {self.path}: {bag_meta['message_count']} messages on "
                        f"{len(bag_meta['topics_with_message_count'])} topics, dropped {report['dropped']} "
                        f"({report['method']})")
                if self._executor is not None:
                    self._executor.remove_node(self.node)
                    self._executor.shutdown()
                self.node.destroy_node()
            except Exception:  # noqa: BLE001
                pass
            self.node = None

    def _write_derived_errors(self, meta: dict) -> None:
        """names.metrics_errors(s) of every recorded ground-truth sample, at its log time."""
        traj = self._plan.get(names.PLAN_TRAJECTORY)
        if not traj or not self._bodies:
            return
        b = SeriesBuilder()
        b.add_raw(names.PLAN_TRAJECTORY, traj)
        series = b.build()
        u_end = resolve_u_end(series, meta)
        if u_end is None or len(series.traj) < 2:
            return
        f = trajectory(series, u_end)
        bodies_type = catalogue.topic(names.GROUND_TRUTH_BODIES).type_name
        msgs = [(lt, deserialize(d, bodies_type)) for lt, d in self._bodies]
        S = max(len(m.poses) for _, m in msgs)
        msgs = [(lt, m) for lt, m in msgs if len(m.poses) == S]
        stamps = [m.header.stamp for _, m in msgs]
        msgs = [(lt, pose_arrays(m)) for lt, m in msgs]
        pos = np.array([p for _, (p, _) in msgs])
        quat = np.array([q for _, (_, q) in msgs])
        u, dist, ori, tilt, on = pose_errors(f, pos, quat)
        entries = [self._add_derived_topic(names.metrics_errors(s), S) for s in range(1, S + 1)]
        self._add_derived_topic(names.METRICS_TAIL_ERRORS, S)
        fields = list(names.METRICS_ERRORS_FIELDS)
        zeros = [0.0] * len(fields)
        for i, (lt, _) in enumerate(msgs):
            for s in range(1, S + 1):
                j = s - 1
                out = entries[j].type()
                out.header.stamp = stamps[i]
                out.header.frame_id = names.WORLD_FRAME
                out.name = fields
                out.position = [float(u[i, j]), float(dist[i, j]), float(ori[i, j]), float(tilt[i, j]),
                                1.0 if on[i, j] else 0.0]
                out.velocity = out.effort = zeros           # see names.metrics_errors
                data = dds_padded(cdr.serialize(out))
                self.writer.write(names.metrics_errors(s), data, lt, lt)
                if s == S:
                    self.writer.write(names.METRICS_TAIL_ERRORS, data, lt, lt)

    def _write_frames(self, meta: dict) -> None:
        """/tf_static once, /joint_states (every joint) for every tick with every segment's joint state, and /tf
        (bodies from ground truth, legs and intersegment links from those joints) at most TF_RATE a second, each
        at the log time of the tick's ground truth."""
        if not self._bodies:
            return
        from fcp_common.robot import load_robot
        js_entry = catalogue.topic(names.JOINT_STATES)
        js_type = js_entry.type
        body_type = catalogue.topic(names.GROUND_TRUTH_BODIES).type_name
        joints: Dict[int, Dict[str, tuple]] = {}          # stamp [ns] -> {joint: (angle, velocity, effort)}
        seen: Dict[int, set] = {}
        for s, data in self._joints:
            m = deserialize(data, js_entry.type_name)
            st = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            n = len(m.name)
            vel = list(m.velocity) if len(m.velocity) == n else [0.0] * n
            eff = list(m.effort) if len(m.effort) == n else [0.0] * n
            joints.setdefault(st, {}).update(zip(m.name, zip(m.position, vel, eff)))
            seen.setdefault(st, set()).add(s)
        msgs = [(lt, deserialize(d, body_type)) for lt, d in self._bodies]
        S = max(len(m.poses) for _, m in msgs)
        if S < names.MIN_SEGMENTS:
            return
        robot = load_robot(segments=S)
        for topic in (names.TF, names.TF_STATIC, names.JOINT_STATES):
            self._add_derived_topic(topic, S)
        first = min(lt for lt, _ in msgs)
        data = dds_padded(serialize_tf(static_transforms(robot, S), 0))
        self.writer.write(names.TF_STATIC, data, first, first)
        order = [n for s in range(1, S + 1) for n in names.segment_joint_names(s)]
        period_ns = int(round(1e9 / TF_RATE))
        next_tf = None
        for lt, m in sorted(msgs, key=lambda x: x[0]):
            if len(m.poses) != S:
                continue
            st = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            q = joints.get(st, {})
            if len(seen.get(st, ())) == S:
                out = js_type()
                out.header.stamp = m.header.stamp
                out.name = order
                # velocity and effort too: an empty float64 sequence after the positions is CDR that rosbags
                # (0.11) misreads (it aligns the empty sequence)
                out.position = [float(q[n][0]) for n in order]
                out.velocity = [float(q[n][1]) for n in order]
                out.effort = [float(q[n][2]) for n in order]
                self.writer.write(names.JOINT_STATES, dds_padded(cdr.serialize(out)), lt, lt)
            if next_tf is not None and st < next_tf:
                continue
            next_tf = st + period_ns - period_ns // 10        # tolerate stamps a little early
            pos, quat = pose_arrays(m)
            tfs = body_transforms(pos, quat) + joint_transforms(robot, S, {k: float(v[0]) for k, v in q.items()})
            self.writer.write(names.TF, dds_padded(serialize_tf(tfs, st)), lt, lt)


# --- command line ----------------------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fcp-record",
        description="Record ROS 2 topics into DIR/walk.mcap + DIR/metadata.yaml (a rosbag2 MCAP bag). "
                    "Ctrl-C or SIGTERM finishes and indexes the file.")
    p.add_argument("topics", nargs="*", help="topics (names or regular expressions); default: all topics, "
                                              "including ones that appear later")
    p.add_argument("--out", help="bag directory to create (required unless --reindex)")
    p.add_argument("--exclude", action="append", default=[], metavar="REGEX", help="topics not to record")
    p.add_argument("--meta", metavar="FILE", help="JSON run description, read at close and stored in the bag")
    p.add_argument("--report", metavar="FILE", help="write the stored run description (with the recorder's "
                                                    "drop report) to this JSON file at close")
    p.add_argument("--duration", type=float, metavar="SECONDS", help="stop after this many wall seconds (> 0)")
    p.add_argument("--depth", type=int, default=1000, help="subscription history depth (>= 1, default 1000)")
    p.add_argument("--flush-period", type=float, default=1.0, metavar="SECONDS",
                   help="close a chunk at least this often (> 0, default 1.0): what a SIGKILL can lose")
    p.add_argument("--executor", choices=("events", "single"), default="events",
                   help="rclpy executor: the EventsExecutor (default; ~2x the message rate) or the "
                        "SingleThreadedExecutor")
    p.add_argument("--no-markers", action="store_true", help=f"do not write {names.PLAN_MARKERS}")
    p.add_argument("--no-derived", action="store_true", help="do not write /metrics/segN/errors at close")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag in --out")
    p.add_argument("--reindex", metavar="BAG", help="rewrite a truncated bag (recorder killed) into a complete "
                                                    "one (the original is kept as *.mcap.truncated) and exit")
    return p


def main(argv: Optional[List[str]] = None) -> int:
    argv, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    parser = _parser()
    args = parser.parse_args(argv)
    if args.reindex:
        try:
            meta = reindex(args.reindex)
        except BagError as exc:
            print(f"fcp-record: {exc}", file=sys.stderr)
            return exitcodes.USAGE
        except OSError as exc:
            print(f"fcp-record: --reindex {args.reindex}: {exc}", file=sys.stderr)
            return exitcodes.USAGE
        print(f"fcp-record: reindexed {args.reindex}: {meta['message_count']} messages on "
              f"{len(meta['topics_with_message_count'])} topics", file=sys.stderr)
        return 0
    if not args.out:
        parser.error("--out DIR is required (the bag directory to create)")
    if args.duration is not None and not args.duration > 0:
        parser.error(f"--duration {args.duration}: must be > 0 seconds")
    if args.depth < 1:
        parser.error(f"--depth {args.depth}: must be >= 1")
    if not args.flush_period > 0:
        parser.error(f"--flush-period {args.flush_period}: must be > 0 seconds")

    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    with node_main.startup_deadline(exitcodes.FAILED):
        rclpy.init(args=["fcp-record"] + ros_args,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    code = exitcodes.FAILED
    try:
        code = _record(args, stop)
    finally:
        # DDS last, once the bag and the report are closed, under exit_guard's deadline (node_main.close_rclpy)
        node_main.close_rclpy(code)
    return code


def _record(args, stop: threading.Event) -> int:
    """Record once rclpy is up, until the duration, a signal or a failure; the exit code."""
    try:
        rec = Recorder(args.out, args.topics or None, exclude=args.exclude, depth=args.depth,
                       markers=not args.no_markers, derived_errors=not args.no_derived,
                       flush_period=args.flush_period, overwrite=args.overwrite)
    except (BagError, ValueError, OSError) as exc:
        print(f"fcp-record: {exc}", file=sys.stderr)
        return 2
    rec.start(spin=False, executor=args.executor)
    end = time.monotonic() + args.duration if args.duration else None
    while not stop.is_set() and rclpy.ok() and rec.failure is None:
        rec.spin_once(0.1)
        if end is not None and time.monotonic() >= end:
            break
    meta = None
    if args.meta:
        try:
            with open(args.meta, encoding="utf-8") as f:
                meta = json.load(f)
        except (OSError, ValueError) as exc:
            rec.node.get_logger().error(f"--meta {args.meta}: {exc}; storing no run description")
    stored = rec.close(meta)
    if args.report:
        tmp = args.report + ".tmp"
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(stored, f, indent=2, sort_keys=True)
            os.replace(tmp, args.report)
        except OSError as exc:
            print(f"fcp-record: --report {args.report}: {exc} (the bag is complete)", file=sys.stderr)
            return exitcodes.USAGE
    if rec.failure is not None:
        print(f"fcp-record: recording failed: {rec.failure['error']} ({rec.path}); the complete chunks are "
              f"readable with fcp-metrics --recover / fcp-record --reindex", file=sys.stderr)
        return exitcodes.FAILED
    return exitcodes.OK


if __name__ == "__main__":
    sys.exit(main())

"""rclpy helpers shared by the recorder, the replayer and the live metrics collector.

- :func:`message_class` imports a message class from its type name.
- :func:`make_executor` builds an rclpy EventsExecutor and gives the process its own SIGINT/SIGTERM handlers back
  (the EventsExecutor of rclpy 7.1 installs C-level handlers that shut the whole context down).
- :func:`raw_subscription` subscribes with serialized messages and *message info* (send/receive timestamps,
  publisher sequence number). rclpy 7.1.6's EventsExecutor calls a message-info callback with one tuple argument
  instead of two (it fails with ``SystemError: null argument to internal routine``), so the callback accepts both.
- :class:`TopicFollower` discovers the graph periodically and subscribes to every matching topic, with the QoS
  rosbag2 requests (reliable / transient_local only when every publisher offers it).
"""
import importlib
import re
import signal
import threading
import time
from typing import Callable, Dict, Iterable, List, Optional

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from .bag import qos_to_dict

_CLASS_CACHE: Dict[str, type] = {}


def message_class(type_name: str):
    """The Python class of a message type 'pkg/msg/Type' (or 'pkg/Type')."""
    if type_name in _CLASS_CACHE:
        return _CLASS_CACHE[type_name]
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    try:
        cls = getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {type_name} is not installed: {exc}") from None
    _CLASS_CACHE[type_name] = cls
    return cls


def split_ros_args(argv: List[str]):
    """(the command's own arguments, ['--ros-args', ...] or []) of a command line."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def make_executor(kind: str = "events", context=None):
    """An executor for a spin_once loop: 'events' (rclpy.experimental.EventsExecutor, the fast one) or 'single'
    (SingleThreadedExecutor). The process's Python SIGINT/SIGTERM handlers are restored afterwards."""
    if kind not in ("events", "single"):
        raise ValueError(f"executor = {kind!r}: allowed 'events' or 'single'")
    in_main = threading.current_thread() is threading.main_thread()
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if in_main else {}
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor(context=context)
    else:
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=context)
    for s, h in saved.items():
        if h is not None:
            signal.signal(s, h)
    return ex


def raw_subscription(node, msg_type, topic: str, qos, callback: Callable[[bytes, dict], None]):
    """Subscribe to `topic` with serialized messages; `callback(data: bytes, info: dict)` gets the message info
    (source_timestamp, received_timestamp [ns, wall clock], publication_sequence_number)."""
    def cb(*args):
        data, info = args[0] if len(args) == 1 else args
        callback(data, info)

    sub = node.create_subscription(msg_type, topic, cb, qos, raw=True)
    # The signature `*args` makes rclpy choose MessageOnly; ask for the info explicitly (see module docstring).
    sub._callback_type = Subscription.CallbackType.WithMessageInfo
    return sub


def request_qos(offered: List, depth: int) -> QoSProfile:
    """rosbag2's adapt_request_to_offers: reliable if every publisher is, transient_local if every publisher is,
    keep_last `depth`."""
    rel = (ReliabilityPolicy.RELIABLE if offered and all(q.reliability == ReliabilityPolicy.RELIABLE
                                                         for q in offered) else ReliabilityPolicy.BEST_EFFORT)
    dur = (DurabilityPolicy.TRANSIENT_LOCAL if offered and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                                               for q in offered) else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel, durability=dur)


class TopicFollower:
    """Subscribes a node to every topic of the graph that `select(topic, type)` accepts, as topics appear.

    on_topic(topic, type_name, offered_profiles: list of dict, type_hash: str) is called once before the
    subscription is made; on_message(topic, data: bytes, info: dict) for every message.
    Topics with more than one type are skipped with a warning.
    """

    def __init__(self, node, select: Callable[[str, str], bool], on_message: Callable[[str, bytes, dict], None],
                 on_topic: Optional[Callable[[str, str, list, str], None]] = None, depth: int = 1000,
                 period: float = 0.5):
        if not depth >= 1:
            raise ValueError(f"depth = {depth}: the subscription history depth must be >= 1")
        if not period > 0:
            raise ValueError(f"period = {period}: the discovery period must be > 0 s")
        self.node = node
        self.select = select
        self.on_message = on_message
        self.on_topic = on_topic
        self.depth = int(depth)
        self.subscriptions: Dict[str, object] = {}
        self.types: Dict[str, str] = {}
        self.publisher_counts: Dict[str, int] = {}     # publishers when the subscription was made
        self._warned = set()
        self._lock = threading.Lock()
        self.discover()
        self.timer = node.create_timer(period, self.discover)

    def discover(self) -> None:
        """Look at the graph once; subscribe to new matching topics that have a publisher."""
        with self._lock:
            for topic, types in self.node.get_topic_names_and_types():
                if topic in self.subscriptions:
                    continue
                if len(types) != 1:
                    if topic not in self._warned and any(self.select(topic, t) for t in types):
                        self._warned.add(topic)
                        self.node.get_logger().warning(
                            f"topic {topic} has several types {types}: not subscribed")
                    continue
                type_name = types[0]
                if not self.select(topic, type_name):
                    continue
                infos = self.node.get_publishers_info_by_topic(topic)
                if not infos:
                    continue
                try:
                    cls = message_class(type_name)
                except ValueError as exc:
                    if topic not in self._warned:
                        self._warned.add(topic)
                        self.node.get_logger().warning(f"topic {topic}: {exc}; not subscribed")
                    continue
                offered = [i.qos_profile for i in infos]
                hashes = {str(i.topic_type_hash) for i in infos} - {"INVALID"}
                if self.on_topic is not None:
                    self.on_topic(topic, type_name, [qos_to_dict(q) for q in offered],
                                  sorted(hashes)[0] if hashes else "")
                self.types[topic] = type_name
                self.publisher_counts[topic] = len(infos)
                self.subscriptions[topic] = raw_subscription(
                    self.node, cls, topic, request_qos(offered, self.depth),
                    lambda data, info, _t=topic: self.on_message(_t, data, info))
                self.node.get_logger().debug(f"subscribed to {topic} [{type_name}]")

    def matched(self, topics: Iterable[str]) -> bool:
        """True when every topic in `topics` is subscribed and matched to at least one publisher."""
        for t in topics:
            sub = self.subscriptions.get(t)
            if sub is None or self.node.count_publishers(t) == 0:
                return False
        return True


class SpinThread:
    """Spins one node in its own executor on a daemon thread (spin_once loop) until stop()."""

    def __init__(self, node, executor: str = "events", context=None, name: str = "spin"):
        self.node = node
        self.executor = make_executor(executor, context=context)
        self.executor.add_node(node)
        self._context = context
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.error: Optional[BaseException] = None
        self._thread.start()

    def _run(self) -> None:
        ctx = self._context
        try:
            while not self._stop.is_set() and rclpy.ok(context=ctx):
                self.executor.spin_once(timeout_sec=0.05)
        except BaseException as exc:  # noqa: BLE001 - reported by stop()
            if rclpy.ok(context=ctx):
                self.error = exc

    def stop(self, timeout: float = 5.0) -> None:
        """Stop spinning and join the thread; re-raises an exception a callback raised."""
        self._stop.set()
        self._thread.join(timeout)
        try:
            self.executor.remove_node(self.node)
        except Exception:  # noqa: BLE001 - the executor may already be shut down with its context
            pass
        try:
            self.executor.shutdown()
        except Exception:  # noqa: BLE001
            pass
        if self.error is not None:
            raise self.error


def wait_until(predicate: Callable[[], bool], timeout: float, period: float = 0.05) -> bool:
    """Poll `predicate` until it is true or `timeout` seconds passed; returns its last value."""
    end = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= end:
            return False
        time.sleep(period)


def topic_regex(patterns: Iterable[str]):
    """A compiled regex that fully matches any of `patterns` (plain topic names or regular expressions)."""
    pats = list(patterns)
    if not pats:
        return None
    return re.compile("|".join(f"(?:{p})" for p in pats) + r"\Z")

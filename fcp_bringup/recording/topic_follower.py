"""Following the live ROS graph: subscribe to every matching topic as it appears, with serialized messages and
their message info (the recorder and the live metrics collector).

- :func:`raw_subscription` subscribes with serialized messages and *message info* (send/receive timestamps,
  publisher sequence number). rclpy 7.1.6's EventsExecutor calls a message-info callback with one tuple argument
  instead of two (it fails with ``SystemError: null argument to internal routine``), so the callback accepts both.
- :class:`TopicFollower` discovers the graph periodically and subscribes to every matching topic, with the QoS
  rosbag2 requests (reliable / transient_local only when every publisher offers it).
- :func:`topic_regex` turns topic names or regular expressions into one pattern.
"""
import re
import threading
from typing import Callable, Dict, Iterable, List, Optional

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from fcp_common import names
from fcp_common.ros.message_types import message_class

from .bag import qos_to_dict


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

    Names: `topic` in select, the callbacks, ``subscriptions`` and matched() is the walk name, relative to
    `namespace` (fcp_common.names.strip_namespace: "/robot_a/seg3/frames" is "seg3/frames" in namespace
    "/robot_a"); with a namespace other than "/" only the topics in it are followed.
    """

    def __init__(self, node, select: Callable[[str, str], bool], on_message: Callable[[str, bytes, dict], None],
                 on_topic: Optional[Callable[[str, str, list, str], None]] = None, depth: int = 1000,
                 period: float = 0.5, namespace: str = "/"):
        if not depth >= 1:
            raise ValueError(f"depth = {depth}: the subscription history depth must be >= 1")
        if not period > 0:
            raise ValueError(f"period = {period}: the discovery period must be > 0 s")
        self.node = node
        self.namespace = names.normalize_namespace(namespace)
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
            for graph_name, types in self.node.get_topic_names_and_types():
                topic = names.strip_namespace(graph_name, self.namespace)
                if topic is None or topic in self.subscriptions:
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
                infos = self.node.get_publishers_info_by_topic(graph_name)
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
                    self.node, cls, graph_name, request_qos(offered, self.depth),
                    lambda data, info, _t=topic: self.on_message(_t, data, info))
                self.node.get_logger().debug(f"subscribed to {graph_name} [{type_name}]")

    def matched(self, topics: Iterable[str]) -> bool:
        """True when every topic in `topics` is subscribed and matched to at least one publisher."""
        for t in topics:
            sub = self.subscriptions.get(t)
            if sub is None or self.node.count_publishers(names.resolve(t, self.namespace)) == 0:
                return False
        return True


def topic_regex(patterns: Iterable[str]):
    """A compiled regex that fully matches any of `patterns` (plain topic names or regular expressions; a
    leading "/" is dropped: they match the relative walk names of TopicFollower)."""
    pats = [p[1:] if p.startswith("/") else p for p in patterns]
    if not pats:
        return None
    return re.compile("|".join(f"(?:{p})" for p in pats) + r"\Z")

"""Live metric topics: builds the same WalkSeries as ``WalkSeries.from_bag`` from subscriptions, so that a run
without recording (``fcp-walk --no-record``) gets metrics.json too, and a recorded run gets the same numbers
live and offline.

    col = LiveCollector(context=ctx).start()      # own node + EventsExecutor thread
    ...
    col.stop()
    series = col.series()                         # then fcp_bringup.analysis.outputs.write_outputs(series, ...)
    col.close()

The collector keeps the serialized messages and deserializes them when the series is built, exactly as the
offline path does with the recorded bytes.
"""
import threading
from typing import List, Optional, Tuple

import rclpy

from ..analysis.series import SeriesBuilder, WalkSeries
from ..analysis.topics import is_metric_topic
from ..rosutil import SpinThread
from .topic_follower import TopicFollower


class LiveCollector:
    """Subscribes to the metric topics (ground truth, gait, plan, bridge status, clock) as they appear.

    Parameters: context (rclpy Context); node_name; depth (subscription history, >= 1); discovery_period [s];
    namespace (the robot's, as Recorder; None = the node's own).
    """

    def __init__(self, context=None, node_name: str = "fcp_metrics", depth: int = 1000,
                 discovery_period: float = 0.2, namespace: Optional[str] = None):
        self.context = context
        self.node_name = node_name
        self.namespace = namespace
        self.depth = depth
        self.discovery_period = discovery_period
        self.node = None
        self.follower: Optional[TopicFollower] = None
        self._spin: Optional[SpinThread] = None
        self._lock = threading.Lock()
        self._msgs: List[Tuple[str, bytes]] = []
        self._stopped = False

    def start(self, executor: str = "events") -> "LiveCollector":
        """Create the node and subscriptions and spin them on a daemon thread; returns self."""
        if self.node is not None:
            return self
        kw = {"namespace": self.namespace} if self.namespace is not None else {}
        self.node = rclpy.create_node(self.node_name, context=self.context, start_parameter_services=False, **kw)
        self.follower = TopicFollower(self.node, lambda t, _type: is_metric_topic(t), self._on_message,
                                      depth=self.depth, period=self.discovery_period,
                                      namespace=self.node.get_namespace())
        self._spin = SpinThread(self.node, executor, context=self.context, name="fcp_metrics")
        return self

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        if self._stopped:
            return
        with self._lock:
            self._msgs.append((topic, bytes(data)))

    def stop(self) -> None:
        """Stop collecting (the series is frozen)."""
        if self._spin is not None:
            self._spin.stop()
            self._spin = None
        self._stopped = True

    def series(self) -> WalkSeries:
        """The WalkSeries of everything received so far."""
        with self._lock:
            msgs = list(self._msgs)
        b = SeriesBuilder()
        for topic, data in msgs:
            b.add_raw(topic, data)
        return b.build()

    def close(self) -> None:
        """Stop and destroy the node."""
        self.stop()
        if self.node is not None:
            self.node.destroy_node()
            self.node = None

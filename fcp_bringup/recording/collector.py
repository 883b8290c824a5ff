"""Live metrics: builds the same WalkSeries as ``WalkSeries.from_bag`` from subscriptions, so that a run
without recording (``fcp-walk --no-record``) gets metrics.json too, and a recorded run gets the same numbers
live and offline.

    col = LiveCollector(context=ctx).start()      # own node + EventsExecutor thread
    col.wait_for_topics([...], timeout=10)
    ...
    metrics = col.write_outputs(meta, out_dir)    # metrics.json, errors.png, path.png
    col.close()

The collector keeps the serialized messages and deserializes them when the series is built, exactly as the
offline path does with the recorded bytes.
"""
import threading
from typing import Iterable, List, Optional, Tuple

import rclpy

from ..analysis.metrics import compute_metrics
from ..analysis.outputs import write_outputs
from ..analysis.series import SeriesBuilder, WalkSeries
from ..analysis.topics import is_metric_topic
from ..rosutil import SpinThread, make_executor, wait_until
from .topic_follower import TopicFollower


class LiveCollector:
    """Subscribes to the metric topics (ground truth, gait, plan, bridge status, clock) as they appear.

    Parameters: context (rclpy Context); node_name; depth (subscription history, >= 1); discovery_period [s].
    """

    def __init__(self, context=None, node_name: str = "fcp_metrics", depth: int = 1000,
                 discovery_period: float = 0.2):
        self.context = context
        self.node_name = node_name
        self.depth = depth
        self.discovery_period = discovery_period
        self.node = None
        self.follower: Optional[TopicFollower] = None
        self._spin: Optional[SpinThread] = None
        self._executor = None
        self._lock = threading.Lock()
        self._msgs: List[Tuple[str, bytes]] = []
        self._stopped = False

    def start(self, spin: bool = True, executor: str = "events") -> "LiveCollector":
        """Create the node and subscriptions; with spin, spin on a daemon thread (else call spin_once)."""
        if self.node is not None:
            return self
        self.node = rclpy.create_node(self.node_name, context=self.context, start_parameter_services=False)
        self.follower = TopicFollower(self.node, lambda t, _type: is_metric_topic(t), self._on_message,
                                      depth=self.depth, period=self.discovery_period)
        if spin:
            self._spin = SpinThread(self.node, executor, context=self.context, name="fcp_metrics")
        else:
            self._executor = make_executor(executor, context=self.context)
            self._executor.add_node(self.node)
        return self

    def spin_once(self, timeout_sec: float = 0.1) -> None:
        self._executor.spin_once(timeout_sec=timeout_sec)

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        if self._stopped:
            return
        with self._lock:
            self._msgs.append((topic, bytes(data)))

    def wait_for_topics(self, topics: Iterable[str], timeout: float = 10.0) -> bool:
        """Wait until every topic is subscribed and matched to a publisher; False on timeout."""
        topics = list(topics)
        return wait_until(lambda: self.follower.matched(topics), timeout)

    def message_count(self) -> int:
        with self._lock:
            return len(self._msgs)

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

    def metrics(self, meta: Optional[dict] = None) -> dict:
        """compute_metrics on the live series."""
        return compute_metrics(self.series(), meta)

    def write_outputs(self, meta: Optional[dict], out_dir: str, plots: bool = True) -> dict:
        """metrics.json (+ errors.png, path.png) into out_dir, as fcp-metrics does for a bag."""
        return write_outputs(self.series(), meta, out_dir, plots=plots)

    def close(self) -> None:
        """Stop and destroy the node."""
        self.stop()
        if self.node is not None:
            if self._executor is not None:
                try:
                    self._executor.remove_node(self.node)
                    self._executor.shutdown()
                except Exception:  # noqa: BLE001
                    pass
            self.node.destroy_node()
            self.node = None

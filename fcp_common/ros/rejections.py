"""A node's rejected messages (fcp_common.inputs): counted per topic, warned about through the node's ROS logger
(rate-limited per topic), and published on names.REJECTED_MESSAGES (latched, at most every PUBLISH_PERIOD s and at
exit) so that the recorder stores them and metrics.json reports them as ``rejected_messages``."""
import time

from rclpy.duration import Duration

from .. import names
from ..inputs import RejectCounter, Rejected, check_finite
from . import catalogue, plan_msgs, walk_msgs

PUBLISH_PERIOD = 0.5     # [s wall]


class RejectionReporter:
    def __init__(self, node):
        self.node = node
        self.counter = RejectCounter()
        entry = catalogue.topic(names.REJECTED_MESSAGES)
        self.pub = node.create_publisher(entry.type, entry.name, entry.qos)
        self._published = 0.0
        self.publish()

    def reject(self, topic: str, reason: str) -> None:
        text = self.counter.reject(topic, reason)
        if text is not None:
            self.node.get_logger().warning(text)

    def accept_plan(self, store: dict, topic: str, msg) -> bool:
        """A latched plan message into `store` ({topic: message}): the first one of each topic, when every number in
        it is finite (else rejected and counted). True when it was stored."""
        if topic in store:
            return False
        try:
            check_finite(plan_msgs.numbers_of(msg), "plan values")
        except Rejected as e:
            self.reject(topic, str(e))
            return False
        store[topic] = msg
        return True

    def publish(self) -> None:
        self.pub.publish(walk_msgs.rejections_msg(self.node.get_name(), self.counter.counts))
        self.counter.changed = False
        self._published = time.monotonic()

    def maybe_publish(self) -> None:
        """Publish when counts changed and PUBLISH_PERIOD has passed."""
        if self.counter.changed and time.monotonic() - self._published >= PUBLISH_PERIOD:
            self.publish()

    def close(self, ack_timeout: float = 0.5) -> None:
        """The final counts, acknowledged by the readers (the recorder) within ack_timeout s."""
        if self.counter.changed:
            self.publish()
            try:
                self.pub.wait_for_all_acked(Duration(seconds=ack_timeout))
            except Exception:  # noqa: BLE001 - the context may be going down
                pass
        if self.counter.total():
            self.node.get_logger().warning(f"rejected messages: {dict(sorted(self.counter.counts.items()))}")

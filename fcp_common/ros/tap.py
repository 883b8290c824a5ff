"""Publishers whose messages also go into the node's tap file (fcp_common.tap_file), for fcp-walk's recorder.

    tap = open_tap(node, directory)                  # None when directory is "" (no tap)
    pub = tapped(node.create_publisher(T, names.frames(s), qos), names.frames(s), tap)
    pub.publish(msg)                                 # to DDS, and its serialized bytes to the file

A tapped publisher publishes the message and appends its serialized bytes (rclpy's serialize_message, ~7 us),
with the wall time and a per-topic sequence number, to the tap; everything else is the publisher's own. Those
bytes are not quite the ones DDS carries (the alignment gaps and, for some messages, a tail differ:
fcp_common.ros.cdr); the recorder makes them so (cdr.canonical) off the walk's critical path.
"""
import os
import time
from typing import Optional

from rclpy.qos import DurabilityPolicy
from rclpy.serialization import serialize_message

from .. import tap_file
from ..errors import ConfigError


def open_tap(node, directory: str, param: str = "tap_dir") -> Optional[tap_file.TapWriter]:
    """The tap writer of `node` in `directory` (DIR/<node name>.tap), or None for directory "". ConfigError naming
    the parameter when the file cannot be opened."""
    if not directory:
        return None
    try:
        return tap_file.TapWriter(os.path.join(directory, tap_file.file_name(node.get_name())))
    except OSError as e:
        raise ConfigError(f"parameter {param} = {directory!r}: cannot write the tap file there ({e.strerror})") \
            from None


class TappedPublisher:
    """A publisher (rclpy) whose every message is also appended to a tap (module docstring). A failed tap write
    (disk full) does not stop the publisher: it is logged through `logger` (an rclpy logger; the first failure and
    every 1000th) and the tap's sequence numbers show the lost message to the recorder (fcp_common.tap_file).

    A volatile topic's message goes to DDS only while a reader is matched (`only_to_readers`): a volatile writer
    keeps nothing for readers that match later, so nobody misses it, and the conversion and write cost the bridge
    ~25-90 us a PoseArray of ground truth on its serial path, which in a recorded walk (the recorder and the monitor
    read the tap) nobody subscribes to."""
    __slots__ = ("_pub", "_topic", "_tap", "_logger", "_only_to_readers")

    def __init__(self, pub, topic: str, tap: tap_file.TapWriter, logger=None, only_to_readers: bool = False):
        self._pub = pub
        self._topic = topic
        self._tap = tap
        self._logger = logger
        self._only_to_readers = only_to_readers

    def publish(self, msg) -> None:
        # DDS serializes the message itself: the bytes on the wire are its own
        if not self._only_to_readers or self._pub.get_subscription_count() > 0:
            self._pub.publish(msg)
        data = msg if isinstance(msg, bytes) else serialize_message(msg)
        try:
            self._tap.write(self._topic, data, time.time_ns())
        except OSError as e:
            if self._logger is not None and self._tap.failures % 1000 == 1:
                self._logger.error(f"tap {self._tap.path}: {e.strerror or e}; {self._tap.failures} message(s) "
                                   "not written (the recording reports them as dropped)")

    def __getattr__(self, name):
        return getattr(self._pub, name)


def tapped(pub, topic: str, tap: Optional[tap_file.TapWriter], logger=None):
    """`pub` itself without a tap, else a TappedPublisher of `topic` (its relative name, fcp_common.names), to DDS
    only while a reader is matched when its durability is volatile."""
    if tap is None:
        return pub
    volatile = pub.qos_profile.durability == DurabilityPolicy.VOLATILE
    return TappedPublisher(pub, topic, tap, logger, only_to_readers=volatile)

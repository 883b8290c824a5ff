"""The three QoS profiles of the walk's topics (which topic uses which: fcp_common.ros.catalogue)."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                        durability=DurabilityPolicy.VOLATILE)
# What the bridge publishes each tick for the recorder and viewers only (/clock, /ground_truth/bodies, feet): like
# SENSOR_QOS, but the writer keeps the last 1000 ticks. Nothing waits for these readers, and KEEP_LAST never blocks
# the writer: a message the recorder did not get (its process starved under load) can only be resent from the
# writer's history, on the next heartbeat (seconds later). With 10 a recording lost ground-truth ticks for good -
# the walk was the same, its metrics were not (a SIGSTOP of fcp-walk for 2 s: 31 ticks; 4 s: 91; with 1000: none).
GROUND_TRUTH_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000,
                              durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The lockstep topics a segment reads or writes each tick (sensors, commands, frames): like SENSOR_QOS, but the
# writer keeps its last `depth` messages for a reader that joins late: a segment restarted mid-walk gets the
# sensors and its neighbours' frames of the ticks it must still answer, the bridge the answers the new process sent
# before it matched (issue 12; docs/DESIGN.md, restart protocol), and the recorder the first ticks of a writer that
# learnt of it late (the two ends of a match are discovered separately; the start gate sees the reader's end only):
# with 10, a loaded machine once let a writer match the recorder after tick 11, and the recording lacked ticks 0-1.
LOCKSTEP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
# What the readers of those topics keep until taken. The writer's depth is the restart history; a reader's
# history is shared by every writer of its topic (DDS keeps the last `depth` samples per instance, and these topics
# have one), so with depth 10 a foreign writer sending a few messages a tick could push a segment's own unread
# answer out of the bridge's reader under load, and the lockstep then waited for it for good (test_trust). Depth
# does not take part in QoS matching.
LOCKSTEP_READER_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)

"""The three QoS profiles of the walk's topics (which topic uses which: fcp_common.ros.catalogue)."""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                        durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The lockstep topics a segment reads or writes each tick (sensors, commands, frames, gait): like SENSOR_QOS, but
# the writer keeps its last `depth` messages for a reader that joins late: a segment restarted mid-walk gets the
# sensors and its neighbours' frames and gait of the ticks it must still answer, and the bridge the answers the new
# process sent before it matched (issue 12; docs/DESIGN.md, restart protocol).
LOCKSTEP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

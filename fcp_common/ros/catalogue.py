"""The topic catalogue: every topic of a walk with its message type and QoS, in one table.

Names come from fcp_common.names (the contract); this module adds what crosses the wire with them. The planner
and the bridge's plan subscriptions are made from it, the launcher announces it, the recorder and the metrics
read it; test_catalogue.py checks that the bridge and the segment nodes offer exactly these types and QoS.
"""
from dataclasses import dataclass
from typing import Dict, List

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import Empty, Float64MultiArray, Int32MultiArray, String
from visualization_msgs.msg import MarkerArray

from .. import names
from .qos import GROUND_TRUTH_QOS, LATCHED_QOS, LOCKSTEP_QOS, SENSOR_QOS

TF_TYPE = "tf2_msgs/msg/TFMessage"    # no wheel: the recorder serialises it with rosbags


@dataclass(frozen=True)
class Topic:
    name: str
    type: object          # the message class, or 'pkg/msg/Type' for a type without a wheel (tf2_msgs)
    qos: object           # an rclpy QoSProfile
    publisher: str        # who publishes it: planner, bridge, segment, launcher

    @property
    def type_name(self) -> str:
        """'pkg/msg/Type' of the message class."""
        if isinstance(self.type, str):
            return self.type
        mod = self.type.__module__.split(".")[0]
        return f"{mod}/msg/{self.type.__name__}"

    @property
    def latched(self) -> bool:
        return self.qos is LATCHED_QOS


def plan_topics() -> List[Topic]:
    P = "planner"
    return [Topic(names.PLAN_CONTACT_POINTS, PoseArray, LATCHED_QOS, P),
            Topic(names.PLAN_TRAJECTORY, Path, LATCHED_QOS, P),
            Topic(names.PLAN_INITIAL_U, Float64MultiArray, LATCHED_QOS, P),
            Topic(names.PLAN_TERRAIN, String, LATCHED_QOS, P),
            Topic(names.PLAN_INITIAL_BODIES, PoseArray, LATCHED_QOS, P),
            Topic(names.PLAN_INITIAL_JOINTS, JointState, LATCHED_QOS, P),
            Topic(names.PLAN_INITIAL_CPS, Int32MultiArray, LATCHED_QOS, P),
            Topic(names.PLAN_SCHEDULE, Float64MultiArray, LATCHED_QOS, P)]


def bridge_topics(S: int) -> List[Topic]:
    B = "bridge"
    t = [Topic(names.CLOCK, Clock, GROUND_TRUTH_QOS, B), Topic(names.ROBOT_DESCRIPTION, String, LATCHED_QOS, B),
         Topic(names.BRIDGE_STATUS, DiagnosticArray, LATCHED_QOS, B),
         Topic(names.GROUND_TRUTH_BODIES, PoseArray, GROUND_TRUTH_QOS, B),
         Topic(names.GROUND_TRUTH_FEET, PoseArray, GROUND_TRUTH_QOS, B),
         Topic(names.GROUND_TRUTH_CONTACTS, PoseArray, LATCHED_QOS, B),
         Topic(names.imu(1), Imu, LOCKSTEP_QOS, B),
         Topic(names.perception(1), PointCloud2, LOCKSTEP_QOS, B),
         Topic(names.perception(2), PointCloud2, LOCKSTEP_QOS, B)]
    for s in range(1, S + 1):
        t += [Topic(names.joint_states(s), JointState, LOCKSTEP_QOS, B)]
    return t


def segment_topics(S: int) -> List[Topic]:
    """What the segment nodes publish."""
    G = "segment"
    return [Topic(n, typ, qos, G) for s in range(1, S + 1)
            for n, typ, qos in ((names.joint_commands(s), JointState, LOCKSTEP_QOS),
                                (names.frames(s), Float64MultiArray, LOCKSTEP_QOS))]


def launcher_topics() -> List[Topic]:
    return [Topic(names.BRIDGE_START, Empty, LATCHED_QOS, "launcher")]


def health_topics() -> List[Topic]:
    """What every node of the walk publishes about itself (the messages it rejected, fcp_common.inputs)."""
    return [Topic(names.REJECTED_MESSAGES, DiagnosticStatus, LATCHED_QOS, "every node")]


#: node names of the walk's processes (fcp-planner, fcp-sim-bridge; a segment is names.node_name(s))
PLANNER_NODE, BRIDGE_NODE, LAUNCHER_NODE = "planner", "sim_bridge", "fcp_walk"


def single_publisher_topics(S: int) -> Dict[str, str]:
    """{topic: the one node that may publish it}: a segment's commands, frames and gait, the plan, the bridge's
    status and ground truth. A second publisher on one of these is an intruder (fcp_bringup.launch.graph)."""
    out = {t.name: PLANNER_NODE for t in plan_topics()}
    out.update({t: BRIDGE_NODE for t in (names.BRIDGE_STATUS, names.GROUND_TRUTH_BODIES, names.GROUND_TRUTH_FEET,
                                         names.GROUND_TRUTH_CONTACTS, names.CLOCK)})
    for s in range(1, S + 1):
        for t in (names.joint_commands(s), names.frames(s)):
            out[t] = names.node_name(s)
    return out


def recorder_topics(S: int) -> List[Topic]:
    """What the recorder derives for viewers and writes into the bag itself (never published)."""
    R = "recorder"
    return ([Topic(names.PLAN_MARKERS, MarkerArray, LATCHED_QOS, R),
             Topic(names.TF, TF_TYPE, SENSOR_QOS, R), Topic(names.TF_STATIC, TF_TYPE, LATCHED_QOS, R),
             Topic(names.JOINT_STATES, JointState, SENSOR_QOS, R)]
            + [Topic(names.metrics_errors(s), JointState, SENSOR_QOS, R) for s in range(1, S + 1)]
            + [Topic(names.METRICS_TAIL_ERRORS, JointState, SENSOR_QOS, R)])


def walk_topics(S: int) -> Dict[str, Topic]:
    """{name: Topic} of every topic of a walk of S segments."""
    return {t.name: t for t in plan_topics() + bridge_topics(S) + segment_topics(S) + launcher_topics()
            + health_topics() + recorder_topics(S)}


def topic(name: str, S: int = names.MAX_SEGMENTS) -> Topic:
    """The catalogue entry of one topic (KeyError for a topic that is not part of a walk)."""
    return walk_topics(S)[name]

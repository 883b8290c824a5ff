"""The launcher's watch over the ROS graph (issue 12, the trust model in the README): topics that must have exactly
one publisher (fcp_common.ros.catalogue.single_publisher_topics) and the nodes of another walk on the same domain
and namespace (fcp_common.inputs holds the pure rules). Public rclpy API only: Node.get_publishers_info_by_topic
and Node.get_node_names_and_namespaces. This rclpy gives no publisher identity per message, so an intruder is
seen as a publisher in the graph, not message by message."""
import time
from typing import Dict, List

from fcp_common import inputs
from fcp_common.ros import catalogue

CHECK_PERIOD = 0.25        # [s wall] between two looks at the graph (detection within 1 s of discovery)
PROBE_TIME = 5.0           # [s wall] how long to listen for another walk before starting (localhost / subnet)
UNNAMED_GRACE = 5.0        # [s wall] a publisher the graph lists before it knows its node (the walk's own, at
                           # start-up) is judged only once named, or once it has stayed unnamed this long
WALK_NODES = (catalogue.PLANNER_NODE, catalogue.BRIDGE_NODE, catalogue.LAUNCHER_NODE, "fcp_recorder")


class GraphWatch:
    """Intruders on the single-publisher topics of a walk of S segments, seen from `node`."""

    def __init__(self, node, S: int, t0: float):
        self.node = node
        self.expected = catalogue.single_publisher_topics(S)
        self.namespace = node.get_namespace() or "/"
        self.t0 = t0
        self.intruders: List[dict] = []
        self._seen = set()
        self._next = 0.0
        self._unnamed_since: Dict[str, float] = {}    # topic -> when an unnamed publisher was first listed on it

    def check(self, sim_time: float, force: bool = False, restarting=()) -> List[dict]:
        """The intruders new since the last call (at most every CHECK_PERIOD s unless force), each
        {topic, node, detected_wall_s (since fcp-walk started), detected_unix_s, sim_time_s}."""
        now = time.monotonic()
        if not force and now < self._next:
            return []
        self._next = now + CHECK_PERIOD
        pubs = {t: [(i.node_namespace, i.node_name) for i in self.node.get_publishers_info_by_topic(t)]
                for t in self.expected}
        unnamed = {t for t, who in pubs.items() if any(name == inputs.UNKNOWN_NODE for _, name in who)}
        self._unnamed_since = {t: self._unnamed_since.get(t, now) for t in unnamed}
        pending = [t for t, t1 in self._unnamed_since.items() if now - t1 < UNNAMED_GRACE]
        new = []
        for topic, who in inputs.find_intruders(pubs, self.expected, self.namespace, restarting, pending):
            if (topic, who) in self._seen:
                continue
            self._seen.add((topic, who))
            entry = {"topic": topic, "node": who, "detected_wall_s": round(now - self.t0, 3),
                     "detected_unix_s": round(time.time(), 3), "sim_time_s": round(float(sim_time), 3)}
            self.intruders.append(entry)
            new.append(entry)
        return new


def other_walk(node, spin, probe_time: float = PROBE_TIME) -> List[str]:
    """The nodes of another walk (planner, bridge, launcher, recorder) on this domain and namespace, listening
    for up to probe_time s (spin(dt) handles the node's events meanwhile); [] when there is none."""
    ns = node.get_namespace() or "/"
    own: Dict[str, int] = {node.get_name(): 1}
    end = time.monotonic() + probe_time
    while True:
        found = inputs.other_walk_nodes(node.get_node_names_and_namespaces(), ns, WALK_NODES, own)
        if found or time.monotonic() >= end:
            return found
        spin(0.1)

"""The topic catalogue is the one table of types and QoS: what the bridge and a segment node really create (their
publishers and subscriptions, read back from the nodes themselves) has exactly the catalogue's type and QoS."""
import rclpy

from fcp_common import names
from fcp_common.ros import catalogue


def test_segment_and_bridge_use_the_catalogue_types(ros_env):
    from fcp_segment.node import SegmentNode
    from fcp_sim_bridge.node import SimBridge
    ctx = rclpy.Context()
    args = ["x", "--ros-args", "-p", "num_segments:=3", "-p", "u0:=[0.0, -0.4, -0.8]", "-p", "initial_cp:=[1, 2]",
            "-p", "use_sim_time:=true", "-p", "segment_index:=2"]
    rclpy.init(args=args, context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        seg = SegmentNode(2, context=ctx)
        S = 3
        table = catalogue.walk_topics(S)
        made = {}
        for pub in [seg.pub_frames]:
            made[names.relative(pub.topic_name)] = (pub.msg_type, pub.qos_profile)
        for sub in seg.subs:
            made[names.relative(sub.topic_name)] = (sub.msg_type, sub.qos_profile)
        assert names.frames(1) in made and names.frames(3) in made and names.PLAN_CONTACT_POINTS in made
        assert names.frames(2) in made and not any(t.endswith("/gait") for t in made)   # the gait rides on frames
        for topic, (typ, qos) in made.items():
            if topic in table:
                assert typ is table[topic].type, topic
                assert qos.durability == table[topic].qos.durability, topic
        seg.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    ctx = rclpy.Context()
    rclpy.init(args=["x", "--ros-args", "-p", "num_segments:=3", "-p", "plan:=false"], context=ctx,
               domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        br = SimBridge(context=ctx)
        pubs = [v for k, v in vars(br).items() if k.startswith("pub_")]
        flat = []
        for p in pubs:
            flat += list(p.values()) if isinstance(p, dict) else [p]
        checked = 0
        for pub in flat:
            entry = table.get(names.relative(pub.topic_name))
            assert entry is not None, f"the bridge publishes {pub.topic_name}, which is not in the catalogue"
            assert pub.msg_type is entry.type, pub.topic_name
            assert pub.qos_profile.durability == entry.qos.durability, pub.topic_name
            assert pub.qos_profile.depth == entry.qos.depth, pub.topic_name
            checked += 1
        assert checked == 9 + S == len(catalogue.bridge_topics(S))    # one /segN/joint_states a segment
        br.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)

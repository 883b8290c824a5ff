"""A stand-in for `fcp-segment` in the launcher tests (FCP_WALK_SEGMENT_CMD="python test/stub_segment.py").

Takes the same --ros-args (segment_index, num_segments, u0, du, initial_cp, ...; any others are accepted), node name
segN. For every /segN/joint_states of tick k it answers /segN/joint_commands stamped k with the posture of the first
joint states it received (the robot stands), and publishes /segN/gait [4, cp_R, 4, cp_L] (both feet in stance on
initial_cp, tick in layout.dim[0]) and /segN/frames (three identity poses). Exits 0 on SIGINT/SIGTERM.
STUB_CRASH_AT_TICK=k in the environment makes segment STUB_CRASH_SEGMENT (default 2) exit with code 7 at tick k.
"""
import os
import signal
import sys

import rclpy
from geometry_msgs.msg import Pose, PoseArray
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Int32MultiArray, MultiArrayDimension

from fcp_common import names
from fcp_common.ros.qos import SENSOR_QOS


def main() -> int:
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    probe = rclpy.create_node("stub_probe", automatically_declare_parameters_from_overrides=True,
                              start_parameter_services=False)
    s = int(probe.get_parameter("segment_index").value)
    cp = list(probe.get_parameter("initial_cp").value) if probe.has_parameter("initial_cp") else [-1, -1]
    probe.destroy_node()
    node = rclpy.create_node(names.node_name(s), automatically_declare_parameters_from_overrides=True)
    crash_tick = int(os.environ.get("STUB_CRASH_AT_TICK", "-1"))
    crash_seg = int(os.environ.get("STUB_CRASH_SEGMENT", "2"))
    pub_cmd = node.create_publisher(JointState, names.joint_commands(s), SENSOR_QOS)
    pub_gait = node.create_publisher(Int32MultiArray, names.gait(s), SENSOR_QOS)
    pub_frames = node.create_publisher(PoseArray, names.frames(s), SENSOR_QOS)
    q0 = {}
    stop = []

    def on_state(msg: JointState) -> None:
        t_ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        if not q0:
            q0.update(zip(msg.name, msg.position))
        dt = float(node.get_parameter("control_dt").value) if node.has_parameter("control_dt") else 5 / 240
        tick = int(round(t_ns * 1e-9 / dt))
        if s == crash_seg and tick == crash_tick:
            os._exit(7)
        cmd = JointState()
        cmd.header.stamp = msg.header.stamp
        cmd.header.frame_id = msg.header.frame_id
        cmd.name = list(msg.name)
        cmd.position = [q0[n] for n in msg.name]
        pub_cmd.publish(cmd)
        g = Int32MultiArray()
        g.layout.dim = [MultiArrayDimension(label=names.GAIT_TICK_LABEL, size=tick, stride=0)]
        g.data = [4, int(cp[0]), 4, int(cp[1])]
        pub_gait.publish(g)
        f = PoseArray()
        f.header.stamp = msg.header.stamp
        f.header.frame_id = names.body_frame(s)
        f.poses = [Pose() for _ in range(3)]
        for p in f.poses:
            p.orientation.w = 1.0
        pub_frames.publish(f)

    node.create_subscription(JointState, names.joint_states(s), on_state, SENSOR_QOS)
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor()
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda signum, frame: stop.append(signum))
    ex.add_node(node)
    try:
        while not stop:
            ex.spin_once(timeout_sec=0.1)
    finally:
        ex.shutdown()
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""fcp_common.ros.cdr: rclpy's serialize_message bytes made canonical, checked against what DDS itself delivers
for the message (published as a message object, received as bytes), for every message type the walk's processes
tap; and against the decoder."""
import time

import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from fcp_bringup.launch.domains import release_domain, reserve_domain
from fcp_bringup.recording.bag import dds_padded
from fcp_common import names
from fcp_common.ros import cdr, walk_msgs


def _messages():
    jn = names.segment_joint_names(3)
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.3]
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = 12, 345
    return {
        "command": walk_msgs.command_msg(3, jn, np.linspace(-1, 1, len(jn)), [4, 7, 1, -1], 123456789),
        "command_head": walk_msgs.command_msg(1, names.segment_joint_names(1), np.zeros(6), [1, -1, 4, 2], 5),
        "joint_states": walk_msgs.sensor_joint_states_msg(3, jn, np.ones(len(jn)), np.zeros(len(jn)),
                                                          np.full(len(jn), 2.5), [150.0, 0.0], 42),
        "frames": walk_msgs.frames_msg(np.stack([T, T, np.eye(4)]), [4, 7, 1, -1], 99),
        "imu": walk_msgs.imu_msg([0, 0, 0, 1], [0.1, 0.2, 0.3], [0, 0, 9.81], 7),
        "perception": walk_msgs.perception_msg(1, [5, 6, 7], np.ones((3, 3)), 11),
        "perception_empty": walk_msgs.perception_msg(2, [], np.zeros((0, 3)), 11),
        "poses": walk_msgs.poses_msg(np.ones((4, 3)), np.tile([0, 0, 0, 1.0], (4, 1)), 13),
        "status": walk_msgs.bridge_status_msg({"state": "running", "tick": 3, "sim_time": 0.0625}, 17),
        "clock": clock,
        "string": String(data="<robot name='x'/>"),
        "empty_joint_state": walk_msgs.joint_state_msg([], []),
    }


def test_canonical_bytes_decode_to_the_same_message_and_are_deterministic():
    """The JointState of a command (empty velocity and effort) is where serialize_message is too long; the
    canonical bytes decode to the same message, are a prefix of serialize_message's but for the gaps, and come out
    the same however the buffer was filled."""
    for name, msg in _messages().items():
        raw = serialize_message(msg)
        c = cdr.canonical(raw, type(msg))
        assert deserialize_message(c, type(msg)) == msg, name
        assert len(c) <= len(raw), name
        # a zero byte whose change the decoder does not notice is an alignment gap: canonical zeroes it again,
        # whatever it held (the decoder is the oracle here, not this module's walk)
        gaps = 0
        for i in range(cdr.HEADER, len(c)):
            if c[i] == 0:
                dirty = bytearray(c)
                dirty[i] = 0xFF
                try:
                    same = deserialize_message(bytes(dirty), type(msg)) == msg
                except Exception:  # noqa: BLE001 - a length byte: the decoder refuses it
                    same = False
                if same:
                    gaps += 1
                    assert cdr.canonical(bytes(dirty), type(msg)) == c, (name, i)
        assert cdr.serialize(msg) == c, name
        if name in ("frames", "poses", "command"):
            assert gaps > 0, name                          # these have gaps (a string before doubles)
    cmd = _messages()["command"]
    assert len(cdr.serialize(cmd)) == len(serialize_message(cmd)) - 8          # the case this module is for
    with pytest.raises(cdr.CdrError):
        cdr.canonical(serialize_message(cmd)[:100], type(cmd))


def test_the_bytes_are_what_dds_delivers():
    dom, lock = reserve_domain()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("cdr_probe", context=ctx, start_parameter_services=False)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got, pubs = {}, {}
        msgs = _messages()
        for name, msg in msgs.items():
            node.create_subscription(type(msg), f"cdr/{name}", lambda data, n=name: got.setdefault(n, data), qos,
                                     raw=True)
            pubs[name] = node.create_publisher(type(msg), f"cdr/{name}", qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + 60.0
        while len(got) < len(msgs) and time.monotonic() < end:
            for name, msg in msgs.items():
                if name not in got and pubs[name].get_subscription_count():
                    pubs[name].publish(msg)            # a message object: DDS serializes it itself
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        release_domain(lock)
    assert set(got) == set(msgs)
    for name, msg in msgs.items():
        assert dds_padded(bytes(got[name])) == dds_padded(cdr.serialize(msg)), name


def test_unsupported_field_types_are_named():
    with pytest.raises(TypeError, match="unsupported"):
        cdr._op(object())

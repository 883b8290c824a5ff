"""fcp_common.ros.walk_msgs and plan_msgs: each message layout of the topic contract survives a round trip, and the
layouts are those fcp_common.names documents (checked field by field, not through the code under test)."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from std_msgs.msg import Float64MultiArray, Header

from fcp_common import names
from fcp_common.ros import walk_msgs
from fcp_common.ros.walk_msgs import MessageError
from fcp_common.transforms import homogeneous, rot_x, rot_z  # noqa: F401

DT_NS = round(names.CONTROL_DT * 1e9)


def test_stamps_and_ticks():
    h = Header(stamp=Time(sec=2, nanosec=83_333_333))          # tick 100 of 5/240 s
    assert walk_msgs.tick_of(h, DT_NS) == 100
    js = walk_msgs.joint_state_msg(names.segment_joint_names(4), np.zeros(8), s=4, t_ns=100 * DT_NS)
    assert (js.header.stamp.sec, js.header.stamp.nanosec) == (2, 83_333_300)
    assert walk_msgs.tick_of(js.header, DT_NS) == 100 and js.header.frame_id == "seg4_body"


def test_the_gait_rides_on_the_frames():
    """/segN/frames' last 4 values are the gait [mode_R, cp_R, mode_L, cp_L], its tick in layout.dim[0]; what the
    bridge and the metrics read of it (gait_from_frames_msg)."""
    msg = walk_msgs.frames_msg(np.array([np.eye(4)] * 3), [4, 17, 1, -1], 42)
    assert list(msg.data)[-4:] == [4, 17, 1, -1]
    assert msg.layout.dim[0].label == names.GAIT_TICK_LABEL and msg.layout.dim[0].size == 42
    tick, g = walk_msgs.gait_from_frames_msg(msg)
    assert tick == 42 and g.tolist() == [4, 17, 1, -1] and g.dtype.kind == "i"
    with pytest.raises(MessageError, match="layout dims"):
        walk_msgs.gait_from_frames_msg(Float64MultiArray(data=[4.0, 17.0, 1.0, -1.0]))
    bad = np.array([np.eye(4)] * 3)
    bad[0, 0, 3] = np.nan                            # a neighbour rejects these frames: their gait does not count
    with pytest.raises(ValueError, match="non-finite frame position"):
        walk_msgs.gait_from_frames_msg(walk_msgs.frames_msg(bad, [4, 17, 1, -1], 42))


def test_frames_round_trip():
    """/segN/frames (names.py): layout dims tick / frames (3) / gait (4); data = 3 poses of x, y, z, qx, qy, qz, qw
    then the 4 gait values; decoded to what a Pose of each frame gives."""
    T = homogeneous(rot_z(0.3) @ rot_x(-0.1), [0.2, -0.05, 0.01])
    frames = np.array([homogeneous(np.eye(3), [0.1, -0.3, -0.2]), homogeneous(np.eye(3), [-0.1, 0.3, -0.2]), T])
    msg = walk_msgs.frames_msg(frames, [4, 17, 1, -1], 42)
    assert [(d.label, d.size) for d in msg.layout.dim] == [("tick", 42), ("frames", 3), ("gait", 4)]
    data = list(msg.data)
    assert len(data) == 25 and data[:7] == [0.1, -0.3, -0.2, 0.0, 0.0, 0.0, 1.0] and data[21:] == [4, 17, 1, -1]
    # the forward body's quaternion (x, y, z, w) of rot_z(0.3) rot_x(-0.1), by the half-angle products
    cz, sz, cx, sx = np.cos(0.15), np.sin(0.15), np.cos(-0.05), np.sin(-0.05)
    np.testing.assert_allclose(data[14:21], [0.2, -0.05, 0.01, cz * sx, sz * sx, sz * cx, cz * cx], atol=1e-15)
    tick, got, gait = walk_msgs.frames_from_msg(msg)
    assert tick == 42 and gait.tolist() == [4, 17, 1, -1]
    np.testing.assert_allclose(got, frames, atol=1e-15)
    msg.data = data[:24]
    with pytest.raises(MessageError, match="25 values"):
        walk_msgs.frames_from_msg(msg)
    msg.data = data[:21] + [4.5, 17, 1, -1]
    with pytest.raises(MessageError, match="not integers"):
        walk_msgs.frames_from_msg(msg)
    msg.layout.dim = msg.layout.dim[:1]
    with pytest.raises(MessageError, match="layout dims"):
        walk_msgs.frames_from_msg(msg)


def test_joint_states_by_name_and_commands():
    jn = names.segment_joint_names(2)
    msg = walk_msgs.joint_state_msg(list(reversed(jn)), np.arange(8.0), np.ones(8), np.zeros(8), s=2, t_ns=DT_NS)
    assert msg.header.frame_id == "seg2_body" and len(msg.velocity) == 8 and len(msg.effort) == 8
    q = walk_msgs.positions_by_name(msg, jn)
    assert q.tolist() == list(reversed(np.arange(8.0).tolist()))         # by name, not by position
    with pytest.raises(MessageError, match="seg2_pitch"):
        walk_msgs.positions_by_name(walk_msgs.joint_state_msg(jn[:1] + jn[2:], np.zeros(7)), jn)
    gn = names.gait_names(2)
    targets, gait, foreign = walk_msgs.joint_targets(
        walk_msgs.joint_state_msg(jn[:2] + ["seg9_yaw"], [0.1, 0.2, 0.3]), set(jn), gn)
    assert targets == {"seg2_yaw": 0.1, "seg2_pitch": 0.2} and gait is None and foreign == ["seg9_yaw"]


def test_a_command_carries_the_gait_after_the_joints():
    """/segN/joint_commands = the joint targets, then the gait of /segN/frames under names.gait_names: the bridge
    takes a segment's whole answer from one message."""
    jn = names.segment_joint_names(3)
    gait = [4, 17, 1, -1]
    cmd = walk_msgs.command_msg(3, jn, np.linspace(-0.3, 0.4, 8), gait, t_ns=7 * DT_NS)
    assert list(cmd.name) == jn + ["seg3_R_mode", "seg3_R_cp", "seg3_L_mode", "seg3_L_cp"]
    assert list(cmd.position)[-4:] == [4.0, 17.0, 1.0, -1.0] and cmd.header.frame_id == "seg3_body"
    assert walk_msgs.tick_of(cmd.header, DT_NS) == 7
    targets, got, foreign = walk_msgs.joint_targets(cmd, set(jn), names.gait_names(3))
    assert got == (4, 17, 1, -1) and foreign == []
    assert list(targets.values()) == np.linspace(-0.3, 0.4, 8).tolist()          # exact, by name
    # another segment's gait names are foreign, not a gait
    _, g5, foreign5 = walk_msgs.joint_targets(cmd, set(jn), names.gait_names(5))
    assert g5 is None and foreign5 == names.gait_names(3)
    with pytest.raises(MessageError, match="without seg3_L_cp"):
        walk_msgs.joint_targets(walk_msgs.joint_state_msg(jn + names.gait_names(3)[:3], np.zeros(11)), set(jn),
                                names.gait_names(3))
    with pytest.raises(MessageError, match="not integers"):
        walk_msgs.joint_targets(walk_msgs.joint_state_msg(jn + names.gait_names(3), [0.0] * 8 + [4.5, 1, 1, -1]),
                                set(jn), names.gait_names(3))


def test_contacts_imu_perception():
    jn = names.segment_joint_names(5)
    c = walk_msgs.sensor_joint_states_msg(5, jn, np.arange(8.0), np.ones(8), np.zeros(8), [120.5, 0.0], 0)
    assert list(c.name) == jn + ["seg5_R_foot", "seg5_L_foot"]
    assert list(c.effort)[-2:] == [120.5, 0.0] and list(c.position)[-2:] == [0.0, 0.0]
    assert walk_msgs.foot_forces_from_msg(c, 5).tolist() == [120.5, 0.0]
    np.testing.assert_array_equal(walk_msgs.positions_by_name(c, jn), np.arange(8.0))
    with pytest.raises(MessageError, match="lacks foot contact"):
        walk_msgs.foot_forces_from_msg(walk_msgs.joint_state_msg(jn, np.zeros(8), effort=np.zeros(8), s=5), 5)
    imu = walk_msgs.imu_msg([0.0, 0.0, 0.6, 0.8], [0.1, 0.2, 0.3], [0.0, 0.0, 9.81], 0)
    assert imu.header.frame_id == names.IMU_FRAME and imu.linear_acceleration.z == 9.81
    assert walk_msgs.imu_orientation_from_msg(imu).tolist() == [0.0, 0.0, 0.6, 0.8]
    pos = np.array([[0.3 * i + 0.1, 0.32, -0.2 - 1e-3 * i] for i in range(3)])
    per = walk_msgs.perception_msg(1, [7, 9, 8], pos, 0)
    assert per.header.frame_id == "seg1_body" and per.width == 3 and per.height == 1
    assert [f.name for f in per.fields] == ["x", "y", "z", "index"] and per.point_step == 28
    got = walk_msgs.perception_from_msg(per)
    assert sorted(got) == [7, 8, 9]
    np.testing.assert_array_equal(got[9], pos[1])                      # float64 end to end
    # the bytes are what a PointCloud2 reader expects: little-endian x, y, z doubles then an int32
    import struct
    assert struct.unpack_from("<dddi", bytes(per.data), 28) == (pos[1][0], pos[1][1], pos[1][2], 9)
    assert walk_msgs.perception_from_msg(walk_msgs.perception_msg(2, [], None, 0)) == {}
    per.fields = per.fields[:3]
    with pytest.raises(MessageError, match="fields"):
        walk_msgs.perception_from_msg(per)


def test_bridge_status_as_diagnostics_round_trips():
    from diagnostic_msgs.msg import DiagnosticStatus

    d = {"state": "running", "tick": 48, "sim_time": 1.0, "falls": 0, "bodies_touching": [2, 3], "error": None}
    msg = walk_msgs.bridge_status_msg(d, 1_000_000_000)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 0)
    st = msg.status[0]
    assert st.name == names.BRIDGE_DIAGNOSTIC and st.level == DiagnosticStatus.OK and st.message == "running"
    assert walk_msgs.bridge_status(msg) == d
    err = walk_msgs.bridge_status_msg({"state": "error", "error": "segment 2 silent"}, 0)
    assert err.status[0].level == DiagnosticStatus.ERROR and err.status[0].message == "segment 2 silent"
    other = walk_msgs.bridge_status_msg(d, 0)
    other.status[0].name = "someone_else"
    assert walk_msgs.bridge_status(other) is None                     # another node on /diagnostics


def test_frames_of_a_message_are_the_transforms_each_pose_gives_to_the_bit():
    """frames_from_arrays builds the three frames in one array (pqs_to_matrices): the same bytes as
    messages.pq_to_matrix of each pose, also for unnormalised and all-zero quaternions (the identity)."""
    from fcp_common.ros.messages import pq_to_matrix, pqs_to_matrices
    rng = np.random.default_rng(7)
    for n in (0, 1, 3, 5):
        for _ in range(200):
            pos, quat = rng.normal(size=(n, 3)), rng.normal(size=(n, 4)) * rng.uniform(1e-3, 10)
            if n:
                quat[rng.integers(n)] = 0.0
            each = np.array([pq_to_matrix(p, q) for p, q in zip(pos, quat)])
            got = pqs_to_matrices(pos, quat)
            assert got.shape == each.shape and got.tobytes() == each.tobytes()
    quat[1] = 0.0
    frames, gait = walk_msgs.frames_from_arrays(pos[:3], quat[:3], np.array([1.0, 3.0, 4.0, -1.0]))
    assert frames.shape == (3, 4, 4) and list(gait) == [1, 3, 4, -1]
    assert np.array_equal(frames[1][:3, :3], np.eye(3)) and np.array_equal(frames[1][:3, 3], pos[1])

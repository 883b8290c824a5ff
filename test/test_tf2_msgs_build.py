"""tf2_msgs/msg/TFMessage built locally by scripts/build_tf2_msgs.py works with rclpy: a publisher in one process
reaches a subscriber in another, the wire type hash is the official RIHS01, and rclpy's CDR bytes equal rosbags'.

CDR alignment padding: rmw_fastrtps does not zero the padding bytes it inserts (after a string, before the next
4/8-byte aligned field), so they can hold stale heap bytes; the installed geometry_msgs wheel does the same, e.g. a
serialised TransformStamped with frame_id "seg1" carries 0x7f after the string's NUL. rosbags writes zeros there.
So bytes are compared exactly for a message whose strings leave no padding (ALIGNED), and for a message with
padding (PADDED) after canonicalising rclpy's bytes through rosbags (deserialise, serialise) and checking that the
length and every byte rosbags does not treat as padding agree.

`make` builds it into the venv wherever gcc and g++ are found; the tests fail when they are and the build is absent,
and are skipped (with the reason printed) where there is no compiler to build it with
(`<venv>/bin/python scripts/build_tf2_msgs.py`)."""
import json
import subprocess
import sys

import pytest
from fixtures import tf2

TYPENAME = "tf2_msgs/msg/TFMessage"

# A TFMessage with two transforms and non-trivial values in every field (stamps, frames, translation, rotation).
MAKE_MSG = r"""
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

# string lengths (with NUL) 8 and 12, then 8 and 8, keep every following field aligned: no padding byte at all
ALIGNED = [("world_0", "seg1_base_0"), ("segment", "leg_1_a")]
PADDED = [("world", "seg1"), ("seg1", "seg2_leg_äö")]

def make_msg(frames):
    m = TFMessage()
    for i, (parent, child) in enumerate(frames):
        t = TransformStamped()
        t.header.stamp.sec = 1700000000 + i
        t.header.stamp.nanosec = 123456789 - i
        t.header.frame_id = parent
        t.child_frame_id = child
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = 0.5 + i, -1.25, 3.0e-3
        t.transform.rotation.x, t.transform.rotation.y = 0.1, -0.2
        t.transform.rotation.z, t.transform.rotation.w = 0.3, 0.927361849549570
        m.transforms.append(t)
    return m

def summary(m):
    return [[t.header.stamp.sec, t.header.stamp.nanosec, t.header.frame_id, t.child_frame_id,
             t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
             t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w]
            for t in m.transforms]
"""

SERIALISE = MAKE_MSG + r"""
import json
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore

ts = get_typestore(Stores.ROS2_JAZZY)
T = ts.types

def rosbags_msg(m):
    return T["tf2_msgs/msg/TFMessage"](transforms=[
    T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=s[0], nanosec=s[1]),
                                        frame_id=s[2]),
        child_frame_id=s[3],
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=s[4], y=s[5], z=s[6]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=s[7], y=s[8], z=s[9], w=s[10])))
    for s in summary(m)])

out = {"rihs01": ts.hash_rihs01("tf2_msgs/msg/TFMessage")}
for name, frames in (("aligned", ALIGNED), ("padded", PADDED)):
    m = make_msg(frames)
    ours = bytes(serialize_message(m))
    theirs = bytes(ts.serialize_cdr(rosbags_msg(m), "tf2_msgs/msg/TFMessage"))
    canon = bytes(ts.serialize_cdr(ts.deserialize_cdr(ours, "tf2_msgs/msg/TFMessage"), "tf2_msgs/msg/TFMessage"))
    back = deserialize_message(theirs, type(m))
    out[name] = {"rclpy": ours.hex(), "rosbags": theirs.hex(), "canonical": canon.hex(), "sent": summary(m),
                 "back": summary(back)}
print(json.dumps(out))
"""

SUBSCRIBER = MAKE_MSG + r"""
import json, sys
import rclpy
from tf2_msgs.msg import TFMessage

rclpy.init()
n = rclpy.create_node("tf2_build_sub")
got, raw = [], []
n.create_subscription(TFMessage, sys.argv[1], got.append, 10)
n.create_subscription(TFMessage, sys.argv[1], raw.append, 10, raw=True)   # the serialised bytes off the wire
print("READY", flush=True)
while not (got and raw):
    rclpy.spin_once(n, timeout_sec=0.5)
print(json.dumps({"received": summary(got[0]), "wire": bytes(raw[0]).hex()}), flush=True)
n.destroy_node()
rclpy.shutdown()
"""

PUBLISHER = MAKE_MSG + r"""
import sys, time
import rclpy
from tf2_msgs.msg import TFMessage

rclpy.init()
n = rclpy.create_node("tf2_build_pub")
p = n.create_publisher(TFMessage, sys.argv[1], 10)
deadline = time.monotonic() + 120.0
while p.get_subscription_count() == 0 and time.monotonic() < deadline:
    rclpy.spin_once(n, timeout_sec=0.1)
info = n.get_publishers_info_by_topic(sys.argv[1])
print("HASH", str(info[0].topic_type_hash) if info else "none", "TYPE", info[0].topic_type if info else "none",
      flush=True)
m = make_msg(ALIGNED)
while time.monotonic() < deadline:   # keep publishing until the test stops us (the subscriber may match late)
    p.publish(m)
    rclpy.spin_once(n, timeout_sec=0.1)
"""


@pytest.fixture(scope="module")
def tf2_built():
    """Skip the module (printing why) unless the venv can import the locally built tf2_msgs typesupport."""
    res = subprocess.run([sys.executable, "-c", "from tf2_msgs.msg import TFMessage; TFMessage.__class__."
                          "__import_type_support__(); assert TFMessage._TYPE_SUPPORT is not None"],
                         capture_output=True, text=True)
    if res.returncode != 0:
        reason = ("tf2_msgs is not built in this venv (run `%s scripts/build_tf2_msgs.py`): %s"
                  % (sys.executable, (res.stderr.strip().splitlines() or ["?"])[-1]))
        if tf2.compiler_available():                 # `make` builds it wherever it can: then its absence is a failure
            pytest.fail(reason + " although gcc and g++ are here (make builds it)")
        print(reason)
        pytest.skip(reason + "; no gcc/g++ here to build it")



def test_serialisation_equals_rosbags(tf2_built, python, ros_env):
    res = subprocess.run([python, "-c", SERIALISE], env=ros_env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["rihs01"] == "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
    al, pad = out["aligned"], out["padded"]
    assert al["rclpy"] == al["rosbags"]                      # no padding: every byte defined, all equal
    # 4 header + 4 count + (sec, nanosec, len 12 + 8 + len 4 + 12 + 56) + (12 + 8 + 4 + 8 + 56)
    assert len(bytes.fromhex(al["rclpy"])) == 188
    assert al["back"] == al["sent"] and pad["back"] == pad["sent"]   # rosbags' bytes read back by rclpy
    ours, theirs = bytes.fromhex(pad["rclpy"]), bytes.fromhex(pad["rosbags"])
    # 4 header + 4 count + (sec, nanosec, len 12 + "world" 6 + pad 2 + 4 + "seg1" 5 + pad 7 + 56)
    #                   + (12 + "seg1" 5 + pad 3 + 4 + "seg2_leg_äö" 14 + pad 2 + 56)
    assert len(ours) == len(theirs) == 196
    assert pad["canonical"] == pad["rosbags"]
    # the bytes that differ, if any, are padding: zero in rosbags' output and directly after a string's NUL run
    for i in (i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b):
        assert theirs[i] == 0 and i > 0 and 0 in theirs[max(0, i - 7):i], i


def test_publish_reaches_subscriber_in_another_process(tf2_built, python, ros_env, spawn):
    topic = "/tf_build_check"
    sub = spawn([python, "-c", SUBSCRIBER, topic], env=ros_env)
    assert sub.stdout.readline().strip() == "READY", sub.stderr.read()
    pub = spawn([python, "-c", PUBLISHER, topic], env=ros_env)
    try:
        out, err = sub.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        sub.kill()
        pytest.fail("subscriber received nothing: " + sub.stderr.read())
    assert sub.returncode == 0, err
    got = json.loads(out.strip().splitlines()[-1])
    ser = subprocess.run([python, "-c", SERIALISE], env=ros_env, capture_output=True, text=True, timeout=120)
    expected = json.loads(ser.stdout.strip().splitlines()[-1])
    assert got["received"] == expected["aligned"]["sent"]
    assert got["wire"] == expected["aligned"]["rosbags"]     # the bytes on the wire are rosbags' bytes
    line = pub.stdout.readline().split()
    assert line[:2] == ["HASH", expected["rihs01"]] and line[3] == TYPENAME

"""tf2_msgs/msg/TFMessage for recordings, serialised with ``rosbags`` (there is no tf2_msgs wheel for this
platform, so rclpy cannot make the type; rosbags knows every standard ROS 2 Jazzy type and writes the same CDR).

:func:`serialize_tf` turns a list of fcp_bringup.viewer.frames transforms into the CDR bytes of one TFMessage;
:data:`TF_TYPE`, :func:`tf_definition` and :func:`tf_type_hash` are what the bag's schema and channel need.
"""
from functools import lru_cache
from typing import Sequence

TF_TYPE = "tf2_msgs/msg/TFMessage"


@lru_cache(maxsize=1)
def _store():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def tf_definition() -> str:
    """The ros2msg text of TFMessage with its dependencies (rosbag2's delimiter format)."""
    text, _ = _store().generate_msgdef(TF_TYPE, ros_version=2)
    return text


def tf_type_hash() -> str:
    """RIHS01 hash of TFMessage (the same as the ROS 2 type description's)."""
    return _store().hash_rihs01(TF_TYPE)


def serialize_tf(transforms: Sequence, stamp_ns: int) -> bytes:
    """CDR bytes of a TFMessage: one geometry_msgs/TransformStamped per (parent, child, translation (3,),
    quaternion (4,) x y z w), all stamped `stamp_ns` (sim time)."""
    ts = _store()
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Stamped, Tr = T["geometry_msgs/msg/TransformStamped"], T["geometry_msgs/msg/Transform"]
    Vec, Quat = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    stamp = Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
    out = []
    for parent, child, t, q in transforms:
        out.append(Stamped(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
                           transform=Tr(translation=Vec(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                                        rotation=Quat(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                                      w=float(q[3])))))
    return bytes(ts.serialize_cdr(T[TF_TYPE](transforms=out), TF_TYPE))


def deserialize_tf(data: bytes):
    """The rosbags TFMessage of CDR bytes."""
    return _store().deserialize_cdr(bytes(data), TF_TYPE)

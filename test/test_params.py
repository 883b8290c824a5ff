"""fcp_common.ros.params: typed, ranged, read-only parameters declared through rclpy's public API; every bad value
or unknown name is a ConfigError that names it (the nodes turn it into exit 2)."""
import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from fcp_common.errors import ConfigError
from fcp_common.ros import params
from fcp_common.ros.params import Param

PARAMS = (Param("count", int, 3, "a count", (1, 10)), Param("gain", float, 0.5, "a gain", (0.0, 2.0)),
          Param("mode", str, "a", "a mode", choices=("a", "b")), Param("flag", bool, False, "a flag"),
          Param("u0", list, [], "numbers", (-5.0, 5.0)), Param("ids", tuple, [1, 2], "integers", (1, 9)))


def declared(*ros_args):
    ctx = rclpy.Context()
    rclpy.init(args=["x", "--ros-args", *ros_args], context=ctx, domain_id=0)
    node = Node("param_test", context=ctx, **params.NODE_OPTIONS)
    try:
        return params.declare_all(node, PARAMS), node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_defaults_and_overrides():
    v, _ = declared()
    assert v == {"count": 3, "gain": 0.5, "mode": "a", "flag": False, "u0": [], "ids": [1, 2]}
    v, _ = declared("-p", "count:=7", "-p", "gain:=1", "-p", "mode:=b", "-p", "flag:=true", "-p", "u0:=[0, 2]",
                    "-p", "ids:=[3, 4]")
    assert v == {"count": 7, "gain": 1.0, "mode": "b", "flag": True, "u0": [0.0, 2.0], "ids": [3, 4]}
    assert isinstance(v["gain"], float) and all(isinstance(x, float) for x in v["u0"])    # integers accepted


@pytest.mark.parametrize("arg,message", [
    ("count:=11", "parameter count = 11 is out of range: allowed 1 .. 10"),
    ("count:=ten", "parameter count = 'ten' has the wrong type: expected 1 .. 10 (int)"),
    ("gain:=-0.1", "parameter gain = -0.1 is out of range: allowed 0.0 .. 2.0"),
    ("mode:=c", "parameter mode = 'c' is not allowed: allowed a | b"),
    ("flag:=3", "parameter flag = 3 has the wrong type"),
    ("u0:=[1.0, 9.0]", "parameter u0 = [1.0, 9.0] has an element out of range: allowed -5.0 .. 5.0"),
    ("ids:=[1.5]", "parameter ids = [1.5] has the wrong type"),
    ("cuont:=3", "unknown parameter(s) cuont; known: count, gain, mode, flag, u0, ids"),
])
def test_bad_values_and_unknown_names_are_named(arg, message):
    with pytest.raises(ConfigError) as e:
        declared("-p", arg)
    assert message in str(e.value)


def test_declared_with_descriptors_read_only():
    ctx = rclpy.Context()
    rclpy.init(args=["x", "--ros-args", "-p", "gain:=1.5", "-p", "use_sim_time:=true"], context=ctx, domain_id=0)
    node = Node("param_test", context=ctx, **params.NODE_OPTIONS)
    try:
        params.declare_all(node, PARAMS)
        d = node.describe_parameter("gain")
        assert d.read_only and d.floating_point_range[0].to_value == 2.0 and d.description == "a gain"
        assert node.get_parameter("use_sim_time").value is True          # rclpy's own stay what they are
        res = node.set_parameters([Parameter("gain", Parameter.Type.DOUBLE, 0.7)])
        assert not res[0].successful and node.get_parameter("gain").value == 1.5
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)

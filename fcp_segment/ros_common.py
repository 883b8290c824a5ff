"""Shared rclpy plumbing of the node shells (bridge, planner, segments): typed parameters with ranges,
QoS profiles, message conversions and the spin_once main loop. The numpy core never imports this module."""
import signal
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
from geometry_msgs.msg import Pose
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .robot import ConfigError
from .transforms import matrix_to_quat, quat_to_matrix, homogeneous

SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                        durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class Param:
    name: str
    kind: type
    default: object
    description: str
    range: Optional[Tuple] = None        # (lo, hi) for numbers (for arrays: of every element)
    choices: Optional[Tuple] = None      # allowed strings


_KINDS = {int: ParameterType.PARAMETER_INTEGER, float: ParameterType.PARAMETER_DOUBLE,
          str: ParameterType.PARAMETER_STRING, bool: ParameterType.PARAMETER_BOOL,
          list: ParameterType.PARAMETER_DOUBLE_ARRAY, tuple: ParameterType.PARAMETER_INTEGER_ARRAY}
_KIND_NAMES = {int: "int", float: "float", str: "str", bool: "bool", list: "double[]", tuple: "int[]"}


def descriptor(p: Param) -> ParameterDescriptor:
    """ParameterDescriptor with type, description and range (list = double array, tuple = integer array)."""
    d = ParameterDescriptor(type=_KINDS[p.kind], description=p.description)
    if p.range and p.kind is int:
        d.integer_range = [IntegerRange(from_value=int(p.range[0]), to_value=int(p.range[1]), step=1)]
    elif p.range and p.kind is float:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.range[0]), to_value=float(p.range[1]),
                                                     step=0.0)]
    if p.choices:
        d.additional_constraints = "one of: " + ", ".join(p.choices)
    return d


def allowed(p: Param) -> str:
    if p.range:
        return f"{p.range[0]} .. {p.range[1]}"
    if p.choices:
        return " | ".join(p.choices)
    return {int: "an integer", float: "a number", str: "a string", bool: "true | false",
            list: "a list of numbers", tuple: "a list of integers"}[p.kind]


def declare_all(node, params: Sequence[Param]) -> dict:
    """Declare every parameter on `node` and return {name: value}. Raises ConfigError naming the parameter and
    its allowed range for a value out of range, of the wrong type, not among the choices, or unknown."""
    from rclpy.parameter import Parameter
    out = {}
    overrides = node._parameter_overrides
    for p in params:
        default = list(p.default) if p.kind in (list, tuple) else p.default
        if p.kind is list and not default:
            default = Parameter.Type.DOUBLE_ARRAY
        # accept integers where numbers are asked for (`-p duration:=10`, `-p u0:=[0, 1]`)
        ov = overrides.get(p.name)
        if ov is not None and p.kind is float and ov.type_ == Parameter.Type.INTEGER:
            overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE, float(ov.value))
        elif ov is not None and p.kind is list and ov.type_ == Parameter.Type.INTEGER_ARRAY:
            overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in ov.value])
        try:
            node.declare_parameter(p.name, default, descriptor(p))
        except InvalidParameterValueException:
            bad = node._parameter_overrides.get(p.name)
            raise ConfigError(f"parameter {p.name} = {bad.value if bad else '?'} is out of range: allowed "
                              f"{allowed(p)}") from None
        except InvalidParameterTypeException:
            bad = node._parameter_overrides.get(p.name)
            raise ConfigError(f"parameter {p.name} = {bad.value if bad else '?'!r} has the wrong type: "
                              f"expected {allowed(p)} ({_KIND_NAMES[p.kind]})") from None
        v = node.get_parameter(p.name).value
        if p.choices and v not in p.choices:
            raise ConfigError(f"parameter {p.name} = {v!r} is not allowed: allowed {allowed(p)}")
        if p.kind in (list, tuple):
            v = list(v)
            if p.range and any(not (p.range[0] <= x <= p.range[1]) for x in v):
                raise ConfigError(f"parameter {p.name} = {v} has an element out of range: allowed {allowed(p)}")
        out[p.name] = v
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters))
    if unknown:
        raise ConfigError(f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(p.name for p in params)}")
    return out


def usage(command: str, summary: str, params: Sequence[Param], extra: Sequence[str] = ()) -> str:
    lines = [f"usage: {command} [--ros-args -p NAME:=VALUE ...]", "", summary, "Parameters:"]
    for p in params:
        lines.append(f"  {p.name:<18} {_KIND_NAMES[p.kind]:<8} default {p.default!r:<14} allowed {allowed(p)}")
        lines.append(f"  {'':<18} {p.description}")
    lines.extend(extra)
    return "\n".join(lines)


def stamp(t_ns: int):
    """(sec, nanosec) of a sim time in integer nanoseconds."""
    return divmod(int(t_ns), 10 ** 9)


def stamp_ns(header) -> int:
    return header.stamp.sec * 10 ** 9 + header.stamp.nanosec


def pose_msg(T: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a (4, 4) transform."""
    return pq_msg(T[:3, 3], matrix_to_quat(T[:3, :3]))


def pq_msg(pos, quat) -> Pose:
    """geometry_msgs/Pose of a position (3,) and quaternion (x, y, z, w)."""
    p = Pose()
    p.position.x, p.position.y, p.position.z = float(pos[0]), float(pos[1]), float(pos[2])
    p.orientation.x, p.orientation.y = float(quat[0]), float(quat[1])
    p.orientation.z, p.orientation.w = float(quat[2]), float(quat[3])
    return p


def pose_to_matrix(p: Pose) -> np.ndarray:
    """(4, 4) transform of a geometry_msgs/Pose."""
    q = (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)
    if not any(q):
        q = (0.0, 0.0, 0.0, 1.0)
    return homogeneous(quat_to_matrix(q), (p.position.x, p.position.y, p.position.z))


def install_stop_handlers(callback) -> None:
    """Route SIGINT/SIGTERM to `callback(signum)` (call after creating an EventsExecutor, which installs its own
    handlers); the spin_once loop then ends cleanly."""
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda signum, frame: callback(signum))


def node_main(argv, command: str, usage_text: str, make_node, exit_config: int = 2, exit_error: int = 1) -> int:
    """The main() of every node executable: --help, refuse stray arguments, rclpy.init, build the node with
    `make_node(argv)` (a ConfigError -> logged, exit_config), drive `node.run(executor)` on an EventsExecutor
    (spin_once loop inside run; SIGINT/SIGTERM routed to node.request_stop), clean up (node.close() if it has
    one), return the exit code."""
    import sys

    import rclpy
    import rclpy.logging
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    rest = remove_ros_args(args=argv)[1:]
    if any(a in ("-h", "--help") for a in rest):
        print(usage_text)
        return 0
    if rest:
        print(f"{command}: unknown argument(s) {' '.join(rest)}; parameters are given as "
              f"--ros-args -p NAME:=VALUE\n\n{usage_text}", file=sys.stderr)
        return exit_config
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = exit_error
    try:
        try:
            node = make_node(argv)
        except ConfigError as e:
            rclpy.logging.get_logger(command.replace("-", "_")).error(f"{command}: {e}")
            return exit_config
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        install_stop_handlers(node.request_stop)      # after the executor, which installs its own handlers
        executor.add_node(node)
        try:
            code = node.run(executor)
        except ConfigError as e:
            node.get_logger().error(str(e))
            code = exit_config
        executor.remove_node(node)
        executor.shutdown()
    finally:
        if node is not None:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code

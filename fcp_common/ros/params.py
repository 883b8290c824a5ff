"""Typed node parameters with ranges (ParameterDescriptor), their validation and the --help text."""
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ..errors import ConfigError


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
    d = ParameterDescriptor(type=_KINDS[p.kind], description=p.description, read_only=True)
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


# what a node created with NODE_OPTIONS has without any override: rclpy's own parameters
RCLPY_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
# every node of the project is created with these: each `-p NAME:=VALUE` (and params-file entry) becomes a
# parameter at once, so that declare_all can read it, validate it and tell an unknown one by its name
NODE_OPTIONS = {"automatically_declare_parameters_from_overrides": True}


def check_value(p: Param, raw):
    """The value of parameter p from `raw` (an override or the default), integers accepted where numbers are
    asked for; ConfigError naming the parameter and its allowed values otherwise."""
    if p.kind is float and isinstance(raw, int) and not isinstance(raw, bool):
        raw = float(raw)
    if p.kind is list and isinstance(raw, (list, tuple)) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                                for x in raw):
        raw = [float(x) for x in raw]
    if p.kind is tuple and isinstance(raw, (list, tuple)):
        raw = list(raw)
    ok = {int: lambda v: isinstance(v, int) and not isinstance(v, bool),
          float: lambda v: isinstance(v, float), str: lambda v: isinstance(v, str), bool: lambda v: isinstance(v, bool),
          list: lambda v: isinstance(v, list) and all(isinstance(x, float) for x in v),
          tuple: lambda v: isinstance(v, list) and all(isinstance(x, int) and not isinstance(x, bool) for x in v)}
    if not ok[p.kind](raw):
        raise ConfigError(f"parameter {p.name} = {raw!r} has the wrong type: expected {allowed(p)} "
                          f"({_KIND_NAMES[p.kind]})")
    if p.choices and raw not in p.choices:
        raise ConfigError(f"parameter {p.name} = {raw!r} is not allowed: allowed {allowed(p)}")
    if p.range and p.kind in (int, float) and not (p.range[0] <= raw <= p.range[1]):
        raise ConfigError(f"parameter {p.name} = {raw} is out of range: allowed {allowed(p)}")
    if p.range and p.kind in (list, tuple) and any(not (p.range[0] <= x <= p.range[1]) for x in raw):
        raise ConfigError(f"parameter {p.name} = {raw} has an element out of range: allowed {allowed(p)}")
    return raw


def declare_all(node, params: Sequence[Param]) -> dict:
    """Declare every parameter on `node` (created with NODE_OPTIONS) with its descriptor, read-only, and return
    {name: value}. Raises ConfigError naming the parameter and its allowed values for a value out of range, of the
    wrong type, not among the choices, or unknown. Public rclpy API only: the overrides were declared as given
    (auto-declare); each is read, checked, undeclared and declared again with its descriptor."""
    out = {}
    for p in params:
        v = list(p.default) if p.kind in (list, tuple) else p.default     # a default is taken as it is
        if node.has_parameter(p.name):
            v = check_value(p, node.get_parameter(p.name).value)
            node.undeclare_parameter(p.name)
        if v == [] and p.kind in (list, tuple):      # an empty array has no type of its own: declare it unset
            from rclpy.parameter import Parameter
            empty = Parameter.Type.DOUBLE_ARRAY if p.kind is list else Parameter.Type.INTEGER_ARRAY
            node.declare_parameter(p.name, empty, descriptor(p), ignore_override=True)
        else:
            node.declare_parameter(p.name, v, descriptor(p), ignore_override=True)
        out[p.name] = v
    known = {p.name for p in params} | RCLPY_PARAMETERS
    unknown = sorted(set(node.get_parameters_by_prefix("")) - known)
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

"""Typed node parameters with ranges (ParameterDescriptor), their validation and the --help text."""
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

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

"""A message's CDR bytes as DDS carries them, from the bytes rclpy's serialize_message gives.

rclpy's serialize_message (rmw_fastrtps' rmw_serialize) differs from what Fast DDS itself puts on the wire for the
same message in two ways, both measured here (test/test_cdr.py): the buffer is the *estimated* size, and the
estimate counts the alignment of a sequence's elements even when the sequence is empty (a JointState command,
with empty velocity and effort, comes out 8 bytes too long); and the alignment gaps between fields are not
written, so they hold whatever the allocation held (DDS writes zeros). A subscriber decodes either; a strict
reader of a recording (the rosbags library) refuses the first, and the second makes a recording's bytes differ
from run to run. canonical(data, msg_type) gives the bytes DDS would have carried: the same fields, zeros in the
gaps, the exact length. The recorder applies it to the tap files' records (fcp_common.tap_file), whose writers
use serialize_message.

CDR version 1 as ROS 2 uses it: a 4-byte encapsulation header (00 01 = little-endian), then each primitive aligned
to its size from the start of the payload; strings as uint32 length (NUL included) + bytes; sequences as uint32
count + elements; fixed arrays without a count.
"""
import struct
from typing import Dict, List, Tuple

from rclpy.serialization import serialize_message
from rosidl_parser.definition import (
    AbstractGenericString,
    AbstractNestedType,
    AbstractWString,
    Array,
    BasicType,
    NamespacedType,
)

from .message_types import message_class

HEADER = 4                      # CDR encapsulation header
_PRIMITIVE = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "uint16": 2, "int16": 2, "wchar": 2,
              "uint32": 4, "int32": 4, "float": 4, "uint64": 8, "int64": 8, "double": 8, "long double": 16}
_U32 = struct.Struct("<I")
_PLANS: Dict[type, list] = {}


class CdrError(ValueError):
    """The bytes are not a CDR message of the type (too short, a length beyond the end)."""


def _class_of(t: NamespacedType):
    return message_class("/".join(list(t.namespaces) + [t.name]))


def _dense(cls):
    """(element size, element count) when every primitive of message class `cls`, at any depth, is of one size and
    there is no string or sequence (a sequence of it is then one block without gaps); else None."""
    sizes, count = set(), 0
    for t in cls.SLOT_TYPES:
        if isinstance(t, BasicType):
            sizes.add(_PRIMITIVE[t.typename])
            count += 1
        elif isinstance(t, NamespacedType):
            d = _dense(_class_of(t))
            if d is None:
                return None
            sizes.add(d[0])
            count += d[1]
        elif isinstance(t, Array) and isinstance(t.value_type, BasicType):
            sizes.add(_PRIMITIVE[t.value_type.typename])
            count += t.size
        else:
            return None
    return (sizes.pop(), count) if len(sizes) == 1 else None


def _op(t) -> tuple:
    if isinstance(t, BasicType):
        return ("prim", _PRIMITIVE[t.typename])
    if isinstance(t, AbstractWString):
        return ("wstring",)
    if isinstance(t, AbstractGenericString):
        return ("string",)
    if isinstance(t, NamespacedType):
        return ("struct", _plan(_class_of(t)))
    if isinstance(t, AbstractNestedType):
        vt = t.value_type
        n = t.size if isinstance(t, Array) else None          # None: a sequence (its count is in the data)
        if isinstance(vt, BasicType):
            return ("prims", n, _PRIMITIVE[vt.typename])
        if isinstance(vt, NamespacedType):
            cls = _class_of(vt)
            d = _dense(cls)
            if d is not None:
                return ("prims", n, d[0], d[1])              # elements of d[1] primitives of size d[0] each
            return ("items", n, ("struct", _plan(cls)))
        return ("items", n, _op(vt))
    raise TypeError(f"unsupported field type {t!r}")


def _plan(cls) -> list:
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = [_op(t) for t in cls.SLOT_TYPES]
    return plan


def _align(off: int, n: int, gaps: List[Tuple[int, int]]) -> int:
    """`off` aligned to `n` bytes; the gap, if any, appended to `gaps`."""
    pad = (-off) % n
    if pad:
        gaps.append((off, off + pad))
    return off + pad


def _u32(data, off: int, what: str) -> int:
    """The uint32 at payload offset `off` (a string length or a sequence count)."""
    if len(data) < HEADER + off + 4:
        raise CdrError(f"cut short in a {what}")
    return _U32.unpack_from(data, HEADER + off)[0]


def _walk(op, data, off: int, gaps: List[Tuple[int, int]]) -> int:
    """The payload offset after the field `op` at payload offset `off`; alignment gaps appended to `gaps`."""
    kind = op[0]
    if kind == "prim":
        return _align(off, op[1], gaps) + op[1]
    if kind == "struct":
        for o in op[1]:
            off = _walk(o, data, off, gaps)
        return off
    if kind in ("string", "wstring"):
        off = _align(off, 4, gaps)
        n = _u32(data, off, "string length")
        return off + 4 + (4 * n if kind == "wstring" else n)
    count = op[1]
    if count is None:                                       # a sequence: its count first
        off = _align(off, 4, gaps)
        count = _u32(data, off, "sequence count")
        off += 4
    if kind == "prims":
        size = op[2]
        per = op[3] if len(op) > 3 else 1
        if count:                                           # no alignment for an empty sequence
            off = _align(off, size, gaps) + count * per * size
        return off
    for _ in range(count):                                  # "items"
        off = _walk(op[2], data, off, gaps)
    return off


def canonical(data: bytes, msg_type) -> bytes:
    """`data` (a CDR message of class `msg_type`, e.g. from serialize_message) as DDS carries it: zeros in the
    alignment gaps, no bytes after the last field. CdrError when `data` is too short for the message it holds."""
    gaps: List[Tuple[int, int]] = []
    end = HEADER + _walk(("struct", _plan(msg_type)), data, 0, gaps)
    if end > len(data):
        raise CdrError(f"{len(data)} bytes, the {msg_type.__name__} they hold needs {end}")
    out = bytearray(data[:end])
    for a, b in gaps:
        out[HEADER + a:HEADER + b] = bytes(b - a)
    return bytes(out)


def serialize(msg) -> bytes:
    """rclpy's serialize_message(msg), canonical (the bytes DDS carries for `msg`)."""
    return canonical(serialize_message(msg), type(msg))

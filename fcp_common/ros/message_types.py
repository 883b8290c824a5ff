"""A ROS message class from its type name ('pkg/msg/Type'): what the recorder, the replayer and the CDR walk
(fcp_common.ros.cdr) look up for types they know only by name."""
import importlib
from typing import Dict

_CLASS_CACHE: Dict[str, type] = {}


def message_class(type_name: str):
    """The Python class of a message type 'pkg/msg/Type' (or 'pkg/Type'); ValueError naming it when it is not of
    that form or not installed."""
    if type_name in _CLASS_CACHE:
        return _CLASS_CACHE[type_name]
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    try:
        cls = getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {type_name} is not installed: {exc}") from None
    _CLASS_CACHE[type_name] = cls
    return cls

"""`fcp-walk --params-file FILE`: check a ROS 2 parameters file, and make the copy the children get.

The file is the standard one (`rcl_yaml_param_parser`): a mapping of node keys (`seg3`, `planner`, `sim_bridge`,
`/**`, `/**/seg3`, `/robot_a/seg3`) to `{ros__parameters: {name: value}}`. What fcp-walk does with it:

1. Checks it: readable YAML, that structure, and rcl's own parser accepts it (a throwaway rclpy Context); a bad
   file is a :class:`ParamsFileError` naming the file and what is wrong (fcp-walk exits 2 before it starts
   anything).
2. Precedence: the parameters fcp-walk sets itself (`MANAGED`: its options and the structure of the run) win. They
   are taken out of every section of the copy, each with a note, because rcl lets a node-keyed file entry beat a
   `-p` argument whatever their order. Everything else (robot_file, latency_compensation, neighbour_timeout, the
   bridge's physics parameters, ...) comes from the file, then from the node's default.
3. One copy per kind of node (planner, bridge, segment) with only the parameters that node declares: every node
   refuses an unknown parameter by name, and a `/**` entry is usually meant for some of them only (e.g.
   latency_compensation for the segments). A parameter no node declares is a ParamsFileError (a typo).
4. Namespace: rcl matches a relative key (`seg3:`) only in the root namespace; with --namespace NS the copies key
   it `NS/seg3` so that the same file works for a robot in a namespace (absolute and wildcard keys are kept).
5. The copies are written to DIR/logs/params/KIND.yaml (a record of what the run used) and passed to the children
   with `--ros-args --params-file`.
"""
import os
from typing import Dict, List, Optional, Tuple

import yaml

from fcp_common import names

# the parameters fcp-walk passes itself (fcp_bringup.launch.run); a file's value for them is dropped with a note
MANAGED = frozenset({
    "segment_index", "num_segments", "use_sim_time", "scenario",                                 # structure
    "intersegment", "lockstep", "control_dt", "model", "perception_noise", "perception_seed",    # options
    "plan", "start_gate", "duration", "wait_for_segments", "startup_timeout",                    # bridge: the run
    "passive_stiffness", "passive_damping",                                                      # options
})
RESTART_MANAGED = frozenset({"timeout", "neighbour_timeout"})    # set by fcp-walk too while it restarts segments


class ParamsFileError(Exception):
    """A params file that cannot be used: the message names the file and the problem."""


def _rcl_check(path: str) -> None:
    """Let rcl's YAML parameter parser read the file (in a throwaway rclpy Context)."""
    import rclpy
    ctx = rclpy.Context()
    try:
        ctx.init(args=["fcp-walk", "--ros-args", "--params-file", path])
    except Exception as e:  # noqa: BLE001 - rclpy raises RCLError (not public) with rcl's message
        text = str(e).split("Error:", 1)[-1].strip()
        raise ParamsFileError(f"--params-file {path}: rcl cannot parse it: {text}") from None
    finally:
        try:
            ctx.try_shutdown()
        except Exception:  # noqa: BLE001
            pass


def load(path: str) -> Dict[str, dict]:
    """The parsed file {node key: {"ros__parameters": {...}}}; ParamsFileError naming the problem."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise ParamsFileError(f"--params-file {path}: {e.strerror or e}") from None
    except yaml.YAMLError as e:
        raise ParamsFileError(f"--params-file {path}: not valid YAML: {str(e).splitlines()[0]} "
                              f"({getattr(e, 'problem_mark', '')})".replace(" ()", "")) from None
    if not isinstance(doc, dict) or not doc:
        raise ParamsFileError(f"--params-file {path}: expected a mapping of node names (seg3:, planner:, /**:) to "
                              "{ros__parameters: {...}}, got " + (type(doc).__name__ if doc is not None else "nothing"))
    for key, sec in doc.items():
        if not isinstance(key, str) or not key.strip():
            raise ParamsFileError(f"--params-file {path}: node key {key!r} is not a node name")
        if not isinstance(sec, dict) or "ros__parameters" not in sec:
            raise ParamsFileError(f"--params-file {path}: section {key!r} has no ros__parameters mapping")
        if not isinstance(sec["ros__parameters"], dict):
            raise ParamsFileError(f"--params-file {path}: {key}.ros__parameters is not a mapping of parameter "
                                  "names to values")
    _rcl_check(path)
    return doc


def _key_in_ns(key: str, ns: str) -> str:
    """A relative node key moved into the namespace ns ("seg3" -> "robot_a/seg3"); others unchanged."""
    if key.startswith("/") or names.normalize_namespace(ns) == "/":
        return key
    return names.normalize_namespace(ns).lstrip("/") + "/" + key


def node_parameters() -> Dict[str, frozenset]:
    """{kind: the parameter names that node declares} for planner, bridge and segment (rclpy's own included)."""
    from fcp_common.ros.params import RCLPY_PARAMETERS
    from fcp_planner.node import PARAMS as PLANNER
    from fcp_segment.node import PARAMS as SEGMENT
    from fcp_sim_bridge.node import PARAMS as BRIDGE
    return {k: frozenset(p.name for p in v) | RCLPY_PARAMETERS
            for k, v in (("planner", PLANNER), ("bridge", BRIDGE), ("segment", SEGMENT))}


def forwarded(doc: Dict[str, dict], namespace: str = "/", path: str = "",
              known: Optional[Dict[str, frozenset]] = None,
              restarts: bool = False) -> Tuple[Dict[str, Dict[str, dict]], List[str]]:
    """({kind: the copy that kind of node gets}, notes): managed parameters removed (a note each; with `restarts`
    also RESTART_MANAGED), only the parameters of that kind, relative keys in `namespace`. ParamsFileError for a
    parameter no node declares."""
    managed = MANAGED | (RESTART_MANAGED if restarts else frozenset())
    known = node_parameters() if known is None else known
    every = frozenset().union(*known.values())
    notes = []
    for key, sec in doc.items():
        for name in sorted(sec["ros__parameters"]):
            if name not in every:
                raise ParamsFileError(f"--params-file {path}: {key}: no node has a parameter {name!r} (see "
                                      "fcp-segment --help, fcp-planner --help, fcp-sim-bridge --help)")
            if name in managed:
                notes.append(f"params file: {key}: {name} = {sec['ros__parameters'][name]!r} ignored: fcp-walk "
                             f"sets {name} itself")
    out = {}
    for kind, names_ in known.items():
        copy = {}
        for key, sec in doc.items():
            new_sec = dict(sec)
            new_sec["ros__parameters"] = {k: v for k, v in sec["ros__parameters"].items()
                                          if k in names_ and k not in managed}
            if new_sec["ros__parameters"]:
                copy[_key_in_ns(key, namespace)] = new_sec
        out[kind] = copy
    return out, notes


def value_for(doc: Optional[Dict[str, dict]], node: str, name: str, default=None, namespace: str = "/"):
    """The value of parameter `name` the file gives node `node` in `namespace` as rcl resolves it for the usual keys
    of the copy that node gets (forwarded: a relative key moved into the namespace): /** first, then the node's own
    (node, its fully qualified name, /**/node); `default` when none sets it."""
    if not doc:
        return default
    v = default
    for key in ("/**", node, names.resolve(node, namespace), "/**/" + node):
        sec = doc.get(key)
        if sec and name in sec.get("ros__parameters", {}):
            v = sec["ros__parameters"][name]
    return v


def write(doc: Dict[str, dict], path: str) -> Optional[str]:
    """Write a copy (YAML) and return its path; None (nothing written) for an empty copy, which rcl refuses."""
    if not doc:
        return None
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        yaml.safe_dump(doc, f, sort_keys=False, default_flow_style=None)
    return path

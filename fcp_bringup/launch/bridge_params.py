"""`fcp-walk --bridge-param NAME=VALUE`: more fcp-sim-bridge parameters for a run, read and checked once.

The same check serves the distributed walk (the launcher passes them as `-p NAME:=VALUE` on the bridge's command
line, fcp_bringup.launch.run) and the in-process twin (fcp_bringup.inprocess.TwinWalk), and the benchmarks'
--bridge-param: every value against the bridge's own parameter table (fcp_sim_bridge.node.PARAMS), and none of the
parameters that fcp-walk sets itself (params_file.MANAGED).
"""
from fcp_common.errors import ConfigError
from fcp_common.ros import params

from .params_file import MANAGED


def parse_bridge_params(items) -> dict:
    """{name: value} of command-line items NAME=VALUE (the value read as YAML: 150 an int, dantzig a string);
    ConfigError for an item without '='. The values are checked by bridge_overrides."""
    import yaml
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ConfigError(f"bridge parameter {item!r}: expected NAME=VALUE")
        out[name] = yaml.safe_load(value)
    return out


def bridge_overrides(given: dict) -> dict:
    """{name: value} of fcp-sim-bridge parameters, each checked against the bridge's own table; ConfigError for an
    unknown one, a bad value, or one that fcp-walk sets itself (params_file.MANAGED)."""
    from fcp_sim_bridge import node as bridge_node  # the bridge's table; pybullet is loaded only here
    table = {p.name: p for p in bridge_node.PARAMS}
    out = {}
    for name, value in given.items():
        if name in MANAGED:
            raise ConfigError(f"bridge parameter {name} is set by fcp-walk's options and run control, not here")
        if name not in table:
            raise ConfigError(f"unknown bridge parameter {name}: `fcp-sim-bridge --help` lists them")
        out[name] = params.check_value(table[name], value)
    return out


def read_bridge_params(items) -> dict:
    """parse_bridge_params then bridge_overrides: the checked {name: value} of NAME=VALUE items."""
    return bridge_overrides(parse_bridge_params(items))

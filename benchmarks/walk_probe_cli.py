"""The command line the in-process walk probes share (touchdown_jump.py, cp_echo.py; chain_lag.py and
chain_closure.py its plan check): the walk's scenario, S, duration and bridge parameters, checked before the walk
starts."""
import argparse
import json
import os
import sys
from typing import Optional

from fcp_bringup.launch.bridge_params import read_bridge_params
from fcp_common.errors import ConfigError
from fcp_planner.node import load_plan


def parser(description: str) -> argparse.ArgumentParser:
    """--scenario, --segments, --duration, --bridge-param (repeatable) and --out."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--scenario", default="flat_curve")
    ap.add_argument("--segments", type=int, default=10)
    ap.add_argument("--duration", type=float, default=None,
                    help="sim time [s]; default: the tail's u(S, t) reaches u_end (eq. 16), where fcp-walk's walk ends")
    ap.add_argument("--bridge-param", action="append", metavar="NAME=VALUE",
                    help="an fcp-sim-bridge parameter for the walk (repeatable), e.g. constraint_solver=dantzig")
    ap.add_argument("--out")
    return ap


def checked_plan(scenario: str, segments: int, prog: str):
    """The plan of the scenario for S segments, or None on bad input (the message naming it on stderr; the probe
    then exits with 2)."""
    try:
        return load_plan(scenario, segments)
    except ConfigError as e:          # a PlanError too
        print(f"{prog}: {e}", file=sys.stderr)
        return None


def checked_bridge_params(a, prog: str) -> Optional[dict]:
    """The parsed --bridge-param values, once the plan can be made and the duration is positive; on bad input
    None, the message naming it on stderr (the probe then exits with 2)."""
    try:
        bridge_params = read_bridge_params(a.bridge_param)
        load_plan(a.scenario, a.segments)
        if a.duration is not None and not a.duration > 0:
            raise ConfigError(f"--duration {a.duration}: must be > 0 s")
    except ConfigError as e:          # a PlanError too
        print(f"{prog}: {e}", file=sys.stderr)
        return None
    return bridge_params


def write_json(path: Optional[str], out: dict) -> None:
    """--out: the probe's whole result as JSON (its directory made); nothing without --out."""
    if path:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w") as f:
            json.dump(out, f, indent=1)


def run(argv, description: str, prog: str, probe):
    """Parse and check the command line, then `probe(scenario, segments, duration, bridge_params=...)`:
    (arguments, its result), or None on bad input (the message on stderr; the probe then exits with 2)."""
    a = parser(description).parse_args(argv)
    bridge_params = checked_bridge_params(a, prog)
    if bridge_params is None:
        return None
    return a, probe(a.scenario, a.segments, a.duration, bridge_params=bridge_params)

"""The command line the in-process walk probes share (touchdown_jump.py, cp_echo.py): the walk's scenario, S,
duration and bridge parameters, checked before the walk starts."""
import argparse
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

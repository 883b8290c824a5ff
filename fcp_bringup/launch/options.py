"""fcp-walk's command line: the options, their allowed values and their validation."""
import argparse
import math
import os
from typing import List, Optional

from fcp_common import names
from fcp_sim_bridge.urdf import PASSIVE_DAMPING_MAX, PASSIVE_STIFFNESS_MAX

INTERSEGMENT = ("active", "passive")
MODELS = ("per_segment", "single")
MAX_DURATION = 1e7              # the bridge's range for `duration`
DISCOVERY = ("server", "localhost", "subnet")


class UsageError(Exception):
    """A bad option or configuration: exit 2 with this message."""


def _parser():
    p = argparse.ArgumentParser(
        prog="fcp-walk",
        description="Run one walk of the fcp_walker robot: planner, pybullet bridge and one process per segment; "
                    "records the walk and writes metrics, plots and a video into --out.",
        epilog="Exit codes: 0 completed (or --duration ended a run that had not failed), 1 the walk failed, "
               "2 bad option/scenario/plan, 130/143 stopped by SIGINT/SIGTERM.")
    p.add_argument("--segments", type=int, required=True, metavar="N",
                   help=f"number of segments S ({names.MIN_SEGMENTS} .. {names.MAX_SEGMENTS})")
    p.add_argument("--scenario", required=True, metavar="NAME",
                   help="scenario: config/scenarios/NAME.yaml, or a path to a scenario YAML")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created; outputs replaced)")
    p.add_argument("--intersegment", choices=INTERSEGMENT, default="active",
                   help="intersegment joints servoed (active, default) or free (passive)")
    p.add_argument("--realtime", action="store_true",
                   help="the bridge steps on the wall clock with the latest commands (default: lockstep)")
    p.add_argument("--duration", type=float, metavar="SECONDS",
                   help=f"stop after this much sim time (0 < SECONDS <= {MAX_DURATION:g}); not a failure")
    p.add_argument("--no-record", action="store_true",
                   help="no walk.mcap: metrics from live subscriptions instead")
    p.add_argument("--no-video", action="store_true", help="no walk.gif")
    p.add_argument("--model", choices=MODELS, default="per_segment",
                   help="physics model of the bridge (single: S <= 16)")
    p.add_argument("--perception-noise", type=float, default=0.0, metavar="SIGMA_M",
                   help="Gaussian noise [m] on each coordinate of the CPs that segments 1 and 2 perceive "
                        "(assumption 5; seeded, the run stays deterministic; 0 .. 0.1, default 0)")
    p.add_argument("--passive-stiffness", type=float, default=0.0, metavar="NM_PER_RAD",
                   help="with --intersegment passive: a spring on each passive joint, torque -k q "
                        f"(0 .. {PASSIVE_STIFFNESS_MAX:g} N m/rad, default 0: limp)")
    p.add_argument("--passive-damping", type=float, default=0.0, metavar="NMS_PER_RAD",
                   help="with --intersegment passive: a damper on each passive joint, torque -c dq/dt "
                        f"(0 .. {PASSIVE_DAMPING_MAX:g} N m s/rad, default 0)")
    p.add_argument("--discovery", choices=DISCOVERY, default="server",
                   help="how the processes find each other: a Fast DDS discovery server of this run on 127.0.0.1 "
                        "(default: every S up to 40 starts, runs stay apart), localhost (ROS_AUTOMATIC_DISCOVERY_"
                        "RANGE=LOCALHOST: loses participants beyond about 32), subnet (multicast on the network: "
                        "for segments on other hosts)")
    p.add_argument("--discovery-address", default="127.0.0.1", metavar="IPV4",
                   help="with --discovery server: the address the server listens on (default 127.0.0.1; an "
                        "address the other hosts reach for segments started there)")
    return p


def parse_args(argv: Optional[List[str]] = None):
    """Parsed and validated options (--out made absolute); UsageError names the bad option and its allowed
    values."""
    from fcp_sim_bridge import urdf
    p = _parser()
    args = p.parse_args(argv)          # unknown options / bad types / choices: argparse's message, exit 2
    if not (names.MIN_SEGMENTS <= args.segments <= names.MAX_SEGMENTS):
        raise UsageError(f"--segments {args.segments} is out of range: allowed {names.MIN_SEGMENTS} .. "
                         f"{names.MAX_SEGMENTS}")
    if args.duration is not None and not (0.0 < args.duration <= MAX_DURATION and math.isfinite(args.duration)):
        raise UsageError(f"--duration {args.duration:g} is out of range: allowed 0 < SECONDS <= {MAX_DURATION:g} "
                         "(seconds of sim time)")
    if args.model == "single" and urdf.model_links(args.segments, "single") > urdf.MAX_LINKS:
        raise UsageError(f"--model single cannot load S = {args.segments} ({urdf.model_links(args.segments, 'single')}"
                         f" links > {urdf.MAX_LINKS}): allowed --segments <= 16 with --model single, or --model "
                         "per_segment")
    if not args.scenario.strip():
        raise UsageError("--scenario is empty: give a scenario name (e.g. straight) or a path")
    if not (0.0 <= args.perception_noise <= 0.1):
        raise UsageError(f"--perception-noise {args.perception_noise:g} is out of range: allowed 0 .. 0.1 m")
    for opt, v, hi in (("--passive-stiffness", args.passive_stiffness, PASSIVE_STIFFNESS_MAX),
                       ("--passive-damping", args.passive_damping, PASSIVE_DAMPING_MAX)):
        if not (0.0 <= v <= hi and math.isfinite(v)):
            raise UsageError(f"{opt} {v:g} is out of range: allowed 0 .. {hi:g}")
        if v and args.intersegment != "passive":
            raise UsageError(f"{opt} goes with --intersegment passive (active joints are servoed)")
    import socket
    try:
        socket.inet_aton(args.discovery_address)
    except OSError:
        raise UsageError(f"--discovery-address {args.discovery_address!r} is not an IPv4 address") from None
    if args.discovery_address != "127.0.0.1" and args.discovery != "server":
        raise UsageError("--discovery-address goes with --discovery server")
    out = os.path.abspath(args.out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    args.out = out
    return args

"""fcp-walk's command line: the options, their allowed values and their validation."""
import argparse
import math
import os
import re
from typing import List, Optional

from fcp_common import names
from fcp_common.perception import SEED_MAX as PERCEPTION_SEED_MAX
from fcp_sim_bridge.urdf import PASSIVE_DAMPING_MAX, PASSIVE_STIFFNESS_MAX

INTERSEGMENT = ("active", "passive")
MODELS = ("per_segment", "single")
MAX_DURATION = 1e7              # the bridge's range for `duration`
DISCOVERY = ("server", "localhost", "subnet")
TRANSPORTS = ("shm", "udp")     # --transport (README "Speed": no cost difference measurable between them here)
VIEW_PORT = 8765                # --view's default port (Foxglove's)
VIDEO_SPEEDUP = 2.0             # --video-speedup's default (walk.mp4 at 2x sim time; README "Watching a walk")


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
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory (created); one that holds an earlier run is refused unless --overwrite")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the earlier run in --out (its recording, metrics, plots, video and logs)")
    p.add_argument("--strict-graph", action="store_true",
                   help="stop the walk (exit 1) as soon as a second publisher appears on a topic that must have "
                        "exactly one (a segment's commands, frames, gait; the plan; the bridge's status and ground "
                        "truth); without it the intruder is reported in the summary and metrics.json")
    p.add_argument("--intersegment", choices=INTERSEGMENT, default="active",
                   help="intersegment joints servoed (active, default) or free (passive)")
    p.add_argument("--realtime", action="store_true",
                   help="the bridge steps on the wall clock with the latest commands (default: lockstep)")
    p.add_argument("--duration", type=float, metavar="SECONDS",
                   help=f"stop after this much sim time (0 < SECONDS <= {MAX_DURATION:g}); not a failure")
    p.add_argument("--no-record", action="store_true",
                   help="no walk.mcap: metrics from live subscriptions instead")
    p.add_argument("--no-video", action="store_true", help="no walk.gif and no walk.mp4")
    p.add_argument("--video-speedup", type=float, default=VIDEO_SPEEDUP, metavar="X",
                   help=f"walk.mp4 plays X times faster than sim time (1 = real time; default {VIDEO_SPEEDUP:g}: "
                        "the video step stays a small part of an S = 10 walk's wall time; 0.5 .. 100)")
    p.add_argument("--view", nargs="?", const=str(VIEW_PORT), default=None, metavar="PORT",
                   help=f"serve the walk live over the Foxglove WebSocket protocol on ws://localhost:PORT "
                        f"(default {VIEW_PORT}; 0 = any free port, printed); open it in the Foxglove app with "
                        "config/foxglove_layout.json")
    p.add_argument("--model", choices=MODELS, default="per_segment",
                   help="physics model of the bridge (single: S <= 16)")
    p.add_argument("--perception-noise", type=float, default=0.0, metavar="SIGMA_M",
                   help="Gaussian noise [m] on each coordinate of the CPs that segments 1 and 2 perceive "
                        "(assumption 5; seeded, the run stays deterministic; 0 .. 0.1, default 0)")
    p.add_argument("--perception-seed", type=int, default=0, metavar="N",
                   help="seed of the perception noise's generator: another seed, another draw of the same noise "
                        f"(0 .. {PERCEPTION_SEED_MAX}, default 0)")
    p.add_argument("--passive-stiffness", type=float, default=0.0, metavar="NM_PER_RAD",
                   help="with --intersegment passive: a spring on each passive joint, torque -k q "
                        f"(0 .. {PASSIVE_STIFFNESS_MAX:g} N m/rad, default 0: limp)")
    p.add_argument("--passive-damping", type=float, default=0.0, metavar="NMS_PER_RAD",
                   help="with --intersegment passive: a damper on each passive joint, torque -c dq/dt "
                        f"(0 .. {PASSIVE_DAMPING_MAX:g} N m s/rad, default 0)")
    p.add_argument("--bridge-param", action="append", default=[], metavar="NAME=VALUE",
                   help="another fcp-sim-bridge parameter for this walk, e.g. constraint_solver=dantzig or "
                        "solver_iterations=150 (repeatable; the value read as YAML and checked against the bridge's "
                        "own table; the same for the distributed walk and --inprocess)")
    p.add_argument("--discovery", choices=DISCOVERY, default="server",
                   help="how the processes find each other: a Fast DDS discovery server of this run on 127.0.0.1 "
                        "(default: every S up to 40 starts, runs stay apart), localhost (ROS_AUTOMATIC_DISCOVERY_"
                        "RANGE=LOCALHOST: loses participants beyond about 32), subnet (multicast on the network: "
                        "for segments on other hosts)")
    p.add_argument("--transport", choices=TRANSPORTS, default=None,
                   help="how DDS carries the data between the processes: shm (Fast DDS's own: shared memory + "
                        "UDPv4) or udp (FASTDDS_BUILTIN_TRANSPORTS=UDPv4 only: for processes on one kernel but in "
                        "different network namespaces or containers). Default: as $FASTDDS_BUILTIN_TRANSPORTS "
                        "says, else shm. --discovery localhost takes shm only (rmw_fastrtps sets its own)")
    p.add_argument("--namespace", default="", metavar="NS",
                   help="the robot's ROS namespace: every node (planner, bridge, segments, recorder, monitor) in "
                        "/NS, every topic under it (/NS/seg3/frames, /NS/clock); the recording keeps the canonical "
                        "names (/seg3/frames). Default: the root namespace")
    p.add_argument("--params-file", metavar="FILE",
                   help="a ROS 2 parameters file (keyed by node name: seg3:, planner:, sim_bridge:, /**:) forwarded "
                        "to every child with --params-file; the parameters fcp-walk sets itself (its options, "
                        "segment_index, num_segments, ...) are taken out of it with a note: fcp-walk's win")
    p.add_argument("--external-segments", action="store_true",
                   help="start planner, bridge, recorder and monitor only; print the command line of every segment "
                        "(with its environment) and wait for them to be started by hand, on this host or others")
    p.add_argument("--domain", type=int, metavar="ID",
                   help="ROS_DOMAIN_ID of the run (0 .. 232; default $ROS_DOMAIN_ID, else a free one reserved for "
                        "the run). Two runs on one domain need --discovery localhost|subnet and two namespaces")
    p.add_argument("--no-restart", action="store_true",
                   help="a segment process that dies or hangs ends the walk, naming it (default: it is restarted "
                        "from its last checkpoint and the walk goes on unchanged)")
    p.add_argument("--discovery-address", default="127.0.0.1", metavar="IPV4",
                   help="with --discovery server: the address the server listens on (default 127.0.0.1; an "
                        "address the other hosts reach for segments started there)")
    p.add_argument("--inprocess", action="store_true",
                   help="run the bridge and every segment in this one process, without DDS: the same code, "
                        "messages and outputs, ground truth equal to the distributed run's tick for tick "
                        "(lockstep only)")
    p.add_argument("--segments-per-process", type=int, default=1, metavar="K",
                   help="K segment nodes per OS process, each its own node with its own topics, on one executor "
                        "(default 1: one process per segment; results are the same for every K)")
    return p


#: what marks a directory as holding a run (fcp-walk's outputs)
RUN_FILES = ("walk.mcap", "metadata.yaml", "metrics.json", "walk.gif", "errors.png", "path.png", "logs")


def earlier_run(out: str) -> List[str]:
    """The outputs of an earlier run in directory `out` (empty when there is none)."""
    return [f for f in RUN_FILES if os.path.exists(os.path.join(out, f))]


def _bridge_params(args) -> dict:
    """{name: value} of the --bridge-param items, checked against fcp-sim-bridge's parameter table (one check for
    both runs: fcp_bringup.launch.bridge_params); UsageError names the item and what is wrong with it."""
    if not args.bridge_param:
        return {}
    from fcp_common.errors import ConfigError

    from .bridge_params import read_bridge_params
    from .params_file import RESTART_MANAGED
    try:
        given = read_bridge_params(args.bridge_param)
    except ConfigError as e:
        raise UsageError(f"--bridge-param: {e}") from None
    clash = sorted(set(given) & RESTART_MANAGED)
    if clash and not args.inprocess and not args.no_restart:
        raise UsageError(f"--bridge-param {clash[0]} is set by fcp-walk while it restarts segments: add "
                         "--no-restart to set it")
    return given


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
    if not (0 <= args.perception_seed <= PERCEPTION_SEED_MAX):
        raise UsageError(f"--perception-seed {args.perception_seed} is out of range: allowed 0 .. "
                         f"{PERCEPTION_SEED_MAX}")
    if not (0.5 <= args.video_speedup <= 100.0):
        raise UsageError(f"--video-speedup {args.video_speedup:g} is out of range: allowed 0.5 .. 100")
    if args.view is not None:
        try:
            args.view = int(args.view)
        except ValueError:
            raise UsageError(f"--view {args.view!r}: a port number 0 .. 65535") from None
        if not 0 <= args.view <= 65535:
            raise UsageError(f"--view {args.view} is out of range: allowed 0 .. 65535 (0 = any free port)")
        if args.no_record:
            raise UsageError("--view goes without --no-record: the view feeds on the recorder's messages")
    if args.inprocess and args.realtime:
        raise UsageError("--inprocess runs lockstep only: drop --realtime")
    if args.inprocess:                 # one process, no ROS graph: the graph's options have nothing to act on
        for opt, given in (("--external-segments", args.external_segments), ("--view", args.view is not None),
                           ("--params-file", args.params_file is not None), ("--namespace", bool(args.namespace)),
                           ("--segments-per-process", args.segments_per_process != 1),
                           ("--strict-graph", args.strict_graph), ("--transport", args.transport is not None)):
            if given:
                raise UsageError(f"{opt} goes with the distributed walk, not with --inprocess (one process, no "
                                 "ROS graph)")
    args.bridge_params = _bridge_params(args)
    if not (1 <= args.segments_per_process <= names.MAX_SEGMENTS):
        raise UsageError(f"--segments-per-process {args.segments_per_process} is out of range: allowed 1 .. "
                         f"{names.MAX_SEGMENTS}")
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
    if args.transport == "udp" and args.discovery == "localhost":
        raise UsageError("--transport udp does not go with --discovery localhost (rmw_fastrtps then configures "
                         "shared memory + UDP itself): allowed --transport shm, or --discovery server|subnet")
    if args.domain is not None and not 0 <= args.domain <= 232:
        raise UsageError(f"--domain {args.domain} is out of range: allowed 0 .. 232")
    ns = args.namespace.strip().strip("/")
    if ns and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*", ns):
        raise UsageError(f"--namespace {args.namespace!r} is not a ROS namespace: allowed letters, digits and '_' "
                         "(not first), tokens separated by '/', e.g. robot_a")
    args.namespace = names.normalize_namespace(ns)
    if args.params_file is not None:
        args.params_file = os.path.abspath(args.params_file)
    out = os.path.abspath(args.out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    earlier = earlier_run(out)
    if earlier and not args.overwrite:
        raise UsageError(f"--out {args.out} holds an earlier run ({', '.join(earlier)}): give --overwrite to "
                         "replace it, or another --out")
    args.out = out
    return args

"""`fcp-walk`: run one walk end to end (DESIGN.md section 5).

    fcp-walk --segments N --scenario NAME --out DIR [--intersegment active|passive] [--realtime]
             [--duration SECONDS] [--no-record] [--no-video] [--model per_segment|single]

What it does, in order:

1. Validates the options (a bad one: a message naming it and its allowed values, exit 2), loads the scenario and
   makes the plan in-process (fcp_planner.plan.make_plan): a bad scenario or an impossible plan fails here, before
   any process is started, with the planner's message (file, CP indices, assumption), exit 2.
2. ROS domain: $ROS_DOMAIN_ID when set, else the first free id of 1 .. 100 reserved with the lock-file protocol of
   test/conftest.py (an exclusive flock on $TMPDIR/fcp_walker_ros_domains/ID.lock, held for the run). Children
   get that id and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (ROS_LOCALHOST_ONLY and ROS_STATIC_PEERS removed).
3. In-process: the Recorder (DIR/walk.mcap + metadata.yaml; with --no-record a LiveCollector instead) and a small
   monitor node (/bridge/status, /ground_truth/bodies, /plan/initial_u).
4. So that the recording misses nothing: the monitor announces every topic the bridge and the segments will
   publish with an idle publisher of the same type and QoS, and `fcp-planner` starts meanwhile. Once the recorder is
   subscribed to all of them the idle publishers are removed (the recorder's subscriptions stay).
5. Starts `fcp-sim-bridge` (plan from the planner's topics, num_segments, model, lockstep, intersegment,
   control_dt, duration = --duration or the plan's max_sim_time, wait_for_segments, start_gate) and waits for the
   planner's latched /plan/initial_u and the bridge's publishers; then starts the N `fcp-segment` processes
   (segment_index, num_segments, u0 = /plan/initial_u, u_end and du of the scenario, initial_cp =
   plan.initial_cp[s-1], intersegment, control_dt, lockstep, use_sim_time). The bridge waits at its start gate
   until it has discovered every segment (state "gated"); this process opens the gate (a latched message on
   /bridge/start) once it, and so the recorder, sees every segment publisher too. Discovery between two
   processes can take seconds here: the gate makes sure tick 0 is recorded from every process.
6. Every child runs in its own session (process group) with PR_SET_PDEATHSIG = SIGTERM (it is stopped even when
   fcp-walk is killed), its output in DIR/logs/NAME.log.
7. Runs with a progress bar on stderr (u of head and tail: nearest point of f to /ground_truth/bodies; sim time;
   real-time factor) until
     - the tail's u(S, t) from ground truth reaches u_end            -> completed, reason "completed";
     - the bridge ends its --duration (status "done")                 -> reason "duration" (not a failure);
     - the bridge ends the plan's max_sim_time without completion    -> failure;
     - head or tail more than LOST_PITCHES segment pitches from f     -> failure, "the robot left f" (fallen);
     - the bridge reports an error (e.g. a segment timed out)         -> failure, the bridge's error text;
     - a child exits                                                  -> failure naming it and its exit code;
     - SIGINT / SIGTERM to fcp-walk                                   -> reason "interrupted by SIGINT" ...
8. Stops every child (SIGINT to its process group, SIGTERM after STOP_GRACE s, SIGKILL after KILL_GRACE s more)
   and reaps it, closes the recording, writes DIR/metrics.json, errors.png, path.png (fcp_bringup.metrics, from
   the recording: the same code as fcp-metrics) and DIR/walk.gif (fcp_bringup.video, unless --no-video), prints
   a summary.

Exit codes: 0 completed, or ended by --duration without a failure; 1 the walk failed (reason in metrics.json and
on stderr); 2 bad option, scenario or plan; 130 / 143 stopped by SIGINT / SIGTERM.

Test hook: FCP_WALK_SEGMENT_CMD (a shell-quoted command prefix) replaces `fcp-segment` for the segment processes;
the launcher appends the same --ros-args.
"""
import argparse
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

from fcp_bringup.launch import domains
from fcp_common import names

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}

CONTROL_DT = names.CONTROL_DT   # [s] the bridge's default tick
PLANNER_TIMEOUT = 60.0          # [s wall] planner start-up (imports + make_plan) until /plan/initial_u
RECORDER_TIMEOUT = 30.0         # [s wall] the recorder subscribed to every announced topic
STARTUP_TIMEOUT = 120.0         # [s wall] bridge + segments until the first tick (the bridge's startup_timeout)
STOP_GRACE = 8.0                # [s wall] after SIGINT before SIGTERM (the bridge waits <= 2 s for status acks)
LOOP_PERIOD = 0.1               # [s wall] the run loop: ground truth, status and children checked this often
KILL_GRACE = 3.0                # [s wall] after SIGTERM before SIGKILL
SEGMENT_CMD_ENV = "FCP_WALK_SEGMENT_CMD"
INTERSEGMENT = ("active", "passive")
MODELS = ("per_segment", "single")
MAX_DURATION = 1e7              # the bridge's range for `duration`

# A child is `python -c "from fcp_bringup.launcher import child; child()" PROG --ros-args ...` (ps shows PROG and
# its parameters): child() asks the kernel for SIGTERM when fcp-walk dies (even by SIGKILL), exits if that already
# happened, then runs the node's main() (or, for `--exec CMD ...`, execs an external command).
CHILD_CODE = "from fcp_bringup.launcher import child; child()"
CHILD_MAINS = {"fcp-planner": "fcp_planner.node", "fcp-sim-bridge": "fcp_sim_bridge.node",
               "fcp-segment": "fcp_segment.node"}
PARENT_ENV = "FCP_WALK_PID"


def child() -> None:
    """Entry point of a child process (see CHILD_CODE)."""
    import ctypes
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))       # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    parent = os.environ.pop(PARENT_ENV, "")
    if parent and os.getppid() != int(parent):
        sys.exit(1)                     # fcp-walk died before prctl: nobody would stop this process
    args = sys.argv[1:]
    if args and args[0] == "--exec":
        os.execvp(args[1], args[1:])
    prog = args[0]
    import importlib
    sys.argv = [prog] + args[1:]
    sys.exit(importlib.import_module(CHILD_MAINS[prog]).main())


class UsageError(Exception):
    """A bad option or configuration: exit 2 with this message."""


# --- options ---------------------------------------------------------------------------------------------------
def _parser():
    from fcp_common import names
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
    return p


def parse_args(argv: Optional[List[str]] = None):
    """Parsed and validated options; UsageError names the bad option and its allowed values."""
    from fcp_common import names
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
    out = os.path.abspath(args.out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError(f"--out {args.out}: exists and is not a directory")
    args.out = out
    return args


# --- ROS domain ------------------------------------------------------------------------------------------------
def reserve_domain():
    """(domain id, open lock file), see fcp_bringup.launch.domains; UsageError when every domain is taken."""
    try:
        return domains.reserve_domain()
    except domains.NoFreeDomain as e:
        raise UsageError(str(e)) from None


def ros_environment(env: Dict[str, str]):
    """(env for the children and this process, domain id, lock file or None)."""
    env = dict(env)
    lock = None
    raw = env.get("ROS_DOMAIN_ID", "").strip()
    if raw:
        try:
            dom = int(raw)
        except ValueError:
            raise UsageError(f"ROS_DOMAIN_ID = {raw!r} is not an integer: allowed 0 .. 232") from None
        if not 0 <= dom <= 232:
            raise UsageError(f"ROS_DOMAIN_ID = {dom} is out of range: allowed 0 .. 232")
    else:
        dom, lock = reserve_domain()
    env["ROS_DOMAIN_ID"] = str(dom)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)       # deprecated; would override the discovery range
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env, dom, lock


# --- child processes -------------------------------------------------------------------------------------------
@dataclass
class Child:
    name: str                  # planner, bridge, seg3
    label: str                 # what a message calls it: "segment 3 (fcp-segment, node seg3)"
    argv: List[str]
    log_path: str
    proc: Optional[subprocess.Popen] = None
    returncode: Optional[int] = None
    signals_sent: List[str] = field(default_factory=list)

    def start(self, env: Dict[str, str]) -> None:
        log = open(self.log_path, "w")
        env = dict(env, **{PARENT_ENV: str(os.getpid())})
        try:
            self.proc = subprocess.Popen(self.argv, env=env, stdin=subprocess.DEVNULL, stdout=log,
                                         stderr=subprocess.STDOUT, start_new_session=True, close_fds=True)
        finally:
            log.close()

    @property
    def pid(self) -> Optional[int]:
        return self.proc.pid if self.proc is not None else None

    def poll(self) -> Optional[int]:
        if self.proc is None:
            return None
        if self.returncode is None:
            self.returncode = self.proc.poll()
        return self.returncode

    def alive(self) -> bool:
        return self.proc is not None and self.poll() is None

    def signal(self, sig: int) -> None:
        """Signal the child's process group (its own session), while the child is not reaped."""
        if not self.alive():
            return
        self.signals_sent.append(signal.Signals(sig).name)
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def log_tail(self, lines: int = 12) -> str:
        try:
            with open(self.log_path, errors="replace") as f:
                text = f.read().splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


def describe_exit(code: int) -> str:
    if code is None:
        return "is still running"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name} (exit code {code})"
        except ValueError:
            return f"was killed by signal {-code} (exit code {code})"
    return f"exited with code {code}"


def node_argv(prog: str, ros_args: List[str]) -> List[str]:
    return [sys.executable, "-c", CHILD_CODE, prog, "--ros-args"] + ros_args


def command_argv(cmd: List[str], ros_args: List[str]) -> List[str]:
    return [sys.executable, "-c", CHILD_CODE, "--exec"] + list(cmd) + ["--ros-args"] + ros_args


def _p(name: str, value) -> List[str]:
    """-p name:=value with ROS parameter syntax (bool lower case, lists as YAML)."""
    if isinstance(value, bool):
        v = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        v = "[" + ", ".join(repr(float(x)) if isinstance(x, float) else str(int(x)) for x in value) + "]"
    elif isinstance(value, float):
        v = repr(float(value))
    else:
        v = str(value)
    return ["-p", f"{name}:={v}"]


def stop_children(children: List[Child], spin=None, stop_grace: float = STOP_GRACE,
                  kill_grace: float = KILL_GRACE) -> None:
    """SIGINT every live child's group, SIGTERM after stop_grace, SIGKILL after kill_grace more; reap all.
    `spin(timeout)` is called while waiting (keeps in-process nodes serviced)."""
    def wait(deadline: float) -> bool:
        while time.monotonic() < deadline:
            if not any(c.alive() for c in children):
                return True
            if spin is not None:
                spin(0.05)
            else:
                time.sleep(0.05)
        return not any(c.alive() for c in children)

    for c in children:
        c.signal(signal.SIGINT)
    if not wait(time.monotonic() + stop_grace):
        for c in children:
            c.signal(signal.SIGTERM)
        if not wait(time.monotonic() + kill_grace):
            for c in children:
                c.signal(signal.SIGKILL)
    for c in children:
        if c.proc is not None:
            try:
                c.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:     # not expected after SIGKILL; never leave it unreaped silently
                os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait()
            c.returncode = c.proc.returncode


# --- the monitor node ------------------------------------------------------------------------------------------
class Monitor:
    """The launcher's own node: the bridge status, the latest ground-truth body positions, /plan/initial_u; and the
    idle 'announce' publishers of step 5."""

    def __init__(self, context=None):
        import rclpy
        from geometry_msgs.msg import PoseArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64MultiArray, String

        from fcp_common import names
        from fcp_common.ros.qos import LATCHED_QOS

        from .rosutil import make_executor
        self.names = names
        self.node = rclpy.create_node("fcp_walk", context=context, start_parameter_services=False)
        self.executor = make_executor("events", context=context)
        self.executor.add_node(self.node)
        self.status: Optional[dict] = None
        self.final_status: Optional[dict] = None
        self.first_running_wall: Optional[float] = None
        self._bodies_raw: Optional[bytes] = None     # the latest /ground_truth/bodies, deserialized on demand
        self.initial_u: Optional[List[float]] = None
        self._announce = []
        latest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(String, names.BRIDGE_STATUS, self._on_status, LATCHED_QOS)
        self.node.create_subscription(PoseArray, names.GROUND_TRUTH_BODIES, self._on_bodies, latest, raw=True)
        self.node.create_subscription(Float64MultiArray, names.PLAN_INITIAL_U, self._on_initial_u, LATCHED_QOS)

    def _on_status(self, msg) -> None:
        try:
            d = json.loads(msg.data)
        except ValueError:
            return
        if not isinstance(d, dict):
            return
        self.status = d
        if d.get("state") == "running" and self.first_running_wall is None:
            self.first_running_wall = time.monotonic()
        if d.get("state") in ("done", "stopped", "error"):
            self.final_status = d

    def _on_bodies(self, data: bytes) -> None:
        self._bodies_raw = data

    @property
    def bodies(self):
        """(stamp [s], positions (S, 3)) of the latest /ground_truth/bodies, or None."""
        if self._bodies_raw is None:
            return None
        import numpy as np
        from geometry_msgs.msg import PoseArray
        from rclpy.serialization import deserialize_message
        msg = deserialize_message(self._bodies_raw, PoseArray)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        return t, np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses]).reshape(-1, 3)

    def _on_initial_u(self, msg) -> None:
        self.initial_u = [float(v) for v in msg.data]

    def spin(self, duration: float = 0.05) -> None:
        """Handle the node's events for `duration` s. (EventsExecutor.spin_once returns after each event; at S = 10
        the status and ground truth arrive ~100 times a second, and the launcher shares its GIL with the recorder:
        callbacks stay trivial and everything else runs once per slice.)"""
        end = time.monotonic() + duration
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=left)

    def announce(self, topics: Dict[str, tuple]) -> None:
        """Idle publishers {topic: (msg type, qos)}: they make the topics known to the recorder's discovery."""
        for topic, (msg_type, qos) in topics.items():
            self._announce.append(self.node.create_publisher(msg_type, topic, qos))

    def has_publishers(self, topics) -> bool:
        """True when this process knows a publisher (not its own) on every topic."""
        me = self.node.get_name()
        for t in topics:
            if not any(i.node_name != me for i in self.node.get_publishers_info_by_topic(t)):
                return False
        return True

    def open_gate(self) -> None:
        """Latched message on /bridge/start: the bridge starts ticking."""
        from std_msgs.msg import Empty

        from fcp_common.ros.qos import LATCHED_QOS
        self._gate = self.node.create_publisher(Empty, self.names.BRIDGE_START, LATCHED_QOS)
        self._gate.publish(Empty())

    def withdraw(self) -> None:
        for pub in self._announce:
            self.node.destroy_publisher(pub)
        self._announce = []

    def close(self) -> None:
        try:
            self.executor.remove_node(self.node)
            self.executor.shutdown()
        except Exception:  # noqa: BLE001 - the context may be shut down already
            pass
        self.node.destroy_node()


def segment_topics(S: int) -> List[str]:
    """What the segment nodes publish."""
    from fcp_common.ros import catalogue
    return [t.name for t in catalogue.segment_topics(S)]


def walk_topics(S: int) -> Dict[str, tuple]:
    """{topic: (message type, QoS)} of everything the bridge and the segments publish (fcp_common.ros.catalogue)."""
    from fcp_common.ros import catalogue
    return {t.name: (t.type, t.qos) for t in catalogue.bridge_topics(S) + catalogue.segment_topics(S)}


# --- the run ---------------------------------------------------------------------------------------------------
LOST_PITCHES = 2.0          # a head or tail farther than this many segment pitches from f ends the run: fallen over


class _Stop(Exception):
    """Ends the run: reason text, whether the walk completed, whether it is a failure."""

    def __init__(self, reason: str, completed: bool = False, failed: bool = True, signum: Optional[int] = None):
        super().__init__(reason)
        self.reason, self.completed, self.failed, self.signum = reason, completed, failed, signum


class Walk:
    def __init__(self, args, plan, env: Dict[str, str], domain: int):
        from fcp_common import names
        self.args = args
        self.plan = plan
        self.env = env
        self.domain = domain
        self.S = plan.segments
        self.names = names
        self.children: List[Child] = []
        self.planner: Optional[Child] = None
        self.bridge: Optional[Child] = None
        self.segments: List[Child] = []
        self.signals: List[int] = []
        self.log_dir = os.path.join(args.out, "logs")
        self.u_head = None
        self.u_tail = None
        self.sim_time = 0.0
        self.wall_start = time.monotonic()
        self.run_wall_start: Optional[float] = None
        self.bridge_duration = args.duration if args.duration is not None else plan.max_sim_time()
        self.bar = None
        self.t_stop: Optional[float] = None

    # -- signals ---------------------------------------------------------------------------------------------
    def on_signal(self, signum, frame) -> None:
        self.signals.append(signum)

    def check_signal(self) -> None:
        if self.signals:
            sig = self.signals[0]
            raise _Stop(f"interrupted by {signal.Signals(sig).name}", failed=True, signum=sig)

    # -- children --------------------------------------------------------------------------------------------
    def _child(self, name: str, label: str, argv: List[str]) -> Child:
        c = Child(name, label, argv, os.path.join(self.log_dir, f"{name}.log"))
        self.children.append(c)
        return c

    def check_children(self, expected_exit: Optional[Child] = None) -> None:
        for c in self.children:
            if c is expected_exit:
                continue
            code = c.poll()
            if code is not None:
                where = f" at sim time {self.sim_time:.2f} s" if self.run_wall_start is not None else " at start-up"
                tail = c.log_tail(6)
                self.note(f"{c.label} {describe_exit(code)}{where}; last lines of {c.log_path}:\n{tail}")
                raise _Stop(f"{c.label} {describe_exit(code)}{where}")

    def note(self, text: str) -> None:
        if self.bar is not None:
            self.bar.clear()
        print(f"fcp-walk: {text}", file=sys.stderr, flush=True)

    def wait_for(self, what: str, predicate, timeout: float, monitor) -> None:
        end = time.monotonic() + timeout
        while not predicate():
            self.check_signal()
            self.check_children()
            if time.monotonic() > end:
                raise _Stop(f"start-up: {what} not within {timeout:g} s")
            monitor.spin(0.05)

    def start_planner(self) -> None:
        a = self.args
        ros = _p("scenario", self.plan.scenario.source) + _p("num_segments", self.S) + _p("use_sim_time", True)
        self.planner = self._child("planner", "planner (fcp-planner)",
                                   node_argv("fcp-planner", ros))
        self.planner.start(self.env)

    def start_bridge(self) -> None:
        a = self.args
        ros = (_p("plan", True) + _p("start_gate", True) + _p("num_segments", self.S) + _p("model", a.model)
               + _p("lockstep", not a.realtime) + _p("intersegment", a.intersegment)
               + _p("control_dt", CONTROL_DT) + _p("duration", float(self.bridge_duration))
               + _p("wait_for_segments", True) + _p("startup_timeout", STARTUP_TIMEOUT))
        self.bridge = self._child("bridge", "bridge (fcp-sim-bridge)",
                                  node_argv("fcp-sim-bridge", ros))
        self.bridge.start(self.env)

    def start_segments(self, u0: List[float]) -> None:
        a = self.args
        custom = os.environ.get(SEGMENT_CMD_ENV, "").strip()
        for s in range(1, self.S + 1):
            right, left = (int(v) for v in self.plan.initial_cp[s - 1])
            ros = (_p("segment_index", s) + _p("num_segments", self.S) + _p("u0", [float(v) for v in u0])
                   + _p("u_end", float(self.plan.scenario.u_end))
                   + _p("du", float(self.plan.scenario.du)) + _p("initial_cp", [right, left])
                   + _p("intersegment", a.intersegment) + _p("control_dt", CONTROL_DT)
                   + _p("lockstep", not a.realtime) + _p("use_sim_time", True))
            argv = (command_argv(shlex.split(custom), ros) if custom
                    else node_argv("fcp-segment", ros))
            c = self._child(f"seg{s}", f"segment {s} (fcp-segment, node {self.names.node_name(s)})", argv)
            c.start(self.env)
            self.segments.append(c)

    # -- progress --------------------------------------------------------------------------------------------
    def update_u(self, monitor) -> None:
        if monitor.bodies is None:
            return
        t, pos = monitor.bodies
        if len(pos) != self.S:
            return
        traj = self.plan.trajectory
        self.sim_time = max(self.sim_time, t)
        head = traj.nearest(pos[0], u_guess=self.u_head, window=0.5) if self.u_head is not None \
            else traj.nearest(pos[0])
        tail = traj.nearest(pos[-1], u_guess=self.u_tail, window=0.5) if self.u_tail is not None \
            else traj.nearest(pos[-1])
        self.u_head, self.u_tail = head[0], tail[0]
        self.off_f = max(head[3], tail[3])          # [m] the farther of head and tail from f

    def progress(self, force: bool = False) -> None:
        if self.bar is None:
            return
        u_end = self.plan.scenario.u_end
        u0s = float(self.plan.u0[-1])
        if self.u_tail is None:
            self.bar.update(0.0, "waiting for the first tick", force=force)
            return
        frac = (self.u_tail - u0s) / max(1e-9, u_end - u0s)
        wall = time.monotonic() - self.run_wall_start if self.run_wall_start else 0.0
        rtf = self.sim_time / wall if wall > 0 else 0.0
        text = (f"head u {self.u_head:6.2f}  tail u {self.u_tail:6.2f} / {u_end:.2f} m  sim {self.sim_time:6.1f} s"
                f"  RTF {rtf:4.2f}")
        if self.args.duration is not None:
            text += f"  (duration {self.args.duration:g} s)"
            frac = max(frac, self.sim_time / self.args.duration)
        self.bar.update(frac, text, force=force)

    # -- the whole thing -------------------------------------------------------------------------------------
    def run(self, sink, monitor) -> _Stop:
        """Start everything and run until the end; returns the _Stop that ended it (never raises _Stop)."""
        from .progress import ProgressBar
        names = self.names
        try:
            # 1. idle publishers announce every topic of the walk, so that the recorder is subscribed before the
            #    bridge and the segments exist (their first messages then reach a subscription that is there);
            #    the planner starts meanwhile (its topics are latched)
            topics = walk_topics(self.S)
            seg_topics = segment_topics(self.S)
            monitor.announce(topics)
            self.start_planner()
            wanted = [t for t in topics if sink.kind == "recorder" or _is_metric_topic(t)]
            self.wait_for("the recorder's subscriptions", lambda: sink.matched(wanted), RECORDER_TIMEOUT, monitor)
            monitor.withdraw()        # before the bridge: it would take /segN/joint_commands for the segments
            # 2. the bridge (it takes the plan from the planner's topics and waits at its start gate), then the
            #    segments
            self.start_bridge()
            self.wait_for("the planner's " + names.PLAN_INITIAL_U, lambda: monitor.initial_u is not None,
                          PLANNER_TIMEOUT, monitor)
            u0 = monitor.initial_u
            if len(u0) != self.S:
                raise _Stop(f"{names.PLAN_INITIAL_U} has {len(u0)} values, expected S = {self.S}")
            if max(abs(a - float(b)) for a, b in zip(u0, self.plan.u0)) > 1e-9:
                self.note(f"warning: {names.PLAN_INITIAL_U} {u0} differs from the in-process plan "
                          f"{list(self.plan.u0)}; using the planner's")
            bridge_topics = [t for t in topics if t not in set(seg_topics)]
            self.wait_for("the bridge's publishers", lambda: monitor.has_publishers(bridge_topics),
                          STARTUP_TIMEOUT, monitor)
            self.start_segments(u0)
            self.bar = ProgressBar()
            # the bridge's start gate opens once this process (and so the recorder) sees every segment publisher
            # and the bridge has seen every segment (state 'gated'): tick 0 is then recorded from every process
            self.wait_for("the segments' publishers and the bridge at its start gate",
                          lambda: monitor.has_publishers(seg_topics)
                          and sink.matched([t for t in seg_topics if t in wanted])
                          and (monitor.status or {}).get("state") == "gated", STARTUP_TIMEOUT, monitor)
            monitor.open_gate()
            self.wait_running(monitor)
            return self.loop(monitor)
        except _Stop as stop:
            return stop

    def wait_running(self, monitor) -> None:
        t0 = time.monotonic()
        end = t0 + STARTUP_TIMEOUT + 10.0
        while True:
            self.check_signal()
            st = monitor.status or {}
            if st.get("state") == "running" or monitor.final_status is not None:
                break
            if st.get("state") == "error":
                raise _Stop(f"bridge: {st.get('error')}")
            self.check_children()
            if time.monotonic() > end:
                raise _Stop(f"start-up: the bridge did not start ticking within {STARTUP_TIMEOUT:g} s")
            self.progress()
            monitor.spin(0.05)
        self.run_wall_start = monitor.first_running_wall or time.monotonic()
        pids = ", ".join(f"{c.name} {c.pid}" for c in self.children)
        self.note(f"running: first tick {self.run_wall_start - self.wall_start:.1f} s after start ({pids})")

    def loop(self, monitor) -> _Stop:
        u_end = self.plan.scenario.u_end
        while True:
            monitor.spin(LOOP_PERIOD)
            self.check_signal()
            self.update_u(monitor)
            st = monitor.status or {}
            if isinstance(st.get("sim_time"), (int, float)):
                self.sim_time = max(self.sim_time, float(st["sim_time"]))
            lost = LOST_PITCHES * self.plan.robot.segment_pitch
            if self.u_tail is not None and getattr(self, "off_f", 0.0) > lost:
                raise _Stop(f"the robot left f: head or tail {self.off_f:.2f} m from it (> {LOST_PITCHES} segment "
                            f"pitches) at sim time {self.sim_time:.1f} s")
            if self.u_tail is not None and self.u_tail >= u_end:
                self.progress(force=True)
                return _Stop("completed", completed=True, failed=False)
            if st.get("state") == "error":
                raise _Stop(f"bridge: {st.get('error')}")
            code = self.bridge.poll()
            if code is not None or st.get("state") in ("done", "stopped"):
                if code is None:                  # the final status is in; give the process a moment to exit
                    end = time.monotonic() + 3.0
                    while self.bridge.poll() is None and time.monotonic() < end:
                        monitor.spin(0.05)
                    code = self.bridge.poll()
                fin = monitor.final_status or {}
                if fin.get("state") == "done" and code in (0, None):
                    self.update_u(monitor)
                    if self.u_tail is not None and self.u_tail >= u_end:
                        return _Stop("completed", completed=True, failed=False)
                    if self.args.duration is not None:
                        return _Stop("duration", failed=False)
                    where = f"{self.u_tail:.3f} m" if self.u_tail is not None else "unknown"
                    raise _Stop(f"max_sim_time = {self.bridge_duration:.1f} s of sim time reached before the tail "
                                f"reached u_end = {u_end:g} m (tail at u = {where})")
                if fin.get("state") == "error":
                    raise _Stop(f"bridge: {fin.get('error')}")
                self.check_children()             # names the bridge and its exit code
                raise _Stop(f"{self.bridge.label} stopped unexpectedly (state {fin.get('state')!r})")
            self.check_children(expected_exit=None)
            self.progress()


def _is_metric_topic(topic: str) -> bool:
    from .metrics import is_metric_topic
    return is_metric_topic(topic)


class _RecorderSink:
    kind = "recorder"

    def __init__(self, out_dir: str):
        from .recorder import Recorder
        self.rec = Recorder(out_dir, overwrite=True, discovery_period=0.1)

    def start(self):
        self.rec.start(spin=True)
        return self

    def matched(self, topics) -> bool:
        return self.rec.follower.matched(topics)

    def finish(self, meta: dict, out_dir: str, plots: bool = True):
        """(metrics dict, series)"""
        from .metrics import WalkSeries, write_outputs
        stored = self.rec.close(meta)
        series = WalkSeries.from_bag(out_dir)
        return write_outputs(series, stored, out_dir, plots=plots), series

    def close(self) -> None:
        try:
            self.rec.close()
        except Exception:  # noqa: BLE001 - best effort on the error path
            pass


class _CollectorSink:
    kind = "collector"

    def __init__(self, out_dir: str):
        from .collector import LiveCollector
        self.col = LiveCollector(discovery_period=0.1)

    def start(self):
        self.col.start(spin=True)
        return self

    def matched(self, topics) -> bool:
        return self.col.follower.matched(topics)

    def finish(self, meta: dict, out_dir: str, plots: bool = True):
        self.col.stop()
        series = self.col.series()
        from .metrics import write_outputs
        return write_outputs(series, meta, out_dir, plots=plots), series

    def close(self) -> None:
        self.col.close()


# --- summary ---------------------------------------------------------------------------------------------------
def summary(m: dict, out_dir: str, files: List[str], timings: Optional[dict] = None) -> str:
    from .plots import plotted_segments
    L = m.get("segment_pitch_m") or float("nan")
    lines = [f"fcp-walk: {m['scenario']}, S = {m['segments']}, {m['intersegment']}, {m['mode']}: "
             + ("completed" if m["completed"] else "ended by --duration (not completed)" if m["reason"] == "duration"
                else f"FAILED: {m['reason']}"),
             f"  sim {m['sim_time_s'] or 0:.2f} s, wall {m['wall_time_s'] or 0:.2f} s, real-time factor "
             f"{m['real_time_factor'] or 0:.2f}; u reached: head {_fmt(m['u_reached']['head'])}, tail "
             f"{_fmt(m['u_reached']['tail'])} of u_end {_fmt(m['u_end'])} m; falls {m['falls']}"]
    for s in plotted_segments(int(m["segments"])):
        e = m["per_segment"].get(str(s), {})
        pm, px = e.get("position_error_mean_m"), e.get("position_error_max_m")
        if pm is None:
            lines.append(f"  segment {s:>2}: never on f")
            continue
        lines.append(f"  segment {s:>2}: position error mean {pm * 1000:6.1f} mm ({100 * pm / L:4.1f} % of L), "
                     f"max {px * 1000:6.1f} mm ({100 * px / L:4.1f} %); orientation mean "
                     f"{e['orientation_error_mean_deg']:5.2f} deg, max {e['orientation_error_max_deg']:5.2f}; "
                     f"tilt max {e['tilt_max_deg']:5.2f} deg")
    f = m["feet"]
    if f["cp_landing_error_mean_m"] is not None:
        lines.append(f"  feet: {f['steps']} steps, CP landing error mean {f['cp_landing_error_mean_m'] * 1000:.1f} "
                     f"mm, max {f['cp_landing_error_max_m'] * 1000:.1f} mm; stance slip max "
                     f"{_fmt(f['stance_slip_max_m'], 1000, 'mm')}")
    else:
        lines.append(f"  feet: {f['steps']} steps")
    rec = m.get("recorder")
    if isinstance(rec, dict):
        lines.append(f"  recorder: {rec.get('received')} messages, dropped {rec.get('dropped')}")
    if timings:
        lines.append("  timings (wall): " + ", ".join(f"{k[:-2].replace('_', ' ')} {v:.1f} s"
                                                    for k, v in timings.items() if k != "launcher_cpu_s")
                     + (f"; fcp-walk's CPU time {timings['launcher_cpu_s']:.1f} s" if "launcher_cpu_s" in timings
                        else ""))
    lines.append(f"  wrote {', '.join(files)} in {out_dir}")
    return "\n".join(lines)


def _fmt(v, scale: float = 1.0, unit: str = "") -> str:
    if v is None:
        return "n/a"
    return f"{v * scale:.3f}" + (f" {unit}" if unit else "") if scale == 1.0 else f"{v * scale:.1f} {unit}".strip()


# --- main ------------------------------------------------------------------------------------------------------
def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parse_args(argv)
    except UsageError as e:
        print(f"fcp-walk: {e}", file=sys.stderr)
        return EXIT_USAGE
    from fcp_common.errors import ConfigError
    from fcp_planner.node import load_plan
    try:
        plan = load_plan(args.scenario, args.segments)
    except ConfigError as e:             # a PlanError is a ConfigError
        print(f"fcp-walk: --scenario {args.scenario}: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        env, domain, lock = ros_environment(os.environ)
    except UsageError as e:
        print(f"fcp-walk: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        os.makedirs(os.path.join(args.out, "logs"), exist_ok=True)
    except OSError as e:
        print(f"fcp-walk: --out {args.out}: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        return _run(args, plan, env, domain)
    finally:
        if lock is not None:
            domains.release_domain(lock)


def _run(args, plan, env, domain) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        os.environ[k] = env[k]
    for k in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"):
        os.environ.pop(k, None)
    logs = os.path.join(args.out, "logs")
    stale = ["walk.gif", "metrics.json", "errors.png", "path.png"] + [os.path.join("logs", f) for f in
                                                                       os.listdir(logs) if f.endswith(".log")]
    for name in stale:                                   # outputs of an earlier run into the same DIR
        try:
            os.unlink(os.path.join(args.out, name))
        except FileNotFoundError:
            pass
    walk = Walk(args, plan, env, domain)
    # signals: noted from here on; the children are in their own sessions and are stopped by us
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, walk.on_signal)
    print(f"fcp-walk: {plan.scenario.name}, S = {plan.segments}, {args.intersegment}, "
          f"{'realtime' if args.realtime else 'lockstep'}, ROS_DOMAIN_ID {domain}, output {args.out}",
          file=sys.stderr, flush=True)
    rclpy.init(args=["fcp-walk"], signal_handler_options=SignalHandlerOptions.NO)
    sink = monitor = None
    stop = None
    try:
        sink = (_CollectorSink(args.out) if args.no_record else _RecorderSink(args.out)).start()
        monitor = Monitor()
        for sg in (signal.SIGINT, signal.SIGTERM):     # the executors may have installed their own
            signal.signal(sg, walk.on_signal)
        stop = walk.run(sink, monitor)
        walk.t_stop = time.monotonic()
    except Exception as exc:  # noqa: BLE001 - never leave children behind, whatever happened
        import traceback
        traceback.print_exc()
        stop = _Stop(f"fcp-walk internal error: {exc!r}")
    finally:
        if walk.bar is not None:
            walk.progress(force=True)
            walk.bar.clear()
        if walk.children:
            stop_children(walk.children, spin=(monitor.spin if monitor is not None else None))
        end_wall = time.monotonic()
        if walk.t_stop is None:
            walk.t_stop = end_wall
    # -- outputs ---------------------------------------------------------------------------------------------
    codes = {c.name: c.returncode for c in walk.children}
    if stop.failed:
        walk.note(f"the walk failed: {stop.reason}")
    fin = (monitor.final_status or monitor.status or {}) if monitor is not None else {}
    sim_time = fin.get("sim_time") if isinstance(fin.get("sim_time"), (int, float)) else walk.sim_time
    wall = fin.get("wall_time") if isinstance(fin.get("wall_time"), (int, float)) and fin.get("wall_time") else (
        end_wall - walk.run_wall_start if walk.run_wall_start else 0.0)
    meta = {"scenario": plan.scenario.name, "segments": plan.segments, "intersegment": args.intersegment,
            "mode": "realtime" if args.realtime else "lockstep", "completed": bool(stop.completed),
            "reason": stop.reason, "u_end": float(plan.scenario.u_end), "sim_time_s": float(sim_time),
            "wall_time_s": float(wall), "real_time_factor": (float(sim_time) / wall) if wall else None,
            "segment_pitch_m": float(plan.robot.segment_pitch), "control_dt": CONTROL_DT,
            "model": args.model, "du": float(plan.scenario.du), "scenario_file": plan.scenario.source,
            "ros_domain_id": domain, "exit_codes": codes, "command": ["fcp-walk"] + sys.argv[1:]}
    run0 = walk.run_wall_start if walk.run_wall_start is not None else walk.t_stop
    import resource
    ru = resource.getrusage(resource.RUSAGE_SELF)
    timings = {"start_up_s": round(run0 - walk.wall_start, 3), "walk_s": round(walk.t_stop - run0, 3),
               "stop_children_s": round(end_wall - walk.t_stop, 3),
               "launcher_cpu_s": round(ru.ru_utime + ru.ru_stime, 3)}       # this process (recorder included)
    meta["launcher_timings"] = timings
    files = []
    m = None
    series = None
    try:
        m, series = sink.finish(meta, args.out)
        timings["outputs_s"] = round(time.monotonic() - end_wall, 3)
        files = (["walk.mcap", "metadata.yaml"] if not args.no_record else []) + ["metrics.json", "errors.png",
                                                                                   "path.png"]
    except Exception as exc:  # noqa: BLE001 - report, keep going to close everything
        walk.note(f"could not write the metrics: {exc!r}")
    finally:
        try:
            sink.close()
        except Exception:  # noqa: BLE001
            pass
        if monitor is not None:
            monitor.close()
        if rclpy.ok():
            rclpy.shutdown()
    if len(walk.signals) > 1:
        walk.note("a second signal: walk.gif skipped")
    elif not args.no_video and series is not None:
        try:
            from .video import render_gif
            t_video = time.monotonic()
            info = render_gif(series, plan.robot, plan.scenario.terrain, os.path.join(args.out, "walk.gif"),
                              title=f"{plan.scenario.name} S={plan.segments}")
            if info:
                files.append("walk.gif")
                timings["video_s"] = round(time.monotonic() - t_video, 3)
            else:
                walk.note("no ground truth recorded: walk.gif not written")
        except Exception as exc:  # noqa: BLE001
            walk.note(f"could not render walk.gif: {exc!r}")
    if m is not None:
        print(summary(m, args.out, files, timings), file=sys.stderr, flush=True)
    if stop.signum is not None:
        return EXIT_SIGNAL.get(stop.signum, EXIT_FAILED)
    return EXIT_FAILED if stop.failed or m is None else EXIT_OK


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()

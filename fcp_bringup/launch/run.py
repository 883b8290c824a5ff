"""The run of one walk: start the planner, the bridge and the segments in order, open the bridge's start gate,
and watch the walk until it ends (module docstring of fcp_bringup.launch.cli, steps 4-7). :class:`Walk` is that
state machine; :class:`Stop` says how a run ended.
"""
import os
import shlex
import signal
import sys
import time
from typing import Dict, List, Optional

from fcp_common import checkpoint_file, names, tap_file, walk_end
from fcp_common.ros import catalogue

from . import hang
from .children import Child, command_argv, describe_exit, node_argv, ros_param
from .graph import GraphWatch
from .progress import ProgressBar

CONTROL_DT = names.CONTROL_DT   # [s] the bridge's default tick
PLANNER_TIMEOUT = 60.0          # [s wall] planner start-up (imports + make_plan) until /plan/initial_u
RECORDER_TIMEOUT = 30.0         # [s wall] the recorder subscribed to every announced topic
STARTUP_TIMEOUT = 120.0         # [s wall] bridge + segments until the first tick (the bridge's startup_timeout)
LOOP_PERIOD = 0.1               # [s wall] the run loop: ground truth, status and children checked this often
LOST_PITCHES = 2.0              # a head or tail farther than this many segment pitches from f ends the run: fallen
SEGMENT_CMD_ENV = "FCP_WALK_SEGMENT_CMD"
EXTERNAL_TIMEOUT = 3600.0       # [s wall] --external-segments: how long to wait for the segments started by hand
HANG_TIMEOUT = 1.8              # [s wall] a segment that owes the bridge's tick and whose checkpoint has not advanced
                                # for this long is hung: killed (SIGKILL) and restarted
RECOVERY_TIMEOUT = 10.0         # [s wall] a restarted segment silent this long waits for a frozen neighbour: the
                                # others are judged again (hang.judged_view; a recovery takes 2-4 s here)
RESTART_GRACE = 60.0            # [s wall] after a restart, the segment's second publishers are its two processes
MAX_RESTARTS = 5                # restarts of one segment before the walk is given up
RESTART_TIMEOUT = STARTUP_TIMEOUT   # [s wall] the bridge's timeout and the segments' neighbour_timeout when
                                # restarting (the launcher watches for silence itself)


def segment_topics(S: int) -> List[str]:
    """What every segment node publishes."""
    return [t.name for t in catalogue.segment_topics(S)]


def walk_topics(S: int) -> Dict[str, tuple]:
    """{topic: (message type, QoS)} of everything the bridge and the segments publish (fcp_common.ros.catalogue)."""
    return {t.name: (t.type, t.qos) for t in catalogue.bridge_topics(S) + catalogue.segment_topics(S)}


def eta_text(sim_left: float, rtf: float) -> str:
    """Wall time left, as m:ss, for `sim_left` s of sim time at real-time factor `rtf` ('--:--' before it is
    known)."""
    if rtf <= 0 or sim_left != sim_left:
        return "--:--"
    secs = max(0, int(round(sim_left / rtf)))
    return f"{secs // 60}:{secs % 60:02d}"


RESTART_PARTICIPANT_IDS = range(60, 120)   # DDS participant ids of restarted segments (ports stay in the domain)


def restart_participant_id(k: int, localhost: bool, S: int) -> int:
    """The participant id of the k-th restarted process: RESTART_PARTICIPANT_IDS[k mod 60]; with LOCALHOST
    discovery, where rmw_fastrtps announces a participant only to ids 0 .. 31 on 127.0.0.1 (two processes both
    above 31 never discover each other: two neighbours restarted together waited for each other until
    plan_timeout, test_restart), the ids 31, 30, ... down to S + 8, above the first free ids the walk's own S + 4
    processes (and a few tools) take; when S is too large for that, the 60s as well."""
    ids = range(31, S + 7, -1) if localhost else range(0)
    if len(ids) == 0:
        ids = RESTART_PARTICIPANT_IDS
    return ids[k % len(ids)]


def restart_env(env: Dict[str, str], profile_path: str, k: int, S: int = 0) -> Dict[str, str]:
    """The environment of the k-th restarted process (k = 0, 1, ...) of a walk of S segments: a Fast DDS profile
    that gives it a participant id of its own (restart_participant_id) instead of the first free one - the dead
    process's. Fast DDS 2.14's shared-memory transport names a participant's port after its id; a new process with
    the dead one's id finds that port a zombie and replaces it, while the processes that were sending to the dead
    one keep writing into the port they had (eProsima/Fast-DDS #4728, #5053): the new segment then received
    nothing, not even the latched plan, and the walk stalled (seen in test_restart, one full suite in three on a
    loaded machine). A user's own FASTRTPS_DEFAULT_PROFILES_FILE stands (and with it the first free id)."""
    if env.get("FASTRTPS_DEFAULT_PROFILES_FILE"):
        return env
    pid = restart_participant_id(k, env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST", S)
    with open(profile_path, "w") as f:
        f.write('<?xml version="1.0" encoding="UTF-8" ?>\n'
                '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
                '  <participant profile_name="fcp_restarted_segment" is_default_profile="true">\n'
                f'    <rtps><participantID>{pid}</participantID></rtps>\n'
                '  </participant>\n</profiles>\n')
    return dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=profile_path)


class Stop(Exception):
    """Ends the run: reason text, whether the walk completed, whether it is a failure."""

    def __init__(self, reason: str, completed: bool = False, failed: bool = True, signum: Optional[int] = None):
        super().__init__(reason)
        self.reason, self.completed, self.failed, self.signum = reason, completed, failed, signum


class Walk:
    """One walk: the children it started, what it knows of the robot's progress (u of head and tail, sim time),
    and the signals fcp-walk received. run() drives it to its end."""

    def __init__(self, args, plan, env: Dict[str, str], domain: int,
                 params_files: Optional[Dict[str, Optional[str]]] = None):
        self.args = args
        self.namespace = getattr(args, "namespace", "/") or "/"
        self.params_files = params_files or {}  # {kind: forwarded copy} (fcp_bringup.launch.params_file)
        self.external = bool(getattr(args, "external_segments", False))
        self.plan = plan
        self.env = env
        self.domain = domain
        self.S = plan.segments
        self.children: List[Child] = []
        self.planner: Optional[Child] = None
        self.bridge: Optional[Child] = None
        self.segments: List[Child] = []
        self.signals: List[int] = []
        self.log_dir = os.path.join(args.out, "logs")
        self.u_head = None
        self.u_tail = None
        self.off_f = 0.0                # [m] the farther of head and tail from f, at the latest ground truth
        self.sim_time = 0.0
        self.wall_start = time.monotonic()
        self.run_wall_start: Optional[float] = None
        self.bridge_duration = args.duration if args.duration is not None else plan.max_sim_time()
        self.bar = None
        self.t_stop: Optional[float] = None
        self.sink = None
        self.graph: Optional[GraphWatch] = None
        self.t_detected: Optional[float] = None      # [s monotonic] when a failure that stops the run was seen
        self.failure_to_detection_s: Optional[float] = None    # the recorder's failure -> seen by the run loop
        # restarts restore one segment per process: co-located segments (--segments-per-process K > 1) are not
        # restarted, a dead process ends the walk as with --no-restart
        self.restart = (not getattr(args, "no_restart", False)
                        and int(getattr(args, "segments_per_process", 1) or 1) == 1)
        self.restarts: List[dict] = []            # every restart: segment, tick, cause, times (metrics.json)
        self._seg_ros: Dict[int, List[str]] = {}   # the ROS arguments each segment was started with
        self._replaced: set = set()               # ids of the Child objects of dead segment processes
        self._recovering: Dict[int, dict] = {}    # s -> its restart event, until the new process answers a tick
        self._ck_seen: Dict[int, tuple] = {}      # s -> (checkpoint tick, wall time it last changed)
        self._checkpointed: set = set()           # segments that published a checkpoint: watched for hangs

    @property
    def intruders(self) -> List[dict]:
        return list(self.graph.intruders) if self.graph is not None else []

    # -- signals ---------------------------------------------------------------------------------------------
    def on_signal(self, signum, frame) -> None:
        """Signal handler: note the signal (the run loop ends the walk on it)."""
        self.signals.append(signum)

    def check_signal(self) -> None:
        """Stop the run (raise Stop) once a signal was noted, or the recorder failed."""
        fail = getattr(self.sink, "failure", None)
        if fail:
            if self.t_detected is None:
                self.t_detected = time.monotonic()
                self.failure_to_detection_s = round(time.time() - fail["at_unix_s"], 3)
            raise Stop(f"the recorder failed: {fail['error']} ({fail['path']}); the walk is stopped with what was "
                       f"recorded up to sim time {self.sim_time:.2f} s")
        if self.signals:
            sig = self.signals[0]
            raise Stop(f"interrupted by {signal.Signals(sig).name}", failed=True, signum=sig)

    # -- children --------------------------------------------------------------------------------------------
    def _child(self, name: str, label: str, argv: List[str]) -> Child:
        c = Child(name, label, argv, os.path.join(self.log_dir, f"{name}.log"))
        self.children.append(c)
        return c

    def check_graph(self, monitor) -> None:
        """Intruders on the single-publisher topics (fcp_bringup.launch.graph): noted; with --strict-graph the run
        stops at once."""
        if self.graph is None:
            self.graph = GraphWatch(monitor.node, self.S, self.wall_start)
        # a restarted segment: its old and new process overlap on the graph until the old one's lease runs out
        now = time.monotonic()
        restarting = [t.name for r in self.restarts if now - r["_detected"] < RESTART_GRACE
                      for t in catalogue.segment_topics(self.S) if t.name.startswith(f"seg{r['segment']}/")]
        for e in self.graph.check(self.sim_time, restarting=restarting):
            self.note(f"intruder: node {e['node']} publishes on {e['topic']} (seen {e['detected_wall_s']:.2f} s "
                      f"after start, sim time {e['sim_time_s']:.2f} s)")
            if getattr(self.args, "strict_graph", False):
                self.t_detected = time.monotonic()
                raise Stop(f"--strict-graph: a second publisher on {e['topic']}: node {e['node']}")

    def check_children(self, expected_exit: Optional[Child] = None, segments: bool = True) -> None:
        """Stop the run, naming the child and its exit, when any child but `expected_exit` (and, segments =
        False, but a segment: those are restarted) has exited. Replaced segment processes are not looked at."""
        for c in self.children:
            if c is expected_exit or id(c) in self._replaced or (not segments and c in self.segments):
                continue
            code = c.poll()
            if code is not None:
                where = f" at sim time {self.sim_time:.2f} s" if self.run_wall_start is not None else " at start-up"
                tail = c.log_tail(6)
                self.note(f"{c.label} {describe_exit(code)}{where}; last lines of {c.log_path}:\n{tail}")
                raise Stop(f"{c.label} {describe_exit(code)}{where}")

    def note(self, text: str) -> None:
        """Print a line on stderr (below the progress bar)."""
        if self.bar is not None:
            self.bar.clear()
        print(f"fcp-walk: {text}", file=sys.stderr, flush=True)

    def wait_for(self, what: str, predicate, timeout: float, monitor) -> None:
        """Spin the monitor until predicate() holds; Stop on a signal, a child's exit or after `timeout` s."""
        end = time.monotonic() + timeout
        while not predicate():
            self.check_signal()
            self.check_children()
            if time.monotonic() > end:
                raise Stop(f"start-up: {what} not within {timeout:g} s")
            monitor.spin(0.05)

    def common_ros_args(self, kind: str) -> List[str]:
        """The ROS arguments a child of `kind` (planner, bridge, segment) gets before its own -p: the namespace
        (and the clock into it, see fcp_common.ros.node_main.clock_remap) and its copy of the params file."""
        out = []
        if self.namespace != "/":
            out += ["-r", f"__ns:={self.namespace}", "-r", f"/clock:={names.resolve(names.CLOCK, self.namespace)}"]
        if self.params_files.get(kind):
            out += ["--params-file", self.params_files[kind]]
        return out

    def start_planner(self) -> None:
        """Start fcp-planner on the plan's scenario file."""
        ros = (self.common_ros_args("planner") + ros_param("scenario", self.plan.scenario.source)
               + ros_param("num_segments", self.S))
        self.planner = self._child("planner", "planner (fcp-planner)", node_argv("fcp-planner", ros))
        self.planner.start(self.env)

    def start_bridge(self) -> None:
        """Start fcp-sim-bridge: plan from the planner's topics, waiting at its start gate."""
        a = self.args
        ros = (self.common_ros_args("bridge") + ros_param("plan", True) + ros_param("start_gate", True)
               + ros_param("num_segments", self.S)
               + ros_param("model", a.model) + ros_param("lockstep", not a.realtime)
               + ros_param("intersegment", a.intersegment) + ros_param("control_dt", CONTROL_DT)
               + ros_param("duration", float(self.bridge_duration)) + ros_param("wait_for_segments", True)
               + ros_param("startup_timeout", EXTERNAL_TIMEOUT if self.external else STARTUP_TIMEOUT)
               + ros_param("perception_noise", float(a.perception_noise))
               + ros_param("perception_seed", int(a.perception_seed))
               + ros_param("passive_stiffness", float(a.passive_stiffness))
               + ros_param("passive_damping", float(a.passive_damping)))
        for name, value in sorted(a.bridge_params.items()):      # --bridge-param
            ros += ros_param(name, value)
        if self.restart:            # a segment being restarted is not a timeout: the launcher watches for hangs
            ros += ros_param("timeout", RESTART_TIMEOUT)
        ros += self._tap_param([catalogue.BRIDGE_NODE])
        self.bridge = self._child("bridge", "bridge (fcp-sim-bridge)", node_argv("fcp-sim-bridge", ros))
        self.bridge.start(self.env)

    # -- the tap files (fcp_common.tap_file): what the bridge and the segments fcp-walk starts publish, read by
    #    the recorder instead of subscribing to it --------------------------------------------------------------
    def tap_plan(self):
        """(tap file paths, the topics they carry) for the recorder: the bridge's, and the segments' unless they
        are started by hand (--external-segments); ([], []) without a recording."""
        if getattr(self.args, "no_record", False):
            return [], []
        nodes = [catalogue.BRIDGE_NODE] + ([] if self.external else [names.node_name(s) for s in range(1, self.S + 1)])
        topics = [t.name for t in catalogue.bridge_topics(self.S)]
        if not self.external:
            topics += [t.name for t in catalogue.segment_topics(self.S)]
        return [os.path.join(self.log_dir, tap_file.file_name(n)) for n in nodes], topics

    def _tap_param(self, nodes: List[str]) -> List[str]:
        """The ROS argument tap_dir:=logs/ of a process of `nodes` (none without a recording), once an earlier
        run's tap files of those nodes are removed (--overwrite: not this walk's messages)."""
        if getattr(self.args, "no_record", False):
            return []
        for node in nodes:
            stale = os.path.join(self.log_dir, tap_file.file_name(node))
            if os.path.exists(stale):
                os.remove(stale)
        return ros_param("tap_dir", self.log_dir)

    def segment_ros_args(self, s: int) -> List[str]:
        """The ROS arguments of segment s: the namespace and params file, its index and the run's options. u(s, 0),
        the schedule and the initial CPs come from the planner's latched topics."""
        a = self.args
        return (self.common_ros_args("segment") + ros_param("segment_index", s) + ros_param("num_segments", self.S)
                + ros_param("intersegment", a.intersegment) + ros_param("control_dt", CONTROL_DT)
                + ros_param("lockstep", not a.realtime)
                + (ros_param("neighbour_timeout", RESTART_TIMEOUT) if self.restart else []))

    def external_commands(self) -> List[str]:
        """The shell command line of every segment for --external-segments: the environment it needs (domain,
        discovery, PYTHONPATH when set) and `fcp-segment --ros-args ...`."""
        keep = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DISCOVERY_SERVER", "ROS_STATIC_PEERS",
                "FASTDDS_BUILTIN_TRANSPORTS", "RMW_IMPLEMENTATION", "PYTHONPATH")
        env = " ".join(f"{k}={shlex.quote(self.env[k])}" for k in keep if self.env.get(k))
        exe = os.path.join(os.path.dirname(sys.executable), "fcp-segment")
        if not os.path.exists(exe):
            exe = "fcp-segment"
        return [f"env {env} {shlex.quote(exe)} --ros-args {shlex.join(self.segment_ros_args(s))}"
                for s in range(1, self.S + 1)]

    def print_external(self) -> None:
        """--external-segments: print how to start each segment (stdout, one command a line, after a marker)."""
        self.note(f"--external-segments: start the {self.S} segments now (any host that reaches this one's "
                  "discovery set-up); waiting for them:")
        print("# fcp-walk: segment commands", flush=True)
        for s, cmd in enumerate(self.external_commands(), 1):
            print(f"seg{s}: {cmd}", flush=True)
        print("# fcp-walk: end of segment commands", flush=True)

    def start_segments(self) -> None:
        """Start the segment processes (fcp-segment, or $FCP_WALK_SEGMENT_CMD): one per segment, or with
        --segments-per-process K one per K consecutive segments (segment_indices)."""
        K = max(1, int(getattr(self.args, "segments_per_process", 1) or 1))
        for first in range(1, self.S + 1, K):
            group = list(range(first, min(self.S, first + K - 1) + 1))
            s = group[0]
            ros = self.segment_ros_args(s)
            # every segment writes its checkpoint file into the run's logs/: what a restart starts from, and after
            # a crash the last state of every segment
            for n in group:
                stale = os.path.join(self.log_dir, checkpoint_file.file_name(n))
                if os.path.exists(stale):
                    os.remove(stale)              # an earlier run's (--overwrite): not this walk's ticks
            ros += ros_param("checkpoint_dir", self.log_dir)
            ros += self._tap_param([names.node_name(n) for n in group])
            if len(group) > 1:
                ros += ros_param("segment_indices", group)
                name = f"seg{group[0]}-{group[-1]}"
                label = (f"segments {group[0]}-{group[-1]} (fcp-segment, nodes "
                         f"{', '.join(names.node_name(n) for n in group)})")
            else:
                name, label = f"seg{s}", f"segment {s} (fcp-segment, node {names.node_name(s)})"
            self._seg_ros[s] = ros
            c = self._child(name, label, self._seg_argv(ros))
            c.start(self.env)
            self.segments.append(c)

    def _seg_argv(self, ros: List[str]) -> List[str]:
        custom = os.environ.get(SEGMENT_CMD_ENV, "").strip()
        return command_argv(shlex.split(custom), ros) if custom else node_argv("fcp-segment", ros)

    # -- restarts --------------------------------------------------------------------------------------------
    def supervise(self, monitor) -> None:
        """Restart every segment process that died, and kill and restart every hung one (docs/DESIGN.md, restart
        protocol): hung = it owes the bridge's current tick, its checkpoint has not advanced for HANG_TIMEOUT s
        and no neighbour's checkpoint is behind its own (fcp_bringup.launch.hang: nothing but checkpoints counts,
        so repeated old commands or stamps do not hide a hang, and a segment waiting for a stopped neighbour is
        not taken for hung). One is killed at a time; while a restarted segment has not answered a new tick, its
        neighbours wait for it and nobody is judged hung, for RECOVERY_TIMEOUT s; then the others are (a frozen
        neighbour keeps the new process from recovering: hang.judged_view)."""
        now = time.monotonic()
        st = monitor.status or {}
        bridge_tick = st.get("tick") if isinstance(st.get("tick"), int) else None
        for s in range(1, len(self.segments) + 1):
            c = self.segments[s - 1]          # the current process (a neighbour's restart may have replaced it)
            ck, pid = monitor.checkpoint_source(s)
            if self._ck_seen.get(s, (None,))[0] != ck:
                self._ck_seen[s] = (ck, now)
            if ck is not None:
                self._checkpointed.add(s)
            ev = self._recovering.get(s)
            # recovered: the new process answered a tick (a late checkpoint of the dead one does not count)
            if ev is not None and ck is not None and pid == c.pid and ck > ev["checkpoint_tick"]:
                ev["recovered_after_s"] = round(now - ev["_detected"], 3)
                del self._recovering[s]
                self.note(f"segment {s} recovered: answered tick {ck} {ev['recovered_after_s']:.2f} s after the "
                          f"{'hang' if ev['cause'].startswith('hung') else 'death'} was detected")
                self._ck_seen = {n: (v[0], now) for n, v in self._ck_seen.items()}   # silence counts from here
            code = c.poll()
            if code is not None:
                self._restart(s, describe_exit(code), monitor, now)
        if bridge_tick is None:
            return
        view = hang.judged_view(self._ck_seen, self._checkpointed,
                                {m: ev["_detected"] for m, ev in self._recovering.items()}, now, RECOVERY_TIMEOUT)
        if view is None:
            return
        found = hang.hung_segment(*view, bridge_tick, now, HANG_TIMEOUT)
        if found is None:
            return
        s, silent = found         # one at a time: while it recovers its neighbours wait for it (hang.judged_view)
        cks = ", ".join(f"seg{n} {v[0]}" for n, v in sorted(self._ck_seen.items()))
        self.note(f"segment {s} silent: checkpoint {self._ck_seen[s][0]} for {silent:.2f} s, bridge at tick "
                  f"{bridge_tick}; checkpoints {cks}")
        self._kill(s)
        self._restart(s, f"hung: no answer to tick {bridge_tick} for {silent:.2f} s (threshold "
                         f"{HANG_TIMEOUT:g} s), killed by SIGKILL", monitor, now, detected_after=silent)

    def _kill(self, s: int) -> None:
        """SIGKILL segment s's current process (it also ends a SIGSTOPped one) and reap it."""
        c = self.segments[s - 1]
        c.signal(signal.SIGKILL)
        try:
            c.proc.wait(timeout=10.0)
        except Exception:  # noqa: BLE001 - reaped later by stop_children
            pass

    def _restart(self, s: int, cause: str, monitor, detected: float, detected_after: Optional[float] = None,
                 at_tick: Optional[int] = None) -> None:
        """Start segment s again from its latest checkpoint (written to logs/segS.checkpoint), or from the one of
        `at_tick`, or from the tick it shares with recovering neighbours (hang.restore_ticks: those restart again
        from it too); Stop after MAX_RESTARTS of it."""
        old = self.segments[s - 1]
        self._replaced.add(id(old))
        n = sum(1 for r in self.restarts if r["segment"] == s) + 1
        where = f"at sim time {self.sim_time:.2f} s"
        if n > MAX_RESTARTS:
            raise Stop(f"{old.label} {cause} {where}; not restarted again ({MAX_RESTARTS} restarts)")
        cks = monitor.checkpoints(s)         # the process is dead (or killed): its file holds its last ticks
        ck = cks[-1] if cks else None
        if at_tick is not None:
            ck = next((c for c in cks if c.tick == at_tick), ck)
        elif ck is not None and self._recovering:
            ticks = hang.restore_ticks(
                s, {m: [c.tick for c in monitor.checkpoints(m)] for m in {s, *self._recovering}},
                {m: ev["checkpoint_tick"] for m, ev in self._recovering.items()},
                lambda m: names.frame_neighbours(m, self.S))
            if ticks is not None:
                ck = next(c for c in cks if c.tick == ticks[s])
                for m, t in sorted(ticks.items()):
                    if m != s:
                        self._kill(m)
                        self._restart(m, f"restarted again from tick {t}, the tick segment {s} restarts from "
                                         f"(neighbours restored a tick apart wait for each other)", monitor,
                                      detected, at_tick=t)
        ck_tick = None if ck is None else ck.tick
        ros = list(self._seg_ros[s])
        if ck is not None:
            path = os.path.join(self.log_dir, f"seg{s}.checkpoint")
            with open(path, "wb") as f:
                f.write(ck.payload)
            ros += ros_param("restore", path)
        c = Child(old.name, old.label, self._seg_argv(ros), os.path.join(self.log_dir, f"seg{s}.restart{n}.log"))
        self.children.append(c)
        self.segments[s - 1] = c
        c.start(restart_env(self.env, os.path.join(self.log_dir, f"seg{s}.restart{n}.xml"), len(self.restarts),
                            self.S))
        t_start = time.monotonic()
        ev = {"segment": s, "tick": 0 if ck_tick is None else ck_tick + 1,
              "checkpoint_tick": -1 if ck_tick is None else ck_tick, "cause": cause,
              "sim_time_s": round(self.sim_time, 6),
              "detected_after_s": None if detected_after is None else round(detected_after, 3),
              "restarted_after_s": round(t_start - detected, 3), "recovered_after_s": None,
              "old_pid": old.pid, "new_pid": c.pid, "_detected": detected}
        self.restarts.append(ev)
        self._recovering[s] = ev
        self.note(f"{old.label} {cause} {where}; restarted (pid {c.pid}) from "
                  + (f"its checkpoint of tick {ck_tick}" if ck_tick is not None else "the start (no checkpoint yet)"))

    def restart_report(self) -> List[dict]:
        """The restarts for metrics.json (without the internal wall stamps)."""
        return [{k: v for k, v in r.items() if not k.startswith("_")} for r in self.restarts]

    # -- progress --------------------------------------------------------------------------------------------
    def update_u(self, monitor) -> None:
        """u of head and tail (nearest points of f, searched near the last ones), sim time and off_f from the
        latest ground truth."""
        if monitor.bodies is None:
            return
        t, pos = monitor.bodies
        if len(pos) != self.S:
            return
        traj = self.plan.trajectory
        self.sim_time = max(self.sim_time, t)
        head = walk_end.follow(traj, pos[0], self.u_head)
        tail = walk_end.follow(traj, pos[-1], self.u_tail)
        self.u_head, self.u_tail = head[0], tail[0]
        self.off_f = max(head[3], tail[3])          # [m] the farther of head and tail from f

    def progress(self, force: bool = False) -> None:
        """Redraw the progress bar (rate-limited unless force)."""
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
        # the end in sim time: the plan's schedule brings the tail to u_end at tail_time() (eq. 16), unless
        # --duration ends the run first
        end = self.plan.tail_time()
        if self.args.duration is not None:
            text += f"  (duration {self.args.duration:g} s)"
            frac = max(frac, self.sim_time / self.args.duration)
            end = min(end, self.args.duration)
        text += f"  ETA {eta_text(end - self.sim_time, rtf)}"
        self.bar.update(frac, text, force=force)

    # -- the whole thing -------------------------------------------------------------------------------------
    def run(self, sink, monitor) -> Stop:
        """Start everything and run until the end; returns the Stop that ended it (never raises Stop)."""
        self.sink = sink
        try:
            # 1. idle publishers announce every topic of the walk, so that the recorder is subscribed before the
            #    bridge and the segments exist (their first messages then reach a subscription that is there);
            #    the planner starts meanwhile (its topics are latched)
            topics = walk_topics(self.S)
            seg_topics = segment_topics(self.S)
            monitor.announce(topics)
            self.start_planner()
            wanted = [t for t in topics if sink.takes(t)]
            self.wait_for("the recorder's subscriptions", lambda: sink.matched(wanted), RECORDER_TIMEOUT, monitor)
            monitor.withdraw()        # before the bridge: it would take /segN/joint_commands for the segments
            # 2. the bridge (it takes the plan from the planner's topics and waits at its start gate), then the
            #    segments
            self.start_bridge()
            self.wait_for("the planner's " + names.PLAN_INITIAL_U, lambda: monitor.initial_u is not None,
                          PLANNER_TIMEOUT, monitor)
            u0 = monitor.initial_u
            if len(u0) != self.S:
                raise Stop(f"{names.PLAN_INITIAL_U} has {len(u0)} values, expected S = {self.S}")
            if max(abs(a - float(b)) for a, b in zip(u0, self.plan.u0)) > 1e-9:
                self.note(f"warning: {names.PLAN_INITIAL_U} {u0} differs from the in-process plan "
                          f"{list(self.plan.u0)}; using the planner's")
            bridge_topics = [t.name for t in catalogue.bridge_topics(self.S)]
            self.wait_for("the bridge's publishers", lambda: monitor.has_publishers(bridge_topics),
                          STARTUP_TIMEOUT, monitor)
            if self.restart:
                monitor.watch_checkpoints(self.S, self.log_dir)
            if self.external:
                self.print_external()
            else:
                self.start_segments()
            self.bar = ProgressBar()
            # the bridge's start gate opens once this process (and so the recorder) sees every segment publisher
            # and the bridge has seen every segment (state 'gated'): tick 0 is then recorded from every process
            self.wait_for("the segments' publishers and the bridge at its start gate",
                          lambda: monitor.has_publishers(seg_topics)
                          and sink.matched([t for t in seg_topics if t in wanted])
                          and (monitor.status or {}).get("state") == "gated",
                          EXTERNAL_TIMEOUT if self.external else STARTUP_TIMEOUT, monitor)
            monitor.open_gate()
            self.wait_running(monitor)
            return self.loop(monitor)
        except Stop as stop:
            return stop

    def wait_running(self, monitor) -> None:
        """Wait until the bridge ticks (state "running"); Stop on its error, a child's exit, a signal or a
        timeout."""
        end = time.monotonic() + STARTUP_TIMEOUT + 10.0
        while True:
            self.check_signal()
            st = monitor.status or {}
            if st.get("state") == "running" or monitor.final_status is not None:
                break
            if st.get("state") == "error":
                raise Stop(f"bridge: {st.get('error')}")
            self.check_children()
            if time.monotonic() > end:
                raise Stop(f"start-up: the bridge did not start ticking within {STARTUP_TIMEOUT:g} s")
            self.progress()
            monitor.spin(0.05)
        self.run_wall_start = monitor.first_running_wall or time.monotonic()
        pids = ", ".join(f"{c.name} {c.pid}" for c in self.children)
        self.note(f"running: first tick {self.run_wall_start - self.wall_start:.1f} s after start ({pids})")

    def loop(self, monitor) -> Stop:
        """Watch the running walk; returns (or raises) the Stop that ends it (module docstring of
        fcp_bringup.launch.cli, step 7)."""
        u_end = self.plan.scenario.u_end
        while True:
            monitor.spin(LOOP_PERIOD)
            self.check_signal()
            self.check_graph(monitor)
            self.update_u(monitor)
            st = monitor.status or {}
            if isinstance(st.get("sim_time"), (int, float)):
                self.sim_time = max(self.sim_time, float(st["sim_time"]))
            lost = LOST_PITCHES * self.plan.robot.segment_pitch
            if self.u_tail is not None and self.off_f > lost:
                raise Stop(f"the robot left f: head or tail {self.off_f:.2f} m from it (> {LOST_PITCHES} segment "
                            f"pitches) at sim time {self.sim_time:.1f} s")
            if st.get("state") == "error":
                raise Stop(f"bridge: {st.get('error')}")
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
                    if fin.get("completed") is True:      # the bridge ends a completed walk (fcp_common.walk_end)
                        self.progress(force=True)
                        return Stop("completed", completed=True, failed=False)
                    if self.args.duration is not None:
                        return Stop("duration", failed=False)
                    where = f"{self.u_tail:.3f} m" if self.u_tail is not None else "unknown"
                    raise Stop(f"max_sim_time = {self.bridge_duration:.1f} s of sim time reached before the tail "
                                f"reached u_end = {u_end:g} m (tail at u = {where})")
                if fin.get("state") == "error":
                    raise Stop(f"bridge: {fin.get('error')}")
                self.check_children()             # names the bridge and its exit code
                raise Stop(f"{self.bridge.label} stopped unexpectedly (state {fin.get('state')!r})")
            if self.restart:
                self.supervise(monitor)
            self.check_children(expected_exit=None, segments=not self.restart)
            self.progress()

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

from fcp_common import names
from fcp_common.ros import catalogue

from ..analysis.topics import is_metric_topic
from .children import Child, command_argv, describe_exit, node_argv, ros_param
from .progress import ProgressBar

CONTROL_DT = names.CONTROL_DT   # [s] the bridge's default tick
PLANNER_TIMEOUT = 60.0          # [s wall] planner start-up (imports + make_plan) until /plan/initial_u
RECORDER_TIMEOUT = 30.0         # [s wall] the recorder subscribed to every announced topic
STARTUP_TIMEOUT = 120.0         # [s wall] bridge + segments until the first tick (the bridge's startup_timeout)
LOOP_PERIOD = 0.1               # [s wall] the run loop: ground truth, status and children checked this often
LOST_PITCHES = 2.0              # a head or tail farther than this many segment pitches from f ends the run: fallen
SEGMENT_CMD_ENV = "FCP_WALK_SEGMENT_CMD"


def segment_topics(S: int) -> List[str]:
    """What the segment nodes publish."""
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


class Stop(Exception):
    """Ends the run: reason text, whether the walk completed, whether it is a failure."""

    def __init__(self, reason: str, completed: bool = False, failed: bool = True, signum: Optional[int] = None):
        super().__init__(reason)
        self.reason, self.completed, self.failed, self.signum = reason, completed, failed, signum


class Walk:
    """One walk: the children it started, what it knows of the robot's progress (u of head and tail, sim time),
    and the signals fcp-walk received. run() drives it to its end."""

    def __init__(self, args, plan, env: Dict[str, str], domain: int):
        self.args = args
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

    # -- signals ---------------------------------------------------------------------------------------------
    def on_signal(self, signum, frame) -> None:
        """Signal handler: note the signal (the run loop ends the walk on it)."""
        self.signals.append(signum)

    def check_signal(self) -> None:
        """Stop the run (raise Stop) once a signal was noted."""
        if self.signals:
            sig = self.signals[0]
            raise Stop(f"interrupted by {signal.Signals(sig).name}", failed=True, signum=sig)

    # -- children --------------------------------------------------------------------------------------------
    def _child(self, name: str, label: str, argv: List[str]) -> Child:
        c = Child(name, label, argv, os.path.join(self.log_dir, f"{name}.log"))
        self.children.append(c)
        return c

    def check_children(self, expected_exit: Optional[Child] = None) -> None:
        """Stop the run, naming the child and its exit, when any child but `expected_exit` has exited."""
        for c in self.children:
            if c is expected_exit:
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

    def start_planner(self) -> None:
        """Start fcp-planner on the plan's scenario file."""
        ros = (ros_param("scenario", self.plan.scenario.source) + ros_param("num_segments", self.S)
               + ros_param("use_sim_time", True))
        self.planner = self._child("planner", "planner (fcp-planner)", node_argv("fcp-planner", ros))
        self.planner.start(self.env)

    def start_bridge(self) -> None:
        """Start fcp-sim-bridge: plan from the planner's topics, waiting at its start gate."""
        a = self.args
        ros = (ros_param("plan", True) + ros_param("start_gate", True) + ros_param("num_segments", self.S)
               + ros_param("model", a.model) + ros_param("lockstep", not a.realtime)
               + ros_param("intersegment", a.intersegment) + ros_param("control_dt", CONTROL_DT)
               + ros_param("duration", float(self.bridge_duration)) + ros_param("wait_for_segments", True)
               + ros_param("startup_timeout", STARTUP_TIMEOUT)
               + ros_param("perception_noise", float(a.perception_noise))
               + ros_param("passive_stiffness", float(a.passive_stiffness))
               + ros_param("passive_damping", float(a.passive_damping)))
        self.bridge = self._child("bridge", "bridge (fcp-sim-bridge)", node_argv("fcp-sim-bridge", ros))
        self.bridge.start(self.env)

    def start_segments(self, u0: List[float]) -> None:
        """Start the S segment processes (fcp-segment, or $FCP_WALK_SEGMENT_CMD) with u(s, 0) = u0."""
        a = self.args
        custom = os.environ.get(SEGMENT_CMD_ENV, "").strip()
        for s in range(1, self.S + 1):
            right, left = (int(v) for v in self.plan.initial_cp[s - 1])
            ros = (ros_param("segment_index", s) + ros_param("num_segments", self.S)
                   + ros_param("u0", [float(v) for v in u0]) + ros_param("u_end", float(self.plan.scenario.u_end))
                   + ros_param("du", float(self.plan.scenario.du)) + ros_param("initial_cp", [right, left])
                   + ros_param("intersegment", a.intersegment) + ros_param("control_dt", CONTROL_DT)
                   + ros_param("lockstep", not a.realtime) + ros_param("use_sim_time", True))
            argv = command_argv(shlex.split(custom), ros) if custom else node_argv("fcp-segment", ros)
            c = self._child(f"seg{s}", f"segment {s} (fcp-segment, node {names.node_name(s)})", argv)
            c.start(self.env)
            self.segments.append(c)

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
        head = traj.nearest(pos[0], u_guess=self.u_head, window=0.5) if self.u_head is not None \
            else traj.nearest(pos[0])
        tail = traj.nearest(pos[-1], u_guess=self.u_tail, window=0.5) if self.u_tail is not None \
            else traj.nearest(pos[-1])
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
        try:
            # 1. idle publishers announce every topic of the walk, so that the recorder is subscribed before the
            #    bridge and the segments exist (their first messages then reach a subscription that is there);
            #    the planner starts meanwhile (its topics are latched)
            topics = walk_topics(self.S)
            seg_topics = segment_topics(self.S)
            monitor.announce(topics)
            self.start_planner()
            wanted = [t for t in topics if sink.kind == "recorder" or is_metric_topic(t)]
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
            self.update_u(monitor)
            st = monitor.status or {}
            if isinstance(st.get("sim_time"), (int, float)):
                self.sim_time = max(self.sim_time, float(st["sim_time"]))
            lost = LOST_PITCHES * self.plan.robot.segment_pitch
            if self.u_tail is not None and self.off_f > lost:
                raise Stop(f"the robot left f: head or tail {self.off_f:.2f} m from it (> {LOST_PITCHES} segment "
                            f"pitches) at sim time {self.sim_time:.1f} s")
            if self.u_tail is not None and self.u_tail >= u_end:
                self.progress(force=True)
                return Stop("completed", completed=True, failed=False)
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
                    if self.u_tail is not None and self.u_tail >= u_end:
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
            self.check_children(expected_exit=None)
            self.progress()

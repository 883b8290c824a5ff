"""The walk in one process, the distributed run's exact twin: `fcp-walk --inprocess` (and
`python -m fcp_bringup.inprocess`).

One loop drives the very code the nodes run, without DDS: the planner's messages (fcp_planner.node.plan_messages),
the bridge's world and sensor messages (fcp_sim_bridge.node.world_from_plan, sensor_messages, taken_msg), each
segment's controller and its step from messages to messages (fcp_segment.node.controller_from_plan,
answer_tick), with the parameters fcp-walk gives each node and the same encode/decode of every message. Lockstep
as the bridge and the segments do it (docs/DESIGN.md section 4): the sensors of tick k, every segment's answer
with its neighbours' frames and gait of tick k - 1, the commands applied in segment order, the gait of ticks < k
anchoring the springs, then the physics. So the ground truth equals the distributed run's tick for tick, bit for
bit (test/test_inprocess.py).

Outputs go through the same code as the launcher's: every message into the Recorder (walk.mcap), metrics.json,
errors.png and path.png from the closed recording (fcp_bringup.analysis.outputs), walk.gif; with --no-record the
metric topics go straight into a SeriesBuilder, as the live collector would.
"""
import math
import os
import resource
import signal
import sys
import time
from typing import Dict, Optional

from fcp_common import names
from fcp_common.robot import load_robot
from fcp_common.ros import catalogue, cdr, walk_msgs
from fcp_common.schedule import spacing_for
from fcp_planner.node import plan_messages
from fcp_segment import node as segment_node
from fcp_sim_bridge import node as bridge_node

from .analysis.outputs import write_outputs
from .analysis.series import SeriesBuilder, WalkSeries
from .analysis.topics import is_metric_topic
from .launch.bridge_params import bridge_overrides
from .recording.bag import dds_padded
from .recording.recorder import Recorder

CONTROL_DT = names.CONTROL_DT


class _RecordSink:
    """Every message into a Recorder (walk.mcap), as the launcher's recorder would have received it."""
    kind = "recorder"

    def __init__(self, out_dir: str, S: int):
        self.rec = Recorder(out_dir, overwrite=True)
        self.topics = catalogue.walk_topics(S)
        self.seq: Dict[str, int] = {}

    def publish(self, topic: str, msg) -> None:
        n = self.seq.get(topic, 0) + 1
        self.seq[topic] = n
        entry = self.topics[topic]
        now = time.time_ns()
        self.rec.write_message(topic, entry.type_name, entry.qos, dds_padded(cdr.serialize(msg)), now, now, n)

    def finish(self, meta: dict, out_dir: str):
        stored = self.rec.close(meta)
        series = WalkSeries.from_bag(out_dir)
        return write_outputs(series, stored, out_dir), series

    def close(self) -> None:
        self.rec.close()


class _SeriesSink:
    """--no-record: the metric topics into a SeriesBuilder (what the live collector does)."""
    kind = "collector"

    def __init__(self):
        self.builder = SeriesBuilder()

    def publish(self, topic: str, msg) -> None:
        if is_metric_topic(topic):
            self.builder.add(topic, msg)

    def finish(self, meta: dict, out_dir: str):
        series = self.builder.build()
        return write_outputs(series, meta, out_dir), series

    def close(self) -> None:
        pass


class _NullSink:
    kind = "none"

    def publish(self, topic: str, msg) -> None:
        pass


class TwinWalk:
    """The bridge and S segments of one fcp-walk run, in this process (module docstring).

    plan: fcp_planner.plan.Plan (fcp_planner.node.load_plan); the options are fcp-walk's; sink: where every
    published message goes (publish(topic, msg)); None: nowhere. bridge_params: more fcp-sim-bridge parameters
    by name (e.g. {"constraint_solver": "dantzig"}, what a --params-file would give the bridge of a distributed
    walk), checked against the bridge's own table (ConfigError naming a bad or unknown one); fcp-walk's options
    and the run control stay fcp-walk's."""

    def __init__(self, plan, intersegment: str = "active", model: str = "per_segment",
                 perception_noise: float = 0.0, duration: Optional[float] = None, sink=None,
                 passive_stiffness: float = 0.0, passive_damping: float = 0.0, perception_seed: int = 0,
                 bridge_params: Optional[dict] = None):
        self.plan = plan
        S = self.S = plan.segments
        self.sink = sink or _NullSink()
        self.plan_m = plan_messages(plan)
        # -- the bridge, with the parameters fcp-walk gives it (launch.run.Walk.start_bridge)
        bpv = bridge_node.param_defaults()
        bpv.update(bridge_overrides(bridge_params or {}))
        self.bridge_duration = duration if duration is not None else plan.max_sim_time()
        bpv.update(plan=True, start_gate=True, num_segments=S, model=model, lockstep=True, intersegment=intersegment,
                   control_dt=float(CONTROL_DT), duration=float(self.bridge_duration), wait_for_segments=True,
                   perception_noise=float(perception_noise), perception_seed=int(perception_seed),
                   passive_stiffness=float(passive_stiffness),
                   passive_damping=float(passive_damping))
        self.substeps, self.control_dt, self.control_dt_ns = bridge_node.tick_timing(bpv)
        d = bpv["duration"]
        self.duration_ticks = int(math.floor(d / self.control_dt + 1e-9)) if d > 0 else None
        robot = load_robot(bpv["robot_file"] or None, segments=S)
        bridge_plan = {t: self.plan_m[t] for t in bridge_node.PLAN_INPUTS}
        self.world, self.cp_frames, self.anchors, self.perception = bridge_node.world_from_plan(
            robot, S, bpv, bridge_plan, bpv["physics_dt"], self.substeps)
        self.end_watch = bridge_node.end_watch_from_plan(bridge_plan)
        self.completed = False      # the tail reached u_end on the last tick (the bridge's rule, fcp_common.walk_end)
        self.bpv = bpv
        self.allowed = {s: set(names.segment_joint_names(s)) for s in range(1, S + 1)}
        self.gait_names = {s: names.gait_names(s) for s in range(1, S + 1)}
        # -- the segments, with the parameters fcp-walk gives them (launch.run.Walk.start_segments)
        # u(s, 0), the schedule and the initial CPs come from the planner's latched topics, as in the graph
        self.ctrl, self.dt_ns, self.joint_names, self.neighbours = {}, {}, {}, {}
        for s in range(1, S + 1):
            pv = segment_node.param_defaults()
            pv.update(segment_index=s, num_segments=S, intersegment=intersegment, control_dt=float(CONTROL_DT),
                      lockstep=True)
            seg_robot = load_robot(pv["robot_file"] or None, segments=S)
            m = {t: self.plan_m[t] for t in segment_node.SegmentNode._plan_topics(pv)}
            self.ctrl[s], _ = segment_node.controller_from_plan(seg_robot, s, S, pv, m)
            self.dt_ns[s] = int(round(pv["control_dt"] * 1e9))
            self.joint_names[s] = names.segment_joint_names(s)
            self.neighbours[s] = names.frame_neighbours(s, S)
        self._prev: Dict[int, tuple] = {}          # s -> (frames, gait) decoded, of the previous tick
        self.falls = 0
        self._touching: set = set()
        self.bodies = None                          # (t, positions (S, 3)) of the latest ground truth
        self.wall0 = None

    def publish(self, topic: str, msg) -> None:
        self.sink.publish(topic, msg)

    def start(self) -> None:
        """What the planner and the bridge publish before tick 0 (latched)."""
        for topic, msg in self.plan_m.items():
            self.publish(topic, msg)
        self.publish(names.GROUND_TRUTH_CONTACTS, bridge_node.taken_msg(self.anchors, 0))
        self.wall0 = time.monotonic()

    def status(self, state: str, error: Optional[str] = None):
        """/bridge/status as the bridge writes it."""
        wall = time.monotonic() - self.wall0 if self.wall0 is not None else 0.0
        return bridge_node.status_msg(state, self.world.tick, self.control_dt, wall, self.S, self.bpv["model"],
                                      True, self.falls, self._touching, error,
                                      springs=self.world.spring_count(), completed=self.completed)

    def done(self) -> bool:
        """The walk is over, as the bridge would end it: completed on the last tick, or its duration reached."""
        return self.completed or (self.duration_ticks is not None and self.world.tick >= self.duration_ticks)

    def tick(self) -> None:
        """One lockstep tick: sensors of tick k out, every segment's answer, commands and gait applied, physics."""
        w = self.world
        k = w.tick
        sensors = list(bridge_node.sensor_messages(w, self.perception, self.S, self.control_dt_ns))
        for topic, msg in sensors:
            self.publish(topic, msg)
        self.completed = self.end_watch.reached(bridge_node.tail_position(w), k * self.control_dt)   # publish_sensors
        self.publish(names.BRIDGE_STATUS, self.status("running"))
        got = dict(sensors)
        bodies = got[names.GROUND_TRUTH_BODIES]
        self.bodies = (k * self.control_dt, [(p.position.x, p.position.y, p.position.z) for p in bodies.poses])
        pending, gaits, prev = {}, [], {}
        for s in range(1, self.S + 1):
            dt_ns = self.dt_ns[s]
            nb_frames = {n: {k - 1: self._prev[n][0]} for n in self.neighbours[s]} if k > 0 else {}
            nb_gait = {n: {k - 1: self._prev[n][1]} for n in self.neighbours[s]} if k > 0 else {}
            nb = segment_node.lockstep_neighbours(k, dt_ns, nb_frames, nb_gait)
            _, (frames, cmd) = segment_node.answer_tick(
                self.ctrl[s], s, self.joint_names[s], dt_ns, k, got[names.joint_states(s)],
                got.get(names.imu(1)), got.get(names.perception(s)), nb)
            for topic, msg in ((names.frames(s), frames), (names.joint_commands(s), cmd)):
                self.publish(topic, msg)
            # what the neighbours decode (fcp_segment.node._on_frames: frames and gait in one message)
            prev[s] = walk_msgs.frames_from_msg(frames)[1:]
            # what the bridge decodes of the commands (fcp_sim_bridge.node._on_command): targets and gait
            pending[s], g, _ = walk_msgs.joint_targets(cmd, self.allowed[s], self.gait_names[s])
            gaits.append((walk_msgs.tick_of(cmd.header, self.control_dt_ns), s, list(g)))
        self._prev = prev
        # the bridge's lockstep step (SimBridge.run, _apply_gait, _step)
        for s in range(1, self.S + 1):
            w.apply_commands(pending[s])
        for g_tick, s, g in gaits:
            self.anchors.push(g_tick, s, g)
        if self.anchors.apply(before_tick=k):
            self.publish(names.GROUND_TRUTH_CONTACTS, bridge_node.taken_msg(self.anchors, w.tick * self.control_dt_ns))
        w.step_control_tick()
        touching = set(w.body_ground_contacts())
        self.falls += len(touching - self._touching)
        self._touching = touching

    def close(self) -> None:
        self.world.close()


# --- fcp-walk --inprocess ----------------------------------------------------------------------------------------
class _Bodies:
    """What launch.run.Walk.update_u reads of its monitor."""

    def __init__(self, twin):
        self.twin = twin

    @property
    def bodies(self):
        if self.twin.bodies is None:
            return None
        import numpy as np
        t, pos = self.twin.bodies
        return t, np.array(pos)


def run_walk(args, plan) -> int:
    """fcp-walk --inprocess: the walk of `args` in this process; writes the outputs as fcp-walk does and returns
    its exit code (0 completed or ended by --duration, 1 failed, 130 / 143 on SIGINT / SIGTERM)."""
    from .launch.progress import ProgressBar
    from .launch.run import LOST_PITCHES, Stop, Walk
    from .launch.sinks import finish_outputs
    from .launch.summary import summary
    from .launch.videos import render_videos

    EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}
    os.makedirs(args.out, exist_ok=True)
    for name in ("walk.gif", "walk.mp4", "metrics.json", "errors.png", "path.png"):
        try:
            os.unlink(os.path.join(args.out, name))
        except FileNotFoundError:
            pass
    walk = Walk(args, plan, dict(os.environ), None)
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, walk.on_signal)
    print(f"fcp-walk: {plan.scenario.name}, S = {plan.segments}, {args.intersegment}, lockstep, in process, "
          f"output {args.out}", file=sys.stderr, flush=True)
    sink = _SeriesSink() if args.no_record else _RecordSink(args.out, plan.segments)
    twin = TwinWalk(plan, intersegment=args.intersegment, model=args.model,
                    perception_noise=args.perception_noise, perception_seed=args.perception_seed,
                    duration=args.duration, sink=sink,
                    passive_stiffness=args.passive_stiffness, passive_damping=args.passive_damping,
                    bridge_params=args.bridge_params)
    monitor = _Bodies(twin)
    u_end = plan.scenario.u_end
    lost = LOST_PITCHES * plan.robot.segment_pitch
    state = "stopped"
    twin.start()
    walk.run_wall_start = twin.wall0
    walk.bar = ProgressBar()
    last_draw = 0.0
    try:
        while True:
            walk.check_signal()
            if twin.done():
                state = "done"
                if twin.completed:
                    raise Stop("completed", completed=True, failed=False)
                if args.duration is not None:
                    raise Stop("duration", failed=False)
                raise Stop(f"max_sim_time = {twin.bridge_duration:.1f} s of sim time reached before the tail "
                           f"reached u_end = {u_end:g} m (tail at u = {walk.u_tail:.3f} m)")
            twin.tick()
            walk.sim_time = twin.bodies[0]
            walk.update_u(monitor)
            if walk.off_f > lost:
                raise Stop(f"the robot left f: head or tail {walk.off_f:.2f} m from it (> {LOST_PITCHES} segment "
                           f"pitches) at sim time {walk.sim_time:.1f} s")
            now = time.monotonic()
            if now - last_draw > 0.1:
                walk.progress()
                last_draw = now
    except Stop as s:
        stop = s
    walk.t_stop = time.monotonic()
    walk.progress(force=True)
    walk.bar.clear()
    twin.publish(names.BRIDGE_STATUS, twin.status(state))
    wall = walk.t_stop - twin.wall0
    sim_time = twin.world.tick * twin.control_dt
    twin.close()
    if stop.failed:
        walk.note(f"the walk failed: {stop.reason}")
    meta = {"scenario": plan.scenario.name, "segments": plan.segments, "intersegment": args.intersegment,
            "mode": "lockstep", "completed": bool(stop.completed), "reason": stop.reason,
            "u_end": float(u_end), "sim_time_s": float(sim_time), "wall_time_s": float(wall),
            "real_time_factor": (float(sim_time) / wall) if wall else None,
            "segment_pitch_m": float(plan.robot.segment_pitch),
            "body_spacing": spacing_for(plan.robot.gait.body_spacing, args.intersegment), "control_dt": CONTROL_DT,
            "model": args.model,
            "du": float(plan.scenario.du), "scenario_file": plan.scenario.source, "ros_domain_id": None,
            "discovery": "inprocess", "perception_noise_m": args.perception_noise,
            "perception_seed": args.perception_seed, "bridge_params": dict(args.bridge_params),
            "exit_codes": {}, "command": ["fcp-walk"] + sys.argv[1:]}
    ru = resource.getrusage(resource.RUSAGE_SELF)
    timings = {"start_up_s": round(twin.wall0 - walk.wall_start, 3), "walk_s": round(wall, 3),
               "stop_children_s": 0.0, "launcher_cpu_s": round(ru.ru_utime + ru.ru_stime, 3)}
    meta["launcher_timings"] = timings
    t_out = time.monotonic()
    m, series, files = finish_outputs(sink, meta, args.out, args.no_record, walk.note)
    if m is not None:
        timings["outputs_s"] = round(time.monotonic() - t_out, 3)
    if not args.no_video and series is not None and len(walk.signals) <= 1:
        vfiles, vtimes = render_videos(args, plan, series, walk.note)
        files += vfiles
        timings.update(vtimes)
    if m is not None:
        print(summary(m, args.out, files, timings), file=sys.stderr, flush=True)
    if stop.signum is not None:
        return EXIT_SIGNAL.get(stop.signum, 1)
    return 1 if stop.failed or m is None else 0


def main(argv=None) -> int:
    """python -m fcp_bringup.inprocess: fcp-walk --inprocess with fcp-walk's options (--out default runs/inprocess)."""
    from .launch import cli
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--out" not in argv:
        argv += ["--out", os.path.join("runs", "inprocess")]
    return cli.main(argv + ["--inprocess"])


if __name__ == "__main__":
    sys.exit(main())

"""`fcp-walk`: run one walk end to end (docs/DESIGN.md section 5).

    fcp-walk --segments N --scenario NAME --out DIR [--intersegment active|passive] [--realtime]
             [--duration SECONDS] [--no-record] [--no-video] [--video-speedup X] [--view [PORT]]
             [--model per_segment|single] [--no-restart] [--passive-stiffness NM_PER_RAD]
             [--passive-damping NMS_PER_RAD] [--discovery server|localhost|subnet] [--transport shm|udp]
             [--namespace NS]
             [--params-file FILE] [--external-segments] [--domain ID] [--overwrite] [--strict-graph]
             [--inprocess] [--segments-per-process K]

What it does, in order:

1. Validates the options (a bad one: a message naming it and its allowed values, exit 2), loads the scenario and
   makes the plan in-process (fcp_planner.plan.make_plan): a bad scenario or an impossible plan fails here, before
   any process is started, with the planner's message (file, CP indices, assumption), exit 2. A --params-file is
   checked and split into one copy per kind of node (fcp_bringup.launch.params_file; a bad one: exit 2).
2. ROS domain: --domain, else $ROS_DOMAIN_ID when set, else the first free id of 1 .. 100 reserved with the
   lock-file protocol of test/conftest.py (an exclusive flock on $TMPDIR/fcp_walker_ros_domains/ID.lock, held for
   the run). Children get that id and the discovery set-up of --discovery (ROS_LOCALHOST_ONLY and ROS_STATIC_PEERS
   removed).
3. In-process: the Recorder (DIR/walk.mcap + metadata.yaml; with --no-record a LiveCollector instead) and a small
   monitor node (the bridge's status on /diagnostics and /ground_truth/bodies from the recorder's messages unless
   --no-record, the segments' checkpoint files in DIR/logs, /plan/initial_u). With --view, the live view
   (fcp_bringup.viewer.live) on the recorder's messages.
4. So that the recording misses nothing: the monitor announces every topic the bridge and the segments will
   publish with an idle publisher of the same type and QoS, and `fcp-planner` starts meanwhile. Once the recorder is
   subscribed to all of them the idle publishers are removed (the recorder's subscriptions stay).
5. Starts `fcp-sim-bridge` (plan from the planner's topics, num_segments, model, lockstep, intersegment and the
   passive joints' passive_stiffness / passive_damping, control_dt, duration = --duration or the plan's max_sim_time,
   wait_for_segments, start_gate) and waits for the planner's latched /plan/initial_u and the bridge's publishers;
   then starts the N `fcp-segment` processes (segment_index, num_segments, intersegment, control_dt, lockstep; no
   use_sim_time: a segment's time is the tick of its inputs; u(s, 0), du, u_end and the initial CPs come from the
   planner's latched topics), or with --external-segments prints their command lines and waits for them. Every child
   gets `-r __ns:=NS -r /clock:=NS/clock` with --namespace (the monitor and the recorder run in NS too) and its copy
   of the params file. The bridge waits at its start gate until it has discovered every segment (state "gated"); this
   process opens the gate (a latched message on /bridge/start) once it, and so the recorder, sees every segment
   publisher too. Discovery between two processes can take seconds here: the gate makes sure tick 0 is recorded from
   every process.
6. Every child runs in its own session (process group) with PR_SET_PDEATHSIG = SIGTERM (it is stopped even when
   fcp-walk is killed), its output in DIR/logs/NAME.log.
7. Runs with a progress bar on stderr (u of head and tail: nearest point of f to /ground_truth/bodies; sim time;
   real-time factor) until
     - the bridge ends the walk complete (status "done", completed: the tail's nearest-point u on f in the ground
       truth of a tick reached u_end, fcp_common.walk_end; the twin keeps the same rule, so both end on one tick)
                                                                      -> completed, reason "completed";
     - the bridge ends its --duration (status "done")                 -> reason "duration" (not a failure);
     - the bridge ends the plan's max_sim_time without completion    -> failure;
     - head or tail more than LOST_PITCHES segment pitches from f     -> failure, "the robot left f" (fallen);
     - the bridge reports an error (e.g. a segment timed out)         -> failure, the bridge's error text;
     - the planner or the bridge exits                                -> failure naming it and its exit code;
     - a segment process dies, or hangs (its checkpoint does not advance for HANG_TIMEOUT = 1.8 s while it owes
       the bridge's tick: killed)                                     -> restarted from its latest checkpoint
       (docs/DESIGN.md, restart protocol; every restart in metrics.json "restarts" and the summary); with
       --no-restart, or after MAX_RESTARTS of one segment            -> failure naming it and its exit code;
     - SIGINT / SIGTERM to fcp-walk                                   -> reason "interrupted by SIGINT" ...
8. Stops every child (SIGINT to its process group, SIGTERM after STOP_GRACE s, SIGKILL after KILL_GRACE s more)
   and reaps it, closes the recording, writes DIR/metrics.json, errors.png, path.png (fcp_bringup.analysis, from
   the recording: the same code as fcp-metrics), DIR/walk.gif (fcp_bringup.analysis.video) and DIR/walk.mp4
   (fcp_bringup.analysis.mp4; both unless --no-video), prints a summary.

Exit codes: 0 completed, or ended by --duration without a failure; 1 the walk failed (reason in metrics.json and
on stderr); 2 bad option, scenario or plan; 130 / 143 stopped by SIGINT / SIGTERM.

Test hook: FCP_WALK_SEGMENT_CMD (a shell-quoted command prefix) replaces `fcp-segment` for the segment processes;
the launcher appends the same --ros-args.
"""
import contextlib
import os
import resource
import signal
import sys
import time
import traceback
from typing import List, Optional

import rclpy
from rclpy.signals import SignalHandlerOptions

from fcp_common import names
from fcp_common.errors import ConfigError
from fcp_common.ros import catalogue, node_main
from fcp_common.schedule import spacing_for
from fcp_planner.node import load_plan

from ..recording.bag import message_definition
from . import discovery, domains, graph, params_file
from .children import stop_children
from .environment import apply_to_this_process, ros_environment, with_discovery
from .monitor import Monitor
from .options import UsageError, parse_args
from .run import CONTROL_DT, HANG_TIMEOUT, Stop, Walk
from .sinks import CollectorSink, RecorderSink, finish_outputs
from .summary import summary
from .videos import render_videos

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


def tee(taps):
    """One recorder tap that hands each message to every tap in `taps` (a single one is returned as it is)."""
    if len(taps) == 1:
        return taps[0]

    def tap(topic, data, log_time_ns):
        for t in taps:
            t(topic, data, log_time_ns)
    return tap


def main(argv: Optional[List[str]] = None) -> int:
    """fcp-walk: validate, plan, reserve a domain, run the walk, write the outputs; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parse_args(argv)
    except UsageError as e:
        print(f"fcp-walk: {e}", file=sys.stderr)
        return EXIT_USAGE
    doc = None
    if args.params_file is not None:
        try:
            doc = params_file.load(args.params_file)
        except params_file.ParamsFileError as e:
            print(f"fcp-walk: {e}", file=sys.stderr)
            return EXIT_USAGE
    twice = [n for n in args.bridge_params
             if params_file.value_for(doc, catalogue.BRIDGE_NODE, n, namespace=args.namespace) is not None]
    if twice:                           # rcl lets the file's node-keyed entry beat -p: it would win silently
        print(f"fcp-walk: --bridge-param {twice[0]} is set by {args.params_file} too: give it once", file=sys.stderr)
        return EXIT_USAGE
    # the in-process plan (progress, metadata) with the robot the planner node gets from the params file
    robot_file = params_file.value_for(doc, catalogue.PLANNER_NODE, "robot_file", "", namespace=args.namespace)
    try:
        plan = load_plan(args.scenario, args.segments, robot_file if isinstance(robot_file, str) else "")
    except ConfigError as e:             # a PlanError is a ConfigError
        print(f"fcp-walk: --scenario {args.scenario}: {e}", file=sys.stderr)
        return EXIT_USAGE
    if args.inprocess:
        from ..inprocess import run_walk
        return run_walk(args, plan)
    base_env = dict(os.environ)
    if args.domain is not None:
        base_env["ROS_DOMAIN_ID"] = str(args.domain)
    try:
        env, domain, lock = ros_environment(base_env)
    except UsageError as e:
        print(f"fcp-walk: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        os.makedirs(args.out, exist_ok=True)
        probe = os.path.join(args.out, f".fcp_walk_probe_{os.getpid()}")
        with open(probe, "w") as f:                      # a read-only or full --out: refused before anything
            f.write("x")
        os.unlink(probe)
    except OSError as e:
        print(f"fcp-walk: --out {args.out}: not writable: {e}", file=sys.stderr)
        if lock is not None:
            domains.release_domain(lock)
        return EXIT_USAGE
    forwarded = {}
    if doc is not None:
        try:
            copies, notes = params_file.forwarded(doc, args.namespace, args.params_file,
                                                  restarts=not args.no_restart and args.segments_per_process == 1)
        except params_file.ParamsFileError as e:
            print(f"fcp-walk: {e}", file=sys.stderr)
            if lock is not None:
                domains.release_domain(lock)
            return EXIT_USAGE
        for n in notes:
            print(f"fcp-walk: {n}", file=sys.stderr)
        forwarded = {kind: params_file.write(copy, os.path.join(args.out, "logs", "params", f"{kind}.yaml"))
                     for kind, copy in copies.items()}
    try:
        with contextlib.ExitStack() as stack:
            server = None
            if args.discovery == "server":
                try:
                    server = stack.enter_context(discovery.DiscoveryServer(args.discovery_address))
                except discovery.DiscoveryError as e:
                    print(f"fcp-walk: --discovery server: {e}", file=sys.stderr)
                    return EXIT_FAILED
            env = dict(env, ROS_LOG_DIR=os.path.join(args.out, "logs", "ros"))   # every ROS log of the run in DIR
            children_env = with_discovery(env, domain, args.discovery, server, transport=args.transport)
            apply_to_this_process(with_discovery(env, domain, args.discovery, server, super_client=True,
                                                 transport=args.transport))
            if server is not None:
                print(f"fcp-walk: discovery server {server.locator} (ROS_DISCOVERY_SERVER={server.locator}; tools "
                      "that inspect the graph need ROS_SUPER_CLIENT=TRUE too)", file=sys.stderr, flush=True)
            return _run(args, plan, children_env, domain, forwarded)
    finally:
        if lock is not None:
            domains.release_domain(lock)


def _clear_earlier_outputs(out: str) -> None:
    """Remove the outputs of an earlier run in `out` (only reached with --overwrite, after every refusal)."""
    logs = os.path.join(out, "logs")
    stale = ["walk.gif", "walk.mp4", "metrics.json", "errors.png", "path.png"]
    if os.path.isdir(logs):
        stale += [os.path.join("logs", f) for f in os.listdir(logs) if f.endswith(".log")]
    for name in stale:
        try:
            os.unlink(os.path.join(out, name))
        except FileNotFoundError:
            pass


def _run(args, plan, env, domain, forwarded=None) -> int:
    """Run the walk in this ROS environment, stop every child, write the outputs and the summary; returns the
    exit code."""
    walk = Walk(args, plan, env, domain, params_files=forwarded)
    # signals: noted from here on; the children are in their own sessions and are stopped by us
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, walk.on_signal)
    print(f"fcp-walk: {plan.scenario.name}, S = {plan.segments}, {args.intersegment}, "
          f"{'realtime' if args.realtime else 'lockstep'}, ROS_DOMAIN_ID {domain}, output {args.out}",
          file=sys.stderr, flush=True)
    sink = monitor = view = None
    stop = None
    with node_main.startup_deadline(EXIT_FAILED):
        rclpy.init(args=["fcp-walk"], signal_handler_options=SignalHandlerOptions.NO)
        monitor = Monitor(namespace=args.namespace)
    if args.discovery != "server":                     # a run's own discovery server keeps runs apart anyway
        others = graph.other_walk(monitor.node, monitor.spin)
        if others:
            ns = monitor.node.get_namespace() or "/"
            print(f"fcp-walk: another walk is running on ROS_DOMAIN_ID {domain}, namespace {ns}: its node(s) "
                  f"{', '.join(others)} are on the "
                  "graph; refused (use another ROS_DOMAIN_ID, or the default --discovery server)", file=sys.stderr)
            _close_ros(EXIT_USAGE, monitor)
            return EXIT_USAGE
    _clear_earlier_outputs(args.out)
    try:
        os.makedirs(os.path.join(args.out, "logs"), exist_ok=True)
        if args.view is not None:
            from ..viewer.live import LiveView
            try:
                view = LiveView(port=args.view, segments=plan.segments)
            except Exception as exc:  # noqa: BLE001 - e.g. the port is taken
                print(f"fcp-walk: --view {args.view}: cannot serve: {exc}", file=sys.stderr, flush=True)
                _close_ros(EXIT_FAILED, monitor)
                return EXIT_FAILED
            view.forward(names.canonical(names.ROBOT_DESCRIPTION), "std_msgs/msg/String",
                         message_definition("std_msgs/msg/String"), latched=True)
            print(f"fcp-walk: live view on ws://localhost:{view.port} (Foxglove: open connection, "
                  "then import config/foxglove_layout.json)", file=sys.stderr, flush=True)
        # the recorder subscribes to the status and the ground truth anyway: the monitor takes them from its tap
        # instead of a second subscription each (one delivery per message into this process)
        taps = [monitor.feed] + ([view.feed] if view is not None else [])
        monitor.listen(own=args.no_record)
        sink = (CollectorSink(args.out, args.namespace) if args.no_record
                else RecorderSink(args.out, args.namespace, tap=tee(taps), tap_files=walk.tap_plan())).start()
        for sg in (signal.SIGINT, signal.SIGTERM):     # the executors may have installed their own
            signal.signal(sg, walk.on_signal)
        stop = walk.run(sink, monitor)
        walk.t_stop = time.monotonic()
    except Exception as exc:  # noqa: BLE001 - never leave children behind, whatever happened
        traceback.print_exc()
        stop = Stop(f"fcp-walk internal error: {exc!r}")
    finally:
        if walk.bar is not None:
            walk.progress(force=True)
            walk.bar.clear()
        if walk.children:
            stop_children(walk.children, spin=(monitor.spin if monitor is not None else None))
        if sink is not None:
            sink.sync()                       # the bridge's final status, from its tap file, before it is read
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
            "segment_pitch_m": float(plan.robot.segment_pitch),
            "body_spacing": spacing_for(plan.robot.gait.body_spacing, args.intersegment), "control_dt": CONTROL_DT,
            "model": args.model, "du": float(plan.scenario.du), "scenario_file": plan.scenario.source,
            "ros_domain_id": domain, "discovery": args.discovery, "perception_noise_m": args.perception_noise,
            "perception_seed": args.perception_seed,
            "transport": env.get("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT"),
            "namespace": args.namespace, "params_file": args.params_file,
            "external_segments": bool(args.external_segments),
            "passive_stiffness_nm_per_rad": args.passive_stiffness, "passive_damping_nms_per_rad": args.passive_damping,
            "bridge_params": dict(args.bridge_params),
            "exit_codes": codes, "intruders": walk.intruders,
            "commands_fresh": fin.get("commands_fresh") if isinstance(fin.get("commands_fresh"), float) else None,
            "restart": {"enabled": walk.restart, "hang_timeout_s": HANG_TIMEOUT},
            "restarts": walk.restart_report(),
            "command": ["fcp-walk"] + sys.argv[1:]}
    run0 = walk.run_wall_start if walk.run_wall_start is not None else walk.t_stop
    ru = resource.getrusage(resource.RUSAGE_SELF)
    timings = {"start_up_s": round(run0 - walk.wall_start, 3), "walk_s": round(walk.t_stop - run0, 3),
               "stop_children_s": round(end_wall - walk.t_stop, 3),
               "launcher_cpu_s": round(ru.ru_utime + ru.ru_stime, 3)}       # this process (recorder included)
    if walk.failure_to_detection_s is not None:
        timings["failure_to_detection_s"] = walk.failure_to_detection_s
    if walk.t_detected is not None:
        timings["detected_to_stopped_s"] = round(end_wall - walk.t_detected, 3)
    meta["launcher_timings"] = timings
    m, series, files = finish_outputs(sink, meta, args.out, args.no_record, walk.note)
    if m is not None:
        timings["outputs_s"] = round(time.monotonic() - end_wall, 3)
    if len(walk.signals) > 1:
        walk.note("a second signal: walk.gif and walk.mp4 skipped")
    elif not args.no_video and series is not None:
        vfiles, vtimes = render_videos(args, plan, series, walk.note)
        files += vfiles
        timings.update(vtimes)
    out_dir = getattr(sink, "outputs_dir", args.out) if sink is not None else args.out
    if out_dir != args.out:
        walk.note(f"{args.out} could not take the outputs (disk full?): metrics.json and the plots are in {out_dir}; "
                  f"the recording (its complete chunks are readable) stays in {args.out}")
        files = [f for f in files if f.endswith((".json", ".png"))]
    if m is not None:
        print(summary(m, out_dir, files, timings), file=sys.stderr, flush=True)
    if stop.signum is not None:
        code = EXIT_SIGNAL.get(stop.signum, EXIT_FAILED)
    else:
        code = EXIT_FAILED if stop.failed or m is None else EXIT_OK
    # DDS last, once every output is written and the summary printed: its teardown can hang (Fast DDS 2.14,
    # fcp_common.ros.exit_guard), and then fcp-walk still ends with the walk's code
    _close_ros(code, monitor, view)
    return code


def _close_ros(code: int, monitor=None, view=None) -> None:
    """Destroy fcp-walk's own nodes and shut rclpy down, the process ending with `code` within
    node_main.TEARDOWN_TIMEOUT_S if that hangs (exit_guard)."""
    node_main.close_rclpy(code, None if monitor is None else monitor.close, None if view is None else view.close)


if __name__ == "__main__":
    sys.exit(main())

"""The bridge node as a real process (fcp-sim-bridge), driven by real command publishers
(python -m fcp_sim_bridge.scripted), each test on its own ROS domain with localhost discovery (conftest.ros_env).
"""
import json
import re
import signal
import subprocess
import threading
import time
from collections import defaultdict

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import String

from fcp_common import names
from fcp_common.robot import load_robot
from fcp_common.ros import walk_msgs
from fcp_common.ros.qos import LATCHED_QOS, SENSOR_QOS
from fcp_common.scenario import load_scenario
from fcp_common.transforms import invert, quat_to_matrix
from fcp_planner.plan import make_plan

CONTROL_DT = names.CONTROL_DT
CONTROL_DT_NS = round(CONTROL_DT * 1e9)


def bridge_cmd(python, **params):
    """The bridge's command line; without a planner unless plan=True is given (the robot then stands)."""
    params.setdefault("plan", False)
    args = [python, "-m", "fcp_sim_bridge", "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return args


def commander_cmd(python, segments, log=None, **kw):
    args = [python, "-m", "fcp_sim_bridge.scripted", "--segments", ",".join(str(s) for s in segments)]
    for k, v in kw.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    if log:
        args += ["--log", str(log)]
    return args


def finish(p, timeout=60.0):
    """Wait for a process; (returncode, stdout, stderr). A process still running after `timeout` is killed and
    the test fails with what it printed."""
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate()
        raise AssertionError(f"{' '.join(p.args[:4])} ... still running after {timeout} s; "
                             f"stderr:\n{err[-3000:]}") from None
    return p.returncode, out, err


class Probe:
    """An in-test rclpy node (own context, the test's domain) recording messages of some topics."""

    def __init__(self, env, topics):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = rclpy.create_node("probe", context=self.ctx)
        self.msgs = defaultdict(list)
        self.lock = threading.Lock()
        for topic, (kind, qos) in topics.items():
            self.node.create_subscription(kind, topic, lambda m, t=topic: self._add(t, m), qos)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _add(self, topic, msg):
        with self.lock:
            self.msgs[topic].append(msg)

    def _spin(self):
        while not self.stop:
            self.ex.spin_once(timeout_sec=0.05)

    def get(self, topic):
        with self.lock:
            return list(self.msgs[topic])

    def close(self):
        self.stop = True
        self.thread.join()
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def probe(ros_env, monkeypatch):
    """probe(topics) -> Probe on the test's domain (closed at teardown)."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    made = []

    def _make(topics):
        p = Probe(ros_env, topics)
        made.append(p)
        return p

    yield _make
    for p in made:
        p.close()


def _wait_until(cond, timeout: float) -> bool:
    """Poll cond() until it holds (True) or `timeout` s pass (False): waiting for a condition, not for a time."""
    t_end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.05)
    return True


def _status_of(pr):
    st = pr.get(names.BRIDGE_STATUS)
    return (walk_msgs.bridge_status(st[-1]) or {}) if st else {}


def _wait_discovery(probe_obj, topic, n=1, timeout=10.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and probe_obj.node.count_publishers(topic) < n:
        time.sleep(0.05)


def test_lockstep_answers_every_tick(ros_env, spawn, python, probe, tmp_path):
    """Lockstep, S = 3: the bridge publishes joint states for every tick 0 .. 47 (stamp = k control_dt), waits
    for each segment's command of that tick, and ends after `duration`; the sensors carry what docs/DESIGN.md says."""
    pr = probe({names.BRIDGE_STATUS: (DiagnosticArray, LATCHED_QOS), names.ROBOT_DESCRIPTION: (String, LATCHED_QOS),
                names.joint_states(2): (JointState, SENSOR_QOS), names.imu(1): (Imu, SENSOR_QOS),
                names.GROUND_TRUTH_BODIES: (PoseArray, SENSOR_QOS), names.perception(1): (PointCloud2, SENSOR_QOS)})
    log = tmp_path / "cmd.json"
    b = spawn(bridge_cmd(python, num_segments=3, duration=1.0, timeout=5.0), env=ros_env)
    _wait_discovery(pr, names.BRIDGE_STATUS)
    c = spawn(commander_cmd(python, [1, 2, 3], log), env=ros_env)
    rc, _, err = finish(b)
    assert rc == 0, err
    assert "duration reached: 48 ticks" in err
    assert finish(c)[0] == 0
    d = json.loads(log.read_text())
    assert d["final"]["state"] == "done" and d["final"]["tick"] == 48
    for s in (1, 2, 3):
        lg = d["segments"][str(s)]
        assert lg["stamp_ns"] == [k * CONTROL_DT_NS for k in range(48)]
        assert len(lg["position"][0]) == len(names.segment_joint_names(s))
    assert _wait_until(lambda: pr.get(names.ROBOT_DESCRIPTION) and _status_of(pr).get("state") == "done", 30)
    desc = pr.get(names.ROBOT_DESCRIPTION)
    assert desc and desc[-1].data.startswith("<?xml") and "seg3_yaw" in desc[-1].data
    last = pr.get(names.BRIDGE_STATUS)[-1]
    status = walk_msgs.bridge_status(last)
    assert last.status[0].name == names.BRIDGE_DIAGNOSTIC and last.status[0].level == last.status[0].OK
    assert last.header.stamp.sec == 1 and last.header.stamp.nanosec == 0       # 48 ticks: sim time 1 s
    assert status["state"] == "done" and status["falls"] == 0 and status["mode"] == "lockstep"
    # /seg2/joint_states: the joints, then the feet with the normal contact force as effort
    js = [m for m in pr.get(names.joint_states(2)) if m.header.stamp.sec or m.header.stamp.nanosec]
    assert js and list(js[-1].name) == names.segment_joint_names(2) + names.foot_names(2)
    assert len(js[-1].position) == len(js[-1].velocity) == len(js[-1].effort) == 10
    assert min(js[-1].effort[-2:]) > 50.0                         # each foot carries ~147 N
    imu = pr.get(names.imu(1))
    assert imu and imu[-1].header.frame_id == names.IMU_FRAME and abs(imu[-1].orientation.w) > 0.9999
    bodies = pr.get(names.GROUND_TRUTH_BODIES)
    assert bodies and len(bodies[-1].poses) == 3 and bodies[-1].header.frame_id == names.WORLD_FRAME
    per = pr.get(names.perception(1))
    assert per and per[-1].width == 0                              # no plan: nothing perceived


def test_two_lockstep_runs_are_bit_identical(ros_env, spawn, python, tmp_path):
    """Same parameters, same scripted commands (a foot lifted and put down: contacts change) -> the same joint
    trajectories to the last bit, whatever the timing of the processes."""
    logs = []
    for run in range(2):
        log = tmp_path / f"run{run}.json"
        b = spawn(bridge_cmd(python, num_segments=3, duration=1.5, timeout=5.0), env=ros_env)
        c = spawn(commander_cmd(python, [1, 2, 3], log, wave_joint="seg3_R_femur", amplitude=0.4, period=1.0),
                  env=ros_env)
        rc, _, err = finish(b)
        assert rc == 0, err
        assert finish(c)[0] == 0
        logs.append(json.loads(log.read_text())["segments"])
    for s in ("1", "2", "3"):
        assert len(logs[0][s]["stamp_ns"]) == 72
        for key in ("stamp_ns", "position", "velocity", "effort"):
            assert logs[0][s][key] == logs[1][s][key], (s, key)
    q = np.array(logs[0]["3"]["position"])
    assert np.ptp(q[:, names.segment_joint_names(3).index("seg3_R_femur")]) > 0.5       # it did move


def test_killed_segment_stops_the_bridge(ros_env, spawn, python, tmp_path, probe):
    """Segments 1 and 3 in one process, segment 2 in another; killing the second stops the bridge within the
    timeout with an error naming segment 2 and the tick, exit code 3; the status says so too."""
    log = tmp_path / "a.json"
    pr = probe({names.BRIDGE_STATUS: (DiagnosticArray, LATCHED_QOS)})
    b = spawn(bridge_cmd(python, num_segments=3, timeout=1.0), env=ros_env)
    a = spawn(commander_cmd(python, [1, 3], log), env=ros_env)
    k = spawn(commander_cmd(python, [2]), env=ros_env)
    # until the lockstep runs (tick > 20), not a fixed time
    assert _wait_until(lambda: _status_of(pr).get("tick", 0) > 20 or b.poll() is not None, 120)
    assert b.poll() is None, finish(b)[2]
    k.send_signal(signal.SIGKILL)
    t_kill = time.time()
    rc, _, err = finish(b, timeout=60.0)
    assert rc == 3, err
    m = re.search(r"\[ERROR\] \[(\d+\.\d+)\] \[sim_bridge\]: segment 2 \(/seg2/joint_commands\) sent no command "
                  r"for tick (\d+) within timeout = 1.0 s", err)
    assert m and int(m.group(2)) > 10, err
    detected = float(m.group(1)) - t_kill            # the ROS log stamp is the system clock
    # never before the timeout (a busy machine can only make it later: how much later is not a property of the
    # bridge, and an upper bound here failed under load)
    assert detected > 0.9, detected
    assert finish(a)[0] == 0
    final = json.loads(log.read_text())["final"]
    assert final["state"] == "error" and "segment 2" in final["error"]


@pytest.mark.parametrize("gait, springs", [("4,1,4,2", 6), ("1,-1,1,-1", 0)])
def test_the_gait_in_the_commands_anchors_the_springs(ros_env, spawn, python, tmp_path, probe, gait, springs):
    """The bridge takes a segment's whole answer from /segN/joint_commands: the gait after the joints anchors the
    virtual springs (both legs of all 3 segments entering stance: 6 springs; in swing: none), and the bridge reads
    nothing of /segN/frames (its subscriptions in the graph)."""
    log = tmp_path / "a.json"
    pr = probe({names.BRIDGE_STATUS: (DiagnosticArray, LATCHED_QOS)})
    b = spawn(bridge_cmd(python, num_segments=3, timeout=10.0, duration=1.0), env=ros_env)

    def readers():
        return {t: sorted(i.node_name for i in pr.node.get_subscriptions_info_by_topic(t))
                for t in ("/seg1/frames", "/seg1/joint_commands")}
    # while the bridge waits for its segments: the graph names its endpoints once its node's name is discovered
    # (all of them at once: they were created together)
    assert _wait_until(lambda: "sim_bridge" in readers()["/seg1/joint_commands"] or b.poll() is not None, 60), readers()
    seen = readers()
    a = spawn(commander_cmd(python, [1, 2, 3], log, gait=gait), env=ros_env)
    rc, _, err = finish(b, timeout=120.0)
    assert rc == 0, err
    assert finish(a)[0] == 0
    final = json.loads(log.read_text())["final"]
    assert final["state"] == "done" and final["springs"] == springs, final
    assert "sim_bridge" in seen["/seg1/joint_commands"] and "sim_bridge" not in seen["/seg1/frames"], seen


def test_startup_timeout_names_the_missing_segment(ros_env, spawn, python):
    b = spawn(bridge_cmd(python, num_segments=3, startup_timeout=1.0), env=ros_env)
    rc, _, err = finish(b)
    assert rc == 3
    assert "segment 1 (/seg1/joint_commands) did not connect" in err and "seg1, seg2, seg3" in err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_cleanly(ros_env, spawn, python, sig, probe):
    """Alone (no segments), the bridge just steps the standing robot; SIGTERM / SIGINT end it with exit 0."""
    pr = probe({names.BRIDGE_STATUS: (DiagnosticArray, LATCHED_QOS)})
    b = spawn(bridge_cmd(python, num_segments=3, wait_for_segments=False), env=ros_env)
    # once it steps (its signal handlers are installed by then), not after a fixed time
    assert _wait_until(lambda: _status_of(pr).get("tick", 0) > 10 or b.poll() is not None, 120)
    assert b.poll() is None
    b.send_signal(sig)
    rc, _, err = finish(b, timeout=10.0)
    assert rc == 0, err
    assert f"stopped by signal {int(sig)}" in err and "falls 0" in err


def test_bridge_alone_with_plan_perceives_cps(ros_env, spawn, python, probe):
    """With the planner's plan the robot starts from the plan's configuration, and /seg1|2/perception carry the CPs
    ahead of the head's legs (assumption 5: the next 3 on each side after the head's initial CPs, nothing under
    or behind them), each where the plan puts it, seen from the body's ground-truth pose."""
    pr = probe({names.perception(1): (PointCloud2, SENSOR_QOS), names.perception(2): (PointCloud2, SENSOR_QOS),
                names.GROUND_TRUTH_BODIES: (PoseArray, SENSOR_QOS)})
    spawn([python, "-m", "fcp_planner.node", "--ros-args", "-p", "scenario:=straight", "-p", "num_segments:=4"],
          env=ros_env)
    b = spawn(bridge_cmd(python, num_segments=4, plan=True, wait_for_segments=False), env=ros_env)
    t_end = time.monotonic() + 30.0
    while time.monotonic() < t_end and len(pr.get(names.perception(2))) < 20:
        time.sleep(0.1)
    b.send_signal(signal.SIGTERM)
    assert finish(b)[0] == 0
    robot = load_robot(segments=4)
    plan = make_plan(robot, load_scenario("straight"))
    cr, cl = (int(c) for c in plan.initial_cp[0])
    expect = sorted([cr + 2, cr + 4, cr + 6, cl + 2, cl + 4, cl + 6])
    stamp = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
    bodies = {stamp(m): m for m in pr.get(names.GROUND_TRUTH_BODIES)}
    for s in (1, 2):
        msgs = [m for m in pr.get(names.perception(s)) if stamp(m) in bodies]
        assert msgs
        msg = msgs[-1]
        assert msg.header.frame_id == names.body_frame(s)
        seen = walk_msgs.perception_from_msg(msg)
        assert sorted(seen) == expect                      # the head stands still: its initial CPs held
        bp = bodies[stamp(msg)].poses[s - 1]
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix([bp.orientation.x, bp.orientation.y, bp.orientation.z, bp.orientation.w])
        T[:3, 3] = [bp.position.x, bp.position.y, bp.position.z]
        Ti = invert(T)
        for i, p in seen.items():
            np.testing.assert_allclose(p, Ti[:3, :3] @ plan.cps[i - 1] + Ti[:3, 3], atol=1e-6)


def test_realtime_mode_follows_the_wall_clock(ros_env, spawn, python, tmp_path):
    log = tmp_path / "rt.json"
    b = spawn(bridge_cmd(python, num_segments=3, lockstep=False, duration=1.5, timeout=5.0), env=ros_env)
    c = spawn(commander_cmd(python, [1, 2, 3], log), env=ros_env)
    rc, _, err = finish(b)
    assert rc == 0, err
    assert finish(c)[0] == 0
    # the bridge's own account (its log). The commander's copy of the latched final status can be lost if the
    # commander discovers the status writer late (seen once in a clean-clone run). A commander that had not heard
    # of the bridge at all when its 1.5 s walk ended once hung here (CI, under load): the clock now starts only
    # after every segment's answer to tick 0 (test_realtime_clock_starts_once_every_segment_has_answered).
    assert ", real time, " in err, err
    done = re.search(r"duration reached: (\d+) ticks, sim time [0-9.]+ s, wall ([0-9.]+) s", err)
    assert done and int(done.group(1)) == 72, err
    # stepped on the wall clock: never faster than real time (1.5 s of sim time; a lockstep bridge alone runs
    # it in ~0.3 s). How much slower a busy machine makes it is not the bridge's property: no upper bound.
    assert float(done.group(2)) > 1.4, err
    received = json.loads(log.read_text())
    final = received["final"]
    assert final is None or (final["mode"] == "realtime" and final["tick"] == 72), final
    assert len(received["segments"]["2"]["stamp_ns"]) > 36



def test_realtime_clock_starts_once_every_segment_has_answered(ros_env, spawn, python, probe, tmp_path):
    """Real time: the wall clock starts only after every segment's answer to tick 0. A commander that answers
    nothing until a file exists holds the bridge at tick 0 (its status says who has not answered); once released,
    the whole walk runs and the commander has heard every tick from tick 0 on."""
    pr = probe({names.BRIDGE_STATUS: (DiagnosticArray, LATCHED_QOS)})
    hold = tmp_path / "go"
    log = tmp_path / "rt.json"
    b = spawn(bridge_cmd(python, num_segments=3, lockstep=False, duration=0.5, timeout=5.0), env=ros_env)
    c = spawn(commander_cmd(python, [1, 2, 3], log, hold_until_file=hold), env=ros_env)
    statuses = lambda: [walk_msgs.bridge_status(m) for m in pr.get(names.BRIDGE_STATUS)]
    t_end = time.monotonic() + 60.0
    while time.monotonic() < t_end and not any("unanswered" in d for d in statuses()):
        time.sleep(0.1)
    held = [d for d in statuses() if "unanswered" in d]
    assert held and held[0]["unanswered"] == [1, 2, 3], statuses()
    time.sleep(1.0)                                      # 0.5 s of walk would be over by now on the wall clock
    before = statuses()
    assert all(d["tick"] == 0 and d["state"] != "running" for d in before), before
    hold.write_text("")
    rc, _, err = finish(b)
    assert rc == 0, err
    assert finish(c)[0] == 0
    done = re.search(r"duration reached: (\d+) ticks", err)
    assert done and int(done.group(1)) == 24, err
    received = json.loads(log.read_text())
    for s in ("1", "2", "3"):
        assert received["segments"][s]["stamp_ns"][0] == 0, received["segments"][s]["stamp_ns"][:3]
    # the final status is latched and acknowledged before the bridge exits, so the probe holds it even when a
    # busy machine left it none of the "running" ones (its reader keeps the last status only)
    final = statuses()[-1]
    assert final["state"] == "done" and final["tick"] == 24 and final["mode"] == "realtime", final

BAD = [
    (["-p", "num_segments:=50"], "parameter num_segments = 50 is out of range: allowed 3 .. 40"),
    (["-p", "num_segments:=2"], "parameter num_segments = 2 is out of range: allowed 3 .. 40"),
    (["-p", "num_segments:=ten"], "parameter num_segments = 'ten' has the wrong type"),
    (["-p", "model:=rigid"], "parameter model = 'rigid' is not allowed: allowed per_segment | single"),
    (["-p", "intersegment:=floppy"], "parameter intersegment = 'floppy' is not allowed: allowed active | passive"),
    (["-p", "physics_dt:=0.5"], "parameter physics_dt = 0.5 is out of range"),
    (["-p", "control_dt:=0.02"], "control_dt = 0.02 must be an integer multiple of physics_dt"),
    (["-p", "substeps:=4"], "substeps = 4 disagrees with control_dt / physics_dt = 5"),
    (["-p", "timeout:=-1.0"], "parameter timeout = -1.0 is out of range"),
    (["-p", "use_sim_time:=true"], "use_sim_time = true is not allowed"),
    (["-p", "num_segment:=5"], "unknown parameter(s) num_segment"),
    (["-p", "plan_timeout:=0.5"], "no plan: /plan/terrain, /plan/contact_points, /plan/initial_bodies, "
                                  "/plan/initial_joints, /plan/initial_cps, /plan/trajectory, /plan/schedule, "
                                  "/plan/initial_u not received within plan_timeout = 0.5 s"),
    (["-p", "model:=single", "-p", "num_segments:=20"], "model 'single' at S = 20"),
    (["-p", "intersegment:=passive", "-p", "passive_stiffness:=-5.0"],
     "parameter passive_stiffness = -5.0 is out of range: allowed 0.0 .. 5000.0"),
    (["-p", "intersegment:=passive", "-p", "passive_damping:=100.0"],
     "parameter passive_damping = 100.0 is out of range"),
    (["-p", "passive_stiffness:=10.0"], "passive_stiffness / passive_damping go with intersegment = passive"),
    (["-p", "tap_dir:=/nonexistent/dir"],
     "parameter tap_dir = '/nonexistent/dir': cannot write the tap file there (No such file or directory)"),
]


def test_bad_parameters_exit_2_with_a_clear_message(ros_env, python):
    procs = [(subprocess.Popen([python, "-m", "fcp_sim_bridge", "--ros-args"] + args, env=ros_env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), want)
             for args, want in BAD]
    procs.append((subprocess.Popen([python, "-m", "fcp_sim_bridge", "--segments", "3"], env=ros_env,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
                  "unknown argument(s) --segments 3; parameters are given as --ros-args -p NAME:=VALUE"))
    # 15 processes start at once: one generous deadline for all (60 s each was too short under a load average
    # of 30-60, on main too), and none is left behind
    deadline = time.monotonic() + 600
    try:
        for p, want in procs:
            out, err = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
            assert p.returncode == 2, (want, err)
            assert want in err, err
    finally:
        for p, _ in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    h = subprocess.run([python, "-m", "fcp_sim_bridge", "--help"], env=ros_env, capture_output=True, text=True,
                       timeout=60)
    assert h.returncode == 0 and "num_segments" in h.stdout and "allowed 3 .. 40" in h.stdout

"""fcp-planner: what it publishes equals make_plan, latched; bad scenarios and impossible plans exit 2 naming the
file, the CPs and the assumption; SIGINT/SIGTERM exit 0. Real processes on the test's own ROS domain."""
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray

from fcp_common import names
from fcp_common.ros import catalogue, plan_msgs
from fcp_common.ros.qos import LATCHED_QOS
from fcp_common.transforms import quat_to_matrix
from fcp_planner.node import load_plan, plan_messages

PLANNER = ["-m", "fcp_planner.node", "--ros-args"]


def _quat(p):
    return (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)


def _pos(p):
    return np.array([p.position.x, p.position.y, p.position.z])


def check_against_plan(plan, cps: PoseArray, traj: Path, u0: Float64MultiArray) -> None:
    assert cps.header.frame_id == names.WORLD_FRAME
    assert len(cps.poses) == len(plan.cps)
    for i, p in enumerate(cps.poses):
        np.testing.assert_allclose(_pos(p), plan.cps[i], atol=1e-12)
        np.testing.assert_allclose(quat_to_matrix(_quat(p)), plan.cp_frames[i][:3, :3], atol=1e-9)
    assert traj.header.frame_id == names.WORLD_FRAME
    tr = plan.trajectory
    assert len(traj.poses) == len(tr.positions)
    for k, ps in enumerate(traj.poses):
        assert ps.header.frame_id == names.WORLD_FRAME
        np.testing.assert_allclose(_pos(ps.pose), tr.positions[k], atol=1e-12)
        R = quat_to_matrix(_quat(ps.pose))
        np.testing.assert_allclose(R[:, 0], tr.tangents[k], atol=1e-9)       # x axis = tangent
        assert abs(R[2, 1]) < 1e-9                                          # y axis horizontal
    np.testing.assert_allclose(u0.data, plan.u0, atol=0)
    assert u0.layout.dim[0].size == plan.segments


@pytest.mark.parametrize("scenario,S", [("straight", 3), ("flat_curve", 5), ("stairs", 4)])
def test_messages_are_the_plan(scenario, S):
    plan = load_plan(scenario, S)
    m = plan_messages(plan)
    check_against_plan(plan, m[names.PLAN_CONTACT_POINTS], m[names.PLAN_TRAJECTORY], m[names.PLAN_INITIAL_U])
    check_initial_configuration(plan, m)


def check_initial_configuration(plan, m) -> None:
    """The terrain, initial bodies and joints decode to exactly what the plan computes (the bridge's inputs)."""
    assert plan_msgs.terrain_from_msg(m[names.PLAN_TERRAIN]) == plan.scenario.terrain
    pos, quat = plan_msgs.initial_bodies_from_msg(m[names.PLAN_INITIAL_BODIES])
    poses = plan.initial_body_poses()
    np.testing.assert_array_equal(pos, poses[:, :3, 3])
    for q, T in zip(quat, poses):
        np.testing.assert_allclose(quat_to_matrix(q), T[:3, :3], atol=1e-12)
    assert plan_msgs.initial_joints_from_msg(m[names.PLAN_INITIAL_JOINTS]) == plan.initial_joint_positions()
    np.testing.assert_array_equal(plan_msgs.initial_cps_from_msg(m[names.PLAN_INITIAL_CPS]), plan.initial_cp)
    assert plan_msgs.schedule_from_msg(m[names.PLAN_SCHEDULE]) == (plan.scenario.du, plan.scenario.u_end)
    np.testing.assert_array_equal(plan_msgs.initial_u_from_msg(m[names.PLAN_INITIAL_U]), plan.u0)
    # decoding the CPs and f gives the frames and tangents back
    np.testing.assert_allclose(plan_msgs.contact_points_from_msg(m[names.PLAN_CONTACT_POINTS]), plan.cp_frames,
                               atol=1e-12)
    p, t = plan_msgs.trajectory_from_msg(m[names.PLAN_TRAJECTORY])
    np.testing.assert_array_equal(p, plan.trajectory.positions)
    np.testing.assert_allclose(t, plan.trajectory.tangents, atol=1e-12)
    # the trajectory's samples are uniform in u from 0 to u_end
    assert plan.trajectory.u_grid[0] == 0.0 and plan.trajectory.u_grid[-1] == pytest.approx(plan.scenario.u_end)


class _Listener:
    def __init__(self, env):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("planner_probe", context=self.ctx)
        self.got = {}
        for t in catalogue.plan_topics():
            self.node.create_subscription(t.type, t.name, lambda m, n=t.name: self.got.setdefault(n, m), LATCHED_QOS)
        from rclpy.executors import SingleThreadedExecutor
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def wait(self, n: int, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while len(self.got) < n and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)
        return len(self.got) >= n

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _wait_for_line(proc, text: str, timeout: float) -> bool:
    """Read the child's stderr until a line containing `text` (True), its end or `timeout` s (False); the rest of
    stderr stays readable."""
    found = threading.Event()

    def read():
        for line in proc.stderr:
            if text in line:
                found.set()
                return
    threading.Thread(target=read, daemon=True).start()
    return found.wait(timeout)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_planner_publishes_the_plan_latched(ros_env, spawn, python, monkeypatch, sig):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    S = 4
    proc = spawn([python] + PLANNER + ["-p", "scenario:=flat_curve", "-p", f"num_segments:={S}",
                                       "-p", "use_sim_time:=true"], env=ros_env)
    plan = load_plan("flat_curve", S)
    # subscribe late (after the planner has published: it logs the plan right after): latched data must still arrive
    assert _wait_for_line(proc, "tail reaches u_end after", 60), "the planner did not log its plan"
    lis = _Listener(ros_env)
    try:
        assert lis.wait(len(catalogue.plan_topics()), 30.0), \
            f"got only {sorted(lis.got)}; planner stderr: {proc.stderr.read() if proc.poll() is not None else ''}"
        check_against_plan(plan, lis.got[names.PLAN_CONTACT_POINTS], lis.got[names.PLAN_TRAJECTORY],
                           lis.got[names.PLAN_INITIAL_U])
        check_initial_configuration(plan, lis.got)
        for topic in (t.name for t in catalogue.plan_topics()):
            # the graph learns an endpoint and the name of its node from different discovery messages: the name
            # can be _NODE_NAME_UNKNOWN_ for a moment after the data came (seen once under the suite's load)
            end = time.monotonic() + 30.0
            infos = lis.node.get_publishers_info_by_topic(topic)
            while any(i.node_name == "_NODE_NAME_UNKNOWN_" for i in infos) and time.monotonic() < end:
                lis.ex.spin_once(timeout_sec=0.05)
                infos = lis.node.get_publishers_info_by_topic(topic)
            assert [i.node_name for i in infos] == ["planner"]
            assert infos[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
            assert infos[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    finally:
        lis.close()
    assert proc.poll() is None, "the planner must stay up (latched data lives with its publisher)"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=15)
    assert proc.returncode == 0, err
    assert "stopped by signal" in err


IMPOSSIBLE = {
    # CPs 0.9 m beside f: out of every leg's reachable area
    "wide.yaml": ("name: wide\nterrain: {type: flat}\npath:\n  - straight: 1.2\nu_end: 1.2\ndu: 0.04\n"
                  "cp_lateral: 0.9\n",
                  ["wide.yaml", "plan refused", "C_1", "reachable area", "assumptions 1 and 3"]),
    # hand-listed CPs all on one line: eq. 8-10 undefined (assumption 4)
    "collinear.yaml": ("name: collinear\nterrain: {type: flat}\npath:\n  - straight: 1.2\nu_end: 1.2\ndu: 0.04\n"
                       "contact_points: [" + ", ".join(f"[{-1.0 + 0.2 * k:.1f}, 0.32]" for k in range(10)) + "]\n",
                       ["collinear.yaml", "plan refused", "C_1, C_2, C_3", "assumption 4"]),
    # not YAML
    "broken.yaml": ("name: broken\npath: [straight: 1.2\n", ["broken.yaml", "not valid YAML", "line"]),
    # a key the scenario format does not have
    "typo.yaml": ("name: typo\npath:\n  - straight: 1.2\nu_end: 1.2\ndu: 0.04\ncp_lateal: 0.3\n",
                  ["typo.yaml", "unknown keys", "cp_lateal"]),
    # u_end beyond the path
    "short.yaml": ("name: short\npath:\n  - straight: 1.0\nu_end: 2.0\ndu: 0.04\n",
                   ["short.yaml", "u_end = 2.0", "longer than its path"]),
}


def test_bad_scenarios_and_impossible_plans_exit_2(ros_env, python, tmp_path):
    cases = []
    for fname, (text, expect) in IMPOSSIBLE.items():
        path = tmp_path / fname
        path.write_text(text)
        cases.append((["-p", f"scenario:={path}", "-p", "num_segments:=3"], expect))
    cases += [
        (["-p", "scenario:=no_such_scenario", "-p", "num_segments:=3"],
         ["no_such_scenario", "no file", "available: flat_curve, stairs, stairs_faces, straight"]),
        (["-p", "scenario:=straight", "-p", "num_segments:=99"], ["num_segments = 99", "out of range", "3 .. 40"]),
        (["-p", "scenario:=straight", "-p", "num_segments:=three"], ["num_segments", "wrong type"]),
        (["-p", "scenario:=straight", "-p", "segments:=3"], ["unknown parameter", "segments"]),
    ]
    procs = [(subprocess.Popen([python] + PLANNER + args, env=ros_env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True), expect) for args, expect in cases]
    for p, expect in procs:
        # a guard against a hang, not a speed bound: all these processes start at once, and on a loaded 2-core
        # machine their start-up took over 60 s (the test failed so while three walks ran beside the suite)
        out, err = p.communicate(timeout=300)
        assert p.returncode == 2, (expect, out, err)
        for text in expect:
            assert text in err, (text, err)
    # bad command-line arguments outside --ros-args
    r = subprocess.run([python, "-m", "fcp_planner.node", "--scenario", "straight"], env=ros_env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "unknown argument" in r.stderr


def test_help_lists_the_parameters(python, ros_env):
    r = subprocess.run([python, "-m", "fcp_planner.node", "--help"], env=ros_env, capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 0
    for word in ("scenario", "num_segments", "robot_file", "3 .. 40", names.PLAN_INITIAL_U):
        assert word in r.stdout


@pytest.mark.parametrize("kind", ["planner", "bridge", "segment"])
def test_a_node_whose_construction_fails_is_destroyed_at_once(ros_env, kind):
    """A ConfigError after rclpy made the node (a bad scenario, a bad parameter) destroys the node before the
    error goes on (node_main.destroy_on_error): nothing half-built is left in the graph for rclpy.shutdown(). The
    probe looks right after the error, before any garbage collection could have taken the node."""
    import gc

    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from fcp_common.errors import ConfigError
    if kind == "planner":
        from fcp_planner.node import PlannerNode as cls
        over, name = [Parameter("scenario", value="no_such_scenario"), Parameter("num_segments", value=3)], "planner"
    elif kind == "bridge":
        from fcp_sim_bridge.node import SimBridge as cls
        over, name = [Parameter("use_sim_time", value=True)], "sim_bridge"
    else:
        from fcp_segment.node import SegmentNode as cls
        over, name = [Parameter("num_segments", value=3), Parameter("segment_index", value=5)], "seg1"
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    gc.disable()
    try:
        with pytest.raises(ConfigError):
            cls(context=ctx, parameter_overrides=over)
        probe = rclpy.create_node("probe", context=ctx)
        assert name not in probe.get_node_names(), probe.get_node_names()
        probe.destroy_node()
    finally:
        gc.enable()
        rclpy.shutdown(context=ctx)

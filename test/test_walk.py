"""The robot walks: planner, bridge and one process per segment, in lockstep physics (issue 4).

Real processes through `fcp-walk`; every test has its own ROS domain. Long S = 10 runs are benchmarks, not tests.
Bounds (issue 4, floors): per segment mean position error <= 5 % of the segment pitch and max <= 15 %, mean
orientation error <= 5 deg, head tilt max <= 3 deg, mean CP landing error <= 2 cm, no falls.
"""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from fcp_common import names

HERE = os.path.dirname(os.path.abspath(__file__))
FCP_WALK = os.path.join(os.path.dirname(sys.executable), "fcp-walk")


def _walk(ros_env, tmp_path, segments, scenario="straight", extra=()):
    out = tmp_path / f"walk_{segments}"
    p = subprocess.run([FCP_WALK, "--segments", str(segments), "--scenario", scenario, "--out", str(out),
                        "--no-video", *extra], env=ros_env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text()), out


def _assert_floors(m):
    L = m["segment_pitch_m"]
    assert m["completed"] and m["reason"] == "completed"
    assert m["falls"] == 0
    assert m["u_reached"]["tail"] >= m["u_end"] - 1e-6
    for s, e in m["per_segment"].items():
        assert e["position_error_mean_m"] <= 0.05 * L, (s, e)
        assert e["position_error_max_m"] <= 0.15 * L, (s, e)
        assert e["orientation_error_mean_deg"] <= 5.0, (s, e)
    assert m["per_segment"]["1"]["tilt_max_deg"] <= 3.0
    assert m["feet"]["cp_landing_error_mean_m"] <= 0.02
    assert m["feet"]["steps"] >= 2 * m["segments"]


@pytest.mark.parametrize("segments", [3, 5])
def test_straight_walk_completes_within_the_bounds(ros_env, tmp_path, segments):
    m, out = _walk(ros_env, tmp_path, segments)
    _assert_floors(m)
    assert m["segments"] == segments and m["mode"] == "lockstep" and m["intersegment"] == "active"
    for f in ("walk.mcap", "metadata.yaml", "errors.png", "path.png"):
        assert (out / f).is_file(), f
    check_perception(out)
    print(json.dumps({k: m[k] for k in ("per_segment", "feet", "real_time_factor")}, indent=1))


def check_perception(out) -> None:
    """Assumption 5 in a recorded walk: every /seg1|2/perception message carries 2 .. 6 CPs, each labelled with its
    CP index, none behind the CP that the head's leg on its side holds or last held (from the gait on /seg1/frames;
    C_i with odd i on the left), and nothing is a pose of the robot."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64MultiArray, Int32MultiArray

    from fcp_bringup.recording.bag import BagReader
    from fcp_common.ros import plan_msgs, walk_msgs
    reader = BagReader(str(out))
    first = next(reader.messages([names.PLAN_INITIAL_CPS]))
    r0, l0 = plan_msgs.initial_cps_from_msg(deserialize_message(first.data, Int32MultiArray))[0]
    held = {"R": int(r0), "L": int(l0)}
    side_of = {int(r0) % 2: "R", int(l0) % 2: "L"}
    dt_ns = round(names.CONTROL_DT * 1e9)
    seen = 0
    for m in reader.messages([names.frames(1), names.perception(1), names.perception(2)]):
        if m.topic == names.frames(1):
            _, g = walk_msgs.gait_from_frames_msg(deserialize_message(m.data, Float64MultiArray))
            for col, side in enumerate(names.LEGS):
                if g[2 * col] == names.STANCE:
                    held[side] = int(g[2 * col + 1])
            continue
        msg = deserialize_message(m.data, PointCloud2)
        cps = walk_msgs.perception_from_msg(msg)
        assert 2 <= len(cps) <= 6, (m.topic, walk_msgs.tick_of(msg.header, dt_ns), sorted(cps))
        for j in cps:
            assert j >= held[side_of[j % 2]], (m.topic, j, held)          # nothing behind the head's legs
        seen += 1
    assert seen > 100


def _allowed_subscriptions(s: int, S: int) -> set:
    """docs/DESIGN.md section 2: own sensors (joint states with the foot contacts), the plan, perception for
    s = 1, 2, the neighbours' frames (with their gait) s-2 .. s+1."""
    allowed = {names.joint_states(s), names.PLAN_CONTACT_POINTS, names.PLAN_TRAJECTORY,
               names.PLAN_INITIAL_U, names.PLAN_SCHEDULE, names.PLAN_INITIAL_CPS,     # u(s, 0), du, u_end, CPs
               "/parameter_events"}          # no /clock: a segment's time is the tick of its inputs' stamps
    if s == 1:
        allowed.add(names.imu(1))
    if s <= 2:
        allowed.add(names.perception(s))
    for n in (s - 2, s - 1, s + 1):
        if 1 <= n <= S:
            allowed.add(names.frames(n))
    return {names.canonical(t) for t in allowed}      # graph names: the walk runs in the root namespace


def test_segments_subscribe_to_nothing_but_what_the_decentralisation_rule_allows(ros_env, tmp_path):
    """Inspect the live graph: every segment node's subscriptions are within docs/DESIGN.md section 2's set, and the
    neighbour links it needs are all there."""
    import rclpy
    from rclpy.context import Context
    S = 5
    out = tmp_path / "graph"
    proc = subprocess.Popen([FCP_WALK, "--segments", str(S), "--scenario", "straight", "--out", str(out),
                             "--no-video", "--no-record", "--duration", "30"], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    # fcp-walk runs its own discovery server and says where: inspect the graph as a super client of it
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)   # never let the pipe fill
    reader.start()
    server, deadline = None, time.monotonic() + 60
    while server is None and time.monotonic() < deadline and proc.poll() is None:
        found = [m.group(1) for m in (re.search(r"discovery server (\d+\.\d+\.\d+\.\d+:\d+)", x)
                                      for x in list(lines)) if m]
        server = found[0] if found else None
        time.sleep(0.1)
    assert server, f"fcp-walk did not name its discovery server: {lines[-5:]}"
    ctx = Context()
    keys = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT")
    old = [os.environ.get(k) for k in keys]
    os.environ.update(ROS_DOMAIN_ID=ros_env["ROS_DOMAIN_ID"], ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",
                      ROS_DISCOVERY_SERVER=server, ROS_SUPER_CLIENT="TRUE")
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("graph_inspector", context=ctx)
        seen = {}
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(seen) < S:
            time.sleep(0.5)
            for name, ns in node.get_node_names_and_namespaces():
                if name.startswith("seg") and name[3:].isdigit():
                    subs = node.get_subscriber_names_and_types_by_node(name, ns)
                    s = int(name[3:])
                    needed = _allowed_subscriptions(s, S) - {"/parameter_events"}
                    if needed <= {t for t, _ in subs}:
                        seen[s] = {t for t, _ in subs}
        assert sorted(seen) == list(range(1, S + 1)), f"segment nodes seen: {sorted(seen)}"
        for s, topics in seen.items():
            extra = topics - _allowed_subscriptions(s, S)
            assert not extra, f"seg{s} subscribes to {sorted(extra)}, outside docs/DESIGN.md section 2"
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        for k, v in zip(keys, old):
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            raise


def _stored_meta(out) -> dict:
    from fcp_bringup.recording.bag import BagReader
    return BagReader(str(out)).fcp_meta() or {}


def test_realtime_straight_walk(ros_env, tmp_path):
    """Every CLI mode is exercised (issue 12): `--realtime`, S = 3 `straight`. The bridge steps on the wall clock
    with the latest commands, so the physics depends on the machine's speed and load (measured here: a fall at a
    real-time factor of 0.63 on a loaded machine; 7 failures of `steps >= 3` in 9 runs at a load average of 10-12):
    what must hold whatever the load is the mode itself - the run lasts its --duration, every segment's commands
    reach the bridge, nothing is rejected, and the bridge measures how much of the walk had fresh commands. That
    the robot then walks along f is asserted when the segments kept up (fresh commands 95 % of the time or more);
    on a machine too busy for that, the test says so and how fresh they were."""
    m, out = _walk(ros_env, tmp_path, 3, extra=("--realtime", "--duration", "15"))
    assert m["mode"] == "realtime" and m["reason"] == "duration", m["reason"]
    assert m["sim_time_s"] == pytest.approx(15.0, abs=0.05)
    assert 0.0 <= m["commands_fresh"] <= 1.0
    if m["commands_fresh"] >= 0.95:
        assert m["feet"]["steps"] >= 3
        assert m["u_reached"]["head"] > 0.1                 # u(1, 0) = 0: the robot walked along f
    else:
        print(f"the segments did not keep up with the wall clock: fresh commands {100 * m['commands_fresh']:.1f} % "
              "of the time; walking along f not asserted")
    assert m["rejected_messages"] == {} and m["intruders"] == []
    assert _stored_meta(out)["mode"] == "realtime"
    from fcp_bringup.recording.bag import BagReader
    counts = {t: i.count for t, i in BagReader(str(out)).topics.items()}
    for s in (1, 2, 3):
        assert counts.get(names.joint_commands(s), 0) > 100, counts.get(names.joint_commands(s))
    print(json.dumps({k: m[k] for k in ("falls", "feet", "real_time_factor", "u_reached")}))


def test_single_model_straight_walk_completes(ros_env, tmp_path):
    """Every CLI mode is exercised (issue 12): `--model single` (one multibody for the whole robot), S = 3
    `straight`, lockstep: completes within the floors, like the per-segment model."""
    m, out = _walk(ros_env, tmp_path, 3, extra=("--model", "single"))
    _assert_floors(m)
    assert _stored_meta(out)["model"] == "single"
    assert m["rejected_messages"] == {} and m["intruders"] == []
    print(json.dumps({k: m[k] for k in ("per_segment", "feet", "real_time_factor")}, indent=1))

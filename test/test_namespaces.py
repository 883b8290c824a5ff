"""Issue 10: relative topic names, namespaces, params files, standalone node errors, --external-segments.

- the name helpers and the clock remapping (fcp_common.names, fcp_common.ros.node_main);
- a segment node and the bridge in /robot_a create every walk topic under /robot_a, and their sim-time clock is
  /robot_a/clock; a recording stores canonical names and reads them back relative, also from a bag written with
  absolute names (every bag before this change);
- a node-keyed params file reaches the right segment (real processes, read back through the parameter services),
  in the root namespace and in a namespace;
- fcp-walk --params-file: a malformed file is exit 2 naming it; what it forwards (managed parameters taken out,
  relative keys moved into the namespace);
- fcp-segment, fcp-planner, fcp-sim-bridge with a missing robot file, a stray argument or a bad params file: exit 2
  naming it, no traceback;
- two robots (S = 3 and S = 4, straight) in two namespaces on one domain at once: each one's metrics equal its solo
  run's (1e-9);
- fcp-walk --external-segments: the printed segment commands, started by hand, walk; metrics equal the normal
  run's (1e-9).
"""
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fcp_bringup.launch import params_file
from fcp_bringup.recording.bag import BagReader, BagWriter
from fcp_common import names
from fcp_common.ros import node_main

BIN = os.path.dirname(sys.executable)
FCP_WALK = os.path.join(BIN, "fcp-walk")
ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "config" / "params.yaml"


# -- names -------------------------------------------------------------------------------------------------------
def test_names_are_relative_and_resolve_into_a_namespace():
    topics = [names.CLOCK, names.PLAN_CONTACT_POINTS, names.BRIDGE_STATUS, names.GROUND_TRUTH_BODIES,
              names.frames(3), names.joint_states(40), names.metrics_errors(2)]
    assert all(not t.startswith("/") for t in topics)
    assert names.resolve(names.frames(3)) == "/seg3/frames"
    assert names.resolve(names.frames(3), "robot_a") == "/robot_a/seg3/frames"
    assert names.resolve(names.CLOCK, "/robot_a/") == "/robot_a/clock"
    assert names.canonical(names.frames(3)) == names.canonical("/seg3/frames") == "/seg3/frames"
    assert names.strip_namespace("/robot_a/seg3/frames", "/robot_a") == "seg3/frames"
    assert names.strip_namespace("/robot_b/seg3/frames", "/robot_a") is None
    assert names.strip_namespace("/seg3/frames", "/") == "seg3/frames"


def test_clock_remap_follows_the_namespace():
    argv = ["fcp-segment", "--ros-args", "-r", "__ns:=/robot_a", "-p", "segment_index:=2"]
    assert node_main.namespace_from_args(argv) == "/robot_a"
    assert node_main.clock_remap(argv)[-3:] == ["--ros-args", "-r", "/clock:=/robot_a/clock"]
    assert node_main.clock_remap(["x", "--ros-args", "-p", "a:=1"]) == ["x", "--ros-args", "-p", "a:=1"]
    mine = argv + ["-r", "/clock:=/sim/clock"]          # an explicit remapping of /clock is left alone
    assert node_main.clock_remap(mine) == mine


def test_segment_and_bridge_in_a_namespace_create_every_topic_there(ros_env):
    import rclpy

    from fcp_segment.node import SegmentNode
    from fcp_sim_bridge.node import SimBridge
    outside = {"/parameter_events", "/rosout"}
    ctx = rclpy.Context()
    args = node_main.clock_remap(["x", "--ros-args", "-r", "__ns:=/robot_a", "-p", "num_segments:=3",
                                  "-p", "use_sim_time:=true", "-p", "segment_index:=2"])
    rclpy.init(args=args, context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        seg = SegmentNode(2, context=ctx)
        assert seg.get_fully_qualified_name() == "/robot_a/seg2"
        made = {seg.pub_frames.topic_name} | {s.topic_name for s in seg.subs}
        assert names.resolve(names.PLAN_INITIAL_CPS, "/robot_a") in made
        assert names.resolve(names.frames(1), "/robot_a") in made
        assert all(t.startswith("/robot_a/") for t in made - outside), sorted(made)
        assert seg.resolve_topic_name("/clock") == "/robot_a/clock"       # rclpy's sim-time subscription
        seg.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    ctx = rclpy.Context()
    rclpy.init(args=["x", "--ros-args", "-r", "__ns:=/robot_a", "-p", "num_segments:=3", "-p", "plan:=false"],
               context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        br = SimBridge(context=ctx)
        pubs = []
        for k, v in vars(br).items():
            if k.startswith(("pub_", "sub_")):
                pubs += list(v.values()) if isinstance(v, dict) else (v if isinstance(v, list) else [v])
        topics = {p.topic_name for p in pubs}
        assert "/robot_a/clock" in topics and "/robot_a/seg3/joint_commands" in topics
        assert all(t.startswith("/robot_a/") for t in topics - outside), sorted(topics)
        br.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_bags_store_canonical_names_and_read_relative_ones(tmp_path):
    """A bag written before names were relative has absolute channel names: it reads the same."""
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    w = BagWriter(str(tmp_path / "new"))
    w.add_topic(names.PLAN_TERRAIN, "std_msgs/msg/String")
    w.write(names.PLAN_TERRAIN, serialize_message(String(data="a")), 1)
    w.close()
    old = tmp_path / "old"
    old.mkdir()
    with open(old / "walk.mcap", "wb") as f:             # an absolute name, as every earlier recording has
        mw = Writer(f)
        mw.start(profile="ros2")
        sid = mw.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=b"string data")
        cid = mw.register_channel(topic="/plan/terrain", message_encoding="cdr", schema_id=sid)
        mw.add_message(channel_id=cid, log_time=1, data=serialize_message(String(data="b")), publish_time=1)
        mw.finish()
    import mcap.reader
    with open(tmp_path / "new" / "walk.mcap", "rb") as f:
        assert [c.topic for c in mcap.reader.make_reader(f).get_summary().channels.values()] == ["/plan/terrain"]
    for d, text in (("new", "a"), ("old", "b")):
        r = BagReader(str(tmp_path / d))
        assert list(r.topics) == [names.PLAN_TERRAIN]
        got = list(r.messages([names.PLAN_TERRAIN])) + list(r.messages(["/plan/terrain"]))
        assert [m.topic for m in got] == [names.PLAN_TERRAIN] * 2 and text.encode() in got[0].data


# -- params files -------------------------------------------------------------------------------------------------
def _get_params(env, fqn: str, params, timeout=60.0):
    """Values of `params` of node `fqn`, through its parameter service (a child process on env's domain)."""
    code = f"""
import json, sys, rclpy
from rcl_interfaces.srv import GetParameters
rclpy.init()
n = rclpy.create_node("param_probe")
cli = n.create_client(GetParameters, {fqn + '/get_parameters'!r})
if not cli.wait_for_service(timeout_sec={timeout}):
    sys.exit("no service")
# a clean-clone suite under heavy load (2026-12-25) saw one request go without a reply for 60 s (a request sent
# before the server has matched this client's reply reader gets none): ask again every 5 s until the deadline
import time
deadline = time.monotonic() + {timeout}
result = None
while result is None and time.monotonic() < deadline:
    fut = cli.call_async(GetParameters.Request(names={list(params)!r}))
    rclpy.spin_until_future_complete(n, fut, timeout_sec=5.0)
    result = fut.result()
if result is None:
    sys.exit("no reply")
vals = [v.bool_value if v.type == 1 else v.integer_value if v.type == 2 else v.double_value if v.type == 3
        else v.string_value for v in result.values]
print(json.dumps(vals))
"""
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout + 30)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("ns", ["", "robot_a"])
def test_a_node_keyed_params_file_reaches_the_right_segment(ros_env, spawn, tmp_path, ns):
    """seg3's own section sets latency_compensation false and neighbour_timeout 7.5 for seg3 only; /** sets
    plan_timeout for both. In a namespace the key is /**/seg3 (rcl matches a relative key in the root only)."""
    key = "/**/seg3" if ns else "seg3"
    pf = tmp_path / "p.yaml"
    pf.write_text(f"/**:\n  ros__parameters:\n    plan_timeout: 300.0\n{key}:\n  ros__parameters:\n"
                  "    latency_compensation: false\n    neighbour_timeout: 7.5\n")
    nsargs = ["-r", f"__ns:=/{ns}"] if ns else []
    for s in (2, 3):
        spawn([os.path.join(BIN, "fcp-segment"), "--ros-args", *nsargs, "--params-file", str(pf),
               "-p", f"segment_index:={s}", "-p", "num_segments:=3", "-p", "use_sim_time:=true"], env=ros_env)
    prefix = f"/{ns}" if ns else ""
    want = ["latency_compensation", "neighbour_timeout", "plan_timeout"]
    assert _get_params(ros_env, f"{prefix}/seg3", want) == [False, 7.5, 300.0]
    assert _get_params(ros_env, f"{prefix}/seg2", want) == [True, 10.0, 300.0]


def test_shipped_params_file_is_accepted_by_every_node_and_forwarded(ros_env):
    import rclpy

    from fcp_planner.node import PlannerNode
    from fcp_segment.node import SegmentNode
    from fcp_sim_bridge.node import SimBridge
    doc = params_file.load(str(SHIPPED))
    assert "/**" in doc and "seg3" in doc
    seg_args = ["-p", "segment_index:=3", "-p", "use_sim_time:=true"]
    for make, extra in ((lambda ctx: SegmentNode(3, context=ctx), seg_args),
                        (lambda ctx: SimBridge(context=ctx), ["-p", "plan:=false"]),
                        (lambda ctx: PlannerNode(context=ctx), [])):
        ctx = rclpy.Context()
        rclpy.init(args=["x", "--ros-args", "--params-file", str(SHIPPED), "-p", "num_segments:=3"] + extra,
                   context=ctx, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
        try:
            node = make(ctx)                  # no unknown parameter, every value in range
            assert node.get_parameter("robot_file").value == ""
            if isinstance(node, SegmentNode):
                assert node.get_parameter("neighbour_timeout").value == 10.0
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
    copies, notes = params_file.forwarded(doc, "/robot_a")
    assert not notes and set(copies) == {"planner", "bridge", "segment"}
    assert copies["segment"]["robot_a/seg3"]["ros__parameters"]["latency_compensation"] is True
    assert copies["planner"] == {"/**": {"ros__parameters": {"robot_file": ""}}}
    assert "timeout" in copies["bridge"]["robot_a/sim_bridge"]["ros__parameters"]
    mixed = {"/**": {"ros__parameters": {"intersegment": "passive", "latency_compensation": False}}}
    copies, notes = params_file.forwarded(mixed)
    assert copies["segment"] == {"/**": {"ros__parameters": {"latency_compensation": False}}}
    assert copies["planner"] == {} and copies["bridge"] == {}
    assert len(notes) == 1 and "intersegment" in notes[0] and "fcp-walk sets" in notes[0]
    with pytest.raises(params_file.ParamsFileError, match="latency_compensaton"):
        params_file.forwarded({"seg2": {"ros__parameters": {"latency_compensaton": False}}}, path="p.yaml")


def test_value_for_reads_what_the_node_in_its_namespace_gets():
    """A relative key reaches the node in any namespace (fcp-walk moves it there), a fully qualified one only the
    node of that name in that namespace; the node's own key beats /**."""
    doc = {"/**": {"ros__parameters": {"a": 1}}, "/robot_a/planner": {"ros__parameters": {"b": 2}},
           "/planner": {"ros__parameters": {"c": 3}}, "planner": {"ros__parameters": {"a": 4}}}
    at = params_file.value_for
    assert [at(doc, "planner", k) for k in "abc"] == [4, None, 3]
    assert [at(doc, "planner", k, namespace="robot_a") for k in "abc"] == [4, 2, None]
    assert at(doc, "sim_bridge", "a", namespace="/robot_a/") == 1
    assert at(doc, "sim_bridge", "b", "none", namespace="robot_a") == "none" and at(None, "planner", "a") is None


@pytest.mark.parametrize("text, expect", [
    ("/**:\n  ros__parameters:\n    a: [1, 2\n", "not valid YAML"),
    ("- 1\n- 2\n", "mapping of node names"),
    ("seg3:\n  latency_compensation: false\n", "no ros__parameters"),
    ("seg3:\n  ros__parameters:\n    a: [1, x]\n", "rcl cannot parse"),
    ("seg3:\n  ros__parameters:\n    latency_compensaton: false\n", "no node has a parameter"),
])
def test_fcp_walk_refuses_a_malformed_params_file(tmp_path, text, expect):
    pf = tmp_path / "bad.yaml"
    pf.write_text(text)
    out = subprocess.run([FCP_WALK, "--segments", "3", "--scenario", "straight", "--out", str(tmp_path / "o"),
                          "--params-file", str(pf)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert str(pf) in out.stderr and expect in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("ns", ["", "robot_a"])
def test_fcp_walk_forwards_the_params_file_to_every_child(ros_env, tmp_path, ns):
    """With the stand-in segments (they write their parameters down): a /** entry reaches every segment, seg2's own
    section only seg2 (moved into --namespace), fcp-walk's own option wins with a note, the planner gets
    robot_file."""
    robot = ROOT / "config" / "robot.yaml"
    pf = tmp_path / "p.yaml"
    pf.write_text(f"/**:\n  ros__parameters:\n    robot_file: {robot}\n    latency_compensation: false\n"
                  "seg2:\n  ros__parameters:\n    neighbour_timeout: 7.5\n    intersegment: passive\n"
                  "sim_bridge:\n  ros__parameters:\n    timeout: 9.0\n")
    dump = tmp_path / "dump"
    dump.mkdir()
    stub = f"{sys.executable} {ROOT / 'test' / 'fixtures' / 'stub_segment.py'}"
    env = dict(ros_env, FCP_WALK_SEGMENT_CMD=stub, STUB_PARAMS_DUMP=str(dump))
    out = tmp_path / "o"
    r = subprocess.run([FCP_WALK, "--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video",
                        "--no-record", "--duration", "1", "--params-file", str(pf),
                            "--no-restart"]
                       + (["--namespace", ns] if ns else []), env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "seg2: intersegment = 'passive' ignored: fcp-walk sets intersegment itself" in r.stderr
    got = {s: json.loads((dump / f"seg{s}.json").read_text()) for s in (1, 2, 3)}
    for s, g in got.items():
        assert g["fqn"] == (f"/{ns}/seg{s}" if ns else f"/seg{s}")
        p = g["params"]
        assert p["latency_compensation"] is False and p["robot_file"] == str(robot) and p["intersegment"] == "active"
        assert ("neighbour_timeout" in p) == (s == 2) and "timeout" not in p
    assert got[2]["params"]["neighbour_timeout"] == 7.5
    copies = {k: (out / "logs" / "params" / f"{k}.yaml").read_text() for k in ("planner", "bridge", "segment")}
    assert str(robot) in copies["planner"] and "latency_compensation" not in copies["planner"]
    assert "timeout: 9.0" in copies["bridge"] and "latency_compensation" not in copies["bridge"]
    assert ((f"{ns}/seg2:" if ns else "seg2:") in copies["segment"])


# -- standalone node errors ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("exe", ["fcp-segment", "fcp-planner", "fcp-sim-bridge"])
@pytest.mark.parametrize("case", ["robot_file", "stray", "params_file", "remap"])
def test_standalone_node_errors_exit_2_naming_them(ros_env, tmp_path, exe, case):
    base = ["--ros-args", "-p", "num_segments:=3"] + (["-p", "use_sim_time:=true"] if exe == "fcp-segment" else [])
    if case == "robot_file":
        argv, expect = base + ["-p", "robot_file:=/nonexistent/robot.yaml"], "/nonexistent/robot.yaml"
    elif case == "stray":
        argv, expect = ["stray_argument"] + base, "stray_argument"
    elif case == "params_file":
        (tmp_path / "bad.yaml").write_text("/**:\n  ros__parameters:\n    a: [1, 2\n")
        argv, expect = base + ["--params-file", str(tmp_path / "bad.yaml")], str(tmp_path / "bad.yaml")
    else:
        argv, expect = base + ["-r", "no_rule_here"], "no_rule_here"
    out = subprocess.run([os.path.join(BIN, exe)] + argv, env=ros_env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, (out.stdout, out.stderr)
    text = out.stdout + out.stderr
    assert expect in text and "Traceback" not in text, text


# -- real walks ----------------------------------------------------------------------------------------------------
def _same_metrics(a: dict, b: dict) -> None:
    for k in ("completed", "reason", "falls", "segments"):
        assert a[k] == b[k], k
    assert a["sim_time_s"] == pytest.approx(b["sim_time_s"], abs=1e-9)
    for k in ("head", "tail"):
        assert a["u_reached"][k] == pytest.approx(b["u_reached"][k], abs=1e-9)
    assert a["per_segment"].keys() == b["per_segment"].keys()
    for s in a["per_segment"]:
        for k, v in a["per_segment"][s].items():
            assert v == pytest.approx(b["per_segment"][s][k], abs=1e-9), (s, k)
    for k, v in a["feet"].items():
        assert v == pytest.approx(b["feet"][k], abs=1e-9), k


def _walk_argv(S, out, extra=()):
    return [FCP_WALK, "--segments", str(S), "--scenario", "straight", "--out", str(out), "--no-video",
            "--duration", "6", *extra]


def _metrics(out) -> dict:
    with open(Path(out) / "metrics.json") as f:
        return json.load(f)


def _complete(out) -> None:
    """The metrics of a recording that lost messages, or of a walk with a restarted segment, say nothing about the
    walk's determinism: name that instead of a metric that differs."""
    m = _metrics(out)
    assert m["recorder"]["dropped"] == 0, (f"{out}: the recorder lost messages", m["recorder"]["dropped_per_topic"])
    assert not m.get("restarts"), (f"{out}: a segment was restarted", m["restarts"])


def test_two_robots_on_one_domain_walk_at_once_as_alone(ros_env, spawn, tmp_path):
    """robot_a (S = 3) and robot_b (S = 4) share ROS_DOMAIN_ID and localhost discovery; no topic of one reaches
    the other: each one's metrics equal its solo run's."""
    robots = {"robot_a": 3, "robot_b": 4}
    extra = {r: ["--namespace", r, "--discovery", "localhost"] for r in robots}
    for r, S in robots.items():                                   # solo runs, one after the other
        out = subprocess.run(_walk_argv(S, tmp_path / f"solo_{r}", extra[r]), env=ros_env, capture_output=True,
                             text=True, timeout=900)
        assert out.returncode == 0, out.stderr[-3000:]
    procs = {r: spawn(_walk_argv(S, tmp_path / f"both_{r}", extra[r]), env=ros_env) for r, S in robots.items()}
    for r, p in procs.items():
        _, err = p.communicate(timeout=900)
        assert p.returncode == 0, (r, err[-3000:])
    for r in robots:                    # measured figures for the README (pytest -s shows them)
        for run in ("solo", "both"):
            t = BagReader(str(tmp_path / f"{run}_{r}")).fcp_meta()["launcher_timings"]
            print(f"\ntwo robots: {r} {run}: first tick {t['start_up_s']:.1f} s after fcp-walk started")
    for r, S in robots.items():
        for run in ("solo", "both"):
            _complete(tmp_path / f"{run}_{r}")
        solo, both = _metrics(tmp_path / f"solo_{r}"), _metrics(tmp_path / f"both_{r}")
        meta = BagReader(str(tmp_path / f"both_{r}")).fcp_meta()
        assert both["segments"] == S and meta["namespace"] == f"/{r}"
        assert meta["ros_domain_id"] == int(ros_env["ROS_DOMAIN_ID"]) and meta["discovery"] == "localhost"
        _same_metrics(both, solo)
        assert BagReader(str(tmp_path / f"both_{r}")).topics[names.GROUND_TRUTH_BODIES].count > 200


def test_external_segments_started_by_hand_walk_like_a_normal_run(ros_env, spawn, tmp_path):
    """fcp-walk --external-segments prints one command per segment; started as printed (only segment_index,
    num_segments, use_sim_time and the run's options; the plan comes from the planner) they walk, and the metrics
    equal the normal run's."""
    S = 3
    normal = subprocess.run(_walk_argv(S, tmp_path / "normal"), env=ros_env, capture_output=True, text=True,
                            timeout=900)
    assert normal.returncode == 0, normal.stderr[-3000:]
    walk = spawn(_walk_argv(S, tmp_path / "ext", ["--external-segments"]), env=ros_env)
    cmds = {}
    end = time.monotonic() + 300
    while len(cmds) < S and time.monotonic() < end:
        line = walk.stdout.readline()
        if not line:
            break
        if line.startswith("seg") and ": " in line:
            k, cmd = line.split(": ", 1)
            cmds[int(k[3:])] = cmd.strip()
    assert sorted(cmds) == [1, 2, 3], cmds
    for s, cmd in cmds.items():
        argv = shlex.split(cmd)
        assert argv[0] == "env" and any(a.startswith("ROS_DOMAIN_ID=") for a in argv)
        assert f"segment_index:={s}" in argv and "u0" not in cmd and "initial_cp" not in cmd
        seg_log = open(tmp_path / f"seg{s}.log", "w")
        spawn(argv, env={"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp")},
              stdout=seg_log, stderr=subprocess.STDOUT)
    _, err = walk.communicate(timeout=900)
    assert walk.returncode == 0, err[-3000:]
    ext = _metrics(tmp_path / "ext")
    assert BagReader(str(tmp_path / "ext")).fcp_meta()["external_segments"] is True
    _same_metrics(ext, _metrics(tmp_path / "normal"))

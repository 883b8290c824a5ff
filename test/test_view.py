"""Seeing the robot, on one real short walk (S = 3 straight, 4 s of sim time, lockstep) with --view:

- a Foxglove WebSocket client (test/fixtures/foxglove_client.py, the `websockets` package) connects while it
  runs, sees the advertised channels (scene, plan, transforms, every segment's errors, /robot_description) and
  receives scene messages and errors stamped in sim time;
- the recording: the independent reader (rosbags) decodes every message of every topic, /tf, /tf_static and
  /joint_states included, and the transforms put each body where ground truth says (within 1e-6 m) and each
  foot where the leg FK of its joint states says;
- walk.mp4 is 960 x 540 at 25 fps with one frame per 1/25 s of sim time (read back with imageio), beside a
  small walk.gif.

The pure parts (frames vs. leg FK, the CP states, the MP4's frame times) are checked without a walk.
"""
import collections
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures import tf2

from fcp_bringup.analysis.mp4 import frame_samples
from fcp_bringup.launch.domains import isolated_env, release_domain, reserve_domain
from fcp_bringup.viewer import frames
from fcp_bringup.viewer.live import cp_states
from fcp_common import names
from fcp_common.kinematics import leg_fk
from fcp_common.robot import load_robot
from fcp_common.transforms import pose_to_matrix

HERE = Path(__file__).resolve().parent
DURATION = 4.0
S = 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    dom, lock = reserve_domain()
    env = isolated_env(dom)
    env["PYTHONUNBUFFERED"] = "1"
    out = tmp_path_factory.mktemp("view") / "run"
    port = _free_port()
    client_out = out.parent / "client.json"
    try:
        walk = subprocess.Popen([sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", str(S), "--scenario",
                                 "straight", "--duration", str(DURATION), "--out", str(out), "--view", str(port),
                                 "--video-speedup", "1"],
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        client = subprocess.run([sys.executable, str(HERE / "fixtures" / "foxglove_client.py"), "--url",
                                 f"ws://127.0.0.1:{port}", "--out", str(client_out), "--timeout", "240",
                                 "--want", "10"], env=env, capture_output=True, text=True, timeout=300)
        try:
            _, err = walk.communicate(timeout=600)
        except subprocess.TimeoutExpired:
            os.killpg(walk.pid, 9)
            _, err = walk.communicate()
            pytest.fail(f"fcp-walk --view did not finish:\n{err}")
        yield {"out": out, "rc": walk.returncode, "err": err, "client_rc": client.returncode,
               "client_err": client.stderr,
               "client": json.loads(client_out.read_text()) if client_out.exists() else None}
    finally:
        release_domain(lock)


def test_the_walk_with_view_ends_well(walk):
    assert walk["rc"] == 0, walk["err"]
    assert "live view on ws://localhost:" in walk["err"]
    m = json.loads((walk["out"] / "metrics.json").read_text())
    assert m["reason"] == "duration" and m["falls"] == 0


def test_a_websocket_client_sees_the_channels_and_scenes(walk):
    assert walk["client_rc"] == 0, walk["client_err"]
    c = walk["client"]
    ch = c["channels"]
    assert ch[names.VIEW_SCENE]["schemaName"] == "foxglove.SceneUpdate"
    assert ch[names.VIEW_PLAN]["schemaName"] == "foxglove.SceneUpdate"
    assert ch[names.VIEW_TF]["schemaName"] == "foxglove.FrameTransforms"
    C = names.canonical                                              # ROS topics are served by their recorded names
    assert ch[C(names.ROBOT_DESCRIPTION)] == {**ch[C(names.ROBOT_DESCRIPTION)], "encoding": "cdr",
                                              "schemaName": "std_msgs/msg/String"}
    for t in [names.metrics_errors(s) for s in range(1, S + 1)] + [names.METRICS_TAIL_ERRORS]:
        assert ch[C(t)]["encoding"] == "json"
    assert c["counts"][names.VIEW_SCENE] >= 10 and c["counts"][names.VIEW_PLAN] >= 1
    assert c["status"] == []                                         # no refused subscription
    e = c["json"][C(names.metrics_errors(1))][0]
    assert e["name"] == list(names.METRICS_ERRORS_FIELDS)
    stamp = e["header"]["stamp"]["sec"] + e["header"]["stamp"]["nsec"] * 1e-9
    assert 0 <= stamp <= DURATION + 0.1                              # sim time, not wall time
    assert e["position"][1] < 0.05                              # S = 3 on the straight: millimetres
    assert all(0 <= t * 1e-9 <= DURATION + 0.1 for t in c["time"])   # the server's clock is sim time


def test_replay_view_serves_the_recording_tf_included(walk):
    """fcp-replay --view: every recorded topic raw (cdr + its ros2msg schema), /tf included, and the scene."""
    dom, lock = reserve_domain()
    try:
        env = isolated_env(dom)
        port = _free_port()
        out = walk["out"].parent / "replay_client.json"
        rp = subprocess.Popen([sys.executable, "-m", "fcp_bringup.recording.replay", str(walk["out"]), "--view",
                               str(port), "--rate", "2", "--no-progress", "--delay", "2"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        client = subprocess.run([sys.executable, str(HERE / "fixtures" / "foxglove_client.py"), "--url",
                                 f"ws://127.0.0.1:{port}", "--out", str(out), "--timeout", "120", "--want", "5"],
                                env=env, capture_output=True, text=True, timeout=180)
        try:
            _, err = rp.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(rp.pid, 9)
            _, err = rp.communicate()
        assert client.returncode == 0, client.stderr
        assert rp.returncode == 0, err
        tf2.replay_note_expected(err, names.TF)
        c = json.loads(out.read_text())
        tf, bodies = names.canonical(names.TF), names.canonical(names.GROUND_TRUTH_BODIES)
        assert c["channels"][tf] == {**c["channels"][tf], "encoding": "cdr", "schemaName": "tf2_msgs/msg/TFMessage"}
        assert c["channels"][bodies]["encoding"] == "cdr"
        assert c["counts"].get(tf, 0) >= 1 and c["counts"][names.VIEW_SCENE] >= 5
        # one channel per name: the recording's own metrics/segN/errors (cdr), no second JSON one of the view's
        advertised = list(c["subscriptions"].values())
        assert len(advertised) == len(set(advertised)), sorted(t for t in advertised if advertised.count(t) > 1)
        for t in [names.metrics_errors(s) for s in range(1, S + 1)] + [names.METRICS_TAIL_ERRORS]:
            assert c["channels"][names.canonical(t)]["encoding"] == "cdr", t
    finally:
        release_domain(lock)


def test_rosbags_decodes_every_topic_and_tf_puts_the_bodies_on_ground_truth(walk):
    from rosbags.highlevel import AnyReader
    robot = load_robot(segments=S)
    seen = collections.Counter()
    truth, tf, joints = {}, {}, {}
    static = []
    with AnyReader([walk["out"]]) as reader:
        for con, _t, raw in reader.messages():
            msg = reader.deserialize(raw, con.msgtype)      # every message of every topic decodes
            topic = names.relative(con.topic)              # the file holds canonical names ("/tf")
            seen[topic] += 1
            if topic == names.GROUND_TRUTH_BODIES:
                st = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                truth[st] = [(np.array([p.position.x, p.position.y, p.position.z]),
                              np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]))
                             for p in msg.poses]
            elif topic == names.TF:
                st = msg.transforms[0].header.stamp
                tf[st.sec * 10**9 + st.nanosec] = msg
            elif topic == names.TF_STATIC:
                static.append(msg)
            elif topic == names.JOINT_STATES:
                st = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                joints[st] = dict(zip(msg.name, msg.position))
        types = {names.relative(c.topic): c.msgtype for c in reader.connections}
    assert types[names.TF] == types[names.TF_STATIC] == "tf2_msgs/msg/TFMessage"
    assert types[names.JOINT_STATES] == "sensor_msgs/msg/JointState"
    assert seen[names.ROBOT_DESCRIPTION] == 1 and seen[names.TF_STATIC] == 1
    ticks = seen[names.GROUND_TRUTH_BODIES]
    assert ticks >= 0.9 * DURATION / names.CONTROL_DT
    assert seen[names.JOINT_STATES] == ticks                          # one per tick, every joint
    assert len(next(iter(joints.values()))) == sum(len(names.segment_joint_names(s)) for s in range(1, S + 1))
    assert seen[names.TF] >= 0.9 * DURATION * 25                       # 25 a second of sim time
    stat = [(t.header.frame_id, t.child_frame_id, np.array([t.transform.translation.x, t.transform.translation.y,
             t.transform.translation.z]), np.array([0, 0, 0, 1.0])) for t in static[0].transforms]
    worst_body = worst_foot = 0.0
    for st, msg in tf.items():
        tr = [(t.header.frame_id, t.child_frame_id,
               np.array([t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]),
               np.array([t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                         t.transform.rotation.w])) for t in msg.transforms] + stat
        for s in range(1, S + 1):
            p, q = truth[st][s - 1]
            T = frames.compose(tr, names.body_frame(s))
            worst_body = max(worst_body, float(np.abs(T - pose_to_matrix(p, q)).max()))
            for side in names.LEGS:
                foot = frames.compose(tr, names.foot_names(s)[names.LEGS.index(side)])[:3, 3]
                qj = [joints[st][j] for j in names.leg_joint_names(s, side)]
                fk = pose_to_matrix(p, q) @ np.append(leg_fk(robot, side, qj), 1.0)
                worst_foot = max(worst_foot, float(np.abs(foot - fk[:3]).max()))
    assert worst_body <= 1e-6, worst_body
    assert worst_foot <= 1e-6, worst_foot


def test_mp4_and_gif(walk):
    import imageio.v3 as iio
    from PIL import Image

    from fcp_bringup.analysis.series import WalkSeries
    path = walk["out"] / "walk.mp4"
    meta = iio.immeta(path)
    n = sum(1 for _ in iio.imiter(path))
    first = next(iter(iio.imiter(path)))
    assert first.shape == (540, 960, 3) and meta["size"] == (960, 540)
    assert meta["fps"] == pytest.approx(25.0)
    # real time: one frame per 1/25 s of sim time from the first ground-truth sample to the last
    t = WalkSeries.from_bag(str(walk["out"])).body_t
    assert n == len(frame_samples(t, 1.0, 25)) == int(np.floor((t[-1] - t[0]) * 25 + 1e-9)) + 1, n
    assert meta["duration"] == pytest.approx(n / 25.0, abs=0.05)
    assert Image.open(walk["out"] / "walk.gif").size == (320, 240)
    assert "walk.mp4: " in walk["err"] and "% walk.mp4 frame" in walk["err"]      # progress, then the result


# --- without a walk -----------------------------------------------------------------------------------------
def test_tf_frames_are_the_leg_kinematics():
    robot = load_robot(segments=4)
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(4, 3))
    quat = rng.normal(size=(4, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    q = {j: float(rng.uniform(-0.8, 0.8)) for s in range(1, 5) for j in names.segment_joint_names(s)}
    tr = frames.body_transforms(pos, quat) + frames.joint_transforms(robot, 4, q) + frames.static_transforms(robot, 4)
    assert len({c for _, c, _, _ in tr}) == len(tr)                     # a tree: one parent per frame
    for s in range(1, 5):
        B = pose_to_matrix(pos[s - 1], quat[s - 1])
        for side in names.LEGS:
            fk = B @ np.append(leg_fk(robot, side, [q[j] for j in names.leg_joint_names(s, side)]), 1.0)
            got = frames.compose(tr, names.foot_names(s)[names.LEGS.index(side)])[:3, 3]
            assert np.abs(got - fk[:3]).max() < 1e-12


def test_cp_states_and_frame_times():
    assert cp_states(5, stance={2, 3}, used={1, 2, 3}) == ["done", "stance", "stance", "planned", "planned"]
    t = np.arange(0, 193) * names.CONTROL_DT                             # 4 s of ticks
    idx = frame_samples(t, speedup=1.0, fps=25)
    assert len(idx) == 101 and idx[-1] == 192 and np.all(np.diff(t[idx]) > 0)
    assert len(frame_samples(t, speedup=4.0, fps=25)) == 26


def test_config_dir_of_an_installed_package(tmp_path):
    """config_dir() without the source tree: the ament index's share/fcp_walker/config (AMENT_PREFIX_PATH), else
    the interpreter's share/fcp_walker/config."""
    import shutil
    site = tmp_path / "site"
    shutil.copytree(Path(__file__).resolve().parent.parent / "fcp_common", site / "fcp_common",
                    ignore=shutil.ignore_patterns("__pycache__"))
    prefix = tmp_path / "prefix"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "fcp_walker").write_text("")
    cfg = prefix / "share" / "fcp_walker" / "config"
    cfg.mkdir(parents=True)
    (cfg / "robot.yaml").write_text("x: 1\n")
    code = "from fcp_common import paths; print(paths.config_dir())"
    env = dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
                       cwd=str(tmp_path))
    assert r.returncode == 0 and r.stdout.strip() == str(cfg), r.stderr
    env["AMENT_PREFIX_PATH"] = ""
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60,
                       cwd=str(tmp_path))
    assert r.returncode != 0 and "config/ not found" in r.stderr     # nothing there: a clear error


def test_the_plain_node_commands_are_in_the_venv_bin():
    """`segment`, `planner`, `sim_bridge` (the names `ros2 run fcp_walker NAME` uses) beside the fcp-* names, in the
    bin/ of the interpreter running the tests (make's editable install), each answering --help."""
    bindir = Path(sys.prefix) / "bin"
    for name in ("segment", "planner", "sim_bridge", "fcp-segment", "fcp-planner", "fcp-sim-bridge", "fcp-walk",
                 "fcp-replay", "fcp-record", "fcp-metrics"):
        assert (bindir / name).is_file() and os.access(bindir / name, os.X_OK), name
    r = subprocess.run([str(bindir / "planner"), "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "num_segments" in r.stdout + r.stderr

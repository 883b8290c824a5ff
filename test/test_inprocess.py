"""fcp-walk --inprocess is the distributed run's exact twin: the same ground truth tick for tick, bit for bit, the
same segment messages, the same metrics; and --segments-per-process K changes nothing either.

Each case runs the real fcp-walk twice (distributed, with its own ROS domain, and in process) and compares the
two recordings message by message (decoded: DDS leaves its alignment padding bytes unset, so raw bytes differ
there)."""
import json
import struct
import subprocess
import sys

import numpy as np
import pytest

from fcp_bringup.recording.bag import BagReader
from fcp_bringup.rosutil import deserialize
from fcp_common import names
from fcp_common.ros.catalogue import TF_TYPE

WALK_TIMEOUT = 900          # [s] generous: the machine may be loaded

# what depends on the machine (wall time) or on the graph (ROS logs, parameter events), not on the walk
RUN_KEYS = {"wall_time_s", "real_time_factor", "launcher_timings", "exit_codes", "command", "ros_domain_id",
            "discovery", "recorder", "restart", "restarts"}    # how the run was run (one process restarts nothing)


def walk(tmp_path, name, env, *extra):
    out = tmp_path / name
    r = subprocess.run([sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", extra[0], "--scenario",
                        "straight", "--duration", extra[1], "--out", str(out), "--no-video", *extra[2:]],
                       env=env, capture_output=True, text=True, timeout=WALK_TIMEOUT)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def messages(out):
    """{topic: [decoded message, ...]} of a recording, in log order."""
    r = BagReader(str(out))
    got = {}
    for m in r.messages():
        typ = r.topics[m.topic].type
        # /tf, /tf_static: no Python package here; the recorder serialises them itself (rosbags), so both runs'
        # bytes are comparable as they are
        got.setdefault(m.topic, []).append(bytes(m.data) if typ == TF_TYPE else deserialize(m.data, typ))
    return got


def pose_bits(msg) -> bytes:
    """The exact bits of a PoseArray's numbers (so that -0.0 != 0.0 and nan == nan)."""
    vals = [v for p in msg.poses for v in (p.position.x, p.position.y, p.position.z, p.orientation.x,
                                            p.orientation.y, p.orientation.z, p.orientation.w)]
    return struct.pack(f"<{len(vals)}d", *vals) + repr(msg.header).encode()


def compare(a, b, S):
    """Every tick's ground truth bit for bit, every segment message and sensor equal; returns the ticks compared."""
    for topic in (names.GROUND_TRUTH_BODIES, names.GROUND_TRUTH_FEET, names.GROUND_TRUTH_CONTACTS):
        x, y = a[topic], b[topic]
        assert len(x) == len(y) and len(x) > 0, (topic, len(x), len(y))
        for i, (p, q) in enumerate(zip(x, y)):
            assert pose_bits(p) == pose_bits(q), f"{topic}: message {i} differs"
    per_seg = ["joint_states", "joint_commands", "frames"]
    topics = [f"seg{s}/{t}" for s in range(1, S + 1) for t in per_seg] + [names.imu(1), names.perception(1),
                                                                          names.perception(2), names.CLOCK]
    for topic in topics:
        x, y = a[topic], b[topic]
        assert len(x) == len(y), (topic, len(x), len(y))
        bad = [i for i, (p, q) in enumerate(zip(x, y)) if p != q]
        assert not bad, f"{topic}: {len(bad)} of {len(x)} messages differ, first {bad[0]}"
    for topic in [t for t in a if t.startswith("plan/") and t != names.PLAN_MARKERS]:
        assert a[topic] == b[topic], topic
    return len(a[names.GROUND_TRUTH_BODIES])


def metrics_of(out):
    m = json.loads((out / "metrics.json").read_text())
    return {k: v for k, v in m.items() if k not in RUN_KEYS}


@pytest.mark.parametrize("S, duration", [(3, "3"), (5, "2.5")])
def test_inprocess_equals_distributed_tick_for_tick(ros_env, tmp_path, S, duration):
    dist = walk(tmp_path, "dist", ros_env, str(S), duration)
    twin = walk(tmp_path, "twin", ros_env, str(S), duration, "--inprocess")
    ticks = compare(messages(dist), messages(twin), S)
    assert ticks == int(float(duration) * 48)
    md, mt = metrics_of(dist), metrics_of(twin)
    assert md == mt
    assert md["per_segment"]["1"]["position_error_mean_m"] is not None and md["falls"] == 0
    assert json.loads((twin / "metrics.json").read_text())["recorder"]["dropped"] == 0
    print(f"S = {S}: {ticks} ticks identical; head position error mean "
          f"{md['per_segment']['1']['position_error_mean_m'] * 1e3:.3f} mm in both")


def test_a_completed_walk_ends_on_the_same_tick_in_both(ros_env, tmp_path):
    """S = 3 `straight` to the end (no --duration): the bridge ends the walk at the tick the tail reaches u_end
    (fcp_common.walk_end), the twin on the same tick; the recordings and every metric are the same, the sim time
    and the u reached included."""
    out = {}
    for name, extra in (("dist", ()), ("twin", ("--inprocess",))):
        out[name] = tmp_path / name
        r = subprocess.run([sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", "3", "--scenario",
                            "straight", "--out", str(out[name]), "--no-video", *extra],
                           env=ros_env, capture_output=True, text=True, timeout=WALK_TIMEOUT)
        assert r.returncode == 0, r.stderr[-3000:]
    ticks = compare(messages(out["dist"]), messages(out["twin"]), 3)
    md, mt = metrics_of(out["dist"]), metrics_of(out["twin"])
    assert md == mt
    assert md["completed"] and md["reason"] == "completed"
    assert md["u_reached"]["tail"] >= md["u_end"]
    # the last tick recorded is the one whose tail reached u_end; it was stepped: sim time one tick more
    assert md["sim_time_s"] == pytest.approx(ticks * names.CONTROL_DT, abs=1e-6)
    print(f"completed at tick {ticks - 1} in both: tail u {md['u_reached']['tail']:.6f} m, sim time "
          f"{md['sim_time_s']} s")


def test_segments_per_process_changes_nothing(ros_env, tmp_path):
    """S = 5 with 2 segment nodes per process (processes of 2, 2, 1 segments): the same walk as the twin."""
    grouped = walk(tmp_path, "k2", ros_env, "5", "2", "--segments-per-process", "2")
    twin = walk(tmp_path, "twin", ros_env, "5", "2", "--inprocess")
    compare(messages(grouped), messages(twin), 5)
    assert metrics_of(grouped) == metrics_of(twin)
    logs = sorted(p.name for p in (grouped / "logs").glob("seg*.log"))
    assert logs == ["seg1-2.log", "seg3-4.log", "seg5.log"], logs


def test_perception_seed_reaches_the_bridge_in_both_runs(ros_env, tmp_path):
    """S = 3 with perception noise: the distributed walk and the twin with --perception-seed 7 are one walk; seed 8
    is another draw of the noise (what segments 1 and 2 perceive differs from the first tick on)."""
    noise = ["--perception-noise", "0.005"]
    dist = walk(tmp_path, "dist7", ros_env, "3", "1.5", *noise, "--perception-seed", "7")
    twin = walk(tmp_path, "twin7", ros_env, "3", "1.5", *noise, "--perception-seed", "7", "--inprocess")
    other = walk(tmp_path, "twin8", ros_env, "3", "1.5", *noise, "--perception-seed", "8", "--inprocess")
    a, b, c = messages(dist), messages(twin), messages(other)
    compare(a, b, 3)
    seen = names.perception(1)
    assert a[seen][0] != c[seen][0]


def test_bridge_param_reaches_the_bridge_in_both_runs(ros_env, tmp_path):
    """S = 3 with --bridge-param constraint_solver=dantzig: the distributed walk and the twin are one walk, and it
    is another walk than the default solver's (the parameter reached the physics of both)."""
    dz = ["--bridge-param", "constraint_solver=dantzig"]
    dist = walk(tmp_path, "dist_dz", ros_env, "3", "1.5", *dz)
    twin = walk(tmp_path, "twin_dz", ros_env, "3", "1.5", *dz, "--inprocess")
    pgs = walk(tmp_path, "twin_pgs", ros_env, "3", "1.5", "--inprocess")
    a, b, c = messages(dist), messages(twin), messages(pgs)
    compare(a, b, 3)
    bodies = names.GROUND_TRUTH_BODIES
    assert any(pose_bits(p) != pose_bits(q) for p, q in zip(a[bodies], c[bodies]))
    for out in (dist, twin):            # the run description in the recording says which solver walked
        assert BagReader(str(out)).fcp_meta()["bridge_params"] == {"constraint_solver": "dantzig"}


def test_pose_bits_tell_signed_zero_and_nan():
    from geometry_msgs.msg import Pose, PoseArray
    a, b = PoseArray(), PoseArray()
    a.poses, b.poses = [Pose()], [Pose()]
    b.poses[0].position.x = -0.0
    assert pose_bits(a) != pose_bits(b)
    a.poses[0].position.x = b.poses[0].position.x = float("nan")
    assert pose_bits(a) == pose_bits(b) and not np.isnan(0.0)


@pytest.mark.parametrize("argv, expect", [
    (["--inprocess", "--realtime"], "--inprocess runs lockstep only"),
    (["--segments-per-process", "0"], "--segments-per-process 0 is out of range: allowed 1 .. 40"),
    (["--transport", "udp", "--discovery", "localhost"], "--transport udp does not go with --discovery localhost"),
    (["--inprocess", "--transport", "shm"], "--transport goes with the distributed walk"),
    (["--bridge-param", "constraint_solver"], "--bridge-param: bridge parameter 'constraint_solver': expected NAME="),
    (["--bridge-param", "constraint_solver=nope"], r"--bridge-param: .*allowed mlcp_pgs \| si \| dantzig"),
    (["--bridge-param", "no_such=1"], "--bridge-param: unknown bridge parameter no_such"),
    (["--bridge-param", "duration=3"], "--bridge-param: bridge parameter duration is set by fcp-walk"),
    (["--bridge-param", "timeout=5"], "--bridge-param timeout is set by fcp-walk while it restarts segments"),
])
def test_bad_speed_options(tmp_path, argv, expect):
    from fcp_bringup.launch.options import UsageError, parse_args
    with pytest.raises(UsageError, match=expect):
        parse_args(["--segments", "3", "--scenario", "straight", "--out", str(tmp_path)] + argv)


def test_bridge_params_are_parsed_once_for_both_runs(tmp_path):
    from fcp_bringup.launch.options import parse_args
    base = ["--segments", "3", "--scenario", "straight", "--out", str(tmp_path)]
    assert parse_args(base).bridge_params == {}
    a = parse_args(base + ["--bridge-param", "constraint_solver=dantzig", "--bridge-param", "solver_iterations=150"])
    assert a.bridge_params == {"constraint_solver": "dantzig", "solver_iterations": 150}
    for extra in (["--no-restart"], ["--inprocess"]):      # nothing of fcp-walk's own sets the bridge's timeout
        assert parse_args(base + ["--bridge-param", "timeout=5"] + extra).bridge_params == {"timeout": 5.0}


@pytest.mark.parametrize("key, ns", [("sim_bridge", []), ("/robot_a/sim_bridge", ["--namespace", "robot_a"])])
def test_a_bridge_param_the_params_file_sets_too_is_refused(tmp_path, capsys, key, ns):
    from fcp_bringup.launch.cli import main
    f = tmp_path / "p.yaml"
    f.write_text(f"{key}:\n  ros__parameters:\n    constraint_solver: si\n")
    code = main(["--segments", "3", "--scenario", "straight", "--out", str(tmp_path / "out"), "--params-file", str(f),
                 "--bridge-param", "constraint_solver=dantzig"] + ns)
    assert code == 2
    assert "--bridge-param constraint_solver is set by" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()

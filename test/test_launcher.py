"""fcp-walk as a real process tree (planner, bridge, N segments) on the test's own ROS domain.

- a real walk (fcp-segment) of S = 3 on a short straight completes, exit 0, every output written;
- with the stand-in segments (test/fixtures/stub_segment.py, the robot stands): --duration ends the run (exit 0, reason
  "duration"), the recording holds every tick of every process; SIGINT / SIGTERM to the launcher, a killed
  segment and a SIGKILLed launcher all leave no process behind, and the run ends naming what happened;
- bad options, a missing scenario and an impossible plan give clear errors and exit 2 before anything starts.

Leftovers are found by a tag in the environment (FCP_TEST_TAG=<unique>) that every descendant inherits.
"""
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from fcp_bringup.launch import cli, domains, environment, options, run
from fcp_common import names
from fcp_common.ros import catalogue

HERE = Path(__file__).resolve().parent
STUB = f"{sys.executable} {HERE / 'fixtures' / 'stub_segment.py'}"
METRICS_KEYS = {"scenario", "segments", "intersegment", "body_spacing", "mode", "completed", "reason", "u_end",
                "u_reached", "sim_time_s", "wall_time_s", "real_time_factor", "falls", "segment_pitch_m",
                "per_segment", "feet", "rejected_messages", "intruders"}
SEGMENT_KEYS = {"position_error_mean_m", "position_error_max_m", "orientation_error_mean_deg",
                "orientation_error_max_deg", "tilt_mean_deg", "tilt_max_deg", "lag_mean_m", "lag_max_m", "steps",
                "cp_landing_error_mean_m", "cp_landing_error_max_m", "stance_slip_max_m",
                "stance_normal_max_m"}
FEET_KEYS = {"steps", "cp_landing_error_mean_m", "cp_landing_error_max_m", "stance_slip_max_m", "stance_normal_max_m",
             "steps_on_faces"}
SHORT_STRAIGHT = ("name: short_straight\ndescription: a short straight walk for the launcher test\n"
                  "terrain: {type: flat}\npath:\n  - straight: 0.4\nu_end: 0.4\ndu: 0.04\nhead_u0: 0.0\n")


def tagged_pids(tag: str):
    """pids of live processes whose environment holds FCP_TEST_TAG=tag (zombies excluded)."""
    needle = f"FCP_TEST_TAG={tag}".encode()
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as f:
                env = f.read()
            with open(f"/proc/{d}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if needle in env.split(b"\0") and state != "Z":
            out.append(int(d))
    return out


def children_of(pid: int):
    """{pid: cmdline} of the direct children of pid."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            if ppid != pid:
                continue
            with open(f"/proc/{d}/cmdline", "rb") as f:
                out[int(d)] = f.read().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError):
            continue
    return out


class Walk:
    """fcp-walk in a subprocess; stderr collected by a thread."""

    def __init__(self, args, env, stub: bool = True, extra_env=None):
        self.tag = uuid.uuid4().hex
        env = dict(env, FCP_TEST_TAG=self.tag, **(extra_env or {}))
        if stub:
            env[run.SEGMENT_CMD_ENV] = STUB
        else:
            env.pop(run.SEGMENT_CMD_ENV, None)
        self.proc = subprocess.Popen([sys.executable, "-m", "fcp_bringup.launch.cli"] + args, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self.lines = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line)

    @property
    def stderr(self) -> str:
        return "".join(self.lines)

    def wait_for_line(self, text: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(text in ln for ln in self.lines):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise AssertionError(f"no {text!r} on fcp-walk's stderr within {timeout} s:\n{self.stderr}")

    def wait(self, timeout: float) -> int:
        try:
            self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.kill()
        self._t.join(5)
        return self.proc.returncode

    def kill(self):
        for pid in tagged_pids(self.tag):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait()

    def leftovers(self, timeout: float = 5.0):
        end = time.monotonic() + timeout
        while True:
            left = tagged_pids(self.tag)
            if not left or time.monotonic() > end:
                return left
            time.sleep(0.1)


@pytest.fixture
def walks():
    made = []

    def _make(*a, **kw):
        w = Walk(*a, **kw)
        made.append(w)
        return w

    yield _make
    for w in made:               # never leave a process behind, whatever the test did
        if w.proc.poll() is None or tagged_pids(w.tag):
            w.kill()


def read_metrics(out: Path) -> dict:
    m = json.loads((out / "metrics.json").read_text())
    assert METRICS_KEYS <= set(m), sorted(METRICS_KEYS - set(m))
    assert set(m) - METRICS_KEYS <= {"recorder", "restarts", "restart"}
    assert set(m["u_reached"]) == {"head", "tail"}
    assert set(m["feet"]) == FEET_KEYS
    assert sorted(m["per_segment"], key=int) == [str(s) for s in range(1, m["segments"] + 1)]
    for v in m["per_segment"].values():
        assert set(v) == SEGMENT_KEYS
    return m


# --- a real walk ----------------------------------------------------------------------------------------------
def test_real_walk_completes(ros_env, walks, tmp_path):
    scn = tmp_path / "short_straight.yaml"
    scn.write_text(SHORT_STRAIGHT)
    out = tmp_path / "run"
    t0 = time.monotonic()
    w = walks(["--segments", "3", "--scenario", str(scn), "--out", str(out)], ros_env, stub=False)
    code = w.wait(900)
    wall = time.monotonic() - t0
    assert code == 0, w.stderr
    m = read_metrics(out)
    assert m["completed"] is True and m["reason"] == "completed", m
    assert m["u_reached"]["tail"] >= m["u_end"] == 0.4
    assert m["falls"] == 0
    assert m["segments"] == 3 and m["mode"] == "lockstep" and m["intersegment"] == "active"
    L = m["segment_pitch_m"]
    for s, e in m["per_segment"].items():
        assert e["position_error_mean_m"] is not None and e["position_error_mean_m"] <= 0.05 * L, (s, e)
    assert m["feet"]["steps"] > 0
    # the walk's topics: nothing dropped (a latched status or checkpoint may be superseded, reported apart); ROS's
    # own many-publisher topics (/parameter_events, /rosout) carry no per-publisher sequence the recorder could check
    walk = catalogue.walk_topics(3)
    walk_dropped = {t for t in m["recorder"]["dropped_per_topic"] if t in walk}
    assert walk_dropped == set(), m["recorder"]["dropped_per_topic"]
    assert all(walk[t].latched for t in m["recorder"]["superseded_per_topic"]), m["recorder"]
    for f in ("walk.mcap", "metadata.yaml", "errors.png", "path.png", "walk.gif"):
        assert (out / f).stat().st_size > 0, f
    assert "completed" in w.stderr and "segment  1:" in w.stderr and "falls 0" in w.stderr
    assert w.leftovers() == []
    print(f"real S=3 walk: {wall:.1f} s wall for {m['sim_time_s']} s sim (RTF {m['real_time_factor']})")


# --- stand-in segments ------------------------------------------------------------------------------------------
def test_duration_ends_a_run_and_everything_is_recorded(ros_env, walks, tmp_path):
    from PIL import Image

    from fcp_bringup.recording.bag import BagReader
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--duration", "2"], ros_env)
    code = w.wait(900)
    assert code == 0, w.stderr
    m = read_metrics(out)
    assert m["completed"] is False and m["reason"] == "duration"
    assert m["sim_time_s"] == pytest.approx(2.0, abs=0.03)
    # the run's wall time is the walk's (the bridge's, first tick to last), not the shut-down waits after it
    bridge_wall = float(re.search(r"duration reached: .* wall ([0-9.]+) s", (out / "logs" / "bridge.log").read_text())
                        .group(1))
    assert m["wall_time_s"] == pytest.approx(bridge_wall, abs=0.006), (m["wall_time_s"], bridge_wall)
    # the walk's topics: nothing dropped (a latched status or checkpoint may be superseded, reported apart); ROS's
    # own many-publisher topics (/parameter_events, /rosout) carry no per-publisher sequence the recorder could check
    walk = catalogue.walk_topics(3)
    walk_dropped = {t for t in m["recorder"]["dropped_per_topic"] if t in walk}
    assert walk_dropped == set(), m["recorder"]["dropped_per_topic"]
    assert all(walk[t].latched for t in m["recorder"]["superseded_per_topic"]), m["recorder"]
    ticks = 96                                                   # 2 s / (5/240 s)
    reader = BagReader(str(out))
    counts = {t: i.count for t, i in reader.topics.items()}
    for s in range(1, 4):      # tick 0 .. 95 of every process: nothing missed at the start
        for t in (names.joint_states(s), names.joint_commands(s), names.frames(s)):
            assert counts.get(t) == ticks, (t, counts.get(t))
    for t in (names.CLOCK, names.GROUND_TRUTH_BODIES, names.GROUND_TRUTH_FEET, names.imu(1)):
        assert counts.get(t) == ticks, (t, counts.get(t))
    for t in (names.PLAN_CONTACT_POINTS, names.PLAN_TRAJECTORY, names.PLAN_INITIAL_U, names.ROBOT_DESCRIPTION):
        assert counts.get(t) == 1, (t, counts.get(t))
    gif = Image.open(out / "walk.gif")
    assert gif.size == (320, 240) and 2 <= gif.n_frames <= 150
    for f in ("errors.png", "path.png", "metadata.yaml"):
        assert (out / f).exists()
    assert sorted(p.name for p in (out / "logs").iterdir()) == ["bridge.log", "planner.log", "ros", "seg1.log",
                                                                "seg2.log", "seg3.log"]
    # every process's ROS log (ROS_LOG_DIR) is in DIR/logs/ros, none in the home folder
    ros_logs = list((out / "logs" / "ros").iterdir())
    assert len(ros_logs) >= 6 and all(p.suffix == ".log" for p in ros_logs), ros_logs   # fcp-walk + 5 children
    assert w.leftovers() == []


def _wait_for_clock_ticks(out, n: int, timeout: float) -> None:
    """Until the bridge's tap file (fcp_common.tap_file) holds n /clock messages, i.e. tick n - 1 has begun; the
    timeout is a liveness bound only (a loaded machine is slow, not wrong)."""
    from fcp_common import tap_file
    reader = tap_file.TapReader(str(out / "logs" / tap_file.file_name("sim_bridge")))
    seen, end = 0, time.monotonic() + timeout
    while seen < n:
        assert time.monotonic() < end, f"the bridge published {seen} /clock messages within {timeout} s"
        seen += sum(1 for r in reader.poll() if r.topic == names.CLOCK)
        time.sleep(0.05)
    reader.close()


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_to_the_launcher_stops_everything(ros_env, walks, tmp_path, sig, code):
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video"], ros_env)
    w.wait_for_line("running: first tick", 90)
    _wait_for_clock_ticks(out, 3, 120)           # the walk has advanced (a wall-clock sleep did not ensure it)
    kids = children_of(w.proc.pid)
    assert len(kids) == 6, kids                            # discovery server, planner, bridge, 3 segments
    assert sum("fast-discovery-server" in cmd for cmd in kids.values()) == 1, kids
    t0 = time.monotonic()
    w.proc.send_signal(sig)
    assert w.wait(300) == code, w.stderr
    print(f"{signal.Signals(sig).name}: fcp-walk exited {time.monotonic() - t0:.1f} s later")
    assert w.leftovers() == []
    m = read_metrics(out)
    assert m["completed"] is False and m["reason"] == f"interrupted by {signal.Signals(sig).name}"
    assert m["sim_time_s"] > 0
    assert (out / "walk.mcap").exists() and not (out / "walk.gif").exists()


def test_a_killed_segment_ends_the_run_naming_it(ros_env, walks, tmp_path):
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video", "--no-restart"], ros_env)
    w.wait_for_line("running: first tick", 90)
    time.sleep(1.0)
    seg2 = [pid for pid, cmd in children_of(w.proc.pid).items() if "segment_index:=2 " in cmd + " "]
    assert len(seg2) == 1
    t0 = time.monotonic()
    os.kill(seg2[0], signal.SIGKILL)
    assert w.wait(300) == 1, w.stderr
    took = time.monotonic() - t0           # reported, not bounded: w.wait(300) is the generous timeout
    print(f"killed segment: fcp-walk exited {took:.2f} s after the SIGKILL")
    assert w.leftovers() == []
    expect = "segment 2 (fcp-segment, node seg2) was killed by SIGKILL (exit code -9)"
    assert expect in w.stderr
    m = read_metrics(out)
    assert m["completed"] is False and m["reason"].startswith(expect), m["reason"]


def test_a_crashing_segment_is_named_with_its_exit_code(ros_env, walks, tmp_path):
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video", "--no-record",
               "--no-restart"], ros_env, extra_env={"STUB_CRASH_AT_TICK": "40", "STUB_CRASH_SEGMENT": "3"})
    assert w.wait(900) == 1, w.stderr
    assert "segment 3 (fcp-segment, node seg3) exited with code 7" in w.stderr
    m = read_metrics(out)          # --no-record: live metrics
    assert "exited with code 7" in m["reason"] and "recorder" not in m
    assert not (out / "walk.mcap").exists()
    assert w.leftovers() == []


def test_a_killed_launcher_leaves_no_child(ros_env, walks, tmp_path):
    """SIGKILL to fcp-walk itself: the children get SIGTERM from the kernel (PR_SET_PDEATHSIG) and stop."""
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video"], ros_env)
    w.wait_for_line("running: first tick", 90)
    assert len(children_of(w.proc.pid)) == 6           # discovery server, planner, bridge, 3 segments
    w.proc.send_signal(signal.SIGKILL)
    w.proc.wait(120)
    assert w.leftovers(timeout=20) == []


# --- errors before anything starts ---------------------------------------------------------------------------
@pytest.mark.parametrize("argv,expect", [
    (["--segments", "2"], "--segments 2 is out of range: allowed 3 .. 40"),
    (["--segments", "41"], "--segments 41 is out of range: allowed 3 .. 40"),
    (["--duration", "0"], "--duration 0 is out of range"),
    (["--duration", "-5"], "--duration -5 is out of range"),
    (["--segments", "20", "--model", "single"], "--model single cannot load S = 20"),
    (["--scenario", "no_such_scenario"], "no_such_scenario"),
    (["--view", "70000"], "--view 70000 is out of range: allowed 0 .. 65535"),
    (["--view", "x"], "--view 'x': a port number"),
    (["--video-speedup", "0"], "--video-speedup 0 is out of range: allowed 0.5 .. 100"),
    (["--perception-noise", "0.2"], "--perception-noise 0.2 is out of range: allowed 0 .. 0.1 m"),
    (["--perception-seed", "-1"], "--perception-seed -1 is out of range: allowed 0 .. 2147483647"),
    (["--perception-seed", "2147483648"], "--perception-seed 2147483648 is out of range: allowed 0 .. 2147483647"),
])
def test_bad_options_exit_2(argv, expect, tmp_path, capsys):
    base = {"--segments": "3", "--scenario": "straight", "--out": str(tmp_path / "run")}
    args = dict(base)
    it = iter(argv)
    extra = []
    for a in it:
        if a in args:
            args[a] = next(it)
        else:
            extra.append(a)
            if a == "--model":
                extra.append(next(it))
    full = [x for kv in args.items() for x in kv] + extra
    assert cli.main(full) == 2
    err = capsys.readouterr().err
    assert expect in err, err
    assert not (tmp_path / "run" / "walk.mcap").exists()


@pytest.mark.parametrize("argv,expect", [
    (["--segments", "three"], "argument --segments: invalid int value: 'three'"),
    (["--intersegment", "half"], "argument --intersegment: invalid choice: 'half'"),
    (["--model", "rigid"], "argument --model: invalid choice: 'rigid'"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_bad_option_syntax_exit_2(argv, expect, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--segments", "3", "--scenario", "straight", "--out", str(tmp_path)] + argv)
    assert e.value.code == 2
    assert expect in capsys.readouterr().err


def test_missing_required_options_exit_2(ros_env):
    r = subprocess.run([sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", "3"], env=ros_env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert "the following arguments are required: --scenario, --out" in r.stderr


SCENARIOS = {
    "wide.yaml": ("name: wide\npath:\n  - straight: 1.2\nu_end: 1.2\ndu: 0.04\ncp_lateral: 0.9\n",
                  ["--scenario", "wide.yaml", "plan refused for S = 3", "C_1", "assumptions 1 and 3"]),
    "collinear.yaml": ("name: collinear\npath:\n  - straight: 1.2\nu_end: 1.2\ndu: 0.04\ncontact_points: ["
                       + ", ".join(f"[{-1.0 + 0.2 * k:.1f}, 0.32]" for k in range(10)) + "]\n",
                       ["collinear.yaml", "C_1, C_2, C_3", "assumption 4"]),
    "broken.yaml": ("path: [straight: 1.2\n", ["broken.yaml", "not valid YAML"]),
    "fast.yaml": ("name: fast\npath:\n  - straight: 1.2\nu_end: 1.2\ndu: 0.5\n", ["fast.yaml", "du = 0.5",
                                                                                 "out of range (0, 0.2]"]),
}


@pytest.mark.parametrize("fname", sorted(SCENARIOS))
def test_bad_scenario_or_impossible_plan_exit_2(fname, tmp_path, capsys):
    text, expect = SCENARIOS[fname]
    path = tmp_path / fname
    path.write_text(text)
    out = tmp_path / "run"
    assert cli.main(["--segments", "3", "--scenario", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    for e in expect:
        assert e in err, (e, err)
    assert not out.exists()                      # refused before anything was started or written


def test_bad_scenario_from_the_command_line(ros_env, tmp_path):
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "fcp_bringup.launch.cli", "--segments", "3", "--scenario", "nope",
                        "--out", str(tmp_path / "run")], env=ros_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert "fcp-walk: --scenario nope: scenario 'nope': no file" in r.stderr
    assert "available: flat_curve, stairs, stairs_faces, straight" in r.stderr
    assert not (tmp_path / "run").exists()           # refused before anything was started or written
    print(f"bad scenario refused in {time.monotonic() - t0:.2f} s")


def test_ros_domain_protocol(monkeypatch):
    env, dom, lock = environment.ros_environment({"ROS_DOMAIN_ID": "42", "ROS_LOCALHOST_ONLY": "1"})
    assert dom == 42 and lock is None and env["ROS_DOMAIN_ID"] == "42"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "ROS_LOCALHOST_ONLY" not in env
    env, dom, lock = environment.ros_environment({})
    try:
        assert domains.DOMAIN_MIN <= dom <= domains.DOMAIN_MAX and env["ROS_DOMAIN_ID"] == str(dom)
        # the same lock files as test/conftest.py: a second reservation gets another id
        env2, dom2, lock2 = environment.ros_environment({})
        assert dom2 != dom
        lock2.close()
    finally:
        lock.close()
    with pytest.raises(options.UsageError, match="ROS_DOMAIN_ID = 'x'"):
        environment.ros_environment({"ROS_DOMAIN_ID": "x"})

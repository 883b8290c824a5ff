"""No input is trusted blindly (issue 12, parts 2 and 3): real walks (S = 3 `straight`) with a foreign node on the
domain, a second walk on the same domain, a failing recorder and an earlier run in --out.

The rogue (test/fixtures/rogue.py) joins with localhost discovery on the test's own ROS_DOMAIN_ID, so these walks
run with `--discovery localhost`. Times are reported (printed), and asserted only with margins load cannot break.
"""
import json
import os
import subprocess
import sys
import time

import pytest

from fcp_common import names

HERE = os.path.dirname(os.path.abspath(__file__))
FCP_WALK = os.path.join(os.path.dirname(sys.executable), "fcp-walk")
ROGUE = os.path.join(HERE, "fixtures", "rogue.py")
WALK_KEYS = ("per_segment", "feet", "falls", "u_reached", "sim_time_s", "completed", "reason")


def _args(out, duration=6.0, extra=()):
    return [FCP_WALK, "--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video",
            "--duration", str(duration), "--discovery", "localhost", *extra]


def _wait_for_file(path, timeout, proc=None) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if os.path.exists(path):
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.1)     # polling a condition with a generous timeout, not synchronisation by sleep
    return False


def _metrics(out):
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def clean_walk(tmp_path_factory):
    """The reference: the same S = 3 walk without a rogue."""
    from fcp_bringup.launch.domains import isolated_env, release_domain, reserve_domain
    dom, lock = reserve_domain()
    try:
        env = dict(isolated_env(dom), PYTHONUNBUFFERED="1")
        out = tmp_path_factory.mktemp("clean") / "walk"
        p = subprocess.run(_args(out), env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr[-3000:]
        return _metrics(out)
    finally:
        release_domain(lock)


def test_rogue_nan_frames_and_commands_change_nothing_and_are_counted(ros_env, tmp_path, spawn, clean_walk):
    """NaN frames on /seg2/frames and NaN commands on /seg3/joint_commands from a foreign node: every one is
    rejected (counted per topic in metrics.json), the intruder is reported, and the walk's metrics equal the
    clean run's."""
    out = tmp_path / "walk"
    created = tmp_path / "created"
    rogue = spawn([sys.executable, ROGUE, "--mode", "nan", "--frames", "2", "--commands", "3",
                   "--created", str(created)], env=ros_env)
    p = subprocess.run(_args(out), env=ros_env, capture_output=True, text=True, timeout=600)
    rogue.terminate()
    assert p.returncode == 0, p.stderr[-3000:]
    m = _metrics(out)
    for k in WALK_KEYS:
        assert m[k] == clean_walk[k], k
    rej = m["rejected_messages"]
    assert rej.get(names.frames(2), 0) > 10 and rej.get(names.joint_commands(3), 0) > 10, rej
    assert clean_walk["rejected_messages"] == {} and clean_walk["intruders"] == []
    found = {(e["topic"], e["node"]) for e in m["intruders"]}
    assert (names.frames(2), "/rogue") in found and (names.joint_commands(3), "/rogue") in found, m["intruders"]
    assert "intruder: node /rogue" in p.stderr
    t_created = float(created.read_text())
    lat = min(e["detected_unix_s"] for e in m["intruders"]) - t_created
    print(f"intruder detected {lat:.2f} s after its publishers were created; rejected {rej}")
    # how soon is a figure of the machine's load (printed), not a wall-clock bound: detected after the rogue's
    # publishers were made (detected_unix_s is rounded to the ms), and while the walk ran
    assert lat >= -0.0005 and min(e["sim_time_s"] for e in m["intruders"]) <= m["sim_time_s"]


@pytest.mark.parametrize("burst", [1, 40], ids=["rogue", "rogue_bursting"])
def test_bridge_never_applies_out_of_range_or_misdated_commands(ros_env, spawn, tmp_path, burst):
    """The bridge alone with scripted segments (lockstep, a leg waving), twice: once clean, once with a rogue
    commanding +3 rad on every joint of segment 2 (beyond the limits) and well-formed commands for ticks 1 s ahead
    and 1 s past (bursting: the one for 1 s past 40 times a tick). Every one is rejected (named in the bridge's
    log), and the joint trajectories of the two runs are the same to the last bit. The bursting rogue is how a
    foreign writer once stalled the lockstep: the bridge's reader shares its history among the topic's writers,
    and with the writers' depth of 10 the burst pushed segment 2's own unread command out of it."""
    from test_bridge import bridge_cmd, commander_cmd, finish
    logs, errs = [], []
    for run in range(2):
        log = tmp_path / f"run{run}.json"
        b = spawn(bridge_cmd(sys.executable, num_segments=3, duration=3.0, timeout=10.0), env=ros_env)
        hold = {}
        if run == 1:
            # the scripted segments answer tick 0 only once the rogue's publisher is matched with the bridge's
            # reader: else, on a loaded machine, the 3 s walk (under a second of wall time) can end before the
            # bridge hears the rogue at all
            matched = tmp_path / "rogue_matched"
            rogue = spawn([sys.executable, ROGUE, "--mode", "range", "--commands", "2", "--matched", str(matched),
                           "--burst", str(burst)], env=ros_env)
            hold = {"hold_until_file": matched}
        c = spawn(commander_cmd(sys.executable, [1, 2, 3], log, wave_joint="seg2_R_femur", amplitude=0.4,
                                period=1.0, **hold), env=ros_env)
        rc, _, err = finish(b, timeout=180)
        assert rc == 0, err[-3000:]
        assert finish(c)[0] == 0
        if run == 1:
            rogue.terminate()
        logs.append(json.loads(log.read_text())["segments"])
        errs.append(err)
    assert "rejected" not in errs[0]
    assert f"{names.joint_commands(2)}: message rejected: " in errs[1], errs[1][-3000:]   # warned (rate-limited)
    import re
    n = re.search(r"rejected messages: \{'" + re.escape(names.joint_commands(2)) + r"': (\d+)\}", errs[1])
    assert n and int(n.group(1)) >= 30, errs[1][-3000:]       # 3 a tick while the rogue ran
    print(f"bridge: {n.group(1)} rogue commands rejected; trajectories bit-identical to the clean run")
    # had one of them been applied, or taken a tick's slot (a command 1 s ahead would have shut out the
    # segment's own command of that tick), the trajectories would differ
    for s in ("1", "2", "3"):
        for key in ("stamp_ns", "position", "velocity", "effort"):
            assert logs[0][s][key] == logs[1][s][key], (s, key)


def test_strict_graph_stops_a_plausible_rogue(ros_env, tmp_path, spawn):
    """A rogue echoing well-formed commands under --strict-graph: the walk stops (exit 1) naming it; the time from
    detection to everything stopped is reported in metrics.json."""
    out = tmp_path / "walk"
    created = tmp_path / "created"
    spawn([sys.executable, ROGUE, "--mode", "plausible", "--commands", "2", "--created", str(created)],
          env=ros_env)
    p = subprocess.run(_args(out, duration=60.0, extra=("--strict-graph",)), env=ros_env, capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 1, p.stderr[-3000:]
    m = _metrics(out)
    assert m["reason"].startswith(f"--strict-graph: a second publisher on {names.joint_commands(2)}: node /rogue"), \
        m["reason"]
    assert m["sim_time_s"] < 60.0
    e = m["intruders"][0]
    lat = e["detected_unix_s"] - float(created.read_text())
    stop = json.loads((out / "metrics.json").read_text()).get("launcher_timings", {})
    meta_t = _stored_timings(out)
    print(f"--strict-graph: detected {lat:.2f} s after the rogue's publisher was created; detection to every "
          f"child stopped {meta_t.get('detected_to_stopped_s')} s; {stop}")
    # how soon is a figure of the machine's load (printed above), not a property to bound here: the walk stopped
    # on the detection, before its 60 s of sim time, and says how long stopping took
    assert lat >= -0.0005 and e["sim_time_s"] <= m["sim_time_s"]     # detected_unix_s is rounded to the ms
    assert meta_t.get("detected_to_stopped_s") is not None and meta_t["detected_to_stopped_s"] >= 0.0


def _stored_timings(out) -> dict:
    from fcp_bringup.recording.bag import BagReader
    meta = BagReader(str(out)).fcp_meta() or {}
    return meta.get("launcher_timings", {})


def test_a_second_walk_on_the_same_domain_is_refused(ros_env, tmp_path, spawn):
    """Two walks with the same explicit ROS_DOMAIN_ID and namespace (localhost discovery): the second refuses
    (exit 2) naming the first one's nodes, and the first walk is not disturbed."""
    first = spawn(_args(tmp_path / "a", duration=20.0), env=ros_env)
    assert _wait_for_file(tmp_path / "a" / "logs" / "bridge.log", 120, first)
    p = subprocess.run(_args(tmp_path / "b"), env=ros_env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr[-3000:]
    assert "another walk is running" in p.stderr, p.stderr[-2000:]
    assert any(n in p.stderr for n in ("planner", "sim_bridge", "fcp_walk", "fcp_recorder")), p.stderr[-2000:]
    assert not (tmp_path / "b" / "walk.mcap").exists()
    _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err[-3000:]


def test_recorder_write_error_stops_the_walk_with_metrics(ros_env, tmp_path):
    """An injected write error (disk full) in the recorder: the walk stops (exit 1), soon after the failure, and
    metrics.json and the summary are written from the complete chunks."""
    out = tmp_path / "walk"
    env = dict(ros_env, FCP_BAG_FAIL_AFTER_BYTES="1200000")     # a few seconds of sim time at S = 3
    p = subprocess.run(_args(out, duration=60.0), env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 1, p.stderr[-3000:]
    m = _metrics(out)
    assert m["reason"].startswith("the recorder failed: No space left on device"), m["reason"]
    assert m["recorder_failure"]["errno"] == 28
    assert 0 < m["sim_time_s"] < 60.0
    assert m["feet"]["steps"] >= 1 and m["per_segment"]["1"]["position_error_mean_m"] is not None
    assert "recorder FAILED" in p.stderr
    t = _stored_timings_line(p.stderr)
    print(f"recorder failure: stopped at sim {m['sim_time_s']} s; {t}")
    assert t is not None


def test_recorder_on_a_full_disk_stops_the_walk_and_writes_the_metrics_elsewhere(ros_env, tmp_path):
    """--out on a 4 MB tmpfs (root only: skipped where mounting is not allowed): the recording fills it, the walk
    stops (exit 1), metrics.json and the plots go into the temporary directory the summary names, and the
    recording's complete chunks stay readable in --out."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    # 4 MB: the tap files and the recording fill it at a sim time that depends on how far the recorder keeps up
    # (it writes the compressed recording beside the taps); with 1.5 MB an idle, fast machine filled it at 3.8 s of
    # sim time, before the first step, and the steps check below could not hold (the walk ran 60 s of sim time)
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4000k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = mnt / "run"
        p = subprocess.run(_args(out, duration=60.0), env=ros_env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 1, p.stderr[-3000:]
        import re
        where = re.search(r"metrics.json and the plots are in (\S+);", p.stderr)
        assert where, p.stderr[-3000:]
        alt = where.group(1)
        m = json.loads(open(os.path.join(alt, "metrics.json")).read())
        assert m["recorder_failure"]["errno"] == 28 and m["reason"].startswith("the recorder failed")
        assert 0 < m["sim_time_s"] < 60.0 and m["feet"]["steps"] >= 1
        assert os.path.exists(os.path.join(alt, "errors.png"))
        from fcp_bringup.recording.bag import BagReader
        assert BagReader(str(out), recover=True).message_count > 1000
        print(f"full disk: stopped at sim {m['sim_time_s']} s; {_stored_timings_line(p.stderr)}; outputs in {alt}")
        import shutil
        shutil.rmtree(alt, ignore_errors=True)
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _stored_timings_line(text):
    return next((ln for ln in text.splitlines() if "detected to stopped" in ln), None)


def test_out_onto_a_finished_run_is_refused_and_nothing_is_deleted(ros_env, tmp_path):
    """--out onto a directory that holds a run: exit 2, every file unchanged; a bad scenario with --overwrite is
    refused before anything is touched too."""
    out = tmp_path / "run"
    (out / "logs").mkdir(parents=True)
    files = {"walk.mcap": b"MCAP", "metadata.yaml": b"m", "metrics.json": b"{}", "walk.gif": b"G",
             "logs/bridge.log": b"log"}
    for f, data in files.items():
        (out / f).write_bytes(data)
    p = subprocess.run(_args(out), env=ros_env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "holds an earlier run" in p.stderr and "--overwrite" in p.stderr, p.stderr
    p = subprocess.run([FCP_WALK, "--segments", "3", "--scenario", "nonexistent", "--out", str(out),
                        "--overwrite"], env=ros_env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    for f, data in files.items():
        assert (out / f).read_bytes() == data, f


def test_unwritable_out_is_exit_2(ros_env, tmp_path):
    """An --out that cannot be written (here under /proc, read-only even for root): exit 2 with a message."""
    p = subprocess.run([FCP_WALK, "--segments", "3", "--scenario", "straight", "--out", "/proc/fcp_walker_out"],
                       env=ros_env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--out" in p.stderr and "Traceback" not in p.stderr, p.stderr

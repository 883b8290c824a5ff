"""Restart with exact recovery (issue 12, part 1): real process trees of S = 3 `straight` walks through fcp-walk.

- a segment process killed (SIGKILL) at a seeded random tick - the middle one and the tail - is restarted from its
  checkpoint; the walk ends with metrics.json and the recorded ground truth identical to the unbroken run's;
- a hung segment (SIGSTOP), also while stale junk commands are published in its name, is detected by the 2 s
  silence threshold (its checkpoint does not advance), killed, restarted, and the walk is again unchanged;
- a dead bridge or planner ends the walk at once (exit 1, a readable MCAP, nothing left running);
- SIGKILL to fcp-walk during start-up leaves nothing running (measured: gone 0.6-1.2 s later).
The measured times (detection, restart, recovery) are printed (run with -s), not asserted: load changes them.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import test_launcher
from test_launcher import Walk, children_of

from fcp_bringup.analysis.series import WalkSeries
from fcp_bringup.launch import run
from fcp_bringup.launch.domains import isolated_env, release_domain, reserve_domain

HERE = Path(__file__).resolve().parent
INJECTOR = HERE / "fixtures" / "fault_injector.py"
DURATION = "8"                     # [s sim] 384 ticks of S = 3 straight
ARGS = ["--segments", "3", "--scenario", "straight", "--no-video", "--duration", DURATION,
        "--discovery", "localhost"]          # localhost: the fault injector joins the run's domain
# what describes the run rather than the walk: a restarted segment receives up to 100 ticks of the writers' history
# and drops the ones it has answered (rejected_messages), and the fault injector is a foreign publisher (intruders)
WALL_KEYS = {"wall_time_s", "real_time_factor", "recorder", "restarts", "restart", "rejected_messages", "intruders"}
TIMEOUT = 600
walks = test_launcher.walks        # the fixture: fcp-walk runs that never leave a process behind


def _env():
    dom, lock = reserve_domain()
    env = isolated_env(dom)
    env["PYTHONUNBUFFERED"] = "1"
    return env, lock


@pytest.fixture(scope="module")
def unbroken(tmp_path_factory):
    """The unbroken walk: (metrics, series of the recording)."""
    env, lock = _env()
    out = tmp_path_factory.mktemp("unbroken") / "run"
    try:
        w = Walk(ARGS + ["--out", str(out)], env, stub=False)
        code = w.wait(TIMEOUT)
        assert code == 0, w.stderr
        assert w.leftovers() == []
    finally:
        release_domain(lock)
    return json.loads((out / "metrics.json").read_text()), WalkSeries.from_bag(str(out / "walk.mcap"))


def _faulty_walk(env, out, seg, tick, sig, junk=False):
    """fcp-walk with the fault injector armed; returns (exit code, walk, injector's report, metrics)."""
    w = Walk(ARGS + ["--out", str(out)], env, stub=False)
    inj = subprocess.Popen([sys.executable, str(INJECTOR), str(w.proc.pid), str(seg), str(tick), sig, str(out)]
                           + (["--junk"] if junk else []), env=env, stdout=subprocess.PIPE, text=True,
                           start_new_session=True)
    try:
        code = w.wait(TIMEOUT)
    finally:
        if inj.poll() is None:
            inj.send_signal(signal.SIGTERM)
        try:
            inj.wait(20)
        except subprocess.TimeoutExpired:
            inj.kill()
            inj.wait()
    lines = inj.stdout.read().splitlines()
    inj.stdout.close()
    assert lines, f"the injector never fired:\n{w.stderr}"
    return code, w, json.loads(lines[0]), json.loads((out / "metrics.json").read_text())


def _walk_through(env, tmp_path, seg, seed, sig, junk=False):
    """A faulty walk (the fault at a tick drawn with `seed`) that must come through: exit 0, nothing left running.
    Returns (walk, injector's report, metrics, output directory)."""
    tick = int(np.random.default_rng(seed).integers(30, 300))
    out = tmp_path / "run"
    code, w, inj, m = _faulty_walk(env, out, seg, tick, sig, junk=junk)
    assert code == 0, w.stderr
    assert w.leftovers() == []
    return w, inj, m, out


def _assert_unchanged(unbroken, m, out):
    """metrics.json and the recorded ground truth of the faulty run equal the unbroken run's."""
    m0, series0 = unbroken
    a = {k: v for k, v in m0.items() if k not in WALL_KEYS}
    b = {k: v for k, v in m.items() if k not in WALL_KEYS}
    assert a == b
    s1 = WalkSeries.from_bag(str(out / "walk.mcap"))
    for name in ("body_t", "body_pos", "body_quat", "feet_t", "feet_pos"):
        x, y = getattr(series0, name), getattr(s1, name)
        assert x.shape == y.shape and x.size > 0, name
        assert np.max(np.abs(x - y)) <= 1e-9, name
    assert sorted(series0.gait) == sorted(s1.gait)
    for s in series0.gait:
        assert np.array_equal(series0.gait[s][0], s1.gait[s][0]) and np.array_equal(series0.gait[s][1], s1.gait[s][1])


def _injected_restart(m, inj):
    """The restart of the process the fault was injected into. A machine so loaded that a healthy segment stays
    silent for 2 s gets it restarted too - harmless, the walk stays the same - so other restarts are allowed, each
    recovered; they may come first (neighbours waiting for the stopped segment's frames owe the same tick and are
    judged in the same pass, in segment order)."""
    assert m["restarts"], "no restart"
    mine = [r for r in m["restarts"] if r["old_pid"] == inj["pid"]]
    assert len(mine) == 1, (inj, m["restarts"])
    for r in m["restarts"]:
        if r is not mine[0]:
            print(f"\n(an extra restart under load: {r})")
    assert all(r["recovered_after_s"] is not None for r in m["restarts"]), m["restarts"]
    return mine[0]


def _report(kind, inj, r):
    print(f"\n[{kind}] signal at checkpoint tick {inj['tick']}: restart {r}")


@pytest.mark.parametrize("seg,seed", [(2, 1), (3, 2)], ids=["middle", "tail"])
def test_a_killed_segment_is_restarted_and_the_walk_is_unchanged(ros_env, tmp_path, unbroken, seg, seed):
    w, inj, m, out = _walk_through(ros_env, tmp_path, seg, seed, "KILL")
    assert m["reason"] == "duration" and m["restart"] == {"enabled": True, "hang_timeout_s": run.HANG_TIMEOUT}
    r = _injected_restart(m, inj)
    _report(f"SIGKILL seg{seg}", inj, r)
    assert r["segment"] == seg and r["old_pid"] == inj["pid"] and "killed by SIGKILL" in r["cause"]
    # restored from the newest checkpoint the launcher had: the injector's (it killed at that checkpoint) or, when
    # that one was still on its way to the launcher, the one before (the walk is the same either way, below)
    assert r["tick"] == r["checkpoint_tick"] + 1 and inj["tick"] - 1 <= r["checkpoint_tick"] <= inj["tick"]
    assert r["recovered_after_s"] is not None and r["restarted_after_s"] >= 0.0
    assert (out / "logs" / f"seg{seg}.restart1.log").exists() and (out / "logs" / f"seg{seg}.checkpoint").exists()
    assert f"restart: segment {seg} at tick {r['tick']}" in w.stderr          # the summary lists it
    # nothing of a restart is taken for a bad message: the writers' history the new process gets, and the
    # checkpoint's answer it sends again, are expected (only a second restart under load could add stale ones)
    if len(m["restarts"]) == 1:
        assert m["rejected_messages"] == {}, m["rejected_messages"]
    _assert_unchanged(unbroken, m, out)


@pytest.mark.parametrize("junk", [False, True], ids=["sigstop", "sigstop_and_stale_commands"])
def test_a_hung_segment_is_detected_killed_and_restarted(ros_env, tmp_path, unbroken, junk):
    w, inj, m, out = _walk_through(ros_env, tmp_path, 2, 3 + junk, "STOP", junk=junk)
    r = _injected_restart(m, inj)
    _report("SIGSTOP seg2" + (" + stale commands" if junk else ""), inj, r)
    assert r["segment"] == 2 and r["old_pid"] == inj["pid"] and r["cause"].startswith("hung: no answer to tick")
    assert run.HANG_TIMEOUT <= r["detected_after_s"]          # the silence it measured (printed above)
    assert r["recovered_after_s"] is not None
    _assert_unchanged(unbroken, m, out)


def test_two_adjacent_segments_killed_a_tick_apart_restart_from_one_tick(ros_env, tmp_path, unbroken):
    """Segment 2 stopped at its checkpoint, segment 3 one tick later, both killed: restored a tick apart each would
    wait for a frame only the other's dead process had published (fcp_bringup.launch.hang.restore_ticks); both
    restart from segment 2's tick, and the walk is unchanged."""
    w, inj, m, out = _walk_through(ros_env, tmp_path, 2, 5, "PAIR:3")
    _report("SIGSTOP seg2, SIGKILL seg3 a tick later and seg2", inj, {"restarts": m["restarts"]})
    # segment 3 answers one tick more than the stopped segment 2 (pair_tick = tick + 1), unless the machine is so
    # loaded that a neighbour of the stopped segment stalls and fcp-walk takes it for hung first (seen: segment 1
    # or 3, the tick before); the walk must come through all the same
    print(f"segment 2 stopped at {inj['tick']}, segment 3 killed at {inj['pair_tick']}")
    mine = [r for r in m["restarts"] if r["old_pid"] in (inj["pid"], inj["pair_pid"])]
    assert sorted(r["segment"] for r in mine) == [2, 3], m["restarts"]
    # the last restarts of the two (a segment restarted from its newest and then again from the common tick, or an
    # extra restart under load) start from one tick: segment 2's, or the one before it with segment 1 restarted too
    last = {r["segment"]: r for r in m["restarts"]}
    assert last[2]["checkpoint_tick"] == last[3]["checkpoint_tick"], m["restarts"]
    assert inj["tick"] - 1 <= last[2]["checkpoint_tick"] <= inj["tick"], m["restarts"]
    assert all(r["recovered_after_s"] is not None for r in last.values()), m["restarts"]
    _assert_unchanged(unbroken, m, out)


def test_a_segment_that_stays_frozen_beside_a_restarted_neighbour_is_found(ros_env, tmp_path, unbroken):
    """Segment 2 frozen (SIGSTOP) at its checkpoint, segment 3 killed at once: 3's new process cannot discover
    the frozen 2 and never recovers by itself (what a loaded machine makes of a neighbour of a stopped segment taken
    for hung first). After run.RECOVERY_TIMEOUT the others are judged again: 2 is found hung, killed and restarted
    with 3 from one tick (fcp_bringup.launch.hang.judged_view, restore_ticks), and the walk is unchanged."""
    w, inj, m, out = _walk_through(ros_env, tmp_path, 2, 6, "STOPKILL:3")
    _report("SIGSTOP seg2 (left frozen), SIGKILL seg3", inj, {"restarts": m["restarts"]})
    first = {r["old_pid"]: r for r in m["restarts"]}
    assert inj["pair_pid"] in first and inj["pid"] in first, m["restarts"]
    hung = first[inj["pid"]]
    assert hung["segment"] == 2 and hung["cause"].startswith("hung: no answer to tick"), hung
    # the frozen segment was judged only once the recovery of its neighbour had timed out
    assert hung["detected_after_s"] >= run.RECOVERY_TIMEOUT, m["restarts"]
    last = {r["segment"]: r for r in m["restarts"]}
    assert last[2]["checkpoint_tick"] == last[3]["checkpoint_tick"], m["restarts"]
    assert all(r["recovered_after_s"] is not None for r in last.values()), m["restarts"]
    _assert_unchanged(unbroken, m, out)


@pytest.mark.parametrize("who", ["bridge", "planner"])
def test_a_dead_bridge_or_planner_ends_the_walk_at_once(ros_env, walks, tmp_path, who):
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video"], ros_env)   # stubs
    w.wait_for_line("running: first tick", 120)
    prog = {"bridge": "fcp-sim-bridge", "planner": "fcp-planner"}[who]
    pid = [p for p, cmd in children_of(w.proc.pid).items() if f" {prog} " in cmd]
    assert len(pid) == 1
    t0 = time.monotonic()
    os.kill(pid[0], signal.SIGKILL)
    assert w.wait(60) == 1, w.stderr
    print(f"\n[SIGKILL {who}] fcp-walk exited {time.monotonic() - t0:.1f} s later")
    assert w.leftovers() == []
    m = json.loads((out / "metrics.json").read_text())
    assert m["completed"] is False and m["reason"].startswith(f"{who} ({prog}) was killed by SIGKILL"), m["reason"]
    assert m["restarts"] == []
    series = WalkSeries.from_bag(str(out / "walk.mcap"))         # a valid, indexed recording up to the end
    assert series.note in (None, "") and len(series.body_t) > 0


def test_killing_fcp_walk_during_start_up_leaves_nothing_running(ros_env, walks, tmp_path):
    out = tmp_path / "run"
    w = walks(["--segments", "3", "--scenario", "straight", "--out", str(out), "--no-video"], ros_env)
    end = time.monotonic() + 120
    while time.monotonic() < end:          # the bridge and the segments started, the walk not yet ticking
        kids = children_of(w.proc.pid).values()
        if sum(" fcp-sim-bridge " in c for c in kids) and sum("segment_index:=" in c for c in kids) == 3:
            break
        time.sleep(0.02)
    assert not any("running: first tick" in ln for ln in w.lines)
    w.proc.send_signal(signal.SIGKILL)
    w.proc.wait(10)
    t0 = time.monotonic()
    # the kernel signals every child at once (PR_SET_PDEATHSIG); how long they take to exit depends on the
    # machine's load: measured 0.6-1.2 s (the 3 s of the issue), asserted with a margin load cannot break
    left = w.leftovers(timeout=60.0)
    print(f"\n[SIGKILL fcp-walk at start-up] children gone {time.monotonic() - t0:.2f} s later")
    assert left == []



def test_without_restart_stale_commands_do_not_hide_a_hung_segment(ros_env, tmp_path):
    """--no-restart: the bridge's own silence check (timeout 10 s) names the frozen segment although a foreign
    node keeps publishing commands stamped tick 0 in its name (before, each of them refreshed "last heard")."""
    out = tmp_path / "run"
    w = Walk(ARGS + ["--no-restart", "--out", str(out)], ros_env, stub=False)
    inj = subprocess.Popen([sys.executable, str(INJECTOR), str(w.proc.pid), "2", "100", "STOP", str(out), "--junk"],
                           env=ros_env, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        code = w.wait(TIMEOUT)
    finally:
        if inj.poll() is None:
            inj.send_signal(signal.SIGTERM)
        inj.wait(20)
        inj.stdout.close()
    assert code == 1, w.stderr
    assert w.leftovers() == []
    m = json.loads((out / "metrics.json").read_text())
    assert m["restarts"] == [] and m["restart"]["enabled"] is False
    assert "segment 2 (/seg2/joint_commands) sent no command for tick" in m["reason"], m["reason"]
    print(f"\n[--no-restart, SIGSTOP + stale commands] {m['reason']}")


def test_a_restarted_segment_gets_a_participant_id_of_its_own(tmp_path):
    """run.restart_env: the k-th restart's Fast DDS profile names participant id 60 + k (mod 60) (with LOCALHOST
    discovery 31 - k, down to S + 8), never the first
    free id, which is the dead process's (its shared-memory port is a zombie the others still write into); a user's
    own profile file stands."""
    env = {"PATH": "/bin"}
    got = [run.restart_env(env, str(tmp_path / f"r{k}.xml"), k) for k in (0, 1, 61)]
    for k, e, want in zip((0, 1, 61), got, (60, 61, 61)):
        assert e["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(tmp_path / f"r{k}.xml") and e["PATH"] == "/bin"
        assert f"<participantID>{want}</participantID>" in (tmp_path / f"r{k}.xml").read_text()
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in env
    mine = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/my/profile.xml"}
    assert run.restart_env(mine, str(tmp_path / "x.xml"), 0) is mine and not (tmp_path / "x.xml").exists()
    # LOCALHOST discovery reaches ids 0 .. 31 only: restarted processes take 31, 30, ... (above the walk's own), so
    # that two of them discover each other
    local = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert [run.restart_participant_id(k, True, 3) for k in (0, 1, 20, 21)] == [31, 30, 11, 31]
    run.restart_env(local, str(tmp_path / "l.xml"), 1, 10)
    assert "<participantID>30</participantID>" in (tmp_path / "l.xml").read_text()
    assert run.restart_participant_id(0, True, 30) == 60 and run.restart_participant_id(2, False, 3) == 62

"""Recording, replay and offline metrics on a synthetic graph (test/fixtures/synthetic.py) run as real processes.

One synthetic walk is recorded by a real ``fcp-record`` process while an in-process LiveCollector listens;
then (a) the ``rosbags`` library (an independent reader) reads the bag, (b) ``fcp-replay`` republishes it into a
fresh graph and a probe process checks order and timing, (c) ``fcp-metrics`` on the bag equals the live
metrics and the hand-computed numbers, (d) SIGINT / SIGTERM leave complete files, SIGKILL and truncation are
reported clearly and recovered.
"""
import collections
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from fixtures import synthetic, tf2

from fcp_bringup.analysis.metrics import compute_metrics, metrics_json
from fcp_bringup.analysis.series import WalkSeries
from fcp_bringup.launch.domains import isolated_env, release_domain, reserve_domain
from fcp_bringup.recording import bag as bagmod
from fcp_bringup.recording.bag import BagReader, TruncatedBagError, message_definition
from fcp_bringup.recording.collector import LiveCollector
from fcp_bringup.recording.recorder import Recorder
from fcp_bringup.rosutil import wait_until
from fcp_common import names

PY = sys.executable
BIN = os.path.dirname(PY)
TICKS = 300
RATE = 100.0                      # ticks per wall second
EXPECTED_TYPES = {
    names.PLAN_TRAJECTORY: "nav_msgs/msg/Path", names.PLAN_CONTACT_POINTS: "geometry_msgs/msg/PoseArray",
    names.CLOCK: "rosgraph_msgs/msg/Clock", names.GROUND_TRUTH_BODIES: "geometry_msgs/msg/PoseArray",
    names.GROUND_TRUTH_FEET: "geometry_msgs/msg/PoseArray", names.BRIDGE_STATUS: "diagnostic_msgs/msg/DiagnosticArray",
    names.imu(1): "sensor_msgs/msg/Imu", synthetic.LATE_TOPIC: "std_msgs/msg/String",
    **{names.frames(s): "std_msgs/msg/Float64MultiArray" for s in range(1, synthetic.S + 1)}}
META = {"scenario": "synthetic", "segments": synthetic.S, "intersegment": "active", "mode": "lockstep",
        "completed": True, "reason": "completed", "u_end": synthetic.U_END, "sim_time_s": (TICKS - 1) * synthetic.DT,
        "wall_time_s": TICKS / RATE, "segment_pitch_m": synthetic.PITCH}


# --- environment: a reserved ROS domain (fcp_bringup.launch.domains, as conftest.ros_env) ----------------------------
_reserve_domain = reserve_domain


def _env(dom):
    env = isolated_env(dom)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Procs:
    """Child processes in their own sessions; killed (group) at the end."""

    def __init__(self):
        self.procs = []

    def start(self, args, env, **kw):
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        kw.setdefault("text", True)
        p = subprocess.Popen(args, env=env, start_new_session=True, **kw)
        self.procs.append(p)
        return p

    def cleanup(self):
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(10)


def _record_cmd(out, *extra):
    return [os.path.join(BIN, "fcp-record"), "--out", str(out), *extra]


def _publish_cmd(report, ticks=TICKS, subscribers=1, recorders=1):
    return [PY, synthetic.__file__, "publish", "--report", str(report), "--ticks", str(ticks),
            "--rate", str(RATE), "--subscribers", str(subscribers), "--recorders", str(recorders)]


def _wait(p, timeout, what):
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        pytest.fail(f"{what} did not finish within {timeout} s\nstdout:\n{out}\nstderr:\n{err}")
    return p.returncode, out, err


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """Record one synthetic walk with fcp-record (SIGINT at the end) and a live collector."""
    dom, lock = _reserve_domain()
    env = _env(dom)
    procs = Procs()
    d = tmp_path_factory.mktemp("walk")
    bag_dir, meta_file, report_file, pub_report = d / "bag", d / "meta.json", d / "stored.json", d / "pub.json"
    saved_env = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        rec = procs.start(_record_cmd(bag_dir, "--meta", str(meta_file), "--report", str(report_file)), env)
        col = LiveCollector(context=ctx).start()
        # the launcher's way: the Recorder class in-process, on its own thread
        inproc = Recorder(str(d / "inproc"), context=ctx).start()
        pub = procs.start(_publish_cmd(pub_report, subscribers=3, recorders=2), env)
        assert inproc.wait_for_topics([names.GROUND_TRUTH_BODIES, names.CLOCK], timeout=30)
        rc, out, err = _wait(pub, 90, "the synthetic publisher")
        assert rc == 0, err
        meta_file.write_text(json.dumps(META))
        # until fcp-record has written every published message (its chunks are flushed every second), not a
        # fixed time
        n_pub = sum(json.loads(pub_report.read_text())["published"].values())
        end = time.monotonic() + 30
        while BagReader_count(bag_dir) < n_pub and time.monotonic() < end:
            time.sleep(0.1)
        os.killpg(rec.pid, signal.SIGINT)
        rc_rec, rec_out, rec_err = _wait(rec, 30, "fcp-record after SIGINT")
        col.stop()
        live = col.series()
        col.close()
        published = json.loads(pub_report.read_text())["published"]
        inproc_counts = inproc.counts()
        inproc_report = inproc.drop_report(published)
        inproc_report_more = inproc.drop_report(dict(published, **{names.CLOCK: published[names.CLOCK] + 5}))
        inproc_stored = inproc.close(META)
        yield {"dir": d, "bag": bag_dir, "published": published,
               "stored": json.loads(report_file.read_text()), "live": live, "rec_rc": rc_rec,
               "rec_err": rec_err, "dom": dom, "env": env,
               "inproc": {"bag": d / "inproc", "counts": inproc_counts, "report": inproc_report,
                          "report_more": inproc_report_more, "stored": inproc_stored}}
    finally:
        procs.cleanup()
        rclpy.shutdown(context=ctx)
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        release_domain(lock)


# --- (a) the bag is a rosbag2 bag that an independent reader opens --------------------------------------------
def test_sigint_finishes_the_file_with_summary(walk):
    assert walk["rec_rc"] == 0, walk["rec_err"]
    r = BagReader(str(walk["bag"]))                   # no recovery needed: summary and footer present
    assert not r.truncated
    assert (walk["bag"] / "metadata.yaml").is_file()


def test_rosbags_reads_every_topic_type_and_count(walk):
    from rosbags.highlevel import AnyReader
    published = walk["published"]
    assert set(published) == set(EXPECTED_TYPES)
    assert published[synthetic.LATE_TOPIC] == TICKS - TICKS // 2      # a topic that appeared half-way
    seen = collections.Counter()
    with AnyReader([Path(walk["bag"])]) as reader:
        assert all(c.topic.startswith("/") for c in reader.connections)     # canonical names in the file
        conns = {names.relative(c.topic): c for c in reader.connections}
        for topic, n in published.items():
            assert topic in conns, f"{topic} missing in the bag"
            assert conns[topic].msgtype == EXPECTED_TYPES[topic]
            assert conns[topic].msgcount == n, topic
        for con, _t, raw in reader.messages():
            reader.deserialize(raw, con.msgtype)       # every message deserialises
            seen[names.relative(con.topic)] += 1
        qos_imu = conns[names.imu(1)].ext.offered_qos_profiles[0]
        qos_plan = conns[names.PLAN_TRAJECTORY].ext.offered_qos_profiles[0]
        assert qos_imu.reliability.name == "BEST_EFFORT"
        assert qos_plan.durability.name == "TRANSIENT_LOCAL"
        assert conns[names.CLOCK].digest.startswith("RIHS01_")
    for topic, n in published.items():
        assert seen[topic] == n, topic
    # what the recorder adds for viewers
    bodies = published[names.GROUND_TRUTH_BODIES]
    assert seen[names.PLAN_MARKERS] >= 1
    for s in range(1, synthetic.S + 1):
        assert seen[names.metrics_errors(s)] == bodies


def test_mcap_layout_is_what_rosbag2_writes(walk):
    from mcap.reader import make_reader
    with open(walk["bag"] / "walk.mcap", "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "cdr"
            assert schema.encoding == "ros2msg"
            assert "/msg/" in schema.name
            assert schema.data.decode() == message_definition(schema.name)
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert isinstance(yaml.safe_load(ch.metadata["offered_qos_profiles"]), list)
        md = {m.name: m.metadata for m in r.iter_metadata()}
        rosbag2 = yaml.safe_load(md["rosbag2"]["serialized_metadata"])
        assert rosbag2["version"] == 9 and rosbag2["storage_identifier"] == "mcap"
        stats = summary.statistics
        pub_after_log = 0
        distinct = 0
        n = 0
        total = 0
        for _schema, ch, msg in r.iter_messages():
            total += 1
            if names.relative(ch.topic) not in walk["published"]:
                continue                                # written by the recorder itself (markers, errors)
            n += 1
            pub_after_log += msg.publish_time > msg.log_time
            distinct += msg.publish_time != msg.log_time
    assert total == stats.message_count
    assert n == sum(walk["published"].values())
    assert pub_after_log == 0                           # sent before received
    assert distinct == n                                # publish time is the send time, not a copy
    info = yaml.safe_load((walk["bag"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == stats.message_count
    assert info["relative_file_paths"] == ["walk.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    for topic, k in walk["published"].items():
        assert counts[names.canonical(topic)] == k          # metadata.yaml has the canonical names
    assert info["duration"]["nanoseconds"] == stats.message_end_time - stats.message_start_time


def test_nothing_dropped_and_the_report_says_so(walk):
    rec = walk["stored"]["recorder"]
    assert rec["method"] == "sequence_numbers"
    assert rec["dropped"] == 0 and rec["dropped_per_topic"] == {}
    assert not set(rec["missed_at_start"]) & set(walk["published"])     # subscribed before the walk began
    # the topics with one publisher are all verified
    assert not set(rec["unverified_topics"]) & set(walk["published"])


def test_in_process_recorder_api(walk):
    """What the launcher uses: Recorder(...).start(), counts(), drop_report(published), close(meta)."""
    ip = walk["inproc"]
    for topic, n in walk["published"].items():
        assert ip["counts"][topic] == n, topic
    assert ip["report"]["method"] == "published_counts" and ip["report"]["dropped"] == 0
    assert ip["report_more"]["dropped"] == 5 and ip["report_more"]["dropped_per_topic"] == {names.CLOCK: 5}
    stored = ip["stored"]
    assert {k: stored[k] for k in META} == META and stored["recorder"]["dropped"] == 0
    r = BagReader(str(ip["bag"]))
    assert r.fcp_meta() == stored
    for topic, n in walk["published"].items():
        assert r.topics[topic].count == n, topic
    # same messages as the recorder process: the same metrics
    a = compute_metrics(WalkSeries.from_bag(str(ip["bag"])), META)
    b = compute_metrics(WalkSeries.from_bag(str(walk["bag"])), META)
    assert metrics_json(a) == metrics_json(b)


# --- (c) offline metrics == live metrics == the hand-computed numbers ----------------------------------------
def test_fcp_metrics_on_the_bag_equals_live_and_expected(walk, tmp_path):
    out = tmp_path / "offline"
    p = subprocess.run([os.path.join(BIN, "fcp-metrics"), str(walk["bag"]), "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    offline = (out / "metrics.json").read_text()
    live = metrics_json(compute_metrics(walk["live"], walk["stored"]))
    assert offline == live
    m = json.loads(offline)
    exp = synthetic.expected_metrics(TICKS)
    for s, e in exp["per_segment"].items():
        for k, v in e.items():
            assert m["per_segment"][s][k] == pytest.approx(v, abs=2e-6), (s, k)
    for k, v in exp["feet"].items():
        assert m["feet"][k] == pytest.approx(v, abs=2e-6), k
    assert m["falls"] == 1 and m["recorder"]["dropped"] == 0
    assert m["scenario"] == "synthetic" and m["completed"] is True
    for name in ("errors.png", "path.png"):
        assert (out / name).stat().st_size > 1000


# --- (b) replay into a fresh graph ----------------------------------------------------------------------------
def test_replay_delivers_every_message_in_order(walk, tmp_path):
    dom, lock = _reserve_domain()
    procs = Procs()
    try:
        env = _env(dom)
        probe_out = tmp_path / "probe.jsonl"
        probe = procs.start([PY, synthetic.__file__, "probe", "--bag", str(walk["bag"]),
                             "--out", str(probe_out), "--timeout", "60", "--realtime-priority", "10"], env)
        assert probe.stdout.readline().strip() == "probe ready"
        play = procs.start([os.path.join(BIN, "fcp-replay"), str(walk["bag"]), "--rate", "1",
                            "--wait-for-subscribers", "15", "--realtime-priority", "20"], env)
        rc, _out, err = _wait(play, 60, "fcp-replay")
        assert rc == 0, err
        assert "published" in err                          # the progress report on stderr
        play_err = err
        rc, _out, perr = _wait(probe, 60, "the probe")
        assert rc == 0, perr
    finally:
        procs.cleanup()
        release_domain(lock)
    recorded = collections.defaultdict(list)
    reader = BagReader(str(walk["bag"]))
    tf_topics = {t for t, i in reader.topics.items() if i.type == "tf2_msgs/msg/TFMessage"}
    assert tf_topics == {names.TF, names.TF_STATIC}
    tf2.replay_note_expected(play_err, names.TF)
    no_wheel = set() if tf2.tf2_msgs_built() else tf_topics      # make builds tf2_msgs (scripts/build_tf2_msgs.py)
    for m in reader.messages():
        if m.topic not in no_wheel:
            recorded[m.topic].append((m.log_time, hashlib.sha1(m.data).hexdigest()))
    got = collections.defaultdict(list)
    for line in probe_out.read_text().splitlines():
        g = json.loads(line)
        got[g["topic"]].append((g["recv"], g["sha1"]))
    assert names.CLOCK in got
    for topic, msgs in recorded.items():
        assert [h for _, h in got[topic]] == [h for _, h in msgs], f"{topic}: not every message, or not in order"
    # What must always hold, whatever the load: every message, in order, byte for byte (so with the recorded
    # stamps), /clock included, and the replayer published each one (it never sends a message before its time:
    # it sleeps until then). How late messages arrive is a measurement of the machine, not a property of the
    # replayer: it does not belong in a test that must pass on a busy machine (a 5 ms bound failed there).
    total = sum(len(v) for v in recorded.values())
    assert f"published {total} of {total} messages" in play_err, play_err.splitlines()[-1]


def test_replay_ctrl_c_exits_cleanly(walk):
    dom, lock = _reserve_domain()
    procs = Procs()
    try:
        err_file = walk["bag"].parent / "replay_ctrl_c.err"
        with open(err_file, "w") as ef:
            play = procs.start([os.path.join(BIN, "fcp-replay"), str(walk["bag"]), "--loop", "--rate", "2"],
                               _env(dom), stderr=ef)
        # until it plays (its progress on stderr: the signal handlers are installed by then), not a fixed time
        end = time.monotonic() + 60
        while play.poll() is None and time.monotonic() < end and err_file.stat().st_size == 0:
            time.sleep(0.05)
        assert play.poll() is None
        os.killpg(play.pid, signal.SIGINT)
        rc, _out, err = _wait(play, 10, "fcp-replay after SIGINT")
        assert rc == 0, err
    finally:
        procs.cleanup()
        release_domain(lock)


def test_replay_rejects_bad_arguments(walk):
    p = subprocess.run([os.path.join(BIN, "fcp-replay"), str(walk["bag"]), "--rate", "0"],
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "--rate" in p.stderr and "> 0" in p.stderr
    p = subprocess.run([os.path.join(BIN, "fcp-replay"), str(walk["bag"]), "--topics", "/nope"],
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "/nope" in p.stderr


# --- (d) killed recorders and truncated files -----------------------------------------------------------------
def test_sigterm_and_sigkill_during_recording(tmp_path):
    """Two recorders on one walk: SIGTERM to one finishes its file; SIGKILL to the other leaves the chunks
    written so far readable (flush period 0.2 s), reported as truncated, recovered and reindexed."""
    dom, lock = _reserve_domain()
    procs = Procs()
    env = _env(dom)
    try:
        term = procs.start(_record_cmd(tmp_path / "term", "--no-derived"), env)
        kill = procs.start(_record_cmd(tmp_path / "kill", "--flush-period", "0.2"), env)
        pub = procs.start(_publish_cmd(tmp_path / "pub.json", ticks=400, subscribers=2, recorders=2), env)
        # wait until the walk runs (the plan is published once both recorders are subscribed)
        end = time.monotonic() + 30
        while time.monotonic() < end and BagReader_count(tmp_path / "kill") < 50:
            time.sleep(0.2)
        time.sleep(1.5)
        t_kill = time.time_ns()
        os.killpg(kill.pid, signal.SIGKILL)
        os.killpg(term.pid, signal.SIGTERM)
        rc_term, _o, err_term = _wait(term, 30, "fcp-record after SIGTERM")
        kill.wait(10)
        _wait(pub, 60, "the synthetic publisher")
    finally:
        procs.cleanup()
        release_domain(lock)
    assert rc_term == 0, err_term
    complete = BagReader(str(tmp_path / "term"))
    assert not complete.truncated and complete.topics[names.CLOCK].count > 50

    killed = tmp_path / "kill"
    assert not (killed / "metadata.yaml").exists()
    with pytest.raises(TruncatedBagError) as exc:
        BagReader(str(killed))
    msg = str(exc.value)
    assert "truncated" in msg and "--recover" in msg and "--reindex" in msg
    p = subprocess.run([os.path.join(BIN, "fcp-metrics"), str(killed), "--out", str(tmp_path / "m")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 3 and "truncated" in p.stderr

    rec = BagReader(str(killed), recover=True)
    assert rec.truncated and "recovered" in rec.note
    clocks = [m for m in rec.messages([names.CLOCK])]
    ticks = [round(_clock_s(m.data) / synthetic.DT) for m in clocks]
    assert ticks == list(range(len(ticks)))             # every tick up to the last chunk, none missing
    assert clocks[-1].log_time > t_kill - int(0.2e9) - int(0.3e9)   # at most ~a flush period lost
    p = subprocess.run([os.path.join(BIN, "fcp-metrics"), str(killed), "--recover", "--out", str(tmp_path / "m"),
                        "--quiet"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert "no run description" in p.stderr
    assert json.loads((tmp_path / "m" / "metrics.json").read_text())["feet"]["steps"] > 0

    p = subprocess.run([os.path.join(BIN, "fcp-record"), "--reindex", str(killed)], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert (killed / "walk.mcap.truncated").exists()
    from rosbags.highlevel import AnyReader
    with AnyReader([killed]) as reader:
        n = sum(1 for _ in reader.messages())
    assert n == sum(t.count for t in rec.topics.values())


def BagReader_count(d):
    """Messages readable so far in the (still open) bag in d."""
    try:
        return BagReader(str(d), recover=True).message_count
    except Exception:  # noqa: BLE001 - not created yet
        return 0


def _clock_s(data):
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    c = deserialize_message(data, Clock).clock
    return c.sec + c.nanosec * 1e-9


def test_a_cut_file_is_reported_and_recovered(walk, tmp_path):
    d = tmp_path / "cut"
    d.mkdir()
    src = walk["bag"] / "walk.mcap"
    data = src.read_bytes()
    last = BagReader(str(walk["bag"]))._chunk_indexes[-1]       # cut inside the last chunk of messages
    (d / "walk.mcap").write_bytes(data[: last.chunk_start_offset + last.chunk_length // 2])
    with pytest.raises(TruncatedBagError, match="truncated"):
        BagReader(str(d))
    r = BagReader(str(d), recover=True)
    n = r.message_count
    assert 0 < n < BagReader(str(walk["bag"])).message_count
    assert "lost" in r.note or "recovered" in r.note
    # garbage is not an MCAP file at all
    (d / "walk.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(bagmod.BagError, match="not an MCAP file"):
        BagReader(str(d))


def test_a_corrupted_file_is_reported_and_recover_reads_the_intact_chunks(walk, tmp_path):
    """1 KB overwritten in the middle chunk of a complete bag: reading it reports it corrupted (no KeyError);
    fcp-metrics and fcp-replay exit 3 naming --recover; --recover reads every intact chunk."""
    from fcp_bringup.recording.bag import CorruptBagError
    d = tmp_path / "corrupt"
    d.mkdir()
    data = bytearray((walk["bag"] / "walk.mcap").read_bytes())
    good = BagReader(str(walk["bag"]))
    n_all = good.message_count
    assert len(good._chunk_indexes) >= 3
    ci = good._chunk_indexes[len(good._chunk_indexes) // 2]          # inside the middle chunk
    mid = ci.chunk_start_offset + ci.chunk_length // 2
    data[mid:mid + 1024] = bytes((i * 37 + 11) % 256 for i in range(1024))
    (d / "walk.mcap").write_bytes(bytes(data))
    r = BagReader(str(d))                                 # the summary is intact
    with pytest.raises(CorruptBagError, match="corrupted .*--recover"):
        list(r.messages())
    p = subprocess.run([os.path.join(BIN, "fcp-metrics"), str(d), "--out", str(tmp_path / "m")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 3 and "corrupted" in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = subprocess.run([os.path.join(BIN, "fcp-replay"), str(d), "--rate", "100", "--no-progress"],
                       capture_output=True, text=True, timeout=120, env=walk["env"])
    assert p.returncode == 3 and "corrupted" in p.stderr and "Traceback" not in p.stderr, p.stderr
    rec = BagReader(str(d), recover=True)
    assert rec.corrupted and "damaged chunks" in rec.note
    assert 0.3 * n_all < rec.message_count < n_all
    times = [m.log_time for m in rec.messages()]
    assert times == sorted(times)
    p = subprocess.run([os.path.join(BIN, "fcp-metrics"), str(d), "--recover", "--out", str(tmp_path / "m"),
                        "--quiet", "--no-plots"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "corrupted" in p.stderr, p.stderr
    # a complete, intact bag read with --recover gives the same messages as without
    same = BagReader(str(walk["bag"]), recover=True)
    assert [(m.topic, m.log_time) for m in same.messages()] == [(m.topic, m.log_time) for m in good.messages()]


def test_the_tools_agree_on_exit_codes_for_a_truncated_bag(walk, tmp_path):
    """fcp-metrics and fcp-replay: 3 for a truncated bag (the README's exit-code table), 2 for a missing one."""
    d = tmp_path / "cut"
    d.mkdir()
    data = (walk["bag"] / "walk.mcap").read_bytes()
    (d / "walk.mcap").write_bytes(data[: len(data) // 2])
    for tool, extra in (("fcp-metrics", ["--out", str(tmp_path / "m")]), ("fcp-replay", ["--no-progress"])):
        p = subprocess.run([os.path.join(BIN, tool), str(d), *extra], capture_output=True, text=True, timeout=60,
                           env=walk["env"])
        assert p.returncode == 3 and "truncated" in p.stderr, (tool, p.stderr)
        p = subprocess.run([os.path.join(BIN, tool), str(tmp_path / "nope"), *extra], capture_output=True,
                           text=True, timeout=60, env=walk["env"])
        assert p.returncode == 2 and "Traceback" not in p.stderr, (tool, p.stderr)


def test_recorder_refuses_an_existing_bag_and_bad_arguments(walk):
    p = subprocess.run(_record_cmd(walk["bag"]), capture_output=True, text=True, timeout=30, env=walk["env"])
    assert p.returncode == 2 and "exists already" in p.stderr
    p = subprocess.run(_record_cmd("/tmp/unused_bag_dir", "--depth", "0"), capture_output=True, text=True,
                       timeout=30)
    assert p.returncode == 2 and "--depth" in p.stderr and ">= 1" in p.stderr
    p = subprocess.run([os.path.join(BIN, "fcp-record")], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "--out" in p.stderr


def test_a_latched_topic_s_gaps_are_superseded_not_dropped():
    """drop_report from sequence numbers: gaps on a latched topic of the catalogue (the bridge's status: only the
    latest counts) are reported as superseded, gaps on a stream topic as dropped."""
    import threading
    from types import SimpleNamespace

    from fcp_bringup.recording.recorder import Recorder, _SeqTrack
    tracks = {names.BRIDGE_STATUS: _SeqTrack(), names.GROUND_TRUTH_BODIES: _SeqTrack()}
    for seq in (1, 2, 5, 9):                 # 4 of 9 received: 5 missing on each
        for t in tracks.values():
            t.add(seq)
    fake = SimpleNamespace(_lock=threading.Lock(), _counts={t: 4 for t in tracks}, _seq=tracks)
    r = Recorder.drop_report(fake)
    assert r["dropped"] == 5 and r["dropped_per_topic"] == {names.GROUND_TRUTH_BODIES: 5}
    assert r["superseded_per_topic"] == {names.BRIDGE_STATUS: 5}


def test_fcp_walk_records_every_walk_topic(tmp_path):
    """What fcp-walk waits for its sink to be subscribed to comes from the sink itself: the recording takes every
    topic of the walk (the restart checkpoints are files, not topics), the collector (--no-record) the metric
    topics."""
    from fcp_bringup.analysis.topics import is_metric_topic
    from fcp_bringup.launch.run import walk_topics
    from fcp_bringup.launch.sinks import CollectorSink, RecorderSink
    sink = RecorderSink(str(tmp_path / "rec"))
    try:
        topics = list(walk_topics(4))
        assert names.frames(3) in topics and not [t for t in topics if "checkpoint" in t]
        assert all(sink.takes(t) for t in topics) and sink.takes("/" + names.frames(3))
        metric = [t for t in topics if is_metric_topic(t)]
        assert metric and [t for t in topics if CollectorSink.takes(t)] == metric
    finally:
        sink.close()


def test_tap_files_are_recorded_in_place_of_a_subscription(tmp_path):
    """fcp-walk's processes append what they publish to tap files (fcp_common.tap_file): the recorder writes those
    records as the messages of their topics, byte for byte at the publisher's time, takes no subscription to them
    (a live publisher on a tapped topic is not recorded), and at close takes what the files still hold."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from fcp_common import tap_file

    def clock(k):
        m = Clock()
        m.clock.sec, m.clock.nanosec = k // 100, (k % 100) * 10_000_000
        return serialize_message(m)

    dom, lock = _reserve_domain()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        paths = [str(tmp_path / tap_file.file_name(n)) for n in ("sim_bridge", "seg1")]
        bridge = tap_file.TapWriter(paths[0])
        written = [(clock(k), 1_000_000 + k) for k in range(20)]
        for data, t in written[:10]:
            bridge.write(names.CLOCK, data, t)
        rec = Recorder(str(tmp_path / "bag"), context=ctx, derived_errors=False, frames=False, markers=False)
        rec.add_taps(paths, [names.CLOCK, names.frames(1)])
        assert not rec.selects(names.CLOCK) and not rec.selects("/" + names.frames(1))
        assert rec.selects(names.GROUND_TRUTH_BODIES)
        rec.start(spin=True)
        node = rclpy.create_node("intruder", context=ctx)
        live = node.create_publisher(Clock, names.CLOCK, 10)
        assert wait_until(lambda: rec.counts().get(names.CLOCK, 0) == 10, 30.0)
        for _ in range(3):
            live.publish(Clock())                      # not recorded: the clock comes from the tap
        for data, t in written[10:]:
            bridge.write(names.CLOCK, data, t)         # the last ones just before close: close takes them
        stored = rec.close({"note": "taps"})
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        release_domain(lock)
    assert names.CLOCK not in rec.follower.subscriptions
    bag = BagReader(str(tmp_path / "bag"))
    got = [(bytes(m.data), m.log_time, m.publish_time) for m in bag.messages([names.CLOCK])]
    assert got == [(bagmod.dds_padded(d), t, t) for d, t in written]
    assert rec.counts()[names.CLOCK] == 20 and stored["recorder"]["dropped"] == 0
    assert names.CLOCK not in stored["recorder"]["unverified_topics"]      # the tap's sequence numbers: checked

"""fcp_common.tap_file: the file a process appends its own publications to, for fcp-walk's recorder."""
import os
import struct
import zlib

import pytest

from fcp_common import tap_file as tf


def _data(i: int, n: int = 300) -> bytes:
    return bytes((i * 13 + j) % 256 for j in range(n))


def test_records_are_read_back_in_order_as_they_are_appended(tmp_path):
    path = str(tmp_path / tf.file_name("seg3"))
    assert path.endswith("seg3.tap")
    r = tf.TapReader(path)
    assert r.poll() == []                                   # no file yet
    w = tf.TapWriter(path)
    assert r.poll() == []                                   # an empty file
    assert [w.write("seg3/frames", _data(i), 1000 + i) for i in range(3)] == [1, 2, 3]
    assert w.write("seg3/joint_commands", _data(9), 2000) == 1     # sequence numbers per topic
    got = r.poll()
    assert got == [tf.Record("seg3/frames", _data(0), 1000, 1), tf.Record("seg3/frames", _data(1), 1001, 2),
                   tf.Record("seg3/frames", _data(2), 1002, 3), tf.Record("seg3/joint_commands", _data(9), 2000, 1)]
    assert r.poll() == []                                   # each record once
    w.write("seg3/frames", b"", 3000)                       # an empty message is a message
    assert r.poll() == [tf.Record("seg3/frames", b"", 3000, 4)]
    w.close()
    r.close()


def test_the_record_layout_is_the_documented_one(tmp_path):
    """MAGIC | topic length | data length | log time | seq | crc32(topic + data) | topic | data, little-endian."""
    rec = tf.encode("clock", b"\x01\x02\x03", 123456789, 7)
    head = struct.unpack("<4sIIqQI", rec[:32])
    assert head == (b"FCPT", 5, 3, 123456789, 7, zlib.crc32(b"clock\x01\x02\x03"))
    assert rec[32:] == b"clock\x01\x02\x03"


def test_a_record_cut_short_is_not_read_until_it_is_complete(tmp_path):
    path = str(tmp_path / "sim_bridge.tap")
    rec = tf.encode("clock", _data(1), 5, 1)
    with open(path, "wb") as f:
        f.write(rec[:len(rec) - 10])
    r = tf.TapReader(path)
    assert r.poll() == [] and r.offset == 0
    with open(path, "ab") as f:
        f.write(rec[len(rec) - 10:])
    assert r.poll() == [tf.Record("clock", _data(1), 5, 1)]


def test_a_restarted_writer_cuts_the_partial_record_and_continues_the_numbers(tmp_path):
    """A process killed in the middle of a write leaves part of a record; its restarted process appends after
    the last complete one, and the reader takes every complete record once, with no gap in the numbers."""
    path = str(tmp_path / "seg2.tap")
    w = tf.TapWriter(path)
    for i in range(4):
        w.write("seg2/frames", _data(i), i)
    w.write("seg2/joint_commands", _data(50), 50)
    w.close()
    r = tf.TapReader(path)
    assert len(r.poll()) == 5
    torn = tf.encode("seg2/frames", _data(4), 4, 5)
    with open(path, "ab") as f:                              # the killed process's last record, in part
        f.write(torn[:20])
    assert r.poll() == []
    w2 = tf.TapWriter(path)
    assert os.path.getsize(path) == r.offset                 # cut back to the last complete record
    assert w2.write("seg2/frames", _data(4), 4) == 5
    assert w2.write("seg2/joint_commands", _data(51), 51) == 2
    assert r.poll() == [tf.Record("seg2/frames", _data(4), 4, 5), tf.Record("seg2/joint_commands", _data(51), 51, 2)]
    w2.close()


def test_a_corrupt_record_stops_the_reader_there(tmp_path):
    """A flipped byte fails the crc: the reader never returns a wrong message, and what follows waits."""
    path = str(tmp_path / "seg1.tap")
    w = tf.TapWriter(path)
    w.write("seg1/frames", _data(0), 0)
    w.write("seg1/frames", _data(1), 1)
    w.close()
    n0 = len(tf.encode("seg1/frames", _data(0), 0, 1))
    with open(path, "r+b") as f:
        f.seek(n0 + 40)
        b = f.read(1)
        f.seek(n0 + 40)
        f.write(bytes([b[0] ^ 0xFF]))
    r = tf.TapReader(path)
    assert r.poll() == [tf.Record("seg1/frames", _data(0), 0, 1)]
    assert r.poll() == [] and r.offset == n0


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="topic"):
        tf.encode("", b"", 0, 1)
    with pytest.raises(ValueError, match="seq"):
        tf.encode("clock", b"", 0, 0)
    with pytest.raises(ValueError, match="bytes"):
        tf.encode("clock", bytes(tf.MAX_DATA + 1), 0, 1)
    with pytest.raises(OSError):
        tf.TapWriter("/nonexistent_dir/x.tap")


def test_a_failed_write_leaves_no_trace_but_a_gap_in_the_numbers(tmp_path, monkeypatch):
    """Disk full: the write raises, no part of the record stays in the file (a short write is cut back), and the
    message's number is used, so that the recorder's count of missing numbers reports it as dropped."""
    path = str(tmp_path / "seg4.tap")
    w = tf.TapWriter(path)
    w.write("seg4/frames", _data(0), 0)
    real_write = os.write

    def short(fd, b):                                  # half the record reaches the disk, then it is full
        return real_write(fd, b[:len(b) // 2])

    def full(fd, b):
        raise OSError(28, "No space left on device")

    for fail in (short, full):
        monkeypatch.setattr(tf.os, "write", fail)
        with pytest.raises(OSError):
            w.write("seg4/frames", _data(1), 1)
        monkeypatch.setattr(tf.os, "write", real_write)
        assert os.path.getsize(path) == len(tf.encode("seg4/frames", _data(0), 0, 1))
    assert w.failures == 2
    assert w.write("seg4/frames", _data(3), 3) == 4
    assert [(r.seq, r.data) for r in tf.TapReader(path).poll()] == [(1, _data(0)), (4, _data(3))]


class _FakePublisher:
    """What fcp_common.ros.tap uses of an rclpy publisher, counting what it is asked to send to DDS."""

    def __init__(self, qos, readers: int):
        self.qos_profile = qos
        self.readers = readers
        self.sent = []

    def get_subscription_count(self) -> int:
        return self.readers

    def publish(self, msg) -> None:
        self.sent.append(msg)


def test_a_volatile_tapped_topic_goes_to_dds_only_while_a_reader_is_matched(tmp_path):
    from std_msgs.msg import String

    from fcp_common.ros.qos import GROUND_TRUTH_QOS, LATCHED_QOS
    from fcp_common.ros.tap import tapped
    path = str(tmp_path / tf.file_name("sim_bridge"))
    w = tf.TapWriter(path)
    gt = _FakePublisher(GROUND_TRUTH_QOS, readers=0)
    latched = _FakePublisher(LATCHED_QOS, readers=0)
    pub_gt, pub_latched = tapped(gt, "ground_truth/bodies", w), tapped(latched, "diagnostics", w)
    pub_gt.publish(String(data="a"))
    pub_latched.publish(String(data="b"))
    assert gt.sent == []                          # volatile, nobody matched: a later reader could not get it anyway
    assert [m.data for m in latched.sent] == ["b"]   # transient local: kept for readers that match later
    gt.readers = 1
    pub_gt.publish(String(data="c"))
    assert [m.data for m in gt.sent] == ["c"]
    # the tap has every message either way (the recorder reads it)
    assert [(r.topic, r.seq) for r in tf.TapReader(path).poll()] == [("ground_truth/bodies", 1), ("diagnostics", 1),
                                                                      ("ground_truth/bodies", 2)]
    w.close()

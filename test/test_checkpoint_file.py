"""fcp_common.checkpoint_file: the two-slot file a segment writes its restart checkpoint to after every tick."""
import os

import pytest

from fcp_common import checkpoint_file as ckf


def _payload(tick: int) -> bytes:
    return bytes((tick * 7 + i) % 256 for i in range(3000))


def test_the_newest_tick_is_read_back_exactly(tmp_path):
    path = str(tmp_path / ckf.file_name(4))
    assert path.endswith("seg4.ckpt")
    assert ckf.read(path) is None                      # no file yet
    w = ckf.CheckpointWriter(path)
    assert ckf.read(path) is None                      # an empty file
    for k in range(0, 7):
        w.write(k, 1234, _payload(k))
        c = ckf.read(path)
        assert (c.tick, c.pid, c.payload) == (k, 1234, _payload(k))
    w.close()
    assert os.path.getsize(path) == ckf.SLOT + len(ckf.encode(5, 1234, _payload(5)))   # two slots, no growth


def test_a_torn_or_corrupt_slot_falls_back_to_the_tick_before(tmp_path):
    """A process killed while writing tick k leaves slot k % 2 part-written: the reader returns tick k - 1."""
    path = str(tmp_path / "seg2.ckpt")
    w = ckf.CheckpointWriter(path)
    w.write(10, 1, _payload(10))
    w.write(11, 1, _payload(11))
    w.close()
    rec = ckf.encode(12, 1, _payload(12))
    with open(path, "r+b") as f:                       # tick 12 written only in part over tick 10's slot
        f.write(rec[:len(rec) // 2])
    assert ckf.read(path).tick == 11
    with open(path, "r+b") as f:                       # one payload byte flipped in tick 11's slot
        f.seek(ckf.SLOT + 100)
        b = f.read(1)
        f.seek(ckf.SLOT + 100)
        f.write(bytes([b[0] ^ 0xFF]))
    assert ckf.read(path) is None                      # neither slot is valid: no checkpoint, not a wrong one


def test_a_restarted_writer_continues_the_file(tmp_path):
    """The new process of a segment, restored from tick k, writes k + 1 next: tick k stays readable until then."""
    path = str(tmp_path / "seg3.ckpt")
    w = ckf.CheckpointWriter(path)
    for k in (40, 41):
        w.write(k, 100, _payload(k))
    w.close()
    w2 = ckf.CheckpointWriter(path)
    assert ckf.read(path) == ckf.Checkpoint(41, 100, _payload(41))
    w2.write(42, 200, _payload(42))
    assert ckf.read(path) == ckf.Checkpoint(42, 200, _payload(42))
    w2.close()


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="slot size"):
        ckf.encode(1, 1, bytes(ckf.MAX_PAYLOAD + 1))
    with pytest.raises(ValueError, match="tick"):
        ckf.encode(-1, 1, b"")
    assert ckf.decode(b"") is None and ckf.decode(bytes(ckf.SLOT)) is None

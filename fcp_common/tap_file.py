"""A process's own publications, appended to a file for the recorder (a "tap"). Pure Python, no ROS.

fcp-walk's recorder would otherwise take every message of the walk through its own DDS subscription: at S = 10
about 37 deliveries a tick, each costing the recording process ~0.3 ms of CPU on a 2-core machine whose cores
the lockstep walk needs (README "Speed"). A process that fcp-walk starts (the bridge, the segments) writes what it
publishes into its tap file as well, one record per message, and the recorder reads the files instead of
subscribing to those topics; it still subscribes to everything else.

The file: records appended one after the other, each

    MAGIC (4 bytes) | topic length (u32) | data length (u32) | log time [ns] (i64) | sequence number (u64) |
    crc32 of topic + data (u32) | topic (UTF-8) | data (the message's CDR bytes, from serialize_message)

little-endian. A writer appends a record with one write() of the whole record; a reader takes only complete
records whose crc matches, so a record cut short by a killed process is not read. A writer that opens an existing
file (a restarted process) first cuts such a partial record off and continues the sequence numbers of each topic
where the file ends, so that the recording's gap count stays exact across a restart.
"""
import os
import struct
import zlib
from typing import Dict, List, NamedTuple, Optional, Tuple

MAGIC = b"FCPT"
_HEAD = struct.Struct("<4sIIqQI")
MAX_TOPIC = 1024                 # [bytes] a longer topic name is not ours: the record is refused
MAX_DATA = 8 << 20               # [bytes] a message larger than this is not ours


class Record(NamedTuple):
    topic: str
    data: bytes
    log_time_ns: int
    seq: int


def file_name(node: str) -> str:
    """The tap file of the node `node` (its name, e.g. "seg3", "sim_bridge") in a run's directory."""
    return f"{node}.tap"


def encode(topic: str, data: bytes, log_time_ns: int, seq: int) -> bytes:
    """One record (module docstring)."""
    t = topic.encode("utf-8")
    if not 0 < len(t) <= MAX_TOPIC:
        raise ValueError(f"topic {topic!r}: 1 .. {MAX_TOPIC} bytes")
    if len(data) > MAX_DATA:
        raise ValueError(f"message of {len(data)} bytes on {topic}: at most {MAX_DATA}")
    if seq < 1 or log_time_ns < 0:
        raise ValueError(f"seq = {seq} (>= 1), log_time_ns = {log_time_ns} (>= 0)")
    crc = zlib.crc32(data, zlib.crc32(t))
    return _HEAD.pack(MAGIC, len(t), len(data), int(log_time_ns), int(seq), crc) + t + data


def decode(buf, offset: int = 0) -> Tuple[Optional[Record], int]:
    """(the record at `offset` of `buf`, the offset after it); (None, offset) when `buf` holds no complete valid
    record there (cut short, or not a record: a bad magic, length or crc)."""
    end_head = offset + _HEAD.size
    if len(buf) < end_head:
        return None, offset
    magic, nt, nd, t_ns, seq, crc = _HEAD.unpack_from(buf, offset)
    if magic != MAGIC or not 0 < nt <= MAX_TOPIC or nd > MAX_DATA:
        return None, offset
    end = end_head + nt + nd
    if len(buf) < end:
        return None, offset
    t = bytes(buf[end_head:end_head + nt])
    data = bytes(buf[end_head + nt:end])
    if zlib.crc32(data, zlib.crc32(t)) != crc:
        return None, offset
    try:
        topic = t.decode("utf-8")
    except UnicodeDecodeError:
        return None, offset
    return Record(topic, data, t_ns, seq), end


def decode_all(buf) -> Tuple[List[Record], int]:
    """(the complete valid records at the start of `buf`, in order; the offset after the last of them)."""
    out, off = [], 0
    while True:
        rec, nxt = decode(buf, off)
        if rec is None:
            return out, off
        out.append(rec)
        off = nxt


def scan(path: str) -> Tuple[int, Dict[str, int]]:
    """(the end of the last complete record of the file, {topic: its last sequence number}); (0, {}) for a file
    that does not exist."""
    try:
        with open(path, "rb") as f:
            records, end = decode_all(f.read())
    except FileNotFoundError:
        return 0, {}
    return end, {r.topic: r.seq for r in records}


class TapWriter:
    """Appends records to `path` (created; an existing file is continued: module docstring). OSError when the
    file cannot be opened. Not thread-safe: one writer per file, one thread."""

    def __init__(self, path: str):
        self.path = path
        self._end, self._seq = scan(path)
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        if os.fstat(self._fd).st_size > self._end:
            os.ftruncate(self._fd, self._end)    # a record a killed process did not finish
        self.failures = 0                        # writes that failed (disk full, I/O error)

    def write(self, topic: str, data: bytes, log_time_ns: int) -> int:
        """Append one message of `topic`; returns its sequence number (1, 2, ... per topic). A write that fails
        (OSError, re-raised) leaves the file as it was and still uses its number, so that the reader's count of
        the numbers missing (the recorder's drop report) shows every message the file lost."""
        seq = self._seq.get(topic, 0) + 1
        self._seq[topic] = seq
        rec = encode(topic, data, log_time_ns, seq)
        try:
            n = os.write(self._fd, rec)
            if n != len(rec):
                raise OSError(28, f"short write ({n} of {len(rec)} bytes)")
        except OSError:
            self.failures += 1
            try:
                os.ftruncate(self._fd, self._end)   # no part of the record stays behind
            except OSError:
                pass
            raise
        self._end += n
        return seq

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class TapReader:
    """Reads the records of `path` as they are appended (the file may not exist yet)."""

    def __init__(self, path: str):
        self.path = path
        self.offset = 0                    # the end of the last record taken
        self._fd: Optional[int] = None

    def poll(self, max_bytes: int = 4 * MAX_DATA) -> List[Record]:
        """The complete records appended since the last poll (at most about max_bytes of them)."""
        if self._fd is None:
            try:
                self._fd = os.open(self.path, os.O_RDONLY)
            except FileNotFoundError:
                return []
        size = os.fstat(self._fd).st_size
        if size < self.offset:             # cut (a restarted writer removed a partial record we never took)
            self.offset = size
        if size == self.offset:
            return []
        out, n = decode_all(os.pread(self._fd, min(size - self.offset, max_bytes), self.offset))
        self.offset += n
        return out

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

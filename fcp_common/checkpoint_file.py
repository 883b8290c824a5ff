"""A segment's restart checkpoint on the local disk: the file a segment process writes after every tick it
answers, and fcp-walk reads when it has to judge or restart that process (docs/DESIGN.md, "Restart protocol").

No ROS here: the payload is opaque bytes (the node shell puts a serialized checkpoint message in it,
fcp_common.ros.walk_msgs.checkpoint_msg). The file has two slots of SLOT bytes, and tick k goes into slot k % 2, so
the newest complete checkpoint survives a process killed in the middle of writing the next one. A slot is

    MAGIC (4 bytes) | tick (int64) | pid (int64) | length (uint32) | crc32 of the payload (uint32) | payload | tick

little-endian; it is valid when the magic, the length, the CRC and the trailing tick agree. One pwrite a tick
(~2 us for 3 kB on this machine's disk, against ~0.3 ms of CPU for a DDS delivery to the launcher), no rename,
nothing on the network: the checkpoint only matters to the launcher that started the process, on its host.

    w = CheckpointWriter(path); w.write(tick, pid, payload); w.close()
    read(path)     -> Checkpoint(tick, pid, payload) of the newest valid slot, or None
    read_all(path) -> the valid slots, oldest first (a restart may need the older one: fcp_bringup.launch.hang)
"""
import os
import struct
import zlib
from typing import List, NamedTuple, Optional

MAGIC = b"FCPK"
SLOT = 1 << 16                          # bytes a slot; a checkpoint of S = 10 is ~3 kB
_HEAD = struct.Struct("<4sqqII")        # magic, tick, pid, length, crc32
_TAIL = struct.Struct("<q")             # tick again: a slot written only in part does not end with its own tick
MAX_PAYLOAD = SLOT - _HEAD.size - _TAIL.size


def file_name(s: int) -> str:
    """The checkpoint file of segment s inside the directory its process was given (`checkpoint_dir`)."""
    return f"seg{s}.ckpt"


class Checkpoint(NamedTuple):
    tick: int
    pid: int
    payload: bytes


def encode(tick: int, pid: int, payload: bytes) -> bytes:
    """One slot's bytes; ValueError for a payload larger than MAX_PAYLOAD or a negative tick."""
    if tick < 0:
        raise ValueError(f"tick {tick} < 0")
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"checkpoint of {len(payload)} bytes > {MAX_PAYLOAD} (the slot size)")
    return _HEAD.pack(MAGIC, tick, pid, len(payload), zlib.crc32(payload)) + payload + _TAIL.pack(tick)


def decode(slot: bytes) -> Optional[Checkpoint]:
    """The checkpoint in one slot's bytes, or None when the slot is empty, torn or corrupt."""
    if len(slot) < _HEAD.size + _TAIL.size:
        return None
    magic, tick, pid, length, crc = _HEAD.unpack_from(slot)
    end = _HEAD.size + length
    if magic != MAGIC or tick < 0 or length > MAX_PAYLOAD or len(slot) < end + _TAIL.size:
        return None
    payload = bytes(slot[_HEAD.size:end])
    if _TAIL.unpack_from(slot, end)[0] != tick or zlib.crc32(payload) != crc:
        return None
    return Checkpoint(tick, pid, payload)


class CheckpointWriter:
    """Writes a segment's checkpoints to `path` (created if missing; slots of earlier processes are kept until
    overwritten, so a restarted process continues the same file)."""

    def __init__(self, path: str):
        self.path = path
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)

    def write(self, tick: int, pid: int, payload: bytes) -> None:
        os.pwrite(self._fd, encode(tick, pid, payload), (tick % 2) * SLOT)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def read_all(path: str) -> List[Checkpoint]:
    """The valid checkpoints in the file (up to two: its slots), oldest first; [] if there is none or no file."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return []
    try:
        found = [decode(os.pread(fd, SLOT, i * SLOT)) for i in (0, 1)]
    finally:
        os.close(fd)
    return sorted((c for c in found if c is not None), key=lambda c: c.tick)


def read(path: str) -> Optional[Checkpoint]:
    """The newest valid checkpoint in the file (the higher tick of the two slots), None if there is none or no
    file."""
    found = read_all(path)
    return found[-1] if found else None

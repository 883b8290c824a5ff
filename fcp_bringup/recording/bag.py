"""MCAP bags in the layout rosbag2 writes (ROS 2 Jazzy, storage plugin ``mcap``, metadata version 9).

There is no rosbag2 for this platform, so this module writes and reads what ``rosbag2_storage_mcap`` does, with
the ``mcap`` library only:

- MCAP profile ``ros2``; one schema per message type, named like ``sensor_msgs/msg/JointState``, encoding
  ``ros2msg``, data = the full ``.msg`` text with its dependencies appended in rosbag2's delimiter format
  (``"=" * 80 + "\\nMSG: pkg/Type\\n"``), read from the installed ``share/<pkg>/msg/*.msg`` files;
- one channel per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (YAML, version 9
  spelling: ``keep_last``, ``reliable``, ...) and ``topic_type_hash`` (``RIHS01_...``);
- messages with log time = receive time and publish time = send time (ns since the Unix epoch);
- chunked, zstd-compressed, with message indexes, chunk indexes, statistics and summary offsets;
- a metadata record ``rosbag2`` (key ``serialized_metadata``) and a ``metadata.yaml`` beside the file, so the
  directory is a rosbag2 bag (``ros2 bag info DIR``, the ``rosbags`` library and Foxglove open it);
- our own metadata record ``fcp_walker`` (key ``meta``, JSON): the run description that ``fcp-metrics`` needs to
  recompute ``metrics.json`` from the recording alone.

A file whose writer was killed has no summary. Every chunk written before the kill is complete on disk (the
writer closes a chunk at least every ``flush_period`` seconds); :class:`BagReader` with ``recover=True`` reads
them by scanning the file, and :func:`reindex` rewrites such a file into a complete bag.
"""
import errno
import io
import json
import mmap
import os
import re
import struct
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Dict, Iterator, List, Optional, Sequence

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from fcp_common import names

ROSBAG2_METADATA_VERSION = 9          # rosbag2 on Jazzy
STORAGE_IDENTIFIER = "mcap"
METADATA_FILE = "metadata.yaml"
DEFAULT_MCAP_FILE = "walk.mcap"
ROSBAG2_RECORD = "rosbag2"
FCP_META_RECORD = "fcp_walker"        # MCAP metadata record holding the run description (key "meta", JSON)
LIBRARY = "fcp_walker recorder (mcap-python)"
RMW_DURATION_INFINITE_NS = 9223372036854775807

_MAGIC = b"\x89MCAP0\r\n"
FAIL_AFTER_ENV = "FCP_BAG_FAIL_AFTER_BYTES"   # test hook: writes to a new bag fail (ENOSPC) beyond this many bytes


class _FailingFile:
    """The bag's file with the FAIL_AFTER_ENV hook: a write that would pass `limit` bytes raises ENOSPC, as on a
    full disk (every later write too)."""

    def __init__(self, f, limit: int):
        self._f, self._limit, self._n = f, int(limit), 0

    def write(self, b) -> int:
        if self._n + len(b) > self._limit:
            raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (injected by {FAIL_AFTER_ENV})")
        self._n += len(b)
        return self._f.write(b)

    def __getattr__(self, name):
        return getattr(self._f, name)


class BagError(RuntimeError):
    """A bag cannot be opened or read; the message says which file and why."""


class TruncatedBagError(BagError):
    """The MCAP file has no summary/footer: its writer did not finish it (killed, power loss, disk full)."""

    def __init__(self, path: str, detail: str):
        super().__init__(
            f"{path}: the MCAP file is truncated ({detail}); the recording was not closed (was the recorder "
            f"killed?). The chunks written before that are readable: `fcp-metrics --recover {path}` reads them, "
            f"`fcp-record --reindex {path}` rewrites the file into a complete bag.")
        self.path = path
        self.detail = detail


# --- message definitions and type hashes ---------------------------------------------------------------------
class CorruptBagError(BagError):
    """The MCAP file is complete but damaged inside (a chunk does not decode or fails its CRC)."""

    def __init__(self, path: str, detail: str):
        super().__init__(
            f"{path}: the MCAP file is corrupted ({detail}). The intact chunks are readable: "
            f"`fcp-metrics --recover {path}` and `fcp-replay --recover {path}` read them.")
        self.path = path
        self.detail = detail


def _share_dirs() -> List[str]:
    """Install prefixes' share/ folders: AMENT_PREFIX_PATH first, then this interpreter's prefix (the venv)."""
    out = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(os.path.join(prefix, "share"))
    for prefix in (sys.prefix, sys.base_prefix):
        out.append(os.path.join(prefix, "share"))
    seen, uniq = set(), []
    for d in out:
        if d not in seen and os.path.isdir(d):
            seen.add(d)
            uniq.append(d)
    return uniq


def _split_type(type_name: str):
    m = re.match(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv|action)/)?([a-zA-Z][a-zA-Z0-9_]*)$", type_name)
    if not m:
        raise BagError(f"message type name {type_name!r} is not of the form pkg/msg/Type")
    return m.group(1), m.group(2) or "msg", m.group(3)


def interface_file(type_name: str, ext: str) -> str:
    """Path of the installed interface file of `type_name` ('pkg/msg/Type' or 'pkg/Type') with extension `ext`."""
    pkg, ns, name = _split_type(type_name)
    for share in _share_dirs():
        path = os.path.join(share, pkg, ns, name + ext)
        if os.path.isfile(path):
            return path
    raise BagError(f"no {ext} file for {type_name} in {_share_dirs()} (is the package installed?)")


_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
               "uint32", "int64", "uint64", "string"}
# The same regular expression rosbag2_storage_mcap uses to find field types in .msg text.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_DELIMITER = "=" * 80 + "\n"


def _msg_dependencies(text: str, package: str) -> List[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


_DEF_CACHE: Dict[str, str] = {}
_WITHOUT_WHEEL = ("tf2_msgs/msg/TFMessage",)   # types the recorder writes with rosbags (fcp_bringup.recording.tf_msgs)


def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` definition text of `type_name`, exactly as rosbag2_storage_mcap builds it.

    The top-level .msg text, then every dependency not yet included (depth first, in sorted order), each after
    ``"=" * 80 + "\\nMSG: pkg/Type\\n"``.
    """
    if type_name in _DEF_CACHE:
        return _DEF_CACHE[type_name]
    try:
        interface_file(type_name, ".msg")
    except BagError:
        if type_name in _WITHOUT_WHEEL:          # e.g. tf2_msgs: rosbags' text, in the same format
            from .tf_msgs import tf_definition
            _DEF_CACHE[type_name] = tf_definition()
            return _DEF_CACHE[type_name]
        raise
    seen = set()

    def rec(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message definition of {type_name} nests deeper than 50 levels")
        pkg, _, _ = _split_type(name)
        with open(interface_file(name, ".msg"), encoding="utf-8") as f:
            text = f.read()
        out = text
        for dep in _msg_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + _DELIMITER + "MSG: " + dep + "\n" + rec(dep, depth - 1)
        return out

    _DEF_CACHE[type_name] = rec(type_name, 50)
    return _DEF_CACHE[type_name]


def type_description_hash(type_name: str) -> str:
    """``RIHS01_...`` hash of `type_name` from the installed type description (.json), '' if not available."""
    try:
        path = interface_file(type_name, ".json")
    except BagError:
        if type_name in _WITHOUT_WHEEL:
            from .tf_msgs import tf_type_hash
            return tf_type_hash()
        return ""
    with open(path, encoding="utf-8") as f:
        desc = json.load(f)
    pkg, ns, name = _split_type(type_name)
    full = f"{pkg}/{ns}/{name}"
    for entry in desc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return entry.get("hash_string", "")
    return ""


# --- QoS profiles in rosbag2's YAML ------------------------------------------------------------------------
def _dur(ns: int) -> dict:
    ns = int(ns)
    if ns < 0 or ns >= RMW_DURATION_INFINITE_NS:
        ns = RMW_DURATION_INFINITE_NS
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_to_dict(qos) -> dict:
    """An rclpy QoSProfile as the dict rosbag2 (metadata version 9) writes for one offered profile."""
    return {
        "history": qos.history.name.lower(),
        "depth": int(qos.depth),
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": _dur(qos.deadline.nanoseconds),
        "lifespan": _dur(qos.lifespan.nanoseconds),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": _dur(qos.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def offered_qos_dict(qos) -> dict:
    """qos_to_dict of a profile as the rmw reports a publisher's offer of it: durations left unspecified are
    infinite and the system-default liveliness is automatic (history and depth as given)."""
    d = qos_to_dict(qos)
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        if getattr(qos, key).nanoseconds == 0:
            d[key] = _dur(RMW_DURATION_INFINITE_NS)
    if d["liveliness"] == "system_default":
        d["liveliness"] = "automatic"
    return d


def qos_yaml(profiles: Sequence[dict]) -> str:
    """The ``offered_qos_profiles`` channel metadata string (a YAML sequence, like yaml-cpp's Dump)."""
    if not profiles:
        return ""
    return yaml.safe_dump(list(profiles), default_flow_style=False, sort_keys=False).rstrip("\n")


def parse_qos_yaml(text: str) -> List[dict]:
    """Inverse of :func:`qos_yaml`; accepts version-8 integers too. Returns a list of dicts."""
    if not text:
        return []
    data = yaml.safe_load(text)
    return list(data) if isinstance(data, list) else []


def qos_from_dict(d: dict, default_depth: int = 10):
    """An rclpy QoSProfile to offer when replaying a topic recorded with profile `d` (rosbag2's rule: the
    recorded reliability, durability, deadline, lifespan and liveliness; history keep_last with at least
    `default_depth`)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    def enum(cls, key, fallback):
        v = d.get(key)
        try:
            e = cls(v) if isinstance(v, int) else cls[str(v).upper()]
        except (KeyError, ValueError):
            return fallback
        return fallback if e.name in ("UNKNOWN", "SYSTEM_DEFAULT", "BEST_AVAILABLE") else e

    def dur(key):
        v = d.get(key) or {}
        ns = int(v.get("sec", 0)) * 1_000_000_000 + int(v.get("nsec", 0))
        return Duration(nanoseconds=min(ns, RMW_DURATION_INFINITE_NS)) if ns > 0 else Duration()

    depth = max(int(d.get("depth", 0) or 0), default_depth)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=enum(ReliabilityPolicy, "reliability", ReliabilityPolicy.RELIABLE),
        durability=enum(DurabilityPolicy, "durability", DurabilityPolicy.VOLATILE),
        deadline=dur("deadline"), lifespan=dur("lifespan"),
        liveliness=enum(LivelinessPolicy, "liveliness", LivelinessPolicy.AUTOMATIC),
        liveliness_lease_duration=dur("liveliness_lease_duration"))


# --- writing -------------------------------------------------------------------------------------------------
@dataclass
class TopicInfo:
    """One recorded topic: its type, offered QoS profiles (dicts), type hash and message count."""
    name: str
    type: str
    offered_qos_profiles: List[dict] = field(default_factory=list)
    type_hash: str = ""
    count: int = 0
    channel_id: int = 0


class BagWriter:
    """Thread-safe writer of one rosbag2-compatible MCAP bag: DIR/<file_name> and DIR/metadata.yaml.

    Parameters: directory (created if missing; an existing metadata.yaml or MCAP file there is an error unless
    overwrite), file_name (default walk.mcap), chunk_size [bytes] (> 0), flush_period [s] (> 0: a chunk is closed
    at least this often, so a SIGKILL loses at most that much data).
    """

    def __init__(self, directory: str, file_name: str = DEFAULT_MCAP_FILE, chunk_size: int = 1 << 20,
                 flush_period: float = 1.0, overwrite: bool = False):
        if not chunk_size > 0:
            raise ValueError(f"chunk_size = {chunk_size} must be > 0 bytes")
        if not flush_period > 0:
            raise ValueError(f"flush_period = {flush_period} must be > 0 s")
        if os.path.basename(file_name) != file_name or not file_name.endswith(".mcap"):
            raise ValueError(f"file_name = {file_name!r} must be a plain file name ending in .mcap")
        os.makedirs(directory, exist_ok=True)
        self.directory = directory
        self.file_name = file_name
        self.path = os.path.join(directory, file_name)
        for p in (self.path, os.path.join(directory, METADATA_FILE)):
            if os.path.exists(p) and not overwrite:
                raise BagError(f"{p} exists already: choose another --out directory or remove it")
        self._file = open(self.path, "wb")
        if os.environ.get(FAIL_AFTER_ENV, "").strip():
            self._file = _FailingFile(self._file, int(os.environ[FAIL_AFTER_ENV]))
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD,
                              index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                              use_chunking=True, use_statistics=True, use_summary_offsets=True)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._file.flush()
        self._lock = threading.Lock()
        self._schemas: Dict[str, int] = {}
        self.topics: Dict[str, TopicInfo] = {}
        self._start = None
        self._end = None
        self._flush_period = float(flush_period)
        self._last_flush = time.monotonic()
        self._closed = False

    # -- topics ---------------------------------------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: Sequence[dict] = (),
                  type_hash: Optional[str] = None, definition: Optional[str] = None) -> TopicInfo:
        """Register a topic (schema + channel, as rosbag2's create_topic). Idempotent for the same type.
        `topic` is a walk name (relative, fcp_common.names; a leading "/" is accepted): the file stores its
        canonical name names.canonical(topic), ``topics`` is keyed by the relative name."""
        topic = names.relative(topic)
        with self._lock:
            if topic in self.topics:
                info = self.topics[topic]
                if info.type != type_name:
                    raise BagError(f"topic {topic} is already recorded with type {info.type}, not {type_name}")
                return info
            if type_name not in self._schemas:
                text = definition if definition is not None else message_definition(type_name)
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding="ros2msg", data=text.encode("utf-8"))
            th = type_hash if type_hash else type_description_hash(type_name)
            profiles = [dict(p) for p in offered_qos_profiles]
            cid = self._writer.register_channel(
                topic=names.canonical(topic), message_encoding="cdr", schema_id=self._schemas[type_name],
                metadata={"offered_qos_profiles": qos_yaml(profiles), "topic_type_hash": th})
            info = TopicInfo(names.canonical(topic), type_name, profiles, th, 0, cid)
            self.topics[topic] = info
            return info

    # -- messages -------------------------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: Optional[int] = None,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message of a registered topic."""
        with self._lock:
            if self._closed:
                raise BagError(f"{self.path} is closed")
            info = self.topics.get(names.relative(topic))
            if info is None:
                raise BagError(f"topic {topic} was not registered with add_topic")
            log_time_ns = int(log_time_ns)
            pt = int(publish_time_ns) if publish_time_ns else log_time_ns
            self._writer.add_message(channel_id=info.channel_id, log_time=log_time_ns, data=bytes(data),
                                     publish_time=pt, sequence=int(sequence) & 0xFFFFFFFF)
            info.count += 1
            self._start = log_time_ns if self._start is None else min(self._start, log_time_ns)
            self._end = log_time_ns if self._end is None else max(self._end, log_time_ns)
            now = time.monotonic()
            if now - self._last_flush >= self._flush_period:
                self._flush_locked(now)

    def flush(self) -> None:
        """Close the open chunk and push it to the OS (it survives a SIGKILL of this process from now on)."""
        with self._lock:
            if not self._closed:
                self._flush_locked(time.monotonic())

    def _flush_locked(self, now: float) -> None:
        self._writer.flush()
        self._last_flush = now

    def maybe_flush(self) -> None:
        """Flush if the last flush is older than flush_period (call from a timer when no messages arrive)."""
        with self._lock:
            now = time.monotonic()
            if not self._closed and now - self._last_flush >= self._flush_period:
                self._flush_locked(now)

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """An MCAP metadata record (name, string -> string map)."""
        with self._lock:
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    # -- finishing -------------------------------------------------------------------------------------------
    def bag_metadata(self) -> dict:
        """The rosbag2 BagMetadata (version 9) of what has been written so far."""
        start = self._start or 0
        duration = (self._end - self._start) if self._start is not None else 0
        count = self.message_count
        return {
            "version": ROSBAG2_METADATA_VERSION,
            "storage_identifier": STORAGE_IDENTIFIER,
            "duration": {"nanoseconds": int(duration)},
            "starting_time": {"nanoseconds_since_epoch": int(start)},
            "message_count": int(count),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": [dict(p) for p in t.offered_qos_profiles],
                                    "type_description_hash": t.type_hash},
                 "message_count": int(t.count)}
                for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": int(start)},
                       "duration": {"nanoseconds": int(duration)}, "message_count": int(count)}],
            "custom_data": {},
            "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
        }

    def close(self) -> dict:
        """Write the ``rosbag2`` metadata record, the summary and footer, and metadata.yaml. Returns the
        BagMetadata dict. Idempotent."""
        with self._lock:
            if self._closed:
                return self.bag_metadata()
            meta = self.bag_metadata()
            self._writer.add_metadata(ROSBAG2_RECORD, {
                "serialized_metadata": yaml.safe_dump(meta, default_flow_style=False, sort_keys=False)})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._closed = True
        write_metadata_yaml(self.directory, meta)
        return meta


def write_metadata_yaml(directory: str, meta: dict) -> str:
    """Write DIR/metadata.yaml ({rosbag2_bagfile_information: meta}) atomically; returns its path."""
    path = os.path.join(directory, METADATA_FILE)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        yaml.safe_dump({"rosbag2_bagfile_information": meta}, f, default_flow_style=False, sort_keys=False)
    os.replace(tmp, path)
    return path


def dds_padded(data: bytes) -> bytes:
    """`data` (CDR) with zero padding to a multiple of 4 bytes, as DDS delivers serialized messages; messages the
    recorder creates itself get it too, so a replay delivers exactly the recorded bytes."""
    pad = (-len(data)) % 4
    return bytes(data) + b"\x00" * pad if pad else bytes(data)


# --- reading -------------------------------------------------------------------------------------------------
@dataclass
class BagMessage:
    """One recorded message: topic, type, log (receive) and publish (send) time [ns], CDR bytes."""
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


def resolve_mcap(path: str) -> str:
    """The MCAP file of a bag given as its directory (metadata.yaml or the only *.mcap in it) or as the file."""
    if os.path.isfile(path):
        return path
    if not os.path.isdir(path):
        raise BagError(f"{path}: no such bag (neither a directory nor an .mcap file)")
    meta = os.path.join(path, METADATA_FILE)
    if os.path.isfile(meta):
        with open(meta, encoding="utf-8") as f:
            info = (yaml.safe_load(f) or {}).get("rosbag2_bagfile_information", {})
        for rel in info.get("relative_file_paths", []):
            cand = os.path.join(path, os.path.basename(rel))
            if os.path.isfile(cand):
                return cand
    files = sorted(f for f in os.listdir(path) if f.endswith(".mcap"))
    if len(files) == 1:
        return os.path.join(path, files[0])
    if not files:
        raise BagError(f"{path}: no .mcap file in this directory")
    raise BagError(f"{path}: several .mcap files ({', '.join(files)}) and no metadata.yaml naming one")


class BagReader:
    """Reads a bag written by :class:`BagWriter` (or rosbag2's mcap plugin).

    path: the bag directory or its .mcap file. recover: if the file has no summary (its writer was killed),
    scan it record by record and read every complete chunk instead of raising :class:`TruncatedBagError`.
    Topic names come out relative (fcp_common.names: "seg3/frames" for the stored "/seg3/frames"), so that a
    walk recorded in any namespace, and a bag written before names were relative, read the same.
    Attributes: ``topics`` {relative name: TopicInfo}, ``truncated`` (bool), ``note`` (what recovery found),
    ``metadata`` {record name: dict}.
    """

    def __init__(self, path: str, recover: bool = False):
        self.path = resolve_mcap(path)
        self.truncated = False
        self.corrupted = False
        self.note = ""
        self.topics: Dict[str, TopicInfo] = {}
        self.metadata: Dict[str, Dict[str, str]] = {}
        self._schemas: Dict[int, Schema] = {}
        self._channels: Dict[int, Channel] = {}
        self._recovered: Optional[List[BagMessage]] = None
        self.start_time = 0          # first / last log time [ns]
        self.end_time = 0
        self._chunk_indexes = []
        detail = self._open_summary()
        if detail is not None:
            if not recover:
                raise TruncatedBagError(self.path, detail)
            self.truncated = True
            self._recover(detail)
        elif recover:
            try:
                self._recovered = list(self._read_all())
            except CorruptBagError as exc:
                self._recover_by_index(exc.detail)

    # -- complete files -----------------------------------------------------------------------------------
    def _open_summary(self) -> Optional[str]:
        """Read the summary; returns None on success, else why the file is not complete."""
        size = os.path.getsize(self.path)
        with open(self.path, "rb") as f:
            head = f.read(8)
            if head != _MAGIC:
                raise BagError(f"{self.path}: not an MCAP file (bad magic {head!r})")
            if size < 8 + 9 + 20 + 8:
                return f"{size} bytes, no footer"
            f.seek(-8, io.SEEK_END)
            if f.read(8) != _MAGIC:
                return "no closing magic at the end of the file"
            f.seek(0)
            try:
                reader = make_reader(f)
                summary = reader.get_summary()
            except Exception as exc:  # noqa: BLE001 - McapError, struct.error, KeyError ...: any damage
                return f"unreadable footer or summary: {type(exc).__name__}: {exc}"
            if summary is None:
                return "the footer has no summary"
            self._chunk_indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            self._schemas = dict(summary.schemas)
            self._channels = dict(summary.channels)
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            if summary.statistics:
                self.start_time = summary.statistics.message_start_time
                self.end_time = summary.statistics.message_end_time
            try:
                for md in reader.iter_metadata():
                    self.metadata[md.name] = dict(md.metadata)
            except Exception as exc:  # noqa: BLE001 - a damaged metadata record (bad UTF-8, lengths ...)
                raise CorruptBagError(self.path, f"metadata record: {type(exc).__name__}: {exc}") from None
        for cid, ch in sorted(self._channels.items()):
            self._add_topic(ch, counts.get(cid, 0))
        return None

    def definition(self, topic: str) -> str:
        """The recorded ros2msg schema text of `topic`'s type."""
        ch = self._channels[self.topics[topic].channel_id]
        schema = self._schemas.get(ch.schema_id)
        return schema.data.decode("utf-8") if schema is not None else ""

    def _add_topic(self, ch: Channel, count: int) -> None:
        schema = self._schemas.get(ch.schema_id)
        md = ch.metadata or {}
        self.topics[names.relative(ch.topic)] = TopicInfo(names.relative(ch.topic), schema.name if schema else "",
                                          parse_qos_yaml(md.get("offered_qos_profiles", "")),
                                          md.get("topic_type_hash", ""), int(count), ch.id)

    # -- truncated files ----------------------------------------------------------------------------------
    def _recover(self, why: str) -> None:
        msgs: List[BagMessage] = []
        chunks = 0
        bad_tail = ""
        with open(self.path, "rb") as f:
            size = os.path.getsize(self.path)
            mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
            try:
                pos = 8
                while pos + 9 <= size:
                    op = mm[pos]
                    (length,) = struct.unpack_from("<Q", mm, pos + 1)
                    end = pos + 9 + length
                    if end > size:
                        bad_tail = f"a {length}-byte record (opcode 0x{op:02x}) cut at byte {size}"
                        break
                    try:
                        records = self._parse_record(bytes(mm[pos:end]))
                    except Exception as exc:  # noqa: BLE001 - any damage ends the readable part
                        bad_tail = f"damaged record at byte {pos}: {exc}"
                        break
                    if op == 0x06:
                        chunks += 1
                    for rec in records:
                        if isinstance(rec, Schema):
                            self._schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            self._channels[rec.id] = rec
                        elif isinstance(rec, Metadata):
                            self.metadata[rec.name] = dict(rec.metadata)
                        elif isinstance(rec, Message):
                            ch = self._channels.get(rec.channel_id)
                            if ch is None:
                                continue
                            sch = self._schemas.get(ch.schema_id)
                            msgs.append(BagMessage(names.relative(ch.topic), sch.name if sch else "", rec.log_time,
                                                   rec.publish_time, rec.data, rec.sequence))
                    pos = end
            finally:
                if size:
                    mm.close()
        cid_of = {names.relative(c.topic): c.id for c in self._channels.values()}
        counts: Dict[int, int] = {}
        for m in msgs:
            counts[cid_of[m.topic]] = counts.get(cid_of[m.topic], 0) + 1
        for cid, ch in sorted(self._channels.items()):
            self._add_topic(ch, counts.get(cid, 0))
        msgs.sort(key=lambda m: m.log_time)   # stable: file order for equal times
        self._recovered = msgs
        if msgs:
            self.start_time, self.end_time = msgs[0].log_time, msgs[-1].log_time
        last = (f", last log time {msgs[-1].log_time * 1e-9:.3f} s since epoch" if msgs else "")
        self.note = (f"{self.path}: {why}; recovered {len(msgs)} messages from {chunks} complete chunks"
                     f"{last}" + (f"; lost: {bad_tail}" if bad_tail else ""))

    def _recover_by_index(self, why: str) -> None:
        """A complete file with damaged chunks: read every chunk the summary indexes, skip the damaged ones."""
        msgs: List[BagMessage] = []
        bad = []
        with open(self.path, "rb") as f:
            for ci in self._chunk_indexes:
                f.seek(ci.chunk_start_offset)
                raw = f.read(ci.chunk_length)
                try:
                    records = self._parse_record(raw)
                except Exception:  # noqa: BLE001 - a damaged chunk: skipped
                    bad.append(ci.chunk_start_offset)
                    continue
                for rec in records:
                    if isinstance(rec, Message):
                        ch = self._channels.get(rec.channel_id)
                        if ch is None:
                            continue
                        sch = self._schemas.get(ch.schema_id)
                        msgs.append(BagMessage(names.relative(ch.topic), sch.name if sch else "", rec.log_time,
                                               rec.publish_time,
                                               rec.data, rec.sequence))
        msgs.sort(key=lambda m: m.log_time)
        self._recovered = msgs
        self.corrupted = True
        counts: Dict[str, int] = {}
        for m in msgs:
            counts[m.topic] = counts.get(m.topic, 0) + 1
        for t, info in self.topics.items():
            info.count = counts.get(t, 0)
        self.note = (f"{self.path}: corrupted ({why}); recovered {len(msgs)} messages from "
                     f"{len(self._chunk_indexes) - len(bad)} of {len(self._chunk_indexes)} chunks; damaged chunks "
                     f"at byte(s) {', '.join(str(b) for b in bad)} skipped")

    @staticmethod
    def _parse_record(raw: bytes) -> list:
        reader = StreamReader(io.BytesIO(raw), skip_magic=True, emit_chunks=True)
        out = []
        it = reader.records
        try:
            rec = next(it)
        except (StopIteration, McapError):
            return out
        if isinstance(rec, Chunk):
            out.extend(breakup_chunk(rec, validate_crc=True))
        else:
            out.append(rec)
        return out

    # -- access ---------------------------------------------------------------------------------------------
    def verify(self) -> int:
        """Read every chunk of the file (a reader of a few topics skips the chunks without them, and so would not
        see their damage); the number of messages. CorruptBagError when a chunk is damaged."""
        return sum(1 for _ in self.messages(log_time_order=False))

    def messages(self, topics: Optional[Sequence[str]] = None, log_time_order: bool = True
                 ) -> Iterator[BagMessage]:
        """The messages (of `topics`: relative or canonical names; default all), by log time (ties in file
        order)."""
        wanted = {names.relative(t) for t in topics} if topics is not None else None
        if self._recovered is not None:
            for m in self._recovered:
                if wanted is None or m.topic in wanted:
                    yield m
            return
        if wanted is not None and not any(names.relative(c.topic) in wanted for c in self._channels.values()):
            return
        yield from self._read_all(wanted, log_time_order)

    def _read_all(self, wanted=None, log_time_order: bool = True) -> Iterator[BagMessage]:
        """The messages of a complete file through its summary; CorruptBagError when a chunk is damaged."""
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                for schema, channel, msg in reader.iter_messages(
                        topics=[c.topic for c in self._channels.values() if names.relative(c.topic) in wanted]
                        if wanted is not None else None, log_time_order=log_time_order):
                    yield BagMessage(names.relative(channel.topic), schema.name if schema else "", msg.log_time,
                                     msg.publish_time, msg.data, msg.sequence)
        except Exception as exc:  # noqa: BLE001 - KeyError, McapError, zstd errors, CRC ...: any damage
            raise CorruptBagError(self.path, f"{type(exc).__name__}: {exc}") from None

    def fcp_meta(self) -> Optional[dict]:
        """The run description stored by the recorder (MCAP metadata record 'fcp_walker'), or None."""
        rec = self.metadata.get(FCP_META_RECORD)
        if not rec or "meta" not in rec:
            return None
        return json.loads(rec["meta"])

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())


def reindex(path: str, out_path: Optional[str] = None) -> dict:
    """Rewrite a truncated bag (`path`: directory or .mcap) into a complete one with summary and metadata.yaml.

    The original file is kept as <file>.truncated unless out_path (a directory) is given. Returns the
    BagMetadata dict of the new file. Raises BagError if the file is already complete.
    """
    src = BagReader(path, recover=True)
    if not src.truncated:
        raise BagError(f"{src.path} is complete (it has a summary); nothing to reindex")
    directory = os.path.dirname(os.path.abspath(src.path))
    name = os.path.basename(src.path)
    if out_path is None:
        backup = src.path + ".truncated"
        os.replace(src.path, backup)
        src.path = backup
        dst_dir = directory
    else:
        dst_dir = out_path
    w = BagWriter(dst_dir, name, overwrite=out_path is None)
    for t in src.topics.values():
        sch = next((s for s in src._schemas.values() if s.name == t.type), None)
        w.add_topic(t.name, t.type, t.offered_qos_profiles, t.type_hash,
                    definition=sch.data.decode("utf-8") if sch is not None else None)
    for m in src.messages():
        w.write(m.topic, m.data, m.log_time, m.publish_time, m.sequence)
    for rec_name, rec in src.metadata.items():
        if rec_name != ROSBAG2_RECORD:
            w.add_metadata(rec_name, rec)
    return w.close()

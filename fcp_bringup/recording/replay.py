"""``fcp-replay BAG [--rate X] [--topics ...] [--loop]``: republish a recording into the live graph.

Every recorded topic (or the ones given) gets a publisher with the QoS its original publishers offered (from the
channel's ``offered_qos_profiles``: reliability, durability - latched topics are transient_local again -,
deadline, lifespan, liveliness; history keep_last, depth >= 10). Messages are published as their recorded CDR
bytes, in log-time order, at their log-time offsets from the first message scaled by 1 / rate, ``/clock``
included, so nodes with ``use_sim_time`` follow the recording. A progress bar goes to stderr. Ctrl-C or SIGTERM
stops cleanly with exit status 0. Exit codes (fcp_bringup.exitcodes): 0 done, 2 bad option or unreadable file,
3 the bag is truncated or corrupted (``--recover`` plays what is intact).

``/tf`` and ``/tf_static`` (tf2_msgs/msg/TFMessage) are republished like the rest: no tf2_msgs wheel exists, and
`make` builds the message package into the venv (scripts/build_tf2_msgs.py). A type without a Python message
package here cannot get an rclpy publisher and is not republished into ROS (a note says which); ``--view [PORT]``
serves every recorded topic, those included, raw (cdr with its recorded ros2msg schema) over the Foxglove WebSocket
protocol, with the scene of fcp_bringup.viewer.live, as the recording plays.
"""
import argparse
import gc
import queue
import signal
import sys
import threading
import time
from typing import Iterable, List, Optional

import rclpy

from fcp_common import names
from fcp_common.ros import node_main
from fcp_common.ros.message_types import message_class

from ..exitcodes import DAMAGED as EXIT_DAMAGED
from ..rosutil import split_ros_args
from .bag import BagError, BagReader, CorruptBagError, TruncatedBagError, qos_from_dict

SPIN_WAIT_S = 0.0005       # the last 0.5 ms before a message's time are busy-waited (sleep() is coarser)
MAX_SLEEP_S = 0.05         # long waits are cut so a stop request is seen within 50 ms
SWITCH_INTERVAL_S = 0.0002 # GIL hand-over while the prefetch thread decodes (default 5 ms would show as lateness)
PREFETCH = 20000           # messages read ahead
SETTLE_S = 0.5             # after all publishers are matched: time for the subscribers to match them back


class Player:
    """Replays one bag. Parameters: bag (directory or .mcap); rate (> 0, 1 = recorded speed); topics (None =
    all); loop; context (rclpy Context); node_name; recover (read a truncated file's chunks); progress (draw a
    progress bar on stderr)."""

    def __init__(self, bag: str, rate: float = 1.0, topics: Optional[Iterable[str]] = None, loop: bool = False,
                 context=None, node_name: str = "fcp_replay", recover: bool = False, progress: bool = True,
                 view=None):
        if not rate > 0:
            raise ValueError(f"rate = {rate}: must be > 0 (1 = recorded speed)")
        self.reader = BagReader(bag, recover=recover)
        if self.reader.truncated:
            print(f"fcp-replay: {self.reader.note}", file=sys.stderr)
        wanted = [names.relative(t) for t in topics] if topics is not None else None
        if wanted is not None:
            unknown = [t for t in wanted if t not in self.reader.topics]
            if unknown:
                raise ValueError(f"--topics {[names.canonical(t) for t in unknown]}: not in the bag (it has "
                                 f"{sorted(names.canonical(t) for t in self.reader.topics)})")
        self.topics = wanted if wanted is not None else sorted(self.reader.topics)
        self.rate = float(rate)
        self.loop = loop
        self.progress = progress
        self.context = context
        self.node = rclpy.create_node(node_name, context=context, start_parameter_services=False)
        self.publishers = {}
        self.view = view
        self.unpublishable = []                 # topics of a type without a message package here
        for t in self.topics:
            info = self.reader.topics[t]
            if not info.count:
                continue
            profiles = info.offered_qos_profiles
            qos = qos_from_dict(profiles[0] if profiles else {})
            if view is not None:
                view.forward(t, info.type, self.reader.definition(t), latched=qos.durability.name == "TRANSIENT_LOCAL")
            try:
                cls = message_class(info.type)
            except ValueError:
                self.unpublishable.append(t)
                continue
            self.publishers[t] = self.node.create_publisher(cls, t, qos)
        if self.unpublishable:
            print(f"fcp-replay: not republished into ROS (no message package for their type here): "
                  f"{', '.join(self.unpublishable)}" + ("; served by --view" if view is not None else
                                                        "; --view serves them"), file=sys.stderr)
        self._played = list(self.publishers) + (self.unpublishable if view is not None else [])
        counts = [self.reader.topics[t].count for t in self._played]
        self.total = sum(counts)
        if set(self._played) == {t for t, i in self.reader.topics.items() if i.count}:
            self.t_first, self.t_last = self.reader.start_time, self.reader.end_time
        else:
            times = [m.log_time for m in self._first_last()]
            self.t_first, self.t_last = (times[0], times[-1]) if times else (0, 0)
        self.published = 0
        self.lateness_max_s = 0.0

    def _first_last(self):
        first = last = None
        for m in self.reader.messages(topics=list(self._played)):
            if first is None:
                first = m
            last = m
        return [m for m in (first, last) if m is not None]

    def wait_for_subscribers(self, timeout: float, stop: Optional[threading.Event] = None) -> bool:
        """Wait (<= timeout s) until every publisher is matched to at least one subscription, then SETTLE_S more:
        a publisher sees a subscription before that subscription knows the publisher, and a reliable message
        sent in between arrives only with the next heartbeat (~0.4 s late)."""
        stop = stop or threading.Event()
        end = time.monotonic() + timeout
        while time.monotonic() < end and not stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                stop.wait(SETTLE_S)
                return True
            time.sleep(0.02)
        return all(p.get_subscription_count() > 0 for p in self.publishers.values())

    def run(self, stop: Optional[threading.Event] = None) -> int:
        """Publish the recording (again and again with loop) until done or `stop` is set; returns the number
        of messages published."""
        stop = stop or threading.Event()
        duration = max(self.t_last - self.t_first, 0) * 1e-9
        bar = _Progress(duration / self.rate, self.total, enabled=self.progress)
        old_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            self._run(stop, bar)
        finally:
            sys.setswitchinterval(old_interval)
        bar.finish(self.published, self.lateness_max_s)
        return self.published

    def _run(self, stop: threading.Event, bar: "_Progress") -> None:
        # a cyclic garbage collection over the prefetched messages pauses every thread for milliseconds: keep the
        # collector off while playing (nothing here builds reference cycles)
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            self._play(stop, bar)
        finally:
            if gc_was_enabled:
                gc.enable()

    def _play(self, stop: threading.Event, bar: "_Progress") -> None:
        while not stop.is_set():
            t0 = None
            pre = _Prefetch(self.reader, list(self._played), stop)
            pre.wait_ready()
            for m in pre:
                if t0 is None:      # the clock starts when the first message is at hand
                    t0 = time.perf_counter() - (m.log_time - self.t_first) * 1e-9 / self.rate
                target = t0 + (m.log_time - self.t_first) * 1e-9 / self.rate
                if not _sleep_until(target, stop):
                    break
                late = time.perf_counter() - target
                if late > self.lateness_max_s:
                    self.lateness_max_s = late
                pub = self.publishers.get(m.topic)
                if pub is not None:
                    pub.publish(m.data)
                if self.view is not None:
                    self.view.feed(m.topic, m.data, m.log_time)
                self.published += 1
                bar.update(time.perf_counter() - t0, self.published)
            if not self.loop or t0 is None:
                break

    def close(self, linger: float = 0.5) -> None:
        """Keep the publishers `linger` s for reliable delivery of the last messages, then destroy the node."""
        if linger > 0:
            time.sleep(linger)
        self.node.destroy_node()


class _Prefetch:
    """Reads the bag on a thread ahead of playback (bounded queue), so that decompressing a chunk never delays
    a message; iterate it like reader.messages()."""

    _END = object()

    def __init__(self, reader: BagReader, topics: List[str], stop: threading.Event, size: int = PREFETCH):
        self._q: "queue.Queue" = queue.Queue(maxsize=size)
        self._stop = stop
        self._error: Optional[BaseException] = None
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._fill, args=(reader, topics), daemon=True, name="prefetch")
        self._thread.start()

    def _fill(self, reader, topics) -> None:
        high = self._q.maxsize
        low = max(1, high // 4)
        try:
            for m in reader.messages(topics=topics):
                if self._q.qsize() >= high - 1:
                    # read in bursts: wait until the player has used 3/4 of the queue
                    while self._q.qsize() > low and not self._stop.is_set():
                        time.sleep(0.05)
                while not self._stop.is_set():
                    try:
                        self._q.put(m, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if self._stop.is_set():
                    break
        except BaseException as exc:  # noqa: BLE001 - re-raised in the player thread
            self._error = exc
        self._done.set()
        while True:
            try:
                self._q.put(self._END, timeout=0.1)
                return
            except queue.Full:
                if self._stop.is_set():
                    return

    def wait_ready(self, timeout: float = 10.0) -> None:
        """Wait until the queue is full or the whole bag is read (the clock starts after that)."""
        end = time.monotonic() + timeout
        while (not self._done.is_set() and self._q.qsize() < self._q.maxsize - 1
               and not self._stop.is_set() and time.monotonic() < end):
            time.sleep(0.01)

    def __iter__(self):
        while True:
            try:
                m = self._q.get(timeout=0.1)
            except queue.Empty:
                if self._stop.is_set():
                    return
                continue
            if m is self._END:
                if self._error is not None:
                    raise self._error
                return
            yield m


def _sleep_until(target: float, stop: threading.Event) -> bool:
    while True:
        if stop.is_set():
            return False
        left = target - time.perf_counter()
        if left <= 0:
            return True
        if left > SPIN_WAIT_S:
            time.sleep(min(left - SPIN_WAIT_S, MAX_SLEEP_S))


class _Progress:
    """A one-line progress bar on stderr (every 0.1 s on a terminal, every 10 % otherwise)."""

    def __init__(self, duration: float, total: int, enabled: bool = True, width: int = 30):
        self.duration = duration
        self.total = total
        self.enabled = enabled
        self.width = width
        self.tty = sys.stderr.isatty()
        self._last = 0.0
        self._last_decile = -1

    def update(self, elapsed: float, n: int) -> None:
        if not self.enabled:
            return
        frac = min(1.0, elapsed / self.duration) if self.duration > 0 else 1.0
        if self.tty:
            if elapsed - self._last < 0.1:
                return
            self._last = elapsed
            fill = int(frac * self.width)
            sys.stderr.write(f"\r[{'#' * fill}{'.' * (self.width - fill)}] {100 * frac:5.1f}%  "
                             f"{elapsed:7.1f} / {self.duration:.1f} s  {n}/{self.total} msgs")
            sys.stderr.flush()
        else:
            dec = int(frac * 10)
            if dec != self._last_decile:
                self._last_decile = dec
                sys.stderr.write(f"fcp-replay: {100 * frac:3.0f}%  {elapsed:.1f} / {self.duration:.1f} s  "
                                 f"{n}/{self.total} msgs\n")
                sys.stderr.flush()

    def finish(self, n: int, late_max: float = 0.0) -> None:
        if self.enabled:
            sys.stderr.write(("\n" if self.tty else "") + f"fcp-replay: published {n} of {self.total} messages "
                             f"(at most {1e3 * late_max:.2f} ms after their time)\n")
            sys.stderr.flush()


def set_realtime_priority(priority: int) -> bool:
    """SCHED_FIFO with `priority` for this process's threads created from now on (call before rclpy.init so the
    DDS threads inherit it). Returns False, with a warning on stderr, where that is not permitted."""
    import os
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError, AttributeError) as exc:
        print(f"fcp-replay: --realtime-priority {priority} not applied ({exc}); normal scheduling",
              file=sys.stderr)
        return False


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fcp-replay", description="Republish a recorded bag (with /clock) into "
                                                               "the live ROS 2 graph, with its timing and QoS.")
    p.add_argument("bag", help="bag directory (or its .mcap file)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (> 0, default 1)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (default: all)")
    p.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    p.add_argument("--delay", type=float, default=0.0, metavar="SECONDS",
                   help="wait this long after creating the publishers (>= 0, default 0)")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="SECONDS",
                   help="wait up to this long until every publisher has a subscriber (>= 0, default 0)")
    p.add_argument("--linger", type=float, default=0.5, metavar="SECONDS",
                   help="keep the publishers this long after the last message (>= 0, default 0.5)")
    p.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                   help="run with SCHED_FIFO priority N (1..99; needs CAP_SYS_NICE) for timing on a loaded "
                        "machine; default 0 = normal scheduling")
    p.add_argument("--recover", action="store_true", help="replay a truncated bag (recorder killed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--view", nargs="?", const="8765", default=None, metavar="PORT",
                   help="serve the replay over the Foxglove WebSocket protocol on ws://localhost:PORT (default "
                        "8765; 0 = any free port): every recorded topic, /tf included, and the robot scene")
    return p


def main(argv: Optional[List[str]] = None) -> int:
    argv, ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    parser = _parser()
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error(f"--rate {args.rate}: must be > 0 (1 = recorded speed)")
    for name in ("delay", "wait_for_subscribers", "linger"):
        if getattr(args, name) < 0:
            parser.error(f"--{name.replace('_', '-')} {getattr(args, name)}: must be >= 0 seconds")
    if not 0 <= args.realtime_priority <= 99:
        parser.error(f"--realtime-priority {args.realtime_priority}: allowed 0 (off) or 1 .. 99")
    view = None
    if args.view is not None:
        try:
            port = int(args.view)
            if not 0 <= port <= 65535:
                raise ValueError
        except ValueError:
            parser.error(f"--view {args.view}: allowed a port 0 .. 65535 (0 = any free port)")
        import re

        from ..recording.bag import BagReader as _Reader
        from ..viewer.live import LiveView
        try:
            topics = _Reader(args.bag, recover=args.recover).topics
        except BagError as exc:
            print(f"fcp-replay: {exc}", file=sys.stderr)
            return 2
        S = len([t for t in topics if re.fullmatch(r"/?seg\d+/joint_states", t)]) or None
        try:
            # the recording's own metrics/segN/errors are forwarded: no second, JSON channel of the same name
            recorded_errors = any(re.fullmatch(r"/?metrics/(seg\d+|tail)/errors", t) for t in topics)
            view = LiveView(port=port, segments=S, errors=not recorded_errors)
        except Exception as exc:  # noqa: BLE001 - e.g. the port is taken
            print(f"fcp-replay: --view {port}: cannot serve: {exc}", file=sys.stderr)
            return 1
        print(f"fcp-replay: live view on ws://localhost:{view.port}", file=sys.stderr, flush=True)
    if args.realtime_priority:
        set_realtime_priority(args.realtime_priority)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    with node_main.startup_deadline(1):
        rclpy.init(args=["fcp-replay"] + ros_args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    code = 1
    try:
        code = _play(args, view, stop)
    finally:
        # DDS last, its teardown under exit_guard's deadline (node_main.close_rclpy)
        node_main.close_rclpy(code, None if view is None else view.close)
    return code


def _play(args, view, stop: threading.Event) -> int:
    """Play the bag once rclpy is up; the exit code. main() closes the live view."""
    try:
        player = Player(args.bag, rate=args.rate, topics=args.topics, loop=args.loop,
                        recover=args.recover, progress=not args.no_progress, view=view)
    except (TruncatedBagError, CorruptBagError) as exc:
        print(f"fcp-replay: {exc}", file=sys.stderr)
        return EXIT_DAMAGED
    except (BagError, ValueError, OSError) as exc:
        print(f"fcp-replay: {exc}", file=sys.stderr)
        return 2
    if args.wait_for_subscribers > 0:
        if not player.wait_for_subscribers(args.wait_for_subscribers, stop):
            missing = [t for t, p in player.publishers.items() if p.get_subscription_count() == 0]
            player.node.get_logger().warning(f"no subscriber after {args.wait_for_subscribers} s on "
                                             f"{len(missing)} topics (e.g. {missing[:3]}); playing anyway")
    if args.delay > 0:
        stop.wait(args.delay)
    try:
        player.run(stop)
    except CorruptBagError as exc:          # found while reading on: what was before it has been played
        print(f"fcp-replay: {exc}", file=sys.stderr)
        player.close(0.0)
        return EXIT_DAMAGED
    player.close(0.0 if stop.is_set() else args.linger)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""ROS helpers shared by the launcher, the recording tools and the analysis (rclpy is imported only by the
helpers that need it).

- :func:`deserialize` decodes CDR bytes (the class from fcp_common.ros.message_types.message_class).
- :func:`make_executor` builds an rclpy EventsExecutor and gives the process its own SIGINT/SIGTERM handlers back
  (the EventsExecutor of rclpy 7.1 installs C-level handlers that shut the whole context down).
- :class:`SpinThread` spins a node on a daemon thread; :func:`wait_until` polls a condition;
  :func:`split_ros_args` separates a command line from its --ros-args.
"""
import signal
import threading
import time
from typing import Callable, List, Optional

from fcp_common.ros.message_types import message_class


def deserialize(data: bytes, type_name: str):
    """The message of type `type_name` ('pkg/msg/Type') serialized (CDR) in `data`."""
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, message_class(type_name))


def split_ros_args(argv: List[str]):
    """(the command's own arguments, ['--ros-args', ...] or []) of a command line."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def make_executor(kind: str = "events", context=None):
    """An executor for a spin_once loop: 'events' (rclpy.experimental.EventsExecutor, the fast one) or 'single'
    (SingleThreadedExecutor). The process's Python SIGINT/SIGTERM handlers are restored afterwards."""
    if kind not in ("events", "single"):
        raise ValueError(f"executor = {kind!r}: allowed 'events' or 'single'")
    in_main = threading.current_thread() is threading.main_thread()
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if in_main else {}
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor(context=context)
    else:
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=context)
    for s, h in saved.items():
        if h is not None:
            signal.signal(s, h)
    return ex


class SpinThread:
    """Spins one node in its own executor on a daemon thread (spin_once loop) until stop()."""

    def __init__(self, node, executor: str = "events", context=None, name: str = "spin"):
        self.node = node
        self.executor = make_executor(executor, context=context)
        self.executor.add_node(node)
        self._context = context
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.error: Optional[BaseException] = None
        self._thread.start()

    def _run(self) -> None:
        import rclpy
        ctx = self._context
        try:
            while not self._stop.is_set() and rclpy.ok(context=ctx):
                self.executor.spin_once(timeout_sec=0.05)
        except BaseException as exc:  # noqa: BLE001 - reported by stop()
            if rclpy.ok(context=ctx):
                self.error = exc

    def stop(self, timeout: float = 5.0) -> None:
        """Stop spinning and join the thread; re-raises an exception a callback raised."""
        self._stop.set()
        self._thread.join(timeout)
        try:
            self.executor.remove_node(self.node)
        except Exception:  # noqa: BLE001 - the executor may already be shut down with its context
            pass
        try:
            self.executor.shutdown()
        except Exception:  # noqa: BLE001
            pass
        if self.error is not None:
            raise self.error


def wait_until(predicate: Callable[[], bool], timeout: float, period: float = 0.05) -> bool:
    """Poll `predicate` until it is true or `timeout` seconds passed; returns its last value."""
    end = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= end:
            return False
        time.sleep(period)

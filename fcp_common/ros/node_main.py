"""The main() of every node executable: --help, stray arguments, rclpy.init, the spin_once loop, clean exit.

Namespaces: every walk topic is relative (fcp_common.names), so `--ros-args -r __ns:=/robot_a` moves all of a
node's topics, except rclpy's sim-time subscription, which is the absolute /clock. So that the same remapping
moves the clock too, node_main adds `-r /clock:=/robot_a/clock` (clock_remap) when the arguments set a namespace
and do not remap /clock themselves: a robot's nodes then follow its own bridge's clock, and two robots on one
domain do not share one.
"""
import contextlib
import functools
import signal
from typing import List, Optional

from ..errors import ConfigError
from . import exit_guard

# longest time a node executable takes to tear down DDS after its run before it ends anyway (exit_guard)
TEARDOWN_TIMEOUT_S = 20.0
# longest time rclpy.init and making an executable's nodes (DDS participant, publishers, services) may take before
# the process ends anyway (exit_guard): normally well under a second, minutes only when DDS is stuck
STARTUP_TIMEOUT_S = 120.0


@contextlib.contextmanager
def startup_deadline(code: int):
    """DDS start-up under a deadline: if the block (rclpy.init, node creation) has not finished within
    STARTUP_TIMEOUT_S, the process ends with `code` (after faulthandler's dump of where it was stuck: a Fast DDS
    shared-memory port locked by a killed process shows as `regenerate_port`; `rm /dev/shm/fastrtps_*` while no
    ROS 2 process runs clears them). The deadline is taken back when the block ends, however it ends."""
    exit_guard.arm(STARTUP_TIMEOUT_S, code)
    try:
        yield
    finally:
        exit_guard.disarm()


def close_rclpy(code: int, *closers) -> None:
    """The last step of an executable that used rclpy: arm the exit deadline (the process ends with `code`
    within TEARDOWN_TIMEOUT_S even if DDS's teardown hangs, exit_guard), call each of `closers` (None skipped;
    one that raises is reported and the rest still run), then shut rclpy down. Call it once every output is
    written, and only as the last step of an executable's main: the deadline ends the whole process, so what runs
    after it (in a test process: the rest of the tests) is cut short."""
    import sys

    import rclpy
    exit_guard.arm(TEARDOWN_TIMEOUT_S, code)
    for close in closers:
        if close is None:
            continue
        try:
            close()
        except Exception as e:  # noqa: BLE001 - a closer's failure must not keep rclpy up
            print(f"closing {getattr(close, '__qualname__', close)}: {e}", file=sys.stderr)
    if rclpy.ok():
        rclpy.shutdown()


def destroy_on_error(init):
    """Decorator of a Node subclass's __init__: when the construction fails once rclpy has made the node (a
    ConfigError naming a parameter, a plan that cannot be made), the node is destroyed before the error goes on,
    so that no half-built node - its handles in the DDS participant - outlives rclpy.shutdown(). (A clean-clone
    run once saw fcp-planner log such an error and then not exit for 60 s, under the load of the whole suite;
    node_main can only destroy the node make_node returned.) In a node executable a ConfigError ends the process
    instead (node_main, _exit_now): the destruction itself can hang."""
    @functools.wraps(init)
    def wrapper(self, *args, **kwargs):
        try:
            init(self, *args, **kwargs)
        except BaseException as e:
            # a node executable ends on a ConfigError at once, without tearing down DDS (_exit_now)
            if not (_EXECUTABLE["ends_on_config_error"] and isinstance(e, ConfigError)):
                try:
                    self.destroy_node()
                except Exception:  # noqa: BLE001 - rclpy never made it (the error came from Node.__init__ itself)
                    pass
            raise
    return wrapper


# Set by node_main: the process is a node executable, which ends at once on a start-up error (_exit_now).
_EXECUTABLE = {"ends_on_config_error": False}


def _exit_now(code: int) -> None:
    """End a node executable that failed to start, without tearing down DDS: destroying a participant can hang
    in Fast DDS 2.14 while discovery runs - rmw's destroy_participant spins in DomainParticipant::set_listener
    waiting for a discovery callback that waits for a lock the destruction holds (gdb, a clean-clone suite of
    2026-12-24: a planner with a bad scenario, one of nine started at once, spinning for 47 min; the error was
    logged, the process never exited). Nothing is lost: a node that never started has published nothing."""
    import os
    import sys
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:  # noqa: BLE001 - a closed stream
            pass
    os._exit(code)


def install_stop_handlers(callback) -> None:
    """Route SIGINT/SIGTERM to `callback(signum)` (call after creating an EventsExecutor, which installs its own
    handlers); the spin_once loop then ends cleanly."""
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda signum, frame: callback(signum))


def _ros_arg_pairs(argv: List[str]):
    """(flag, value) of every -r/--remap inside --ros-args sections of argv."""
    out = []
    in_ros = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a in ("-r", "--remap") and i + 1 < len(argv):
            out.append((a, argv[i + 1]))
            i += 1
        i += 1
    return out


def namespace_from_args(argv: List[str]) -> Optional[str]:
    """The namespace a global `-r __ns:=NS` (or `--remap __ns:=NS`) in argv sets, None without one (the last one
    counts, as in rcl)."""
    ns = None
    for _, rule in _ros_arg_pairs(argv):
        if rule.startswith("__ns:="):
            ns = rule.split(":=", 1)[1]
    return ns


def clock_remap(argv: List[str]) -> List[str]:
    """argv with `--ros-args -r /clock:=NS/clock` appended when argv sets the namespace NS (not "/") and remaps
    nothing to or from /clock itself (see the module docstring)."""
    from .. import names
    ns = namespace_from_args(argv)
    if ns is None or names.normalize_namespace(ns) == "/":
        return list(argv)
    if any(rule.split(":=", 1)[0] in ("/clock", "clock") for _, rule in _ros_arg_pairs(argv)):
        return list(argv)
    return list(argv) + ["--ros-args", "-r", f"/clock:={names.resolve(names.CLOCK, ns)}"]


def _rcl_text(e: Exception) -> str:
    """rcl's message without its source locations."""
    import re
    text = str(e).replace("failed to initialize rcl: ", "").replace("Failed to parse ROS arguments: ", "")
    return re.sub(r",? at /project/\S+", "", text).strip()


def node_main(argv, command: str, usage_text: str, make_node, exit_config: int = 2, exit_error: int = 1) -> int:
    """The main() of every node executable: --help, refuse stray arguments, rclpy.init, build the node with
    `make_node(argv)` (a ConfigError -> logged, exit_config), drive `node.run(executor)` on an EventsExecutor
    (spin_once loop inside run; SIGINT/SIGTERM routed to node.request_stop), clean up (node.close() if it has
    one), return the exit code. From the end of the run on, the process ends with that code within
    TEARDOWN_TIMEOUT_S even if DDS's teardown hangs (exit_guard)."""
    import sys

    import rclpy
    import rclpy.logging
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    try:
        rest = remove_ros_args(args=argv)[1:]
    except Exception as e:  # noqa: BLE001 - rcl's RCLInvalidROSArgsError: a bad --params-file or --ros-args rule
        print(f"{command}: bad --ros-args: {_rcl_text(e)}\n\n{usage_text}", file=sys.stderr)
        return exit_config
    if any(a in ("-h", "--help") for a in rest):
        print(usage_text)
        return 0
    if rest:
        print(f"{command}: unknown argument(s) {' '.join(rest)}; parameters are given as "
              f"--ros-args -p NAME:=VALUE\n\n{usage_text}", file=sys.stderr)
        return exit_config
    argv = clock_remap(argv)
    with startup_deadline(exit_error):
        try:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as e:  # noqa: BLE001 - rcl's RCLError (a bad --params-file, a malformed --ros-args rule)
            print(f"{command}: bad --ros-args: {_rcl_text(e)}\n\n{usage_text}", file=sys.stderr)
            return exit_config
    node = None
    code = exit_error
    armed = False
    try:
        try:
            _EXECUTABLE["ends_on_config_error"] = True
            with startup_deadline(exit_error):
                node = make_node(argv)
        except ConfigError as e:
            rclpy.logging.get_logger(command.replace("-", "_")).error(f"{command}: {e}")
            _exit_now(exit_config)
        finally:
            _EXECUTABLE["ends_on_config_error"] = False
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        install_stop_handlers(node.request_stop)      # after the executor, which installs its own handlers
        executor.add_node(node)
        try:
            code = node.run(executor)
        except ConfigError as e:
            node.get_logger().error(str(e))
            code = exit_config
        # the run is over (its last status out and acknowledged): if tearing down DDS hangs, the process still
        # ends, with the run's code, TEARDOWN_TIMEOUT_S from now (exit_guard)
        exit_guard.arm(TEARDOWN_TIMEOUT_S, code)
        armed = True
        executor.remove_node(node)
        executor.shutdown()
    finally:
        if not armed:
            exit_guard.arm(TEARDOWN_TIMEOUT_S, code)
        if node is not None:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code

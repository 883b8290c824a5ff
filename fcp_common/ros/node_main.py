"""The main() of every node executable: --help, stray arguments, rclpy.init, the spin_once loop, clean exit."""
import signal

from ..errors import ConfigError


def install_stop_handlers(callback) -> None:
    """Route SIGINT/SIGTERM to `callback(signum)` (call after creating an EventsExecutor, which installs its own
    handlers); the spin_once loop then ends cleanly."""
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda signum, frame: callback(signum))


def node_main(argv, command: str, usage_text: str, make_node, exit_config: int = 2, exit_error: int = 1) -> int:
    """The main() of every node executable: --help, refuse stray arguments, rclpy.init, build the node with
    `make_node(argv)` (a ConfigError -> logged, exit_config), drive `node.run(executor)` on an EventsExecutor
    (spin_once loop inside run; SIGINT/SIGTERM routed to node.request_stop), clean up (node.close() if it has
    one), return the exit code."""
    import sys

    import rclpy
    import rclpy.logging
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    rest = remove_ros_args(args=argv)[1:]
    if any(a in ("-h", "--help") for a in rest):
        print(usage_text)
        return 0
    if rest:
        print(f"{command}: unknown argument(s) {' '.join(rest)}; parameters are given as "
              f"--ros-args -p NAME:=VALUE\n\n{usage_text}", file=sys.stderr)
        return exit_config
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = exit_error
    try:
        try:
            node = make_node(argv)
        except ConfigError as e:
            rclpy.logging.get_logger(command.replace("-", "_")).error(f"{command}: {e}")
            return exit_config
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
        install_stop_handlers(node.request_stop)      # after the executor, which installs its own handlers
        executor.add_node(node)
        try:
            code = node.run(executor)
        except ConfigError as e:
            node.get_logger().error(str(e))
            code = exit_config
        executor.remove_node(node)
        executor.shutdown()
    finally:
        if node is not None:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code

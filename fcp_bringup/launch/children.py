"""fcp-walk's child processes: how a child starts (its own session, SIGTERM when fcp-walk dies), its command
line, its exit described in words, and stopping them all.

A child is `python -c "from fcp_bringup.launch.children import child; child()" PROG --ros-args ...` (ps shows
PROG and its parameters): child() asks the kernel for SIGTERM when fcp-walk dies (even by SIGKILL), exits if that
already happened, then runs the node's main() (or, for `--exec CMD ...`, execs an external command).
"""
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

STOP_GRACE = 8.0                # [s wall] after SIGINT before SIGTERM (the bridge waits <= 2 s for status acks)
KILL_GRACE = 3.0                # [s wall] after SIGTERM before SIGKILL
CHILD_CODE = "from fcp_bringup.launch.children import child; child()"
CHILD_MAINS = {"fcp-planner": "fcp_planner.node", "fcp-sim-bridge": "fcp_sim_bridge.node",
               "fcp-segment": "fcp_segment.node"}
PARENT_ENV = "FCP_WALK_PID"


def child() -> None:
    """Entry point of a child process (see CHILD_CODE)."""
    import ctypes
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))       # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    parent = os.environ.pop(PARENT_ENV, "")
    if parent and os.getppid() != int(parent):
        sys.exit(1)                     # fcp-walk died before prctl: nobody would stop this process
    args = sys.argv[1:]
    if args and args[0] == "--exec":
        os.execvp(args[1], args[1:])
    prog = args[0]
    import importlib
    sys.argv = [prog] + args[1:]
    sys.exit(importlib.import_module(CHILD_MAINS[prog]).main())


@dataclass
class Child:
    """One child process: its names, command line and log file; once started its Popen, exit code and the
    signals sent to it."""
    name: str                  # planner, bridge, seg3
    label: str                 # what a message calls it: "segment 3 (fcp-segment, node seg3)"
    argv: List[str]
    log_path: str
    proc: Optional[subprocess.Popen] = None
    returncode: Optional[int] = None
    signals_sent: List[str] = field(default_factory=list)

    def start(self, env: Dict[str, str]) -> None:
        """Start the process in its own session, stdout and stderr into log_path."""
        log = open(self.log_path, "w")
        env = dict(env, **{PARENT_ENV: str(os.getpid())})
        try:
            self.proc = subprocess.Popen(self.argv, env=env, stdin=subprocess.DEVNULL, stdout=log,
                                         stderr=subprocess.STDOUT, start_new_session=True, close_fds=True)
        finally:
            log.close()

    @property
    def pid(self) -> Optional[int]:
        return self.proc.pid if self.proc is not None else None

    def poll(self) -> Optional[int]:
        """The exit code (negative: killed by that signal), None while it runs or before it started."""
        if self.proc is None:
            return None
        if self.returncode is None:
            self.returncode = self.proc.poll()
        return self.returncode

    def alive(self) -> bool:
        return self.proc is not None and self.poll() is None

    def signal(self, sig: int) -> None:
        """Signal the child's process group (its own session), while the child is not reaped."""
        if not self.alive():
            return
        self.signals_sent.append(signal.Signals(sig).name)
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def log_tail(self, lines: int = 12) -> str:
        """The last `lines` lines of the child's log ("" when unreadable)."""
        try:
            with open(self.log_path, errors="replace") as f:
                text = f.read().splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


def describe_exit(code: Optional[int]) -> str:
    """An exit code in words: "exited with code 3", "was killed by SIGKILL (exit code -9)", "is still running"."""
    if code is None:
        return "is still running"
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name} (exit code {code})"
        except ValueError:
            return f"was killed by signal {-code} (exit code {code})"
    return f"exited with code {code}"


def node_argv(prog: str, ros_args: List[str]) -> List[str]:
    """The command line of a child running the node PROG (a key of CHILD_MAINS) with these ROS arguments."""
    return [sys.executable, "-c", CHILD_CODE, prog, "--ros-args"] + ros_args


def command_argv(cmd: List[str], ros_args: List[str]) -> List[str]:
    """The command line of a child exec'ing the external command `cmd` with these ROS arguments appended."""
    return [sys.executable, "-c", CHILD_CODE, "--exec"] + list(cmd) + ["--ros-args"] + ros_args


def ros_param(name: str, value) -> List[str]:
    """-p name:=value with ROS parameter syntax (bool lower case, lists as YAML)."""
    if isinstance(value, bool):
        v = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        v = "[" + ", ".join(repr(float(x)) if isinstance(x, float) else str(int(x)) for x in value) + "]"
    elif isinstance(value, float):
        v = repr(float(value))
    else:
        v = str(value)
    return ["-p", f"{name}:={v}"]


def stop_children(children: List[Child], spin=None, stop_grace: float = STOP_GRACE,
                  kill_grace: float = KILL_GRACE) -> None:
    """SIGINT every live child's group, SIGTERM after stop_grace, SIGKILL after kill_grace more; reap all.
    `spin(timeout)` is called while waiting (keeps in-process nodes serviced)."""
    def wait(deadline: float) -> bool:
        while time.monotonic() < deadline:
            if not any(c.alive() for c in children):
                return True
            if spin is not None:
                spin(0.05)
            else:
                time.sleep(0.05)
        return not any(c.alive() for c in children)

    for c in children:
        c.signal(signal.SIGINT)
    if not wait(time.monotonic() + stop_grace):
        for c in children:
            c.signal(signal.SIGTERM)
        if not wait(time.monotonic() + kill_grace):
            for c in children:
                c.signal(signal.SIGKILL)
    for c in children:
        if c.proc is not None:
            try:
                c.proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:     # not expected after SIGKILL; never leave it unreaped silently
                os.killpg(c.proc.pid, signal.SIGKILL)
                c.proc.wait()
            c.returncode = c.proc.returncode

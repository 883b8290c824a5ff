"""A deadline for a process's exit: `arm(seconds, code)` makes the process end with `code` that many seconds
later if it has not ended by itself.

Why: a node that has finished (its last status published and acknowledged, its outputs closed) still tears down
DDS on its way out (rclpy destroys the node, rmw_fastrtps the domain participant with the process's last node),
and Fast DDS 2.14's participant destruction can hang when discovery traffic arrives meanwhile
(`DomainParticipant::set_listener` waiting for a discovery callback that waits for a lock the destruction holds:
node_main._exit_now). A clean-clone suite of 2026-12-24 saw the bridge of test_trust log its orderly end and then
not exit for 180 s, while the scripted segments and a rogue ended around it. The hang is in C++ called from
Python, which may keep the GIL all along, so a Python thread or signal handler cannot be relied on to end it:
the deadline is a POSIX timer (timer_create, SIGEV_THREAD) whose C thread calls libc's `_exit(code)` itself,
without Python. Just before it, faulthandler writes every thread's Python stack to stderr, so that a hang is
seen and can be told apart.

The same deadline guards DDS start-up (node_main.startup_deadline): a clean-clone suite of 2026-12-25 saw a
bridge block for 6+ min inside Fast DDS's shared-memory transport while its node was created
(`SharedMemManager::Port::regenerate_port`, waiting on a port mutex left locked in /dev/shm by a killed process),
before any of the project's own timeouts could run. `disarm` takes back every armed deadline once the start-up is
through.

Linux (glibc) only, as the ROS 2 wheels this project runs on; `arm` returns False and does nothing where the
timer cannot be made.
"""
import ctypes
import ctypes.util
import faulthandler
import sys

_SIGEV_THREAD = 2
_CLOCK_MONOTONIC = 1
_timers = []          # the armed timers (ctypes objects kept alive with the process)


class _SigevThread(ctypes.Structure):
    _fields_ = [("function", ctypes.c_void_p), ("attribute", ctypes.c_void_p)]


class _SigevUnion(ctypes.Union):
    _fields_ = [("_pad", ctypes.c_int * 12), ("thread", _SigevThread)]


class _Sigevent(ctypes.Structure):
    """struct sigevent of glibc on Linux (64 bytes on LP64)."""
    _fields_ = [("sigev_value", ctypes.c_void_p), ("sigev_signo", ctypes.c_int), ("sigev_notify", ctypes.c_int),
                ("_sigev_un", _SigevUnion)]


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


def arm(seconds: float, code: int) -> bool:
    """End the process with exit status `code` (0..255) after `seconds` (> 0) unless it has ended before; the
    Python stacks of all threads go to stderr one second earlier (or at once for seconds <= 1). True when armed."""
    if not 0 <= int(code) <= 255 or not seconds > 0:
        raise ValueError(f"arm({seconds}, {code}): seconds must be > 0 and code 0 .. 255")
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        exit_fn = ctypes.cast(libc._exit, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return False
    ev = _Sigevent()
    ev.sigev_notify = _SIGEV_THREAD
    ev.sigev_value = int(code)              # union sigval: its int member, as _exit reads its argument
    ev._sigev_un.thread.function = exit_fn
    timer = ctypes.c_void_p()
    if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(ev), ctypes.byref(timer)) != 0:
        return False
    whole = int(seconds)
    spec = _Itimerspec(it_value=_Timespec(whole, int(round((seconds - whole) * 1e9))))
    if libc.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
        return False
    _timers.append((libc, timer, ev))
    try:
        faulthandler.dump_traceback_later(max(0.001, seconds - 1.0), exit=False, file=sys.stderr)
    except (RuntimeError, ValueError, OSError):      # no usable stderr: the deadline alone
        pass
    return True


def disarm() -> None:
    """Take back every deadline armed so far (and its pending stack dump): the process ends by itself again."""
    faulthandler.cancel_dump_traceback_later()
    while _timers:
        libc, timer, _ev = _timers.pop()
        libc.timer_delete(timer)

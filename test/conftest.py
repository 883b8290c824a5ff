"""Shared pytest fixtures.

ros_env  an environment (dict) for child processes with a ROS_DOMAIN_ID of its own (1 .. 100) and
         ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The domain is reserved with an exclusive lock file for the test's
         duration, so that concurrent test runs on this machine (other pytest sessions, xdist workers) never share
         one. The test process's own os.environ is not changed: pass the dict as env= to subprocesses.
spawn    start a child process in its own session (process group); at the end of the test every group still
         alive is sent SIGTERM, then SIGKILL after 5 s, so no test leaves a process behind.
python   the interpreter running the tests (the project's venv).
"""
import errno
import fcntl
import itertools
import os
import signal
import subprocess
import sys
import tempfile
import time

import pytest

DOMAIN_MIN, DOMAIN_MAX = 1, 100
_LOCK_DIR = os.path.join(tempfile.gettempdir(), "fcp_walker_ros_domains")
_counter = itertools.count()


def _reserve_domain():
    """(domain id, open lock file): the first free id, starting from a pid-derived offset so that sessions
    started together try different ids first."""
    os.makedirs(_LOCK_DIR, exist_ok=True)
    n = DOMAIN_MAX - DOMAIN_MIN + 1
    start = (os.getpid() * 7 + next(_counter)) % n
    for k in range(n):
        dom = DOMAIN_MIN + (start + k) % n
        f = open(os.path.join(_LOCK_DIR, f"{dom}.lock"), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            f.close()
            if e.errno in (errno.EAGAIN, errno.EACCES):
                continue
            raise
        return dom, f
    raise RuntimeError(f"no free ROS domain in {DOMAIN_MIN} .. {DOMAIN_MAX} (all locked in {_LOCK_DIR})")


@pytest.fixture
def ros_env():
    """Environment for ROS child processes: a reserved ROS_DOMAIN_ID and localhost-only discovery."""
    dom, lock = _reserve_domain()
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(dom)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)       # deprecated; would override the discovery range
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    try:
        yield env
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


@pytest.fixture
def spawn():
    """spawn(args, env=..., **popen_kwargs) -> Popen (stdout/stderr piped as text unless given). Children are
    started in their own session and cleaned up at the end of the test."""
    procs = []

    def _spawn(args, **kw):
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        kw.setdefault("text", True)
        kw.setdefault("start_new_session", True)
        p = subprocess.Popen(args, **kw)
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        if p.poll() is None:
            _signal_group(p, signal.SIGTERM)
    deadline = time.monotonic() + 5.0
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _signal_group(p, signal.SIGKILL)
            p.wait()
        for stream in (p.stdout, p.stderr):
            if stream is not None:
                stream.close()


def _signal_group(p, sig) -> None:
    """Signal the process group the child leads (start_new_session), else the child alone."""
    try:
        os.killpg(p.pid, sig)
    except (ProcessLookupError, PermissionError):
        try:
            p.send_signal(sig)
        except ProcessLookupError:
            pass


@pytest.fixture
def python():
    """The interpreter running the tests (the project's venv)."""
    return sys.executable

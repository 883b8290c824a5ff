"""Shared pytest fixtures.

ros_env  an environment (dict) for child processes with a ROS_DOMAIN_ID of its own (1 .. 100) and
         ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The domain is reserved with an exclusive lock file for the test's
         duration, so that concurrent test runs on this machine (other pytest sessions, xdist workers) never share
         one. The test process's own os.environ is not changed: pass the dict as env= to subprocesses.
spawn    start a child process in its own session (process group); at the end of the test every group still
         alive is sent SIGTERM, then SIGKILL after 5 s, so no test leaves a process behind.
python   the interpreter running the tests (the project's venv).
"""
import fcp_common.numerics  # noqa: F401, I001  - before numpy: the BLAS kernel of the walks' processes
import os
import signal
import subprocess
import sys
import time

import pytest

from fcp_bringup.launch.domains import isolated_env, release_domain, reserve_domain

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture
def ros_env():
    """Environment for ROS child processes: a reserved ROS_DOMAIN_ID and localhost-only discovery."""
    dom, lock = reserve_domain()
    env = isolated_env(dom)
    env["PYTHONUNBUFFERED"] = "1"
    # the tree under test first: the venv's editable install maps fcp_* to the tree it was installed from, so a
    # console script (fcp-walk: launcher, recorder, metrics) run for another checkout sharing the venv would run
    # that tree's code, while its `python -c` children import the working directory's
    env["PYTHONPATH"] = os.pathsep.join([ROOT] + [p for p in [env.get("PYTHONPATH")] if p])
    try:
        yield env
    finally:
        release_domain(lock)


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

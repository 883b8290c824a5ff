"""ROS domain reservation: every fcp-walk run and every test takes a ROS_DOMAIN_ID of its own, held with an
exclusive lock file in a shared folder, so that concurrent runs on one machine never share a graph."""
import errno
import fcntl
import itertools
import os
import tempfile

DOMAIN_MIN, DOMAIN_MAX = 1, 100
LOCK_DIR = os.path.join(tempfile.gettempdir(), "fcp_walker_ros_domains")
_counter = itertools.count()


class NoFreeDomain(RuntimeError):
    pass


def reserve_domain():
    """(domain id, open lock file): the first free id of DOMAIN_MIN .. DOMAIN_MAX, starting from a pid-derived
    offset so that processes started together try different ids first. Release with release_domain(file)."""
    os.makedirs(LOCK_DIR, exist_ok=True)
    n = DOMAIN_MAX - DOMAIN_MIN + 1
    start = (os.getpid() * 7 + next(_counter) * 13) % n
    for k in range(n):
        dom = DOMAIN_MIN + (start + k) % n
        f = open(os.path.join(LOCK_DIR, f"{dom}.lock"), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            f.close()
            if e.errno in (errno.EAGAIN, errno.EACCES):
                continue
            raise
        return dom, f
    raise NoFreeDomain(f"no free ROS domain in {DOMAIN_MIN} .. {DOMAIN_MAX} (all locked in {LOCK_DIR}); "
                       "set ROS_DOMAIN_ID")


def release_domain(f) -> None:
    fcntl.flock(f, fcntl.LOCK_UN)
    f.close()


def isolated_env(dom: int, base=None) -> dict:
    """A copy of the environment for ROS processes on domain `dom` with localhost-only discovery."""
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(dom)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)       # deprecated; would override the discovery range
    env.pop("ROS_STATIC_PEERS", None)
    return env

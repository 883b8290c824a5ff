"""The ROS environment of a walk: its domain (given, or reserved with fcp_bringup.launch.domains) and the
variables every child process and fcp-walk itself run with."""
import os
from typing import Dict, Optional

from . import discovery, domains
from .options import UsageError


def reserve_domain():
    """(domain id, open lock file), see fcp_bringup.launch.domains; UsageError when every domain is taken."""
    try:
        return domains.reserve_domain()
    except domains.NoFreeDomain as e:
        raise UsageError(str(e)) from None


def ros_environment(env: Dict[str, str]):
    """(env for the children and this process, domain id, lock file or None): $ROS_DOMAIN_ID of `env` when set
    (UsageError when it is not 0 .. 232), else a reserved domain; localhost-only discovery (with_discovery then
    sets the run's discovery), unbuffered output."""
    lock = None
    raw = env.get("ROS_DOMAIN_ID", "").strip()
    if raw:
        try:
            dom = int(raw)
        except ValueError:
            raise UsageError(f"ROS_DOMAIN_ID = {raw!r} is not an integer: allowed 0 .. 232") from None
        if not 0 <= dom <= 232:
            raise UsageError(f"ROS_DOMAIN_ID = {dom} is out of range: allowed 0 .. 232")
    else:
        dom, lock = reserve_domain()
    env = domains.isolated_env(dom, env)
    env["PYTHONUNBUFFERED"] = "1"
    return env, dom, lock


def with_discovery(env: Dict[str, str], domain: int, mode: str, server=None, super_client: bool = False,
                   transport: Optional[str] = None):
    """`env` with the discovery set-up `mode` (fcp_bringup.launch.discovery): for "server" the run's server, and
    super_client for a process that must see the whole graph (fcp-walk's monitor and recorder); transport "udp"
    (UDPv4 only), "shm" (Fast DDS's default: shared memory + UDPv4) or None (as `env` says)."""
    out = discovery.discovery_env(mode, env, domain, server=server if mode == "server" else None,
                                  super_client=super_client and mode == "server", udp_only=transport == "udp")
    if transport == "shm":
        out["FASTDDS_BUILTIN_TRANSPORTS"] = "DEFAULT"     # shared memory + UDPv4, whatever the caller's env had
    return out


def apply_to_this_process(env: Dict[str, str]) -> None:
    """Make this process's own ROS participants (monitor, recorder) use `env`'s domain and discovery."""
    for k in discovery.DISCOVERY_VARS + ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "FASTDDS_BUILTIN_TRANSPORTS"):
        if k in env:
            os.environ[k] = env[k]
        else:
            os.environ.pop(k, None)

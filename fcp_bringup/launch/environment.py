"""The ROS environment of a walk: its domain (given, or reserved with fcp_bringup.launch.domains) and the
variables every child process and fcp-walk itself run with."""
from typing import Dict

from . import domains
from .options import UsageError


def reserve_domain():
    """(domain id, open lock file), see fcp_bringup.launch.domains; UsageError when every domain is taken."""
    try:
        return domains.reserve_domain()
    except domains.NoFreeDomain as e:
        raise UsageError(str(e)) from None


def ros_environment(env: Dict[str, str]):
    """(env for the children and this process, domain id, lock file or None): $ROS_DOMAIN_ID of `env` when set
    (UsageError when it is not 0 .. 232), else a reserved domain; localhost-only discovery, unbuffered output."""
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

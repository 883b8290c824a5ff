"""Segments on other hosts, for real on this machine: fcp-walk, the planner, the bridge and the recorder in one
Linux network namespace, the segments in two others, joined by veth pairs on a Linux bridge (scripts/netns.sh),
DDS over UDPv4 only (no shared memory) and a discovery server on the first namespace's veth address. Lockstep
makes the walk exact: its recorded ground truth equals the one-host run's tick for tick.

Skipped, with the reason printed, where network namespaces cannot be made (not root, no iproute2)."""
import fcntl
import os
import shutil
import subprocess
import sys

import pytest
from geometry_msgs.msg import PoseArray
from rclpy.serialization import deserialize_message

from fcp_bringup.recording.bag import BagReader
from fcp_common import names

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NETNS_SH = os.path.join(ROOT, "scripts", "netns.sh")
WRAPPER = os.path.join(ROOT, "test", "fixtures", "netns_segment.sh")
FCP_WALK = os.path.join(os.path.dirname(sys.executable), "fcp-walk")
NET = os.environ.get("FCPNS_NET", "10.213.7")
WALK = ["--segments", "3", "--scenario", "straight", "--duration", "6", "--no-video"]


def _why_not():
    if os.geteuid() != 0:
        return "not root: network namespaces need CAP_NET_ADMIN"
    if not shutil.which("ip"):
        return "no `ip` (iproute2)"
    probe = f"fcpprobe{os.getpid()}"
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode:
        return "cannot create a network namespace: " + r.stderr.strip()
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


# The namespaces, bridge and addresses of netns.sh are the machine's, one set for everybody: a second test run
# on this machine (another pytest session) waits for this lock instead of tearing them down under the first one
# (seen: two clean-clone suites at once, "Cannot open network namespace fcpns1").
LOCK = "/tmp/fcp_walker_netns.lock"


@pytest.fixture(scope="module")
def namespaces():
    why = _why_not()
    if why:
        print(f"\nSKIP test_netns: {why}")
        pytest.skip(why)
    with open(LOCK, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)          # released when the file closes, or by the kernel on a crash
        r = subprocess.run(["bash", NETNS_SH, "up", "3"], capture_output=True, text=True)
        if r.returncode:
            print(f"\nSKIP test_netns: netns.sh up 3 failed: {r.stderr.strip()}")
            pytest.skip("netns.sh up 3 failed: " + r.stderr.strip())
        try:
            yield ["fcpns1", "fcpns2", "fcpns3"]
        finally:
            subprocess.run(["bash", NETNS_SH, "down"], capture_output=True, text=True)
            left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
            assert "fcpns" not in left, f"namespaces left after netns.sh down: {left}"


def ground_truth(out_dir):
    """{stamp [ns]: ((x, y, z, qx, qy, qz, qw) of every body)} of a recording's /ground_truth/bodies."""
    got = {}
    for m in BagReader(str(out_dir)).messages([names.GROUND_TRUTH_BODIES]):
        msg = deserialize_message(m.data, PoseArray)
        t = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        got[t] = tuple((p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                        p.orientation.z, p.orientation.w) for p in msg.poses)
    return got


def test_segments_in_other_namespaces_walk_exactly_as_on_one_host(namespaces, ros_env, tmp_path):
    one = subprocess.run([FCP_WALK] + WALK + ["--out", str(tmp_path / "one")], env=ros_env, capture_output=True,
                         text=True, timeout=600)
    assert one.returncode == 0, one.stderr[-3000:]
    log = tmp_path / "segments.log"
    env = dict(ros_env, FASTDDS_BUILTIN_TRANSPORTS="UDPv4", FCP_WALK_SEGMENT_CMD=f"bash {WRAPPER}",
               FCP_PYTHON=sys.executable, FCP_NETNS_LOG=str(log))
    multi = subprocess.run(["ip", "netns", "exec", namespaces[0], FCP_WALK] + WALK
                           + ["--out", str(tmp_path / "multi"), "--discovery-address", f"{NET}.1"],
                           env=env, capture_output=True, text=True, timeout=600)
    assert multi.returncode == 0, multi.stderr[-3000:]
    assert f"discovery server {NET}.1:" in multi.stderr
    # the segments really ran in the other two namespaces
    placed = sorted(tuple(line.split()) for line in log.read_text().splitlines())
    assert placed == [("1", "fcpns3"), ("2", "fcpns2"), ("3", "fcpns3")]
    # every process of the multi-host run on UDPv4 (the caller's FASTDDS_BUILTIN_TRANSPORTS), not shared memory
    assert BagReader(str(tmp_path / "multi")).fcp_meta()["transport"] == "UDPv4"
    for run in ("one", "multi"):        # measured figures for the README (pytest -s shows them)
        t = BagReader(str(tmp_path / run)).fcp_meta()["launcher_timings"]
        print(f"\ntest_netns: {run} host(s): first tick {t['start_up_s']:.1f} s after fcp-walk started")
    a, b = ground_truth(tmp_path / "one"), ground_truth(tmp_path / "multi")
    ticks = round(6.0 / names.CONTROL_DT)
    assert len(a) >= ticks and len(b) >= ticks
    common = sorted(set(a) & set(b))
    assert len(common) >= ticks
    for t in common:
        assert a[t] == b[t], f"ground truth differs at sim time {t * 1e-9:.4f} s"

"""Discovery for big robots (fcp_bringup.launch.discovery, fcp-walk's default --discovery server): 40 bare rclpy
processes in a ring, like 40 segments, all match their neighbours with a discovery server; two runs with their
own servers on the same ROS domain do not see each other; what a plain client and a super client of the server
see of the graph (why fcp-walk's monitor and recorder are super clients). Real processes; the only wall-clock bound
is a generous time-out for the whole ring (FCP_RING_TIMEOUT, default 120 s)."""
import os
import signal
import subprocess
import sys
import time

import pytest
from fixtures.ring import TIMEOUT, Roles, _assert_full, _describe, _recv, run_ring

from fcp_bringup.launch import discovery
from fcp_bringup.launch.discovery import DiscoveryError, DiscoveryServer, discovery_env


@pytest.fixture
def domain():
    from fcp_bringup.launch.domains import release_domain, reserve_domain
    dom, lock = reserve_domain()
    yield dom
    release_domain(lock)


def test_ring40_with_a_discovery_server_every_neighbour_pair_matches(domain):
    res = run_ring(40, "server", domain, steady=0.5)
    print(f"\nserver ring 40: full match {res['t_match']} s, data {res['t_data']} s; " + _describe(res)[:200])
    _assert_full(res)
    assert len(res["matched"]) == 40 and len(res["data"]) == 40


def test_two_servers_on_one_domain_keep_runs_apart(domain):
    """Same domain id, same topic name, two servers: each listener gets only its own run's messages."""
    r = Roles()
    try:
        with DiscoveryServer("127.0.0.1") as sa, DiscoveryServer("127.0.0.1") as sb:
            ea = discovery_env("server", None, domain, server=sa)
            eb = discovery_env("server", None, domain, server=sb)
            r.start(ea, "talk", "/iso/chatter", "A")
            la = r.start(ea, "listen", "/iso/chatter", "A")
            r.start(eb, "talk", "/iso/chatter", "B")
            lb = r.start(eb, "listen", "/iso/chatter", "B")
            assert r.wait_for(lambda: _recv(r, la) and _recv(r, lb), TIMEOUT), f"no delivery: {r.last}"
            r.pump(3.0)                                   # time for any cross-talk to show up
            assert _recv(r, la) == {"A"} and _recv(r, lb) == {"B"}, (r.last[la], r.last[lb])
            assert r.last[la]["pub_count"] == 1 and r.last[lb]["pub_count"] == 1
    finally:
        r.stop()


def test_a_super_client_sees_the_whole_graph_a_plain_client_only_its_own_topics(domain):
    r = Roles()
    try:
        with DiscoveryServer("127.0.0.1") as s:
            env = discovery_env("server", None, domain, server=s)
            r.start(env, "talk", "/g/chatter", "t")
            lis = r.start(env, "listen", "/g/chatter", "l")
            plain = r.start(env, "monitor", "/g/chatter", "plain")
            sup = r.start(discovery_env("server", None, domain, server=s, super_client=True), "monitor",
                          "/g/chatter", "super")
            assert r.wait_for(lambda: _recv(r, lis) and r.last[sup]
                              and r.last[sup]["graph"]["count_publishers"] == 1, TIMEOUT), f"no delivery: {r.last}"
            r.pump(2.0)
            gs, gp, gl = r.last[sup]["graph"], r.last[plain]["graph"], r.last[lis]["graph"]
            assert gs["publishers_info"] == ["talk_t"] and gs["subscriptions_info"] == ["listen_l"], gs
            assert gl["publishers_info"] == ["talk_t"], gl       # a client sees the endpoints of its own topics
            assert gp["count_publishers"] == 0, gp               # ... and nothing of the others
    finally:
        r.stop()


def test_discovery_env_modes_and_errors():
    base = {"ROS_LOCALHOST_ONLY": "1", "ROS_STATIC_PEERS": "x", "PATH": "/bin"}
    e = discovery_env("localhost", base, 7)
    assert e["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and e["ROS_DOMAIN_ID"] == "7"
    assert "ROS_LOCALHOST_ONLY" not in e and "ROS_STATIC_PEERS" not in e and e["PATH"] == "/bin"
    e = discovery_env("server", base, 7, server="127.0.0.1:11888", super_client=True)
    assert e["ROS_DISCOVERY_SERVER"] == "127.0.0.1:11888" and e["ROS_SUPER_CLIENT"] == "TRUE"
    assert e["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    for kw, msg in [(dict(mode="nearby"), "allowed localhost, subnet, server"),
                    (dict(mode="server"), "needs server="),
                    (dict(mode="server", server="localhost"), "is not HOST:PORT"),
                    (dict(mode="localhost", server="127.0.0.1:1"), "only used with mode 'server'"),
                    (dict(mode="subnet", domain=300), "out of range")]:
        kw.setdefault("domain", 7)
        with pytest.raises(DiscoveryError, match=msg):
            discovery_env(kw.pop("mode"), base, **kw)


def test_the_walk_s_transport_reaches_the_environment(tmp_path):
    """fcp-walk --transport: udp -> UDPv4 only, shm -> Fast DDS's default, whatever the caller's environment said;
    not given -> as the environment says."""
    from fcp_bringup.launch.environment import with_discovery
    from fcp_bringup.launch.options import parse_args
    base = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "PATH": "/bin"}
    assert with_discovery(base, 7, "subnet", transport="udp")["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    assert with_discovery(base, 7, "subnet", transport="shm")["FASTDDS_BUILTIN_TRANSPORTS"] == "DEFAULT"
    e = with_discovery({}, 7, "server", server="127.0.0.1:11888", transport="udp")
    assert e["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4" and e["ROS_DISCOVERY_SERVER"] == "127.0.0.1:11888"
    argv = ["--segments", "3", "--scenario", "straight", "--out", str(tmp_path)]
    assert with_discovery(base, 7, "subnet")["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    assert "FASTDDS_BUILTIN_TRANSPORTS" not in with_discovery({}, 7, "subnet")
    assert parse_args(argv).transport is None
    assert parse_args(argv + ["--transport", "udp"]).transport == "udp"


def test_the_server_dies_with_the_process_that_started_it(tmp_path):
    """A killed owner (SIGKILL: no clean-up code runs) leaves no discovery server behind."""
    code = ("import sys, time\nfrom fcp_bringup.launch.discovery import DiscoveryServer\n"
            "s = DiscoveryServer('127.0.0.1').start()\nprint(s.proc.pid, flush=True)\ntime.sleep(60)\n")
    owner = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(owner.stdout.readline())
        os.kill(pid, 0)                                     # the server runs
        owner.send_signal(signal.SIGKILL)
        owner.wait(timeout=10)
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    finally:
        if owner.poll() is None:
            owner.kill()
        owner.stdout.close()
    assert discovery.find_server_executable().endswith("fast-discovery-server")

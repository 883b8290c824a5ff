"""What one DDS message costs on this machine, apart from any controller or physics (issue 13's accounting):

    .venv/bin/python benchmarks/bench_delivery.py --out runs/bench [--rate 200] [--seconds 10] [--readers 1 2 4]

For each reader count N, one publisher process publishes a segment's sensor_msgs/JointState (8 joints and 2 feet,
as /segN/joint_states) at RATE Hz for SECONDS, with the walk's lockstep QoS, to N subscriber processes (each an rclpy
node on the EventsExecutor in a spin_once loop, like a segment). Every process is a plain rclpy process on its own
ROS domain with localhost discovery and Fast DDS's default transports (shared memory + UDPv4), or UDPv4 only with
--transport udp. CPU time (user + system, psutil) over the publishing window, less each process's CPU over 2 s of
idling before it (matched, nothing sent), gives, per message: the publisher's CPU a publication (building the
Python message included), a subscriber's CPU a delivery, and all processes' CPU a message. Prints a table and
writes DIR/bench_delivery.json. Absolute figures move with the machine's hour; compare them within one run.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import psutil

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from fcp_bringup.launch.domains import isolated_env, release_domain, reserve_domain  # noqa: E402

TOPIC = "bench/joint_states"
CHILD = r"""
import sys, time
import rclpy
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from fcp_common import names
from fcp_common.ros import walk_msgs
from fcp_common.ros.qos import LOCKSTEP_QOS, LOCKSTEP_READER_QOS
role, rate, seconds, readers = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
rclpy.init()
node = rclpy.create_node("bench_" + role)
ex = EventsExecutor()
ex.add_node(node)
if role == "pub":
    pub = node.create_publisher(JointState, "%s", LOCKSTEP_QOS)
    while pub.get_subscription_count() < readers:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(1.0)
    print("start", flush=True)
    t_idle = time.monotonic() + 2.0               # idle: every process matched, nothing sent (the baseline)
    while time.monotonic() < t_idle:
        ex.spin_once(timeout_sec=max(0.0, t_idle - time.monotonic()))
    print("go", flush=True)
    jn = names.segment_joint_names(3) + ["seg3_R_foot", "seg3_L_foot"]
    period, t0, k = 1.0 / rate, time.monotonic(), 0
    while k < rate * seconds:
        pub.publish(walk_msgs.joint_state_msg(jn, [0.1 * k] * len(jn), s=3, t_ns=k * 20833333))
        k += 1
        while time.monotonic() < t0 + k * period:
            ex.spin_once(timeout_sec=max(0.0, t0 + k * period - time.monotonic()))
    print("done", k, flush=True)
    time.sleep(1.0)
else:
    got = [0]
    node.create_subscription(JointState, "%s", lambda m: got.__setitem__(0, got[0] + 1), LOCKSTEP_READER_QOS)
    while True:
        ex.spin_once(timeout_sec=0.05)
        if got[0] >= rate * seconds:
            break
    print("got", got[0], flush=True)
""" % (TOPIC, TOPIC)


def cpu(p: psutil.Process) -> float:
    t = p.cpu_times()
    return t.user + t.system


def run(readers: int, rate: float, seconds: float, transport: str) -> dict:
    dom, lock = reserve_domain()
    env = isolated_env(dom)
    if transport == "udp":
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    try:
        subs = [subprocess.Popen([sys.executable, "-c", CHILD, "sub", str(rate), str(seconds), str(readers)],
                                 env=env, stdout=subprocess.PIPE, text=True) for _ in range(readers)]
        pub = subprocess.Popen([sys.executable, "-c", CHILD, "pub", str(rate), str(seconds), str(readers)],
                               env=env, stdout=subprocess.PIPE, text=True)
        assert pub.stdout.readline().strip() == "start"
        procs = [psutil.Process(p.pid) for p in [pub] + subs]
        ci, wi = [cpu(p) for p in procs], time.monotonic()
        assert pub.stdout.readline().strip() == "go"
        c0, w0 = [cpu(p) for p in procs], time.monotonic()
        line = pub.stdout.readline().split()
        c1, w1 = [cpu(p) for p in procs], time.monotonic()
        n = int(line[1])
        got = [int(s.stdout.readline().split()[1]) for s in subs]
        for p in [pub] + subs:
            p.wait(30)
    finally:
        release_domain(lock)
    idle = [(b - a) / (w0 - wi) for a, b in zip(ci, c0)]           # CPU seconds a second, nothing sent
    d = [b - a - r * (w1 - w0) for a, b, r in zip(c0, c1, idle)]   # the traffic's CPU, the baseline taken off
    return {"readers": readers, "messages": n, "delivered": got, "wall_s": round(w1 - w0, 3),
            "publisher_us_per_publication": round(1e6 * d[0] / n, 1),
            "subscriber_us_per_delivery": round(1e6 * sum(d[1:]) / max(1, sum(got)), 1),
            "all_us_per_message": round(1e6 * sum(d) / n, 1),
            "idle_core_pct": [round(100 * r, 2) for r in idle]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/bench")
    ap.add_argument("--rate", type=float, default=200.0, help="publications a second (1 .. 5000, default 200)")
    ap.add_argument("--seconds", type=float, default=10.0, help="publishing window (1 .. 600 s, default 10)")
    ap.add_argument("--readers", type=int, nargs="+", default=[1, 2, 4], help="subscriber counts (1 .. 16)")
    ap.add_argument("--transport", choices=("default", "udp"), default="default")
    a = ap.parse_args(argv)
    if not 1 <= a.rate <= 5000 or not 1 <= a.seconds <= 600 or not all(1 <= r <= 16 for r in a.readers):
        print("bench_delivery: --rate must be in 1 .. 5000, --seconds in 1 .. 600, --readers in 1 .. 16",
              file=sys.stderr)
        return 2
    rows = []
    for r in a.readers:
        row = run(r, a.rate, a.seconds, a.transport)
        rows.append(row)
        print(f"readers {r}: {row['messages']} messages, delivered {row['delivered']}; CPU a publication "
              f"{row['publisher_us_per_publication']} us, a delivery {row['subscriber_us_per_delivery']} us, "
              f"all processes a message {row['all_us_per_message']} us (idle: {row['idle_core_pct']} % of a core)",
              flush=True)
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "bench_delivery.json")
    with open(path, "w") as f:
        json.dump({"benchmark": "bench_delivery", "rate_hz": a.rate, "seconds": a.seconds, "transport": a.transport,
                   "cpus": os.cpu_count(), "load_average_start": list(os.getloadavg()), "rows": rows}, f, indent=1)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

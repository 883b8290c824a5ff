"""A synthetic walk with known errors, for testing recording, replay and metrics without the simulator.

``python -m fcp_bringup.synthetic publish --report FILE [--ticks N] [--rate HZ] [--subscribers N] [--recorders M]``
publishes, with the real topic names and types of DESIGN.md section 3:

- ``/plan/trajectory`` (latched): f = straight line along +x at z = BODY_Z, u in [0, U_END], sampled every DU;
- ``/plan/contact_points`` (latched): C_i = (CP_SPACING i, +-CP_Y, 0), i = 1..N_CP (odd i left, even right);
- per tick k (sim time k DT): ``/clock``, ``/ground_truth/bodies``, ``/ground_truth/feet``, ``/segN/gait``;
  ``/bridge/status`` every STATUS_EVERY ticks (JSON with tick, sim_time, falls = 1 from FALL_TICK on);
  ``/seg1/imu`` best effort every IMU_EVERY ticks; and a topic created half-way, ``LATE_TOPIC``, to exercise the
  recorder's discovery of new topics.

Body s at tick k: x = X0 - (s - 1) PITCH + V k DT, y = Y_OFFSET s (1 + (k mod 2)), z = BODY_Z, yaw = YAW_DEG s,
roll = ROLL_DEG s; so its position error is |y|, its orientation error YAW_DEG s and its tilt ROLL_DEG s, while
0 <= x <= U_END (on f). Each leg cycles with period CYCLE ticks: stance (mode 4) for STANCE ticks, then modes
1, 2, 3; left legs are half a cycle later. A foot lands LANDING_OFFSET s (in x) from its CP and then slides
SLIP_PER_TICK s per tick in y during stance. :func:`expected_metrics` gives the exact expected numbers.

``python -m fcp_bringup.synthetic probe --bag BAG --out FILE [--timeout S]`` subscribes to every topic of BAG
with its recorded QoS and writes, for each message received, topic, receive time [ns] and a SHA-1 of the bytes
(JSON lines); used to check a replay.
"""
import argparse
import hashlib
import json
import math
import signal
import sys
import threading
import time
from typing import Dict, List, Optional

from fcp_common import names

S = 3
DT = 0.01               # s, control period (stamp = tick * DT)
U_END = 2.0             # m
DU = 0.02               # m, trajectory sample spacing
BODY_Z = 0.22           # m
PITCH = 0.4             # m
X0 = 0.6025             # m, head x at tick 0 (the tail starts behind u = 0; no sample exactly on 0 or U_END)
V = 0.5                 # m/s
Y_OFFSET = 0.01         # m, per segment index
YAW_DEG = 1.0           # deg, per segment index
ROLL_DEG = 0.5          # deg, per segment index
CP_SPACING = 0.1        # m
CP_Y = 0.36             # m
N_CP = 30
CYCLE = 40              # ticks
STANCE = 24             # ticks in mode 4 at the start of a cycle; then 6 x mode 1, 4 x mode 2, 6 x mode 3
LANDING_OFFSET = 0.004  # m, per segment index
SLIP_PER_TICK = 0.0001  # m per tick, per segment index
STATUS_EVERY = 10
IMU_EVERY = 5
FALL_TICK = 150
LATE_TOPIC = "/synthetic/late"


def body_pose(s: int, k: int):
    """(x, y, z), (qx, qy, qz, qw) of body s at tick k."""
    x = X0 - (s - 1) * PITCH + V * k * DT
    y = Y_OFFSET * s * (1 + (k % 2))
    yaw, roll = math.radians(YAW_DEG * s), math.radians(ROLL_DEG * s)
    # q = qz(yaw) * qx(roll)
    cz, sz, cx, sx = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    q = (cz * sx, sz * sx, sz * cx, cz * cx)
    return (x, y, BODY_Z), q


def leg_phase(side: str, k: int) -> int:
    return (k + (CYCLE // 2 if side == "L" else 0)) % CYCLE


def leg_mode(side: str, k: int) -> int:
    p = leg_phase(side, k)
    if p < STANCE:
        return 4
    if p < STANCE + 6:
        return 1
    if p < STANCE + 10:
        return 2
    return 3


def leg_cp(s: int, side: str, k: int) -> int:
    """The CP (1-based) the leg stands on in the stance phase containing tick k."""
    cycle = (k + (CYCLE // 2 if side == "L" else 0)) // CYCLE
    c = 2 * cycle + (1 if side == "L" else 2) + 2 * (S - s)
    return max(1, min(N_CP, c))


def cp_position(i: int):
    return (CP_SPACING * i, CP_Y if i % 2 else -CP_Y, 0.0)


def foot_position(s: int, side: str, k: int):
    """Ground truth of the foot: on its CP + landing offset + slip during stance; 0.1 m up in swing."""
    cp = cp_position(leg_cp(s, side, k))
    p = leg_phase(side, k)
    if leg_mode(side, k) == 4:
        return (cp[0] + LANDING_OFFSET * s, cp[1] + SLIP_PER_TICK * s * p, cp[2])
    return (cp[0], cp[1], 0.1)


def expected_metrics(ticks: int) -> dict:
    """The exact metrics of a synthetic walk of `ticks` ticks (computed from the definitions, not the code)."""
    per = {}
    for s in range(1, S + 1):
        ys = []
        for k in range(ticks):
            (x, y, _), _ = body_pose(s, k)
            if 0.0 <= x <= U_END:
                ys.append(y)
        per[str(s)] = {"position_error_mean_m": sum(ys) / len(ys), "position_error_max_m": max(ys),
                       "orientation_error_mean_deg": YAW_DEG * s, "orientation_error_max_deg": YAW_DEG * s,
                       "tilt_mean_deg": ROLL_DEG * s, "tilt_max_deg": ROLL_DEG * s}
    steps = 0
    for s in range(1, S + 1):
        for side in ("R", "L"):
            steps += sum(1 for k in range(1, ticks) if leg_mode(side, k - 1) == 3 and leg_mode(side, k) == 4)
    slip = 0.0
    for s in range(1, S + 1):
        for side in ("R", "L"):
            start = None
            for k in range(ticks):
                if leg_mode(side, k) == 4:
                    if start is None:
                        start = foot_position(s, side, k)
                    f = foot_position(s, side, k)
                    slip = max(slip, math.dist(f, start))
                else:
                    start = None
    landing = [LANDING_OFFSET * s for s in range(1, S + 1) for side in ("R", "L")
               for k in range(1, ticks) if leg_mode(side, k - 1) == 3 and leg_mode(side, k) == 4]
    head_x = body_pose(1, ticks - 1)[0][0]
    tail_x = body_pose(S, ticks - 1)[0][0]
    return {"per_segment": per, "falls": 1 if ticks > FALL_TICK else 0, "u_end": U_END,
            "u_reached": {"head": head_x, "tail": tail_x},
            "feet": {"steps": steps, "cp_landing_error_mean_m": sum(landing) / len(landing),
                     "cp_landing_error_max_m": max(landing), "stance_slip_max_m": slip}}


# --- the publisher process ------------------------------------------------------------------------------------
def publish(ticks: int, rate: float, subscribers: int, report: str, wait_timeout: float = 20.0,
            recorders: int = 1) -> int:
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Pose, PoseArray, PoseStamped
    from nav_msgs.msg import Path
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Int32MultiArray, MultiArrayDimension, String

    from .metrics import is_metric_topic

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    signal.signal(signal.SIGINT, lambda *a: stop.set())
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("synthetic_walk", start_parameter_services=False)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    stream = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    pubs = {
        names.PLAN_TRAJECTORY: node.create_publisher(Path, names.PLAN_TRAJECTORY, latched),
        names.PLAN_CONTACT_POINTS: node.create_publisher(PoseArray, names.PLAN_CONTACT_POINTS, latched),
        names.CLOCK: node.create_publisher(Clock, names.CLOCK, stream),
        names.GROUND_TRUTH_BODIES: node.create_publisher(PoseArray, names.GROUND_TRUTH_BODIES, stream),
        names.GROUND_TRUTH_FEET: node.create_publisher(PoseArray, names.GROUND_TRUTH_FEET, stream),
        names.BRIDGE_STATUS: node.create_publisher(String, names.BRIDGE_STATUS, stream),
        names.imu(1): node.create_publisher(Imu, names.imu(1), best_effort),
    }
    for s in range(1, S + 1):
        pubs[names.gait(s)] = node.create_publisher(Int32MultiArray, names.gait(s), stream)
    counts: Dict[str, int] = {t: 0 for t in pubs}

    def send(topic, msg):
        pubs[topic].publish(msg)
        counts[topic] += 1

    def wait_matched(topics) -> bool:
        end = time.monotonic() + wait_timeout
        while time.monotonic() < end and not stop.is_set():
            if all(pubs[t].get_subscription_count() >= (max(subscribers, recorders) if is_metric_topic(t)
                                                         else recorders) for t in topics):
                return True
            time.sleep(0.02)
        return False

    def stamp(k):
        ns = int(round(k * DT * 1e9))
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    path = Path()
    path.header.frame_id = names.WORLD_FRAME
    n = int(round(U_END / DU)) + 1
    for j in range(n):
        ps = PoseStamped()
        ps.header.frame_id = names.WORLD_FRAME
        ps.pose.position.x = j * DU
        ps.pose.position.z = BODY_Z
        ps.pose.orientation.w = 1.0
        path.poses.append(ps)
    cps = PoseArray()
    cps.header.frame_id = names.WORLD_FRAME
    for i in range(1, N_CP + 1):
        p = Pose()
        p.position.x, p.position.y, p.position.z = cp_position(i)
        p.orientation.w = 1.0
        cps.poses.append(p)

    ok = wait_matched([t for t in pubs])
    if not ok:
        print(f"synthetic: subscribers not matched after {wait_timeout} s", file=sys.stderr)
    send(names.PLAN_TRAJECTORY, path)
    send(names.PLAN_CONTACT_POINTS, cps)
    t0 = time.perf_counter()
    late_pub = None
    for k in range(ticks):
        if stop.is_set():
            break
        if k == ticks // 2 and late_pub is None:
            late_pub = pubs[LATE_TOPIC] = node.create_publisher(String, LATE_TOPIC, stream)
            counts[LATE_TOPIC] = 0
            wait_matched([LATE_TOPIC])
            t0 = time.perf_counter() - k / rate
        target = t0 + k / rate
        while time.perf_counter() < target:
            time.sleep(max(0.0, min(0.002, target - time.perf_counter())))
        st = stamp(k)
        send(names.CLOCK, Clock(clock=st))
        bodies = PoseArray()
        bodies.header.frame_id = names.WORLD_FRAME
        bodies.header.stamp = st
        for s in range(1, S + 1):
            (x, y, z), (qx, qy, qz, qw) = body_pose(s, k)
            p = Pose()
            p.position.x, p.position.y, p.position.z = x, y, z
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = qx, qy, qz, qw
            bodies.poses.append(p)
        send(names.GROUND_TRUTH_BODIES, bodies)
        feet = PoseArray()
        feet.header.frame_id = names.WORLD_FRAME
        feet.header.stamp = st
        for s in range(1, S + 1):
            for side in ("R", "L"):
                p = Pose()
                p.position.x, p.position.y, p.position.z = foot_position(s, side, k)
                p.orientation.w = 1.0
                feet.poses.append(p)
        send(names.GROUND_TRUTH_FEET, feet)
        for s in range(1, S + 1):
            g = Int32MultiArray()
            g.layout.dim = [MultiArrayDimension(label=names.GAIT_TICK_LABEL, size=k, stride=0)]
            mr, ml = leg_mode("R", k), leg_mode("L", k)
            g.data = [mr, leg_cp(s, "R", k) if mr == 4 else -1, ml, leg_cp(s, "L", k) if ml == 4 else -1]
            send(names.gait(s), g)
        if k % STATUS_EVERY == 0:
            send(names.BRIDGE_STATUS, String(data=json.dumps(
                {"tick": k, "sim_time": k * DT, "state": "running", "falls": 1 if k >= FALL_TICK else 0})))
        if k % IMU_EVERY == 0:
            imu = Imu()
            imu.header.stamp = st
            imu.header.frame_id = names.body_frame(1)
            imu.orientation.w = 1.0
            send(names.imu(1), imu)
        if late_pub is not None:
            send(LATE_TOPIC, String(data=f"tick {k}"))
    time.sleep(0.5)             # reliable delivery of the last messages
    with open(report, "w", encoding="utf-8") as f:
        json.dump({"published": counts, "ticks": ticks, "interrupted": stop.is_set()}, f)
    node.destroy_node()
    rclpy.shutdown()
    return 0


# --- the probe process ----------------------------------------------------------------------------------------
def probe(bag: str, out: str, timeout: float, expect: Optional[int], realtime_priority: int = 0) -> int:
    import rclpy

    from .bag import BagReader, qos_from_dict
    from .rosutil import make_executor, message_class, raw_subscription

    if realtime_priority:
        from .replay import set_realtime_priority
        set_realtime_priority(realtime_priority)      # the DDS receive threads inherit it: exact receive times
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    signal.signal(signal.SIGINT, lambda *a: stop.set())
    reader = BagReader(bag)
    total = expect if expect is not None else reader.message_count
    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("replay_probe", start_parameter_services=False)
    got: List[tuple] = []
    for t, info in reader.topics.items():
        if not info.count:
            continue
        qos = qos_from_dict(info.offered_qos_profiles[0] if info.offered_qos_profiles else {}, default_depth=1000)
        raw_subscription(node, message_class(info.type), t, qos,
                         lambda data, mi, _t=t: got.append(
                             (_t, int(mi.get("received_timestamp") or time.time_ns()),
                              hashlib.sha1(bytes(data)).hexdigest())))
    ex = make_executor("events")
    ex.add_node(node)
    print("probe ready", flush=True)
    end = time.monotonic() + timeout
    while not stop.is_set() and time.monotonic() < end and len(got) < total:
        ex.spin_once(timeout_sec=0.05)
    with open(out, "w", encoding="utf-8") as f:
        for t, ns, h in got:
            f.write(json.dumps({"topic": t, "recv": ns, "sha1": h}) + "\n")
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="python -m fcp_bringup.synthetic")
    sub = p.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("publish", help="publish the synthetic walk")
    a.add_argument("--ticks", type=int, default=300)
    a.add_argument("--rate", type=float, default=100.0, help="ticks per wall second")
    a.add_argument("--subscribers", type=int, default=1,
                   help="before publishing, wait for this many subscribers on every metric topic")
    a.add_argument("--recorders", type=int, default=1,
                   help="... and for this many on every topic (also the one that appears half-way)")
    a.add_argument("--report", required=True, help="JSON file: messages published per topic")
    b = sub.add_parser("probe", help="subscribe to a bag's topics and log what arrives")
    b.add_argument("--bag", required=True)
    b.add_argument("--out", required=True)
    b.add_argument("--timeout", type=float, default=60.0)
    b.add_argument("--expect", type=int, help="exit after this many messages (default: the bag's count)")
    b.add_argument("--realtime-priority", type=int, default=0, help="SCHED_FIFO priority (0 = off)")
    args = p.parse_args(argv)
    if args.cmd == "publish":
        if args.ticks < 2 or not args.rate > 0:
            p.error("--ticks must be >= 2 and --rate > 0")
        return publish(args.ticks, args.rate, args.subscribers, args.report, recorders=args.recorders)
    return probe(args.bag, args.out, args.timeout, args.expect, args.realtime_priority)


if __name__ == "__main__":
    sys.exit(main())

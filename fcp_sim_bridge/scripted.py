"""`python -m fcp_sim_bridge.scripted`: a scripted stand-in for segment nodes, for tests and benchmarks.

One process answers the bridge for the segments it is given: for every /segN/joint_states of tick k it publishes
/segN/joint_commands stamped k (the same stamp) with the joint targets of the script and a gait (walk_msgs.command_msg;
--gait, by default both legs SWING_UP with no CP, which anchors no spring):
    q*(t) = q_0 + A sin(2 pi t / T) for the joint --wave-joint (t = k * control_dt from the stamp), q_0 elsewhere,
where q_0 are the positions of the first joint states received (the initial posture). With --log FILE it writes,
at exit, every joint state it received as JSON {"segments": {N: {"stamp_ns": [...], "position": [[...]], ...}}}
(floats in repr form: bit-exact). With --hold-until-file PATH it answers nothing until PATH exists (the joint
states received meanwhile are answered then, in order): a test can make the lockstep bridge wait at tick 0 until
something else is ready. It exits when the bridge's status (/diagnostics) reports a final state (done, error,
stopped), when the bridge's publishers it knows of (status, joint states) disappear, or on SIGINT/SIGTERM.
"""
import argparse
import json
import math
import os
import signal
import sys
from typing import Dict

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from fcp_common import names
from fcp_common.ros import node_main, walk_msgs
from fcp_common.ros.qos import LATCHED_QOS, LOCKSTEP_QOS, SENSOR_QOS

FINAL_STATES = ("done", "error", "stopped")


class ScriptedSegments(Node):
    def __init__(self, segments, wave_joint: str = "", amplitude: float = 0.0, period: float = 1.0,
                 gait=(names.SWING_UP, -1, names.SWING_UP, -1), hold_until_file: str = ""):
        super().__init__("scripted_segments")
        self.hold_until_file = hold_until_file    # answer nothing until this file exists
        self._held = []                           # (s, joint states) received while holding
        self.gait = [int(v) for v in gait]        # [mode_R, cp_R, mode_L, cp_L] of every command
        self.segments = list(segments)
        self.wave_joint, self.amplitude, self.period = wave_joint, amplitude, period
        self.q0: Dict[int, Dict[str, float]] = {}
        self.log: Dict[int, dict] = {s: {"stamp_ns": [], "position": [], "velocity": [], "effort": []}
                                     for s in self.segments}
        self.final = None
        # the answer of a tick, as a segment node sends it to the bridge (the catalogue's QoS)
        self.pub = {s: self.create_publisher(JointState, names.joint_commands(s), LOCKSTEP_QOS) for s in self.segments}
        self.subs = [self.create_subscription(JointState, names.joint_states(s),
                                              lambda m, s=s: self._on_state(s, m), SENSOR_QOS) for s in self.segments]
        self.sub_status = self.create_subscription(DiagnosticArray, names.BRIDGE_STATUS, self._on_status,
                                                   LATCHED_QOS)

    def _on_status(self, msg: DiagnosticArray) -> None:
        d = walk_msgs.bridge_status(msg)
        if d is None:
            return
        if d.get("state") in FINAL_STATES:
            self.final = d

    def release(self) -> None:
        """Stop holding once the hold file exists: answer what came meanwhile, in order."""
        if self.hold_until_file and os.path.exists(self.hold_until_file):
            self.hold_until_file = ""
            held, self._held = self._held, []
            for s, msg in held:
                self._on_state(s, msg)

    def _on_state(self, s: int, msg: JointState) -> None:
        if self.hold_until_file:
            self._held.append((s, msg))
            return
        t_ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        jn = names.segment_joint_names(s)          # the joints (the message also names the feet, for contacts)
        idx = [list(msg.name).index(n) for n in jn]
        if s not in self.q0:
            self.q0[s] = {n: msg.position[i] for n, i in zip(jn, idx)}
        lg = self.log[s]
        lg["stamp_ns"].append(t_ns)
        lg["position"].append([msg.position[i] for i in idx])
        lg["velocity"].append([msg.velocity[i] for i in idx])
        lg["effort"].append([msg.effort[i] for i in idx])
        t = t_ns * 1e-9
        q = []
        for n in jn:
            v = self.q0[s][n]
            if n == self.wave_joint:
                v += self.amplitude * math.sin(2.0 * math.pi * t / self.period)
            q.append(v)
        self.pub[s].publish(walk_msgs.command_msg(s, jn, q, self.gait, t_ns))


def main(argv=None) -> int:
    from rclpy.utilities import remove_ros_args
    argv = list(sys.argv if argv is None else argv)
    ap = argparse.ArgumentParser(prog="python -m fcp_sim_bridge.scripted", description=__doc__.split("\n\n")[0])
    ap.add_argument("--segments", required=True, help="comma-separated segment indices to answer for, e.g. 1,2,3")
    ap.add_argument("--wave-joint", default="", help="joint name to move by A sin(2 pi t / T)")
    ap.add_argument("--amplitude", type=float, default=0.0, help="A [rad]")
    ap.add_argument("--period", type=float, default=1.0, help="T [s]")
    ap.add_argument("--gait", default=f"{names.SWING_UP},-1,{names.SWING_UP},-1",
                    help="MODE_R,CP_R,MODE_L,CP_L: the gait of every command (default: both legs SWING_UP, no CP)")
    ap.add_argument("--log", default="", help="write the received joint states to this JSON file at exit")
    ap.add_argument("--hold-until-file", default="", help="answer nothing until this file exists")
    args = ap.parse_args(remove_ros_args(args=argv)[1:])
    segs = [int(a) for a in args.segments.split(",") if a.strip()]
    stop = []
    with node_main.startup_deadline(1):
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        node = ScriptedSegments(segs, args.wave_joint, args.amplitude, args.period,
                                [int(v) for v in args.gait.split(",")], args.hold_until_file)
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor()
    for sg in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sg, lambda signum, frame: stop.append(signum))
    ex.add_node(node)
    seen_bridge = False
    try:
        while not stop and node.final is None:
            ex.spin_once(timeout_sec=0.05)
            node.release()
            # the bridge gone without a final status (killed, or gone before this node had discovered its status
            # writer, whose latched final status is then lost: a 1.5 s real-time walk under load): stop too. Any of
            # its writers this node reads counts, and so does a joint state received.
            alive = node.count_publishers(names.BRIDGE_STATUS) > 0 or any(
                node.count_publishers(names.joint_states(s)) > 0 for s in node.segments)
            if alive or any(node.log[s]["stamp_ns"] for s in node.segments):
                seen_bridge = True
            if seen_bridge and not alive:
                break
    finally:
        if args.log:
            with open(args.log, "w") as f:
                json.dump({"final": node.final, "segments": {str(s): v for s, v in node.log.items()}}, f)
        # DDS last, under exit_guard's deadline (node_main.close_rclpy)
        node_main.close_rclpy(0, ex.shutdown, node.destroy_node)
    return 0


if __name__ == "__main__":
    sys.exit(main())

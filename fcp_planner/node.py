"""`fcp-planner`: the planner node (DESIGN.md sections 1 and 3).

    fcp-planner --ros-args -p scenario:=NAME -p num_segments:=S [-p robot_file:=PATH] [-p use_sim_time:=true]

Loads config/scenarios/NAME.yaml (or a path), makes the plan with fcp_planner.plan.make_plan for the robot of
config/robot.yaml with S segments, publishes it once, latched (reliable, transient_local, depth 1), and then
stays up (latched data lives with its publisher) until SIGINT/SIGTERM:

  /plan/contact_points  geometry_msgs/PoseArray, frame `world`: poses[i-1] = C_i, orientation = Sigma_{C_i}
                        (eq. 8-10; the rotation of plan.cp_frames[i-1])
  /plan/trajectory      nav_msgs/Path, frame `world`: one pose per sample of f(u), uniform in u from 0 to u_end;
                        orientation = body_rotation(tangent): x axis along the tangent, y axis horizontal
  /plan/initial_u       std_msgs/Float64MultiArray: data[s-1] = u(s, 0) for s = 1..S (eq. 16), the schedule the
                        launcher hands to the segment nodes; layout.dim[0] = ("segment", S, 1)

Stamps are 0 (the plan does not depend on time). A bad scenario file or a plan that breaks an assumption of the
paper is reported on the ROS logger with the file, the CP indices and the assumption, and the node exits with
code 2 before publishing anything. Exit codes: 0 stopped by SIGINT/SIGTERM, 2 bad parameter / scenario / plan,
1 anything else.
"""
import sys
from typing import Optional

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from fcp_segment import names, ros_common
from fcp_segment.robot import ConfigError, load_robot
from fcp_segment.ros_common import LATCHED_QOS, Param
from fcp_segment.trajectory import body_rotation
from fcp_segment.transforms import matrix_to_quat

from .plan import Plan, PlanError, make_plan
from .scenario import load_scenario

EXIT_OK, EXIT_ERROR, EXIT_CONFIG = 0, 1, 2
NODE_NAME = "planner"
SUMMARY = ("The planner of fcp_walker: makes the trajectory f(u) and the CP plan of a scenario and publishes them "
           "latched on " + ", ".join((names.PLAN_CONTACT_POINTS, names.PLAN_TRAJECTORY, names.PLAN_INITIAL_U))
           + ".")
INITIAL_U_LABEL = "segment"

PARAMS = (
    Param("scenario", str, "straight", "scenario name (config/scenarios/NAME.yaml) or path to a scenario YAML"),
    Param("num_segments", int, 10, "number of segments S", (names.MIN_SEGMENTS, names.MAX_SEGMENTS)),
    Param("robot_file", str, "", "robot description YAML; '' = config/robot.yaml"),
)


# --- messages (pure functions of the plan; also used by the tests) ------------------------------------------------
def contact_points_msg(plan: Plan) -> PoseArray:
    """/plan/contact_points: poses[i-1] = ^G T_{C_i} (position C_i, orientation Sigma_{C_i})."""
    msg = PoseArray()
    msg.header.frame_id = names.WORLD_FRAME
    msg.poses = [ros_common.pose_msg(np.asarray(T, dtype=float)) for T in plan.cp_frames]
    return msg


def trajectory_msg(plan: Plan) -> Path:
    """/plan/trajectory: one PoseStamped per sample of f, orientation = body_rotation(tangent)."""
    traj = plan.trajectory
    msg = Path()
    msg.header.frame_id = names.WORLD_FRAME
    poses = []
    for p, t in zip(traj.positions, traj.tangents):
        ps = PoseStamped()
        ps.header.frame_id = names.WORLD_FRAME
        ps.pose = ros_common.pq_msg(p, matrix_to_quat(body_rotation(t)))
        poses.append(ps)
    msg.poses = poses
    return msg


def initial_u_msg(plan: Plan) -> Float64MultiArray:
    """/plan/initial_u: data[s-1] = u(s, 0)."""
    u0 = [float(u) for u in plan.u0]
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=INITIAL_U_LABEL, size=len(u0), stride=1)]
    msg.data = u0
    return msg


def load_plan(scenario: str, segments: int, robot_file: str = "") -> Plan:
    """The plan of a scenario (name or path) for S segments. Raises ConfigError (a PlanError for a plan that breaks
    an assumption) whose message starts with the scenario file."""
    robot = load_robot(robot_file or None, segments=segments)
    scn = load_scenario(scenario)
    try:
        return make_plan(robot, scn)
    except PlanError as e:
        raise PlanError(f"scenario {scn.source}: plan refused for S = {segments}: {e}") from None
    except ConfigError as e:
        msg = str(e)
        raise ConfigError(msg if msg.startswith("scenario ") else f"scenario {scn.source}: {msg}") from None


class PlannerNode(Node):
    """Declares the parameters, makes the plan and publishes it latched. Raises ConfigError / PlanError."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.params = ros_common.declare_all(self, PARAMS)
        pv = self.params
        if not pv["scenario"]:
            raise ConfigError("parameter scenario is empty: give a scenario name (e.g. straight) or a path")
        self.plan = load_plan(pv["scenario"], pv["num_segments"], pv["robot_file"])
        self.pub_cps = self.create_publisher(PoseArray, names.PLAN_CONTACT_POINTS, LATCHED_QOS)
        self.pub_traj = self.create_publisher(Path, names.PLAN_TRAJECTORY, LATCHED_QOS)
        self.pub_u0 = self.create_publisher(Float64MultiArray, names.PLAN_INITIAL_U, LATCHED_QOS)
        self.pub_cps.publish(contact_points_msg(self.plan))
        self.pub_traj.publish(trajectory_msg(self.plan))
        self.pub_u0.publish(initial_u_msg(self.plan))
        self._stop_signal: Optional[int] = None
        p = self.plan
        self.get_logger().info(
            f"scenario {p.scenario.name} ({p.scenario.source}), S = {p.segments}: {len(p.cps)} CPs, "
            f"{len(p.trajectory.positions)} samples of f on [0, {p.trajectory.u_end:g}] m, "
            f"u(s, 0) = {p.u0[0]:g} .. {p.u0[-1]:g} m, tail reaches u_end after {p.tail_time():.1f} s of sim time")

    def request_stop(self, signum: int) -> None:
        self._stop_signal = signum

    def run(self, executor) -> int:
        while self._stop_signal is None and rclpy.ok(context=self.context):
            executor.spin_once(timeout_sec=0.2)
        self.get_logger().info("stopped" + (f" by signal {self._stop_signal}" if self._stop_signal else ""))
        return EXIT_OK


def usage() -> str:
    return ros_common.usage("fcp-planner", SUMMARY, PARAMS, [
        "  use_sim_time       optional (the plan carries no time)",
        "Exit codes: 0 stopped by SIGINT/SIGTERM, 2 bad parameter, scenario or plan, 1 anything else."])


def main(argv=None) -> int:
    return ros_common.node_main(argv, "fcp-planner", usage(), lambda args: PlannerNode(),
                                exit_config=EXIT_CONFIG, exit_error=EXIT_ERROR)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()

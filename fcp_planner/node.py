"""`fcp-planner`: the planner node (docs/DESIGN.md sections 1 and 3).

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
  /plan/terrain         std_msgs/String: the scenario's terrain block as JSON (the bridge builds the ground from it)
  /plan/initial_bodies  geometry_msgs/PoseArray, frame `world`: poses[s-1] = ^W T_{B_s} at t = 0
  /plan/initial_joints  sensor_msgs/JointState: every joint's angle at t = 0 (the bridge's initial configuration)
  /plan/initial_cps     std_msgs/Int32MultiArray: [right_1, left_1, right_2, ...] the CP under each foot at t = 0
  /plan/schedule        std_msgs/Float64MultiArray: [delta_u, u_end] (eq. 16; where f ends), labelled in the layout

Stamps are 0 (the plan does not depend on time). A bad scenario file or a plan that breaks an assumption of the
paper is reported on the ROS logger with the file, the CP indices and the assumption, and the node exits with
code 2 before publishing anything. Exit codes: 0 stopped by SIGINT/SIGTERM, 2 bad parameter / scenario / plan,
1 anything else.
"""
import sys
from typing import Optional

import rclpy
from rclpy.node import Node

from fcp_common import names
from fcp_common.errors import ConfigError
from fcp_common.robot import load_robot
from fcp_common.ros import catalogue, node_main, params, plan_msgs
from fcp_common.ros.params import Param
from fcp_common.scenario import load_scenario
from fcp_common.trajectory import body_rotation

from .plan import Plan, PlanError, make_plan

EXIT_OK, EXIT_ERROR, EXIT_CONFIG = 0, 1, 2
NODE_NAME = "planner"
SUMMARY = ("The planner of fcp_walker: makes the trajectory f(u) and the CP plan of a scenario and publishes them "
           "latched on " + ", ".join(t.name for t in catalogue.plan_topics()) + ".")

PARAMS = (
    Param("scenario", str, "straight", "scenario name (config/scenarios/NAME.yaml) or path to a scenario YAML"),
    Param("num_segments", int, 10, "number of segments S", (names.MIN_SEGMENTS, names.MAX_SEGMENTS)),
    Param("robot_file", str, "", "robot description YAML; '' = config/robot.yaml"),
)


# --- messages (pure functions of the plan; the encoding lives in fcp_common.ros.plan_msgs) --------------------
def plan_messages(plan: Plan) -> dict:
    """{topic: message} of everything the planner publishes latched."""
    traj = plan.trajectory
    return {names.PLAN_CONTACT_POINTS: plan_msgs.contact_points_msg(plan.cp_frames),
            names.PLAN_TRAJECTORY: plan_msgs.trajectory_msg(traj.positions, [body_rotation(t) for t in traj.tangents]),
            names.PLAN_INITIAL_U: plan_msgs.initial_u_msg(plan.u0),
            names.PLAN_TERRAIN: plan_msgs.terrain_msg(plan.scenario.terrain),
            names.PLAN_INITIAL_BODIES: plan_msgs.initial_bodies_msg(plan.initial_body_poses()),
            names.PLAN_INITIAL_JOINTS: plan_msgs.initial_joints_msg(plan.initial_joint_positions()),
            names.PLAN_INITIAL_CPS: plan_msgs.initial_cps_msg(plan.initial_cp),
            names.PLAN_SCHEDULE: plan_msgs.schedule_msg(plan.scenario.du, plan.scenario.u_end)}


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

    @node_main.destroy_on_error
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **params.NODE_OPTIONS, **kwargs)
        self.params = params.declare_all(self, PARAMS)
        pv = self.params
        if not pv["scenario"]:
            raise ConfigError("parameter scenario is empty: give a scenario name (e.g. straight) or a path")
        self.plan = load_plan(pv["scenario"], pv["num_segments"], pv["robot_file"])
        self.pubs = {}
        for topic, msg in plan_messages(self.plan).items():
            entry = catalogue.topic(topic)
            self.pubs[topic] = self.create_publisher(entry.type, topic, entry.qos)
            self.pubs[topic].publish(msg)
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
    return params.usage("fcp-planner", SUMMARY, PARAMS, [
        "  use_sim_time       optional (the plan carries no time)",
        "Exit codes: 0 stopped by SIGINT/SIGTERM, 2 bad parameter, scenario or plan, 1 anything else."])


def main(argv=None) -> int:
    return node_main.node_main(argv, "fcp-planner", usage(), lambda args: PlannerNode(),
                                exit_config=EXIT_CONFIG, exit_error=EXIT_ERROR)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()

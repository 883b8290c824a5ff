"""`fcp-sim-bridge`: the pybullet bridge node (docs/DESIGN.md sections 3 and 4).

Publishes (every tick k, stamp = k * control_dt of sim time; topic names from fcp_common.names):
  /clock                       rosgraph_msgs/Clock
  /robot_description           std_msgs/String, transient_local (latched): the URDF (urdf.description_urdf)
  /segN/joint_states           sensor_msgs/JointState, names.segment_joint_names(N), effort = motor torque [N m],
                               then the feet names.foot_names(N), effort = normal contact force [N]
  /seg1/imu                    sensor_msgs/Imu, frame names.IMU_FRAME: orientation in world, angular velocity and
                               proper acceleration in the head body frame
  /seg1/perception, /seg2/perception  sensor_msgs/PointCloud2 in segN_body: the CPs ahead of the head's legs
                               (assumption 5, fcp_common.perception): x, y, z and the CP index; empty
                               without a plan
  /ground_truth/bodies, /ground_truth/feet, /ground_truth/contacts   geometry_msgs/PoseArray (world)
  /diagnostics                 diagnostic_msgs/DiagnosticArray, transient_local: the status (state, tick,
                               sim_time, falls, error ...) as KeyValues of one DiagnosticStatus "fcp_sim_bridge"
Subscribes:
  /segN/joint_commands         sensor_msgs/JointState: target positions by name, then the segment's gait
                               [mode_R, cp_R, mode_L, cp_L] as names.gait_names(N) (walk_msgs.command_msg), used
                               only to anchor the virtual springs (Sec. 4.1) and to log where C_i was taken; stamp =
                               the tick it answers. The bridge reads nothing of /segN/frames.

Within a tick the sensors are published in this order: IMU, perception, joint states with the foot contacts (a
segment that has the joint_states of tick k has been sent everything else it needs of tick k), then /clock and
ground truth (for the recorder and viewers: built and sent while the segments work).

Lockstep (default): publish the sensors of tick k, wait until every segment's command stamped k has arrived,
apply, step the physics `substeps` times, advance. A segment silent for `timeout` s of wall time stops the run
with an error naming it and the tick (exit code 3). Before tick 0 the bridge waits until every segment's command
publisher and joint-state subscriber are matched (`wait_for_segments`; within `startup_timeout`).
Real time (lockstep:=false): step on the wall clock, with the latest command of each segment. With
`wait_for_segments` the clock starts only once every segment has answered tick 0's sensors (published once,
reliable: a segment whose end of the match is discovered late still gets them), so that every segment hears the
bridge before the walk runs (within `startup_timeout`). Until a segment's first command, its joints hold the
initial posture.
The end: a walk on a plan is complete at the first tick whose ground truth has the tail's nearest point on f
(/plan/trajectory) at or beyond u_end (/plan/schedule; watched from when /plan/initial_u and eq. 16 schedule the
tail near it) (fcp_common.walk_end); that tick is stepped, then the bridge
ends by itself, state "done" with completed true (`duration`, if it comes first, ends it with completed false).
Exit codes: 0 done / stopped by SIGINT or SIGTERM, 2 bad parameter or configuration, 3 a segment timed out, 1
anything else.
"""
import math
import os
import sys
import time
from typing import Dict, List, Optional, Tuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, PoseArray
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2
from std_msgs.msg import Empty, String

from fcp_common import inputs, names
from fcp_common.errors import ConfigError
from fcp_common.perception import SEED_MAX, PerceptionSensor, held_at_start
from fcp_common.robot import load_robot
from fcp_common.ros import catalogue, messages, node_main, params, plan_msgs, walk_msgs
from fcp_common.ros.params import Param
from fcp_common.ros.qos import GROUND_TRUTH_QOS, LATCHED_QOS, LOCKSTEP_QOS, LOCKSTEP_READER_QOS
from fcp_common.ros.rejections import RejectionReporter
from fcp_common.ros.tap import open_tap, tapped
from fcp_common.trajectory import Trajectory
from fcp_common.walk_end import TailWatch

from . import urdf
from .anchors import GaitAnchors
from .world import (
    CONSTRAINT_SOLVERS,
    INTERSEGMENT_MODES,
    PASSIVE_DAMPING_MAX,
    PASSIVE_STIFFNESS_MAX,
    World,
    standing_configuration,
)

EXIT_OK, EXIT_ERROR, EXIT_CONFIG, EXIT_TIMEOUT = 0, 1, 2, 3
FINAL_ACK_TIMEOUT = 2.0      # [s] wait for the final status on /diagnostics to be acknowledged by its readers
FRESH_TICKS = 2              # real time: a command answering tick k - 2 or later is fresh at tick k

PARAM_DESCRIPTION = "The pybullet bridge of fcp_walker (see docs/DESIGN.md)."
PARAMS = (
    Param("num_segments", int, 10, "number of segments S", (names.MIN_SEGMENTS, names.MAX_SEGMENTS)),
    Param("plan", bool, True, "take the terrain, the CPs and the initial configuration from the planner's latched "
          "/plan/* topics; false = the robot standing on flat ground (no plan, empty perception)"),
    Param("plan_timeout", float, 60.0, "longest wait for the planner's topics [s, wall]", (0.1, 3600.0)),
    Param("start_gate", bool, False, "before tick 0 also wait for a message on /bridge/start (the launcher opens "
          "the gate once its recorder sees every process)"),
    Param("robot_file", str, "", "robot description YAML; '' = config/robot.yaml"),
    Param("model", str, "per_segment", "physics model: one multibody per segment, or one for the whole robot "
          "(S <= 16)", choices=urdf.MODELS),
    Param("physics_dt", float, names.PHYSICS_DT, "physics step [s]", (1e-4, 0.02)),
    Param("control_dt", float, names.CONTROL_DT, "control tick [s]: sensors out, commands in; an integer multiple of "
          "physics_dt", (1e-3, 0.2)),
    Param("substeps", int, 0, "physics steps per control tick; 0 = control_dt / physics_dt, otherwise it must "
          "equal that", (0, 1000)),
    Param("solver_iterations", int, 100, "pybullet constraint solver iterations (>= 50 for the glued "
          "per_segment model)", (1, 10000)),
    Param("constraint_solver", str, "mlcp_pgs", "pybullet constraint solver (see fcp_sim_bridge.world)",
          choices=tuple(CONSTRAINT_SOLVERS)),
    Param("lockstep", bool, True, "true: wait for every segment's command of each tick; false: real time on "
          "the wall clock with the latest commands"),
    Param("wait_for_segments", bool, True, "wait for the segment nodes (their command publishers) before tick 0 "
          "and, in lockstep, for their commands each tick; false: run alone (the robot stands)"),
    Param("timeout", float, 10.0, "a segment silent for this long [s, wall] after its first command stops the run "
          "(exit 3); before it, startup_timeout", (0.01, 3600.0)),
    Param("startup_timeout", float, 120.0, "longest wait for the segments before tick 0 [s, wall]", (0.1, 3600.0)),
    Param("duration", float, 0.0, "stop (exit 0) after this much sim time [s]; 0 = run until stopped or, on a plan, "
          "completed (the tail at u_end)",
          (0.0, 1e7)),
    Param("virtual_spring", bool, True, "the anti-slip virtual spring of Sec. 4.1 on stance feet"),
    Param("perception_noise", float, 0.0, "Gaussian noise [m] on each coordinate of a CP that segments 1 and 2 "
          "perceive (assumption 5)", (0.0, 0.1)),
    Param("perception_seed", int, 0, "seed of the perception noise (a lockstep run stays deterministic)",
          (0, SEED_MAX)),
    Param("intersegment", str, "active", "intersegment joints servoed ('active') or free ('passive', motors off)",
          choices=INTERSEGMENT_MODES),
    Param("passive_stiffness", float, 0.0, "spring of each passive intersegment joint, torque -k q [N m/rad] "
          "(intersegment passive only; 0 = limp)", (0.0, PASSIVE_STIFFNESS_MAX)),
    Param("passive_damping", float, 0.0, "damper of each passive intersegment joint, torque -c dq/dt [N m s/rad] "
          "(intersegment passive only)", (0.0, PASSIVE_DAMPING_MAX)),
    Param("tap_dir", str, "", "also append every message the bridge publishes to DIR/sim_bridge.tap, for "
          "fcp-walk's recorder (fcp_common.tap_file; fcp-walk sets it); '' = none"),
)


def usage() -> str:
    return params.usage("fcp-sim-bridge", PARAM_DESCRIPTION, PARAMS, [
        "  use_sim_time       must stay false: the bridge publishes /clock",
        "Exit codes: 0 done or stopped, 2 bad parameter/configuration, 3 a segment timed out."])




# what the bridge takes from the planner (latched)
PLAN_INPUTS = (names.PLAN_TERRAIN, names.PLAN_CONTACT_POINTS, names.PLAN_INITIAL_BODIES, names.PLAN_INITIAL_JOINTS,
               names.PLAN_INITIAL_CPS, names.PLAN_TRAJECTORY, names.PLAN_SCHEDULE, names.PLAN_INITIAL_U)


# --- the bridge's logic as pure functions (the node and the in-process twin, fcp_bringup.inprocess, both call
#     these: one code path from the world to the messages) ------------------------------------------------------
def param_defaults() -> dict:
    """{name: default} of the bridge's parameters."""
    return {p.name: p.default for p in PARAMS}


def tick_timing(pv: dict) -> Tuple[int, float, int]:
    """(substeps, control_dt [s], control_dt [ns]) of the parameters; ConfigError unless control_dt is an integer
    multiple of physics_dt and substeps agrees."""
    physics_dt = pv["physics_dt"]
    ratio = pv["control_dt"] / physics_dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError(f"control_dt = {pv['control_dt']} must be an integer multiple of physics_dt = "
                          f"{physics_dt} (ratio {ratio:.6f})")
    substeps = int(round(ratio))
    if pv["substeps"] not in (0, substeps):
        raise ConfigError(f"substeps = {pv['substeps']} disagrees with control_dt / physics_dt = {substeps}"
                          f"; allowed 0 (derived) or {substeps}")
    control_dt = substeps * physics_dt
    return substeps, control_dt, int(round(control_dt * 1e9))


def status_msg(state: str, tick: int, control_dt: float, wall: float, S: int, model: str, lockstep: bool,
               falls: int, touching, error: Optional[str], **extra) -> DiagnosticArray:
    """The bridge's status on /diagnostics (walk_msgs.bridge_status_msg, stamped with the sim time): state, tick,
    sim_time, wall_time, real_time_factor, falls, error ..."""
    d = {"state": state, "tick": tick, "sim_time": tick * control_dt, "wall_time": wall,
         "real_time_factor": (tick * control_dt / wall) if wall > 0 else 0.0, "segments": S,
         "model": model, "mode": "lockstep" if lockstep else "realtime", "control_dt": control_dt,
         "falls": falls, "bodies_touching": sorted(touching), "error": error}
    d.update(extra)
    return walk_msgs.bridge_status_msg(d, int(round(tick * control_dt * 1e9)))


def world_from_plan(robot, S: int, pv: dict, m: Optional[dict], physics_dt: float, substeps: int):
    """(World, CP frames (N, 4, 4), GaitAnchors, PerceptionSensor or None) from the parameters `pv` and the
    latched plan messages `m` ({topic: message}; None: standing on flat ground). ConfigError for a bad plan."""
    terrain = None
    cp_frames = np.zeros((0, 4, 4))
    if m is not None:
        terrain = plan_msgs.terrain_from_msg(m[names.PLAN_TERRAIN])
        cp_frames = plan_msgs.contact_points_from_msg(m[names.PLAN_CONTACT_POINTS])
        pos, quat = plan_msgs.initial_bodies_from_msg(m[names.PLAN_INITIAL_BODIES])
        joints = plan_msgs.initial_joints_from_msg(m[names.PLAN_INITIAL_JOINTS])
        if len(pos) != S:
            raise ConfigError(f"{names.PLAN_INITIAL_BODIES} has {len(pos)} bodies but num_segments = {S}")
    try:
        world = World(robot, S, model=pv["model"], terrain=terrain, physics_dt=physics_dt,
                      substeps=substeps, solver_iterations=pv["solver_iterations"],
                      intersegment=pv["intersegment"], virtual_spring=pv["virtual_spring"],
                      constraint_solver=pv["constraint_solver"],
                      passive_stiffness=pv["passive_stiffness"], passive_damping=pv["passive_damping"])
        if m is not None:
            world.set_initial_configuration((pos, quat), joints)
        else:
            world.set_initial_configuration(*standing_configuration(robot, S, terrain))
    except ValueError as e:
        raise ConfigError(str(e)) from None
    anchors = GaitAnchors(world, len(cp_frames))
    perception = None
    if m is not None:
        head_cps = plan_msgs.initial_cps_from_msg(m[names.PLAN_INITIAL_CPS])[0]
        perception = PerceptionSensor(cp_frames[:, :3, 3], held_at_start(head_cps),
                                      robot.perception.cps_per_leg, robot.perception.range,
                                      pv["perception_noise"], pv["perception_seed"])
        anchors.listeners.append(lambda s, gait: perception.head_gait(gait) if s == 1 else None)
    return world, cp_frames, anchors, perception


def end_watch_from_plan(m: Optional[dict]) -> Optional[TailWatch]:
    """The watch that ends a completed walk (fcp_common.walk_end) on f and u_end of the latched plan messages `m`;
    None without a plan (nothing to complete)."""
    if m is None:
        return None
    pos, tan = plan_msgs.trajectory_from_msg(m[names.PLAN_TRAJECTORY])
    du, u_end = plan_msgs.schedule_from_msg(m[names.PLAN_SCHEDULE])
    u0 = plan_msgs.initial_u_from_msg(m[names.PLAN_INITIAL_U])
    return TailWatch(Trajectory(u_end, pos, tan), u_end, float(u0[-1]), du)


def tail_position(w: World) -> np.ndarray:
    """The tail body's position (3,) of the world's current tick, as /ground_truth/bodies carries it."""
    return w.body_positions_quaternions()[0][-1]


def sensor_messages(w: World, perception, S: int, control_dt_ns: int):
    """(topic, message) of the world's current tick, one at a time in publishing order (a generator: each is sent
    before the next is built): what the segments wait for first - IMU, perception, the joint states (with the foot
    contacts) of segment 1 .. S - then /clock and ground truth, which only the recorder and viewers read, so that
    building and sending them overlaps with the segments' work. Reading the world has no side effect: the order
    changes no value."""
    t_ns = w.tick * control_dt_ns
    q, omega = w.imu()
    yield names.imu(1), walk_msgs.imu_msg(q, omega, w.imu_linear_acceleration(), t_ns)
    for s in (1, 2):
        idx, pos = perception.observe(w.body_pose(s)) if perception is not None else ((), ())
        yield names.perception(s), walk_msgs.perception_msg(s, idx, pos, t_ns)
    for s in range(1, S + 1):
        jn, pos, vel, eff = w.read_joint_states(s)
        yield names.joint_states(s), walk_msgs.sensor_joint_states_msg(s, jn, pos, vel, eff,
                                                                       w.foot_contact_forces(s), t_ns)
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = messages.stamp(t_ns)
    yield names.CLOCK, clock
    yield names.GROUND_TRUTH_BODIES, walk_msgs.poses_msg(*w.body_positions_quaternions(), t_ns)
    yield names.GROUND_TRUTH_FEET, walk_msgs.poses_msg(*w.foot_positions_quaternions(), t_ns)


def taken_msg(anchors: GaitAnchors, t_ns: int) -> PoseArray:
    """/ground_truth/contacts: where the head's feet took each CP (nan until taken)."""
    msg = PoseArray()
    msg.header.frame_id = names.WORLD_FRAME
    msg.header.stamp.sec, msg.header.stamp.nanosec = messages.stamp(t_ns)
    for p in anchors.taken:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in p)
        pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


class SegmentTimeout(RuntimeError):
    pass


class SimBridge(Node):
    """The bridge: owns a fcp_sim_bridge.world.World and the topics of docs/DESIGN.md section 3.
    Raises ConfigError (the message names the parameter) for a bad parameter or configuration."""

    @node_main.destroy_on_error
    def __init__(self, **kwargs):
        super().__init__("sim_bridge", **params.NODE_OPTIONS, **kwargs)
        self._ppid = os.getppid()
        self.params = self._declare_all()
        pv = self.params
        if self.get_parameter("use_sim_time").value:
            raise ConfigError("use_sim_time = true is not allowed for the bridge: it publishes /clock itself")
        self.S = pv["num_segments"]
        self.physics_dt = pv["physics_dt"]
        self.substeps, self.control_dt, self.control_dt_ns = tick_timing(pv)
        if pv["intersegment"] != "passive" and (pv["passive_stiffness"] or pv["passive_damping"]):
            raise ConfigError("passive_stiffness / passive_damping go with intersegment = passive (active joints are "
                              "servoed)")
        robot = load_robot(pv["robot_file"] or None, segments=self.S)
        try:
            urdf.check_loadable(self.S, pv["model"])
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.robot = robot
        self.world: Optional[World] = None
        self.cp_frames = np.zeros((0, 4, 4))
        self._plan_msgs: Dict[str, object] = {}
        self._gate_open = not pv["start_gate"]
        self.rejections = RejectionReporter(self)
        self._make_topics()
        self.lockstep = pv["lockstep"]
        self.wait = pv["wait_for_segments"]
        self.timeout = pv["timeout"]
        self.state = "init"
        self.error: Optional[str] = None
        self.falls = 0
        self._touching: set = set()
        self._stop_signal: Optional[int] = None
        self._wall0 = None
        self._wall_end = None          # monotonic time the walk ended (_finish): the final status's wall_time
        self.end_watch: Optional[TailWatch] = None
        self.completed = False         # the tail reached u_end (fcp_common.walk_end): the walk ends after this tick
        self._pending: Dict[int, Dict[int, tuple]] = {s: {} for s in range(1, self.S + 1)}     # (targets, gait)
        self._latest: Dict[int, Tuple[int, Dict[str, float]]] = {}
        self._held_tick: Dict[int, int] = {}       # the newest command tick taken per segment
        self._rt_ticks = self._rt_fresh = 0        # real time: (tick, segment) pairs, and those with a fresh command
        self._last_heard: Dict[int, float] = {}
        self._heard_tick: Dict[int, int] = {}        # the newest tick heard from each segment
        self._warned: set = set()
        self._limits: Dict[int, Dict[str, Tuple[float, float]]] = {}    # joint limits of the robot model
        # lockstep: the answers (targets, gait) applied in the recent ticks, per segment: the same message again (a
        # restarted segment re-sends its checkpoint's answer) is ignored, not rejected
        self._applied: Dict[int, Dict[int, tuple]] = {s: {} for s in range(1, self.S + 1)}

    # -- the world, from the plan ----------------------------------------------------------------------------
    def _on_plan(self, topic: str, msg) -> None:
        self.rejections.accept_plan(self._plan_msgs, topic, msg)

    def _on_start(self, msg) -> None:
        self._gate_open = True

    def _wait_for_plan(self, executor) -> bool:
        """Until every /plan/* topic the bridge needs has arrived (latched); ConfigError after plan_timeout."""
        deadline = time.monotonic() + self.params["plan_timeout"]
        while self._stop_signal is None:
            missing = [t for t in PLAN_INPUTS if t not in self._plan_msgs]
            if not missing:
                return True
            if time.monotonic() > deadline:
                missing = [self._fq(t) for t in missing]
                raise ConfigError(f"no plan: {', '.join(missing)} not received within plan_timeout = "
                                  f"{self.params['plan_timeout']} s (is fcp-planner running on this domain and "
                                  "namespace? plan:=false runs the bridge without one)")
            self._spin(executor, 0.05)
        return False

    def _build_world(self) -> None:
        """The World on the plan's terrain, in the plan's initial configuration (or standing on flat ground)."""
        pv = self.params
        m = self._plan_msgs if pv["plan"] else None
        self.world, self.cp_frames, self.anchors, self.perception = world_from_plan(
            self.robot, self.S, pv, m, self.physics_dt, self.substeps)
        self.end_watch = end_watch_from_plan(m)
        self._limits = {s: {n: self.world.joint_limits(n) for n in self._seg_names[s]}
                        for s in range(1, self.S + 1)}
        self._publish_taken()
        self.get_logger().info(
            f"S = {self.S}, model {pv['model']}, terrain {self.world.terrain.kind}, "
            f"{'plan from the planner' if pv['plan'] else 'no plan (standing)'}, physics_dt {self.physics_dt:.6g} s x "
            f"{self.substeps} = control_dt "
            f"{self.control_dt:.6g} s, {pv['constraint_solver']} x {pv['solver_iterations']} iterations, "
            f"{'lockstep' if self.lockstep else 'real time'}, intersegment {pv['intersegment']}"
            + (f" (k {pv['passive_stiffness']:g} N m/rad, c {pv['passive_damping']:g} N m s/rad)"
               if pv["intersegment"] == "passive" else "") + ", virtual spring "
            f"{'on' if pv['virtual_spring'] else 'off'}, {len(self.cp_frames)} planned CPs")

    # -- parameters ------------------------------------------------------------------------------------------
    def _declare_all(self) -> dict:
        return params.declare_all(self, PARAMS)

    # -- topics ----------------------------------------------------------------------------------------------
    def _make_topics(self) -> None:
        S = self.S
        self.tap = open_tap(self, self.params["tap_dir"])

        def pub(msg_type, topic, qos):
            return tapped(self.create_publisher(msg_type, topic, qos), topic, self.tap, self.get_logger())
        self.pub_clock = pub(Clock, names.CLOCK, GROUND_TRUTH_QOS)
        self.pub_description = pub(String, names.ROBOT_DESCRIPTION, LATCHED_QOS)
        self.pub_status = pub(DiagnosticArray, names.BRIDGE_STATUS, LATCHED_QOS)
        self.pub_bodies = pub(PoseArray, names.GROUND_TRUTH_BODIES, GROUND_TRUTH_QOS)
        self.pub_feet = pub(PoseArray, names.GROUND_TRUTH_FEET, GROUND_TRUTH_QOS)
        self.pub_taken = pub(PoseArray, names.GROUND_TRUTH_CONTACTS, LATCHED_QOS)
        # the sensors a segment reads keep a short history for a segment process restarted mid-walk, and the
        # commands and gait are read with the same LOCKSTEP_QOS (transient local): an answer a segment sent before
        # its writer had matched this reader (the two sides of a DDS match are discovered separately) is delivered
        # from the writer's history when it matches, never lost (a lost tick-0 command stalled a walk)
        self.pub_imu = pub(Imu, names.imu(1), LOCKSTEP_QOS)
        self.pub_perception = {s: pub(PointCloud2, names.perception(s), LOCKSTEP_QOS) for s in (1, 2)}
        self.pub_joints = {s: pub(JointState, names.joint_states(s), LOCKSTEP_QOS) for s in range(1, S + 1)}
        self._sensor_pubs = {names.CLOCK: self.pub_clock, names.GROUND_TRUTH_BODIES: self.pub_bodies,
                             names.GROUND_TRUTH_FEET: self.pub_feet, names.imu(1): self.pub_imu,
                             **{names.perception(s): p for s, p in self.pub_perception.items()},
                             **{names.joint_states(s): p for s, p in self.pub_joints.items()}}
        self.sub_commands = {s: self.create_subscription(JointState, names.joint_commands(s),
                                                         lambda m, s=s: self._on_command(s, m), LOCKSTEP_READER_QOS)
                             for s in range(1, S + 1)}
        self._seg_names = {s: names.segment_joint_names(s) for s in range(1, S + 1)}
        self._seg_name_set = {s: set(v) for s, v in self._seg_names.items()}
        self._foot_names = {s: names.foot_names(s) for s in range(1, S + 1)}
        self._gait_names = {s: names.gait_names(s) for s in range(1, S + 1)}
        self.sub_plan = ([self.create_subscription(catalogue.topic(t).type, t, lambda m, t=t: self._on_plan(t, m),
                                                   LATCHED_QOS) for t in PLAN_INPUTS] if self.params["plan"] else [])
        self.sub_start = self.create_subscription(Empty, names.BRIDGE_START, self._on_start, LATCHED_QOS)
        self.pub_description.publish(String(data=urdf.description_urdf(self.robot, S)))

    def _fq(self, topic: str) -> str:
        """The graph name of a walk topic for messages (its namespace included)."""
        return self.resolve_topic_name(topic)

    def _warn_once(self, key, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _command_window(self, s: int, tick: int) -> None:
        """A command is for the tick being worked on or a little ahead, and the first of its tick (lockstep); in
        real time newer than the one held."""
        k = self.world.tick
        if self.lockstep and self.wait:
            inputs.check_tick(tick, k, k + inputs.MAX_TICKS_AHEAD, self._pending[s])
        else:
            inputs.check_tick(tick, self._held_tick.get(s, -1) + 1, k + inputs.MAX_TICKS_AHEAD)

    def _on_command(self, s: int, msg: JointState) -> None:
        """A segment's answer: its joint targets and its gait (walk_msgs.command_msg). Taken only when it is for
        the right tick, every target is finite and within its joint's limits and the gait is one
        (fcp_common.inputs); a rejected one never replaces a good one, the joints hold their last good targets. The
        gait anchors the springs (GaitAnchors); a command without one leaves the segment's springs as they are."""
        if self.world is None:
            return
        topic = names.joint_commands(s)
        try:
            tick = walk_msgs.tick_of(msg.header, self.control_dt_ns)
            targets, gait, foreign = walk_msgs.joint_targets(msg, self._seg_name_set[s], self._gait_names[s])
            if self._is_repeat(s, tick, (targets, gait)):
                return
            self._command_window(s, tick)
            inputs.check_targets(targets, self._limits[s])
            if gait is not None:
                inputs.check_gait(gait, len(self.cp_frames) if self.params["plan"] else None)
        except ValueError as e:            # inputs.Rejected, walk_msgs.MessageError
            self.rejections.reject(topic, str(e))
            return
        for n in foreign:
            self._warn_once(("name", s, n), f"{topic}: joint {n!r} is not one of segment {s}'s "
                                            f"{self._seg_names[s]}; ignored")
        # "heard" only for a tick not heard before: a frozen segment whose old commands are repeated (or a
        # publisher sending stale stamps) stays silent
        if tick > self._heard_tick.get(s, -1):
            self._heard_tick[s] = tick
            self._last_heard[s] = time.monotonic()
        if self.lockstep and self.wait:
            self._pending[s][tick] = (targets, gait)
        self._latest[s] = (tick, targets)
        self._held_tick[s] = tick
        if gait is not None:
            # anchored before the step of a later tick only (GaitAnchors.apply(before_tick)), as the segments'
            # neighbours take it from /segN/frames one tick later
            self.anchors.push(tick, s, list(gait))

    def _is_repeat(self, s: int, tick: int, answer) -> bool:
        """Lockstep: the command's targets and gait are the very ones already taken for its tick."""
        if not (self.lockstep and self.wait):
            return False
        held = self._applied[s].get(tick, self._pending[s].get(tick))
        return held is not None and answer == held

    def _apply_gait(self, before_tick: Optional[int]) -> None:
        if self.anchors.apply(before_tick):
            self._publish_taken()

    def _publish_taken(self) -> None:
        self.pub_taken.publish(taken_msg(self.anchors, self.world.tick * self.control_dt_ns))

    # -- publishing ------------------------------------------------------------------------------------------
    def publish_sensors(self) -> None:
        """Everything of the current tick (sensor_messages' order), each message sent as soon as it is built."""
        pubs = self._sensor_pubs
        for topic, msg in sensor_messages(self.world, self.perception, self.S, self.control_dt_ns):
            pubs[topic].publish(msg)
        # this tick's tail at u_end: the walk is complete, it ends once this tick is stepped (fcp_common.walk_end)
        w = self.world
        self.completed = (self.end_watch is not None
                          and self.end_watch.reached(tail_position(w), w.tick * self.control_dt))

    def publish_status(self, **extra) -> None:
        tick = self.world.tick if self.world is not None else 0
        wall = self._walk_wall()
        springs = self.world.spring_count() if self.world is not None else 0
        if not self.lockstep and self._rt_ticks:
            extra.setdefault("commands_fresh", self._rt_fresh / self._rt_ticks)
        self.pub_status.publish(status_msg(self.state, tick, self.control_dt, wall, self.S, self.params["model"],
                                           self.lockstep, self.falls, self._touching, self.error, springs=springs,
                                           completed=self.completed, **extra))

    # -- the loop --------------------------------------------------------------------------------------------
    def request_stop(self, signum: int) -> None:
        self._stop_signal = signum

    def _spin(self, executor, timeout: float) -> None:
        executor.spin_once(timeout_sec=max(0.0, timeout))

    def _missing_peers(self) -> List[int]:
        """Segments not yet connected both ways: segment s's command publisher is matched, the node that
        publishes /segS/joint_commands is among the readers of /segS/joint_states the graph lists, and every
        one of those readers (a recorder too) is matched, so that tick 0 reaches the segment itself."""
        missing = []
        for s in range(1, self.S + 1):
            readers = self.get_subscriptions_info_by_topic(names.joint_states(s))
            reader_nodes = {(r.node_namespace, r.node_name) for r in readers}
            writers = self.get_publishers_info_by_topic(names.joint_commands(s))
            if (self.sub_commands[s].get_publisher_count() < 1 or not writers
                    or any((w.node_namespace, w.node_name) not in reader_nodes for w in writers)
                    or self.pub_joints[s].get_subscription_count() < len(readers)):
                missing.append(s)
        return missing

    def _wait_for_segments(self, executor) -> bool:
        """Before tick 0: every /segN/joint_commands publisher and /segN/joint_states subscriber matched."""
        return self._wait_for_all(executor, self._missing_peers, "missing", "did not connect", " before tick 0")

    def _wait_for_first_answers(self, executor) -> bool:
        """Real time, before the clock starts: until every segment has answered the sensors of tick 0 (already
        published). The bridge's end of a match says nothing of the segment's end, which a loaded machine can
        discover seconds later: a 1.5 s walk was once over before a segment had heard of the bridge at all."""
        return self._wait_for_all(executor, lambda: [s for s in range(1, self.S + 1) if s not in self._heard_tick],
                                  "unanswered", "did not answer the sensors of tick 0", "")

    def _wait_for_all(self, executor, missing_of, status_key: str, failed: str, when: str) -> bool:
        """Spin until missing_of() (segment indices) is empty, publishing the status with {status_key: missing}
        once a second; SegmentTimeout naming the first missing segment after startup_timeout; False when
        stopped by a signal."""
        deadline = time.monotonic() + self.params["startup_timeout"]
        next_status = 0.0
        while self._stop_signal is None:
            missing = missing_of()
            if not missing:
                return True
            now = time.monotonic()
            if now > deadline:
                seg = missing[0]
                raise SegmentTimeout(f"segment {seg} ({self._fq(names.joint_commands(seg))}) {failed} within "
                                     f"startup_timeout = {self.params['startup_timeout']} s{when} "
                                     f"(missing: {', '.join(f'seg{m}' for m in missing)})")
            if now >= next_status:
                self.publish_status(**{status_key: missing})
                next_status = now + 1.0
            self._spin(executor, 0.05)
        return False

    def _wait_for_gate(self, executor) -> bool:
        """start_gate: until the launcher's message on /bridge/start (state 'gated' meanwhile)."""
        if not self._gate_open:
            self.state = "gated"
            self.publish_status()
            self.get_logger().info(f"segments connected; waiting for {self._fq(names.BRIDGE_START)}")
        while self._stop_signal is None and not self._gate_open:
            self._spin(executor, 0.05)
        return self._gate_open and self._stop_signal is None

    def _answered(self, s: int, k: int) -> bool:
        """Lockstep: segment s's answer to tick k (its command, with the gait) is in; the gait of tick k - 1, which
        anchors the springs for the step of tick k (GaitAnchors.apply(before_tick=k)), came with the command of
        tick k - 1, so the anchors, and the walk, do not depend on arrival times."""
        return k in self._pending[s]

    def _wait_for_commands(self, executor) -> bool:
        """Lockstep: until every segment's answer for the current tick is in (_answered); SegmentTimeout when one
        is silent."""
        k = self.world.tick
        start = time.monotonic()
        while self._stop_signal is None:
            missing = [s for s in range(1, self.S + 1) if not self._answered(s, k)]
            if not missing:
                return True
            now = time.monotonic()
            for s in missing:
                heard = max(self._last_heard.get(s, start), start)
                # until a segment's first command, startup_timeout: the first message on a new DDS match can wait
                # for a heartbeat of the reliable protocol (seconds), which is start-up, not a silent segment
                limit = self.timeout if s in self._last_heard else max(self.timeout, self.params["startup_timeout"])
                if now - heard > limit:
                    raise SegmentTimeout(f"segment {s} ({self._fq(names.joint_commands(s))}) sent no command "
                                         f"for tick {k} "
                                         f"within {'timeout' if limit == self.timeout else 'startup_timeout'} = "
                                         f"{limit} s")
            self._spin(executor, 0.1)
        return False

    def _count_fresh(self, k: int) -> None:
        """Real time: of every segment at tick k, whether the command the joints hold answers tick k - 2 or later
        (FRESH_TICKS): the physics runs on the wall clock, so how much of the walk had fresh commands says whether
        the segments kept up with it (status `commands_fresh`)."""
        for s in range(1, self.S + 1):
            self._rt_ticks += 1
            held = self._held_tick.get(s)
            if held is not None and k - held <= FRESH_TICKS:
                self._rt_fresh += 1

    def _step(self) -> None:
        w = self.world
        w.step_control_tick()
        touching = set(w.body_ground_contacts())
        self.falls += len(touching - self._touching)
        self._touching = touching

    def run(self, executor) -> int:
        """The main loop; returns the exit code."""
        pv = self.params
        duration_ticks = int(math.floor(pv["duration"] / self.control_dt + 1e-9)) if pv["duration"] > 0 else None
        try:
            self.state = "planning"
            self.publish_status()
            if pv["plan"] and not self._wait_for_plan(executor):
                return self._finish("stopped", EXIT_OK)
            self._build_world()
            w = self.world
            if self.wait:
                self.state = "waiting"
                self.get_logger().info(f"waiting for {self.S} segment(s) to connect")
                if not self._wait_for_segments(executor):
                    return self._finish("stopped", EXIT_OK)
            if not self._wait_for_gate(executor):
                return self._finish("stopped", EXIT_OK)
            published = -1                         # the tick whose sensors are out
            if not self.lockstep and self.wait:
                if duration_ticks == 0:
                    return self._finish("done", EXIT_OK)
                self.publish_sensors()
                published = w.tick
                if not self._wait_for_first_answers(executor):
                    return self._finish("stopped", EXIT_OK)
            self.state = "running"
            self._wall0 = time.monotonic()
            while self._stop_signal is None:
                if self.completed or (duration_ticks is not None and w.tick >= duration_ticks):
                    return self._finish("done", EXIT_OK)
                if published != w.tick:
                    self.publish_sensors()
                    published = w.tick
                self.publish_status()
                self.rejections.maybe_publish()
                k = w.tick
                if self.lockstep and self.wait:
                    if not self._wait_for_commands(executor):
                        break
                    for s in range(1, self.S + 1):
                        applied = self._applied[s]
                        applied[k] = self._pending[s].pop(k)
                        w.apply_commands(applied[k][0])
                        for old in [t for t in self._pending[s] if t <= k]:
                            del self._pending[s][old]
                        for old in [t for t in applied if t < k - inputs.MAX_TICKS_AHEAD]:
                            del applied[old]
                    self._apply_gait(before_tick=k)
                else:
                    self._spin(executor, 0.0)
                    for _s, (_, targets) in sorted(self._latest.items()):
                        w.apply_commands(targets)
                    self._latest.clear()
                    self._count_fresh(k)
                    self._apply_gait(before_tick=None)
                    if self.wait:
                        now = time.monotonic()
                        for s in range(1, self.S + 1):
                            if now - self._last_heard.get(s, self._wall0) > self.timeout:
                                raise SegmentTimeout(f"segment {s} ({self._fq(names.joint_commands(s))}) sent no "
                                                     f"command "
                                                     f"for {self.timeout} s (tick {k})")
                self._step()
                if not self.lockstep:
                    delay = self._wall0 + w.tick * self.control_dt - time.monotonic()
                    if delay > 0:
                        t_end = time.monotonic() + delay
                        while self._stop_signal is None and time.monotonic() < t_end:
                            self._spin(executor, t_end - time.monotonic())
            return self._finish("stopped", EXIT_OK)
        except SegmentTimeout as e:
            self.error = str(e)
            self.get_logger().error(self.error)
            return self._finish("error", EXIT_TIMEOUT)

    def _walk_wall(self) -> float:
        """[s] wall time of the walk: from the first tick to now, or to the end of the last tick once finished
        (the final status's wall_time, and so the run's real-time factor, leaves out the shut-down waits)."""
        if self._wall0 is None:
            return 0.0
        return (self._wall_end if self._wall_end is not None else time.monotonic()) - self._wall0

    def _finish(self, state: str, code: int) -> int:
        self.state = state
        if self._wall0 is not None and self._wall_end is None:
            self._wall_end = time.monotonic()
        wall = self._walk_wall()
        if os.getppid() == self._ppid and self.world is not None:
            # the last tick's ground truth reaches the recorder before the final status ends the walk (a reader
            # across a slower transport, e.g. UDPv4 between network namespaces, could otherwise miss it)
            for name in ("pub_bodies", "pub_feet", "pub_clock"):
                pub = getattr(self, name, None)
                if pub is not None:
                    pub.wait_for_all_acked(Duration(seconds=FINAL_ACK_TIMEOUT))
        self.publish_status()
        self.rejections.close()
        # the final status is what a launcher reads: let every matched reader acknowledge it before exiting (not
        # when the parent that started this process is gone: its readers died with it)
        if os.getppid() == self._ppid:
            self.pub_status.wait_for_all_acked(Duration(seconds=FINAL_ACK_TIMEOUT))
        done = "completed (the tail at u_end)" if self.completed else "duration reached"
        how = {"done": done, "stopped": "stopped" + (f" by signal {self._stop_signal}" if self._stop_signal else ""),
               "error": "error"}[state]
        tick = self.world.tick if self.world is not None else 0
        self.get_logger().info(
            f"{how}: {tick} ticks, sim time {tick * self.control_dt:.3f} s, wall {wall:.2f} s, real-time factor "
            f"{(tick * self.control_dt / wall) if wall > 0 else 0.0:.2f}, falls {self.falls}, "
            f"bodies touching now {sorted(self._touching)}")
        return code

    def close(self) -> None:
        if self.world is not None:
            self.world.close()


def main(argv=None) -> int:
    return node_main.node_main(argv, "fcp-sim-bridge", usage(), lambda args: SimBridge(),
                                exit_config=EXIT_CONFIG, exit_error=EXIT_ERROR)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()

"""Topic names, frame ids, joint names and message layouts: the contract of docs/DESIGN.md section 3, in one place.

Everything that crosses a process boundary is named here and nowhere else.

Topic names are RELATIVE (no leading "/"): a node creates its topics with these names as they are, so the node's
namespace (`--ros-args -r __ns:=/robot_a`) moves every topic of the robot: "seg3/frames" is /seg3/frames in
the root namespace and /robot_a/seg3/frames in robot_a. Absolute names exist only on the ROS graph (namespace +
relative name: :func:`resolve`) and in recordings, which store the canonical name :func:`canonical` ("/" +
relative: a walk recorded in any namespace reads and replays like one in the root namespace). A new topic name
added here must be relative too.
"""

WORLD_FRAME = "world"

# Segment indices are 1-based, as in the paper: 1 = head, S = tail.
MIN_SEGMENTS = 3
MAX_SEGMENTS = 40

CLOCK = "clock"
ROBOT_DESCRIPTION = "robot_description"
PLAN_CONTACT_POINTS = "plan/contact_points"      # PoseArray, poses[i-1] = C_i in world, orientation = Sigma_{C_i}
PLAN_TRAJECTORY = "plan/trajectory"              # Path, f(u) sampled uniformly in u, 0 .. u_end (+ the lead-out)
PLAN_INITIAL_U = "plan/initial_u"                # Float64MultiArray (latched), data[s-1] = u(s, 0) [m], eq. 16
PLAN_TERRAIN = "plan/terrain"                    # String (latched): JSON of the scenario's terrain block
PLAN_INITIAL_BODIES = "plan/initial_bodies"      # PoseArray (latched): poses[s-1] = ^W T_{B_s} at t = 0
PLAN_INITIAL_JOINTS = "plan/initial_joints"      # JointState (latched): every joint's angle at t = 0 [rad]
PLAN_INITIAL_CPS = "plan/initial_cps"            # Int32MultiArray (latched): [R_1, L_1, R_2, ...] CPs at t = 0
PLAN_SCHEDULE = "plan/schedule"                  # Float64MultiArray (latched): [delta_u, u_end] of eq. 16
PLAN_MARKERS = "plan/markers"                    # MarkerArray, for viewers
GROUND_TRUTH_BODIES = "ground_truth/bodies"      # PoseArray, poses[s-1] = body s in world
GROUND_TRUTH_FEET = "ground_truth/feet"          # PoseArray, poses[2(s-1)] = right foot of s, [2(s-1)+1] left
GROUND_TRUTH_CONTACTS = "ground_truth/contacts"  # PoseArray, poses[i-1].position = where C_i was taken (nan if not)
DIAGNOSTICS = "diagnostics"                      # diagnostic_msgs/DiagnosticArray (latched): the bridge's status
BRIDGE_STATUS = DIAGNOSTICS                      # its DiagnosticStatus BRIDGE_DIAGNOSTIC: state, tick, sim time...
BRIDGE_DIAGNOSTIC = "fcp_sim_bridge"             # DiagnosticStatus.name of the bridge's status
BRIDGE_START = "bridge/start"                    # std_msgs/Empty (latched): opens the bridge's start gate
REJECTED_MESSAGES = "rejected_messages"          # diagnostic_msgs/DiagnosticStatus (latched), one per node:
#                                                  name = the node, values = {topic: messages it rejected}
TF = "tf"                                        # tf2_msgs/TFMessage (recorder): world -> segN_body, body -> legs
TF_STATIC = "tf_static"                          # tf2_msgs/TFMessage (recorder, latched): feet, IMU
JOINT_STATES = "joint_states"                    # sensor_msgs/JointState (recorder): every joint of the robot


def seg_ns(s: int) -> str:
    return f"seg{s}"


def canonical(topic: str) -> str:
    """The name a recording stores for the relative name `topic`: "/" + topic (its name in the root namespace).
    Idempotent."""
    return "/" + topic.lstrip("/")


def relative(topic: str) -> str:
    """The relative name of a canonical (recorded) or relative name: without the leading "/". Idempotent."""
    return topic.lstrip("/")


def normalize_namespace(ns: str) -> str:
    """A namespace as ROS writes it: "" or "/" -> "/", "robot_a" or "/robot_a/" -> "/robot_a"."""
    ns = "/" + (ns or "").strip().strip("/")
    return ns


def resolve(topic: str, ns: str = "/") -> str:
    """The absolute graph name of the relative name `topic` for a node in namespace `ns`."""
    ns = normalize_namespace(ns)
    return (ns.rstrip("/") + "/" + relative(topic)) if ns != "/" else canonical(topic)


def strip_namespace(graph_name: str, ns: str = "/"):
    """The relative walk name of the absolute graph name `graph_name` seen from namespace `ns`, or None when it is
    not in that namespace ("/robot_a/seg3/frames" in /robot_a -> "seg3/frames")."""
    ns = normalize_namespace(ns)
    if ns == "/":
        return relative(graph_name)
    prefix = ns + "/"
    return graph_name[len(prefix):] if graph_name.startswith(prefix) else None


def joint_states(s: int) -> str:
    return f"seg{s}/joint_states"


def joint_commands(s: int) -> str:
    return f"seg{s}/joint_commands"


def imu(s: int = 1) -> str:
    return f"seg{s}/imu"


def perception(s: int) -> str:
    return f"seg{s}/perception"


def frames(s: int) -> str:
    return f"seg{s}/frames"


def frame_neighbours(s: int, S: int) -> list:
    """The segments whose /segN/frames segment s of S subscribes to: s - 2 and s - 1 (the chain of transforms to the
    forward bodies, eq. 30-31) and s + 1 (the rear neighbour's joint), those that exist."""
    return [n for n in (s - 2, s - 1, s + 1) if 1 <= n <= S]


def body_frame(s: int) -> str:
    return f"seg{s}_body"


IMU_FRAME = "seg1_imu"      # frame_id of /seg1/imu: the head's IMU link (axes parallel to Sigma_{B_1})


def node_name(s: int) -> str:
    return f"seg{s}"


# --- joints -------------------------------------------------------------------------------------------------
LEGS = ("R", "L")                    # right leg first, everywhere
LEG_JOINTS = ("coxa", "femur", "tibia")


def leg_joint_names(s: int, side: str) -> list:
    return [f"seg{s}_{side}_{j}" for j in LEG_JOINTS]


def intersegment_joint_names(s: int) -> list:
    """Segment s >= 2 owns the joint to its forward body: yaw gamma_s, then pitch beta_s."""
    return [f"seg{s}_yaw", f"seg{s}_pitch"] if s >= 2 else []


def segment_joint_names(s: int) -> list:
    """The order of /segN/joint_states and /segN/joint_commands: [yaw, pitch,] R coxa/femur/tibia, L ..."""
    return intersegment_joint_names(s) + leg_joint_names(s, "R") + leg_joint_names(s, "L")


# --- message layouts ----------------------------------------------------------------------------------------
# The foot contacts ride on /segN/joint_states (sensor_msgs/JointState, named scalars with a stamp): after the
# joints, name = foot_names(N) (right, left), position = velocity = 0, effort = the foot's total normal contact
# force [N] (0 in the air).


def foot_names(s: int) -> list:
    return [f"seg{s}_R_foot", f"seg{s}_L_foot"]


# /segN/joint_commands ends with the segment's gait (fcp_common.ros.walk_msgs.command_msg): four more entries whose
# position is [mode_R, cp_R, mode_L, cp_L] (the gait of /segN/frames), so that the bridge, which needs the gait
# for its spring anchors (Sec. 4.1) and nothing else of the frames, takes a segment's whole answer in one message.
def gait_names(s: int) -> list:
    return [f"seg{s}_{side}_{what}" for side in LEGS for what in ("mode", "cp")]

# /segN/frames: Float64MultiArray, flat (fcp_common.ros.walk_msgs.frames_msg), a segment's whole answer to its
# neighbours, the bridge and the recording besides its joint commands: three poses in Sigma_{B_N} of 7 values
# (x, y, z, qx, qy, qz, qw), in this order, then its gait [mode_R, cp_R, mode_L, cp_L] (cp = -1 when not in
# stance); layout.dim = [(GAIT_TICK_LABEL, size = tick), (FRAMES_LABEL, 3), (GAIT_LABEL, 4)]: dim[0] carries the
# tick the message answers, so that a lockstep receiver knows it holds the previous tick's state.
GAIT_TICK_LABEL = "tick"
FRAMES_LABEL = "frames"
GAIT_LABEL = "gait"
FRAME_RIGHT_FOOT = 0
FRAME_LEFT_FOOT = 1
FRAME_FORWARD_BODY = 2    # ^{B_N}T_{B_{N-1}} from the segment's own joint angles; identity for the head

# The FCP control modes of Fig. 4 as /segN/frames carries them (fcp_segment.gait runs the automaton).
SWING_UP, WAIT, DESCEND, STANCE = 1, 2, 3, 4
MODES = (SWING_UP, WAIT, DESCEND, STANCE)

# Lockstep: a tick's stamp is tick * control_dt of sim time; joint commands carry the same stamp.
PHYSICS_DT = 1.0 / 240.0          # [s] pybullet's step (the bridge's default physics_dt)
CONTROL_DT = 5.0 / 240.0          # [s] the default control tick: 5 physics steps


# --- recording (fcp_bringup) ---------------------------------------------------------------------------------
def metrics_errors(s: int) -> str:
    """sensor_msgs/JointState the recorder derives from ground truth for viewers (Foxglove plots against sim
    time): one message per /ground_truth/bodies sample, same log time and header stamp (sim time), name =
    METRICS_ERRORS_FIELDS, position = their values, velocity and effort zeros (rosbags 0.11 misreads a JointState
    with an empty float64 sequence after a filled one). The live view serves the same layout as JSON."""
    return f"metrics/seg{s}/errors"


METRICS_TAIL_ERRORS = "metrics/tail/errors"      # the same as metrics_errors(S): a layout that fits any S

# u [m] of the nearest point of f, position error [m], orientation error [deg], tilt [deg], 1.0 when on f else 0.0
METRICS_ERRORS_FIELDS = ("u", "position_error_m", "orientation_error_deg", "tilt_deg", "on_f")


# --- the live view (fcp_bringup.viewer.live: Foxglove WebSocket channels, not ROS topics) --------------------
VIEW_SCENE = "/view/scene"                        # foxglove.SceneUpdate: bodies, legs, feet, foot targets
VIEW_PLAN = "/view/plan"                          # foxglove.SceneUpdate: the CPs coloured by state, f
VIEW_TF = "/view/tf"                              # foxglove.FrameTransforms: the frames of /tf
# and, as JSON in the layout of the recording: metrics_errors(s) and METRICS_TAIL_ERRORS

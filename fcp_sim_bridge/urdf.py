"""URDF of the segmented robot, generated from the Robot description (config/robot.yaml).

Two physics models of the same robot, behind one option `model`:

per_segment (default): one pybullet multibody per segment. The base of multibody s is body s. For s >= 2 the
    intersegment chain hangs off the FRONT of body s, exactly as fcp_common.kinematics states it when seen from
    the rear body:
        body s --[seg{s}_yaw, axis (0,0,-1), origin (L/2,0,0)]--> seg{s}_link (the 0.5 kg intersegment link)
               --[seg{s}_pitch, axis (0,-1,0), origin (0,0,0)]--> seg{s}_glue (frame at the joint point)
    so that ^{B_s}T_{glue} = Trans(L/2) R_z(-gamma_s) R_y(-beta_s) and, with ^{glue}T_{B_{s-1}} = Trans(L/2),
        ^{B_s}T_{B_{s-1}} = Trans(L/2) R_z(-gamma) R_y(-beta) Trans(L/2)
                          = (Trans(-L/2) R_y(beta) R_z(gamma) Trans(-L/2))^-1,
    the inverse of ^{B_{s-1}}T_{B_s} of kinematics.forward_to_rear. The glue link is welded to body s-1 by a
    pybullet JOINT_FIXED constraint (made by fcp_sim_bridge.world). HALF of body s-1's mass and inertia is moved
    into the glue link (its inertial frame sits at the centre of body s-1): the welded pair has the same total
    mass, centre of mass and inertia as body s-1 alone, and the constraint passes forces between two heavy links
    (a light glued link drifts; see README).
single: one multibody for the whole robot, base = the head body; for s >= 2
        body s-1 --[seg{s}_pitch, axis (0,1,0), origin (-L/2,0,0)]--> seg{s}_link
                 --[seg{s}_yaw, axis (0,0,1), origin (0,0,0)]--> seg{s}_yaw_link; body s at (-L/2,0,0) of it
    i.e. ^{B_{s-1}}T_{B_s} = Trans(-L/2) R_y(beta_s) R_z(gamma_s) Trans(-L/2) directly. The joint values mean the
    same in both models. The stock pybullet wheel refuses multibodies of more than 128 links (measured: getJointState
    fails at 129 links), i.e. `single` loads up to S = 16 (127 links; S = 17 has 135 and is refused).

Legs (side sigma = +1 left, -1 right), as in the kinematics docstring: coxa axis (0,0,1) at the hip
(0, sigma hip_y, 0); femur axis (sigma,0,0) at (0, sigma coxa, 0) of the coxa link; tibia axis (sigma,0,0) at
(0, sigma femur, 0) of the femur link; the foot seg{s}_{R|L}_foot at (0, sigma tibia, 0) of the tibia:
a sphere of leg.foot_radius whose centre is the "foot point" (in the physics models the sphere is the tibia
link's collision shape at that point and the foot link is left out, see _leg_xml). The head carries a near-massless
IMU link (fixed) at imu.position. Collision shapes: the body boxes and the foot spheres only (the leg rods are
visual), and fcp_sim_bridge.world filters them so that robot links touch the ground and never each other.

Masses (Table 1: 30.5 kg a segment): body 25.0 + 2 legs x 2.5 + intersegment link 0.5; the head has no
intersegment link, so its body carries the 0.5 kg (25.5 kg).
"""
from typing import List

import numpy as np

from fcp_common import names
from fcp_common.robot import Robot, side_sign

MODELS = ("per_segment", "single")

LEG_ROD_RADIUS = 0.02          # visual/inertia radius of the leg rods [m]
LINK_CUBE = 0.05               # edge of the intersegment link cube (inertia and visual) [m]
IMU_MASS = 1e-3                # [kg]
IMU_INERTIA = 1e-8             # [kg m^2]
# passive intersegment joints (World, intersegment='passive'): ranges of their spring and damper
PASSIVE_STIFFNESS_MAX = 5000.0  # [N m/rad]
PASSIVE_DAMPING_MAX = 50.0      # [N m s/rad]; applied explicitly at 1/240 s: stable for c dt / I < 2 with a
                                # body's yaw inertia I ~ 0.3 kg m^2, i.e. c < ~140


# --- link names (frames in /robot_description) ---------------------------------------------------------------
def body_link(s: int) -> str:
    return names.body_frame(s)


def intersegment_link(s: int) -> str:
    return f"seg{s}_link"


def glue_link(s: int) -> str:
    """per_segment model only: the last link of segment s's chain, welded to body s-1."""
    return f"seg{s}_glue"


def leg_link(s: int, side: str, joint: str) -> str:
    return f"seg{s}_{side}_{joint}_link"


def foot_link(s: int, side: str) -> str:
    return names.foot_names(s)[names.LEGS.index(side)]


def imu_link() -> str:
    return names.IMU_FRAME


# --- mass properties -----------------------------------------------------------------------------------------
def box_inertia(m: float, a: float, b: float, c: float) -> np.ndarray:
    """Principal inertia (3,) [kg m^2] of a solid box of mass m and edges a, b, c along x, y, z about its centre:
    I_xx = m (b^2 + c^2) / 12, etc."""
    return np.array([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12.0


def rod_inertia_y(m: float, length: float, r: float) -> np.ndarray:
    """Principal inertia (3,) of a solid cylinder of mass m, length `length` along y and radius r about its
    centre: I_yy = m r^2 / 2, I_xx = I_zz = m (3 r^2 + length^2) / 12."""
    t = m * (3 * r * r + length * length) / 12.0
    return np.array([t, m * r * r / 2.0, t])


def body_mass_total(robot: Robot, s: int) -> float:
    """Mass of body s's rigid box [kg]: body.mass, plus the intersegment link's mass for the head (which has none)."""
    return robot.body_mass + (robot.link_mass if s == 1 else 0.0)


def body_mass_split(robot: Robot, s: int, S: int, model: str):
    """(base mass, glued mass) of body s: in per_segment, bodies 1..S-1 keep half, the glue link of s+1 the other
    half; the tail body (and every body in `single`) keeps all."""
    m = body_mass_total(robot, s)
    if model == "per_segment" and s < S:
        return m / 2.0, m / 2.0
    return m, 0.0


# --- XML helpers ---------------------------------------------------------------------------------------------
def _f(v) -> str:
    return " ".join(f"{float(a):.10g}" for a in np.atleast_1d(v))


def _inertial(mass: float, inertia, xyz=(0.0, 0.0, 0.0)) -> str:
    i = np.asarray(inertia, dtype=float)
    return (f'    <inertial><origin xyz="{_f(xyz)}" rpy="0 0 0"/><mass value="{mass:.10g}"/>'
            f'<inertia ixx="{i[0]:.10g}" ixy="0" ixz="0" iyy="{i[1]:.10g}" iyz="0" izz="{i[2]:.10g}"/></inertial>\n')


def _visual(geometry: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), material: str = "grey") -> str:
    return (f'    <visual><origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/><geometry>{geometry}</geometry>'
            f'<material name="{material}"/></visual>\n')


def _collision(geometry: str, xyz=(0.0, 0.0, 0.0)) -> str:
    return f'    <collision><origin xyz="{_f(xyz)}" rpy="0 0 0"/><geometry>{geometry}</geometry></collision>\n'


def _link(name: str, body: str) -> str:
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, xyz, axis=None, limit=None, robot: Robot = None) -> str:
    out = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/><child link="{child}"/>\n'
    out += f'    <origin xyz="{_f(xyz)}" rpy="0 0 0"/>\n'
    if axis is not None:
        out += f'    <axis xyz="{_f(axis)}"/>\n'
    if limit is not None:
        out += (f'    <limit lower="{limit[0]:.10g}" upper="{limit[1]:.10g}" effort="{robot.max_torque:.10g}" '
                f'velocity="{robot.max_velocity:.10g}"/>\n    <dynamics damping="0" friction="0"/>\n')
    return out + "  </joint>\n"


_MATERIALS = ('  <material name="grey"><color rgba="0.55 0.57 0.6 1"/></material>\n'
              '  <material name="head"><color rgba="0.85 0.35 0.2 1"/></material>\n'
              '  <material name="leg"><color rgba="0.2 0.3 0.5 1"/></material>\n'
              '  <material name="foot"><color rgba="0.9 0.8 0.2 1"/></material>\n')


def _body_link_xml(robot: Robot, s: int, mass: float, name: str = None, offset=(0.0, 0.0, 0.0)) -> str:
    """Body s's box (mass, inertia scaled to `mass`, visual, collision) centred at `offset` of link `name`."""
    a, b, c = robot.body_size
    m_full = body_mass_total(robot, s)
    inertia = box_inertia(m_full, a, b, c) * (mass / m_full)
    box = f'<box size="{_f(robot.body_size)}"/>'
    return _link(name or body_link(s), _inertial(mass, inertia, offset)
                 + _visual(box, offset, material="head" if s == 1 else "grey") + _collision(box, offset))


def _leg_xml(robot: Robot, s: int, side: str, foot_frames: bool, parent: str = None, offset=(0.0, 0.0, 0.0)) -> str:
    """Links and joints of one leg, hanging off body s (kinematics docstring). The foot sphere is the only
    collision shape of the tibia link (at its end); `foot_frames` adds a massless fixed link seg{s}_{side}_foot
    at the sphere centre, for viewers only: pybullet's stock wheel refuses multibodies of more than 128 links, so
    the physics models leave it out (with it, `single` would load only up to S = 12). The hip is at
    `offset` + hip of link `parent` (default body s, offset 0)."""
    g = robot.leg
    sg = side_sign(side)
    jn = names.leg_joint_names(s, side)
    lengths = (g.coxa, g.femur, g.tibia)
    links = [leg_link(s, side, j) for j in names.LEG_JOINTS]
    axes = ((0.0, 0.0, 1.0), (sg, 0.0, 0.0), (sg, 0.0, 0.0))
    origins = (robot.hip(side) + np.asarray(offset), (0.0, sg * g.coxa, 0.0), (0.0, sg * g.femur, 0.0))
    parents = (parent or body_link(s), links[0], links[1])
    sphere = f'<sphere radius="{g.foot_radius:.10g}"/>'
    foot_xyz = foot_offset(robot, side)
    out = ""
    for k in range(3):
        L, m = lengths[k], g.link_masses[k]
        rod = f'<cylinder radius="{LEG_ROD_RADIUS:.10g}" length="{L:.10g}"/>'
        body = (_inertial(m, rod_inertia_y(m, L, LEG_ROD_RADIUS), (0.0, sg * L / 2, 0.0))
                + _visual(rod, (0.0, sg * L / 2, 0.0), (np.pi / 2, 0.0, 0.0), "leg"))
        if k == 2:
            body += _visual(sphere, foot_xyz, material="foot") + _collision(sphere, foot_xyz)
        out += _link(links[k], body)
        out += _joint(jn[k], "revolute", parents[k], links[k], origins[k], axes[k], g.limits[k], robot)
    if foot_frames:
        out += _link(foot_link(s, side), "")
        out += _joint(f"{foot_link(s, side)}_joint", "fixed", links[2], foot_link(s, side), foot_xyz)
    return out


def foot_offset(robot: Robot, side: str) -> np.ndarray:
    """(3,) the foot point (sphere centre) in the tibia link's frame: (0, sigma tibia, 0)."""
    return np.array([0.0, side_sign(side) * robot.leg.tibia, 0.0])


def _imu_xml(robot: Robot) -> str:
    out = _link(imu_link(), _inertial(IMU_MASS, [IMU_INERTIA] * 3)
                + _visual('<box size="0.03 0.03 0.01"/>', material="foot"))
    return out + _joint(f"{imu_link()}_joint", "fixed", body_link(1), imu_link(), robot.imu_position)


def _link_cube(robot: Robot, s: int) -> str:
    cube = f'<box size="{LINK_CUBE} {LINK_CUBE} {LINK_CUBE}"/>'
    return _link(intersegment_link(s), _inertial(robot.link_mass, box_inertia(robot.link_mass, *[LINK_CUBE] * 3))
                 + _visual(cube))


def segment_urdf(robot: Robot, s: int, S: int, foot_frames: bool = False) -> str:
    """per_segment model: the URDF of segment s's multibody (base = body s; legs; for s >= 2 the yaw-link-pitch
    chain ending in the glue link that carries half of body s-1; for s = 1 the IMU link)."""
    h = robot.segment_pitch / 2.0
    base_mass, _ = body_mass_split(robot, s, S, "per_segment")
    out = f'<?xml version="1.0"?>\n<robot name="fcp_walker_seg{s}">\n' + _MATERIALS
    out += _body_link_xml(robot, s, base_mass)
    for side in names.LEGS:
        out += _leg_xml(robot, s, side, foot_frames)
    if s == 1:
        out += _imu_xml(robot)
    else:
        yaw, pitch = names.intersegment_joint_names(s)
        out += _link_cube(robot, s)
        out += _joint(yaw, "revolute", body_link(s), intersegment_link(s), (h, 0.0, 0.0), (0.0, 0.0, -1.0),
                      (-robot.yaw_limit, robot.yaw_limit), robot)
        _, glued = body_mass_split(robot, s - 1, S, "per_segment")
        a, b, c = robot.body_size
        inertia = box_inertia(body_mass_total(robot, s - 1), a, b, c) * 0.5
        out += _link(glue_link(s), _inertial(glued, inertia, (h, 0.0, 0.0)))
        out += _joint(pitch, "revolute", intersegment_link(s), glue_link(s), (0.0, 0.0, 0.0), (0.0, -1.0, 0.0),
                      (-robot.pitch_limit, robot.pitch_limit), robot)
    return out + "</robot>\n"


def yaw_link(s: int) -> str:
    """single model, s >= 2: the child link of seg{s}_yaw, its frame at the intersegment joint point."""
    return f"seg{s}_yaw_link"


def single_urdf(robot: Robot, S: int, frames: bool = False) -> str:
    """single model: the whole robot as one tree (base = head body).

    A revolute joint turns its child about the child's frame origin, so the child of seg{s}_yaw, yaw_link(s),
    has its frame at the joint point and body s sits at (-L/2, 0, 0) of it. For physics (frames=False) body s's
    box, mass and legs are put straight on yaw_link(s) at that offset (a fixed link more per segment would cap
    the model at S = 14); its centre of mass frame is Sigma_{B_s}. With frames=True (the /robot_description of
    both models: same joints, same joint-value meaning; per_segment's glue links are physics only) yaw_link(s)
    is empty and a fixed joint puts body_link(s) = segN_body at the body centre, and the foot frames are added."""
    h = robot.segment_pitch / 2.0
    out = '<?xml version="1.0"?>\n<robot name="fcp_walker">\n' + _MATERIALS
    for s in range(1, S + 1):
        m = body_mass_total(robot, s)
        if s == 1:
            out += _body_link_xml(robot, s, m)
            out += _imu_xml(robot)
            parent, offset = body_link(1), (0.0, 0.0, 0.0)
        else:
            yaw, pitch = names.intersegment_joint_names(s)
            parent_prev = body_link(s - 1) if (frames or s == 2) else yaw_link(s - 1)
            off_prev = (0.0, 0.0, 0.0) if (frames or s == 2) else (-h, 0.0, 0.0)
            out += _link_cube(robot, s)
            out += _joint(pitch, "revolute", parent_prev, intersegment_link(s),
                          (off_prev[0] - h, 0.0, 0.0), (0.0, 1.0, 0.0), (-robot.pitch_limit, robot.pitch_limit), robot)
            if frames:
                out += _link(yaw_link(s), "")
                out += _body_link_xml(robot, s, m)
                out += _joint(f"seg{s}_body_joint", "fixed", yaw_link(s), body_link(s), (-h, 0.0, 0.0))
                parent, offset = body_link(s), (0.0, 0.0, 0.0)
            else:
                out += _body_link_xml(robot, s, m, name=yaw_link(s), offset=(-h, 0.0, 0.0))
                parent, offset = yaw_link(s), (-h, 0.0, 0.0)
            out += _joint(yaw, "revolute", intersegment_link(s), yaw_link(s), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                          (-robot.yaw_limit, robot.yaw_limit), robot)
        for side in names.LEGS:
            out += _leg_xml(robot, s, side, frames, parent=parent, offset=offset)
    return out + "</robot>\n"


def description_urdf(robot: Robot, S: int) -> str:
    """The URDF published on /robot_description: the single tree with body and foot frames (for viewers)."""
    return single_urdf(robot, S, frames=True)


def model_urdfs(robot: Robot, S: int, model: str) -> List[str]:
    """The URDF texts that make up `model`: S of them (segment 1 .. S) for per_segment, one for single."""
    check_model(model)
    if model == "single":
        return [single_urdf(robot, S)]
    return [segment_urdf(robot, s, S) for s in range(1, S + 1)]


def check_model(model: str) -> None:
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: allowed {' | '.join(MODELS)}")


def model_links(S: int, model: str) -> int:
    """Number of links (pybullet joints, fixed ones included) of the largest multibody of `model`."""
    per_segment_legs = 2 * len(names.LEG_JOINTS)
    if model == "single":
        return per_segment_legs * S + 2 * (S - 1) + 1
    return per_segment_legs + 2


MAX_LINKS = 128     # the stock pybullet 3.2.7 wheel: a multibody with more links cannot be read back


def check_loadable(S: int, model: str) -> None:
    """ValueError naming the limit when `model` cannot be loaded for S segments."""
    if model == "single" and model_links(S, model) > MAX_LINKS:
        raise ValueError(f"model 'single' at S = {S} has {model_links(S, model)} links; the pybullet wheel takes "
                         f"at most {MAX_LINKS} (S <= 16): use model 'per_segment'")

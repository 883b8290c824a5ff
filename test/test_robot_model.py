"""The robot model (fcp_sim_bridge.urdf) and the simulated world (fcp_sim_bridge.world): real pybullet physics.

Every tolerance below is a requirement or a measured margin (see the comments); none is set to make a test pass.
"""
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from fcp_common import names
from fcp_common.kinematics import forward_to_rear, in_reachable_area, leg_fk, leg_ik
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_common.terrain import stairs_profile
from fcp_common.transforms import quat_to_matrix, translation
from fcp_planner.plan import make_plan
from fcp_sim_bridge import urdf
from fcp_sim_bridge.anchors import GaitAnchors
from fcp_sim_bridge.world import World, spring_force, standing_configuration, tilt_rotation

ROBOT = load_robot()
G = 9.81


def tilt_deg(T):
    """Sec. 4.2 tilt: inclination of the body's y axis to the horizontal plane [deg]."""
    return float(np.degrees(np.arcsin(abs(T[2, 1]))))


def angle_deg(Ra, Rb):
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1.0) / 2.0, -1.0, 1.0))))


# --- URDF ---------------------------------------------------------------------------------------------------
def _links(text):
    root = ET.fromstring(text)
    out = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        out[link.get("name")] = float(m.get("value")) if m is not None else 0.0
    return root, out


def _segment_of(name):
    return int(name[3:].split("_")[0])


@pytest.mark.parametrize("model", urdf.MODELS)
def test_urdf_masses_table1(model):
    """Table 1: 30.5 kg a segment; the per_segment model moves half of body s-1 into seg s's glue link and
    keeps every total."""
    S = 5
    mass = {s: 0.0 for s in range(1, S + 1)}
    for text in urdf.model_urdfs(ROBOT, S, model):
        _, links = _links(text)
        for name, m in links.items():
            if name == urdf.imu_link():
                continue
            owner = _segment_of(name) - 1 if name.endswith("_glue") else _segment_of(name)
            mass[owner] += m
    for s in range(1, S + 1):
        assert mass[s] == pytest.approx(30.5, abs=1e-9), s
        assert ROBOT.segment_mass(s) == pytest.approx(30.5)
    if model == "per_segment":
        _, l1 = _links(urdf.segment_urdf(ROBOT, 1, S))
        _, l2 = _links(urdf.segment_urdf(ROBOT, 2, S))
        assert l1[names.body_frame(1)] == pytest.approx(25.5 / 2) and l2[urdf.glue_link(2)] == pytest.approx(25.5 / 2)
        _, lS = _links(urdf.segment_urdf(ROBOT, S, S))
        assert lS[names.body_frame(S)] == pytest.approx(25.0)       # the tail keeps all of its body


def test_urdf_joints_axes_and_names():
    """Joint names from fcp_common.names; axes and origins as the kinematics docstring states."""
    S, h = 4, ROBOT.segment_pitch / 2
    root = ET.fromstring(urdf.single_urdf(ROBOT, S))
    joints = {j.get("name"): j for j in root.findall("joint")}
    want = {n for s in range(1, S + 1) for n in names.segment_joint_names(s)}
    revolute = {n for n, j in joints.items() if j.get("type") == "revolute"}
    assert revolute == want

    def axis(j):
        return [float(v) for v in joints[j].find("axis").get("xyz").split()]

    def origin(j):
        return [float(v) for v in joints[j].find("origin").get("xyz").split()]

    assert axis("seg2_pitch") == [0, 1, 0] and axis("seg2_yaw") == [0, 0, 1]
    assert origin("seg2_pitch") == pytest.approx([-h, 0, 0]) and origin("seg3_pitch") == pytest.approx([-2 * h, 0, 0])
    for side, sg in (("R", -1), ("L", 1)):
        assert axis(f"seg1_{side}_coxa") == [0, 0, 1]
        assert axis(f"seg1_{side}_femur") == [sg, 0, 0] and axis(f"seg1_{side}_tibia") == [sg, 0, 0]
        assert origin(f"seg1_{side}_coxa") == pytest.approx([0, sg * ROBOT.leg.hip_y, 0])
    seg = ET.fromstring(urdf.segment_urdf(ROBOT, 3, S))
    sj = {j.get("name"): j for j in seg.findall("joint")}
    assert sj["seg3_yaw"].find("axis").get("xyz").split() == ["0", "0", "-1"]
    assert sj["seg3_pitch"].find("axis").get("xyz").split() == ["0", "-1", "0"]
    # the description URDF (for viewers) has segN_body at the body centre and the foot frames
    desc = {link.get("name") for link in ET.fromstring(urdf.description_urdf(ROBOT, S)).findall("link")}
    assert {names.body_frame(s) for s in range(1, S + 1)} <= desc
    assert {f for s in range(1, S + 1) for f in names.foot_names(s)} <= desc and names.IMU_FRAME in desc


def test_single_model_link_limit():
    """The stock pybullet wheel reads back at most 128 links: single loads to S = 16 and is refused above."""
    assert urdf.model_links(16, "single") <= urdf.MAX_LINKS < urdf.model_links(17, "single")
    with pytest.raises(ValueError, match="per_segment"):
        World(ROBOT, 17, model="single")


@pytest.mark.parametrize("model", urdf.MODELS)
def test_forward_kinematics_match_core(model):
    """Joint values mean the same in the simulator and in fcp_common.kinematics (both models): random
    intersegment and leg angles give the bodies ^{B_{s-1}}T_{B_s} = forward_to_rear and the feet leg_fk."""
    S = 4
    rng = np.random.default_rng(7)
    poses, joints = standing_configuration(ROBOT, S)
    for s in range(2, S + 1):
        yaw, pitch = names.intersegment_joint_names(s)
        joints[yaw], joints[pitch] = rng.uniform(-0.6, 0.6, 2)
        poses[s - 1] = poses[s - 2] @ forward_to_rear(ROBOT, joints[pitch], joints[yaw])
    for s in range(1, S + 1):
        for side in names.LEGS:
            for k, n in enumerate(names.leg_joint_names(s, side)):
                lo, hi = ROBOT.leg.limits[k]
                joints[n] = rng.uniform(lo, hi)
    with World(ROBOT, S, model=model) as w:
        w.set_initial_configuration(poses, joints)
        for s in range(1, S + 1):
            assert np.abs(w.body_pose(s) - poses[s - 1]).max() < 1e-9
            for side in names.LEGS:
                q = [joints[n] for n in names.leg_joint_names(s, side)]
                want = poses[s - 1][:3, :3] @ leg_fk(ROBOT, side, q) + poses[s - 1][:3, 3]
                assert np.linalg.norm(w.foot_position(s, side) - want) < 1e-6     # pybullet stores float32 frames
        n, pos, _, _ = w.read_joint_states(3)
        assert n == names.segment_joint_names(3)
        assert pos == pytest.approx([joints[x] for x in n], abs=1e-9)


def test_inconsistent_initial_configuration_is_refused():
    poses, joints = standing_configuration(ROBOT, 3)
    poses[2] = translation(0.01) @ poses[2]
    with World(ROBOT, 3) as w, pytest.raises(ValueError, match="segment 3"):
        w.set_initial_configuration(poses, joints)


# --- reachability ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("side", names.LEGS)
def test_reachable_areas_overlap(side):
    """Sec. 4.1 / issue: each foot's reachable area overlaps those of the feet before and after. A CP at the rear
    of one foot's area (x_hip - reach_x + 1 cm, nominal stance) is inside the next segment's area, and one at the
    front of the rear foot's area is inside the forward segment's, for the straight robot."""
    L = ROBOT.segment_pitch
    rc = ROBOT.reach
    sg = 1.0 if side == "L" else -1.0
    y = sg * ROBOT.foot_lateral
    z = -(ROBOT.body_height - ROBOT.leg.foot_radius)
    rear = np.array([-rc.reach_x + 0.01, y, z])
    assert in_reachable_area(ROBOT, side, rear)
    assert in_reachable_area(ROBOT, side, rear + [L, 0, 0])      # the same point in the rear segment's frame
    front = np.array([rc.reach_x - 0.01, y, z])
    assert in_reachable_area(ROBOT, side, front)
    assert in_reachable_area(ROBOT, side, front - [L, 0, 0])     # ... in the forward segment's frame
    assert 2 * rc.reach_x - L > 0.1                                # the overlap stated in config/robot.yaml


# --- standing -------------------------------------------------------------------------------------------------
def _stand(S, model="per_segment", seconds=5.0, **kw):
    with World(ROBOT, S, model=model, **kw) as w:
        F0 = w.foot_poses()[:, :, :3, 3]
        worst_tilt, min_force, touching = 0.0, np.inf, []
        for _ in range(int(round(seconds / w.control_dt))):
            w.step_control_tick()
            touching += w.body_ground_contacts()
            if w.tick % 12 == 0:
                worst_tilt = max(worst_tilt, max(tilt_deg(T) for T in w.body_poses()))
                min_force = min(min_force, min(min(w.foot_contact_forces(s)) for s in range(1, S + 1)))
        F = w.foot_poses()[:, :, :3, 3]
        forces = np.array([w.foot_contact_forces(s) for s in range(1, S + 1)])       # (S, 2)
        total = float(forces.sum())
        pe, ae = w.constraint_errors()
        return dict(tilt=worst_tilt, min_force=min_force, touching=touching,
                    slip=float(np.linalg.norm((F - F0)[:, :, :2], axis=2).max()), total=total, weight=S * 30.5 * G,
                    sink=F0[:, :, 2] - F[:, :, 2], forces=forces,
                    cerr=(float(pe.max()), float(np.degrees(ae.max()))))


@pytest.mark.parametrize("S,model", [(3, "per_segment"), (10, "per_segment"), (40, "per_segment"), (10, "single")])
def test_robot_stands_5s(S, model):
    """Issue 2: stands 5 s of sim time: every foot in contact, body tilt < 0.5 deg, no body touches the ground."""
    r = _stand(S, model)
    assert r["touching"] == []
    assert r["tilt"] < 0.5
    assert r["min_force"] > 50.0                 # every foot carries load at every sampled tick (~147 N each)
    assert r["total"] == pytest.approx(r["weight"], rel=1e-3)
    assert r["slip"] < 1e-3                      # horizontal; measured 0.011-0.013 mm
    # the compliant foot pad carries each foot's load: it is pressed in by F / k (the feet start touching);
    # measured within 0.012 mm of F / k (0.5 mm) at S = 3, 10, 40. Rigid contacts (the pad ignored) sink 0.01 mm
    assert r["sink"] == pytest.approx(r["forces"] / ROBOT.foot_pad_stiffness, rel=0.05, abs=5e-5)
    if model == "per_segment":
        assert r["cerr"][0] < 0.5e-3 and r["cerr"][1] < 0.1     # measured 0.09 mm / 0.001 deg (the pad's CFM)


def test_commanded_joint_angle_reached():
    """A commanded joint angle is reached: the right femur of segment 2 lifts its foot by +0.35 rad (the other
    five feet carry the robot), then the right coxa swings +0.3 rad; both within 1 mrad after 0.5 s each."""
    with World(ROBOT, 3) as w:
        q0 = w.targets()
        for name, dq in (("seg2_R_femur", 0.35), ("seg2_R_coxa", 0.3)):
            w.apply_commands({name: q0[name] + dq})
            for _ in range(24):
                w.step_control_tick()
            n, pos, _, _ = w.read_joint_states(2)
            assert pos[n.index(name)] == pytest.approx(q0[name] + dq, abs=1e-3)
        assert w.foot_contact_forces(2)[0] == 0.0                       # the foot is in the air
        assert max(tilt_deg(T) for T in w.body_poses()) < 0.5
        assert w.body_ground_contacts() == []


def test_joint_targets_are_clipped_to_limits():
    with World(ROBOT, 3) as w:
        w.apply_commands({"seg2_yaw": 5.0, "seg2_pitch": float("nan")})
        assert w.targets()["seg2_yaw"] == pytest.approx(ROBOT.yaw_limit)
        assert w.targets()["seg2_pitch"] == 0.0 and w.rejected_commands == 1
        with pytest.raises(KeyError):
            w.apply_commands({"seg9_yaw": 0.1})


def test_passive_intersegment_has_no_motor():
    with World(ROBOT, 3, intersegment="passive") as w:
        for _ in range(3):
            w.step_control_tick()
        _, _, _, eff = w.read_joint_states(2)
        assert eff[0] == 0.0 and eff[1] == 0.0 and np.abs(eff[2:]).max() > 1.0


# --- IMU --------------------------------------------------------------------------------------------------------
def test_imu_reports_tilt_of_tilted_ground():
    """The head IMU on a flat ground tilted by roll 4 deg, pitch -3 deg (the robot standing on it): orientation =
    the ground's rotation within 0.05 deg, angular velocity ~0, proper acceleration = g in the body frame."""
    roll, pitch = np.radians(4.0), np.radians(-3.0)
    R = tilt_rotation(roll, pitch)
    with World(ROBOT, 3, ground_tilt=(roll, pitch)) as w:
        for _ in range(48):
            w.step_control_tick()
        q, omega = w.imu()
        Rm = quat_to_matrix(q)
        assert angle_deg(Rm, R) < 0.05
        assert np.degrees(np.arcsin(Rm[2, 1])) == pytest.approx(np.degrees(np.arcsin(R[2, 1])), abs=0.05)
        assert np.linalg.norm(omega) < 1e-3
        acc = w.imu_linear_acceleration()
        assert acc == pytest.approx(Rm.T @ np.array([0.0, 0.0, G]), abs=0.02)
        assert w.body_ground_contacts() == []


# --- terrain ----------------------------------------------------------------------------------------------------
def test_stairs_face_is_pi_over_3():
    """The stairs of config/scenarios/stairs.yaml, probed with rays: the steepest face measures pi/3 within 0.5
    deg (its surface normal too), and the surface follows Terrain.height within 1 mm farther than 2 mm from a
    corner (pybullet rounds convex-hull corners by its 1 mm margin)."""
    t = load_scenario("stairs").terrain
    with World(ROBOT, 3, terrain=t) as w:
        y = 5.0        # clear of the robot
        xs = np.linspace(t.start_x - 0.2, t.end_x + 0.2, 600)
        hits = w.ray_test([[x, y, 2.0] for x in xs], [[x, y, -2.0] for x in xs])
        z = np.array([h[1][2] for h in hits])
        run = t.face_run
        corners = stairs_profile(t)[:, 0]
        away = np.array([np.abs(corners - x).min() > 0.002 for x in xs])     # measured: 0.06 mm beyond 2 mm
        assert np.abs(z - t.height(xs))[away].max() < 1e-3
        slopes = []
        for k in range(t.steps_up):
            x0 = t.start_x + k * (run + t.tread)
            a, b = x0 + 0.2 * run, x0 + 0.8 * run
            ha, hb = w.ray_test([[a, y, 2.0], [b, y, 2.0]], [[a, y, -2.0], [b, y, -2.0]])
            slopes.append(np.degrees(np.arctan2(hb[1][2] - ha[1][2], b - a)))
            assert np.degrees(np.arccos(ha[2][2])) == pytest.approx(60.0, abs=0.5)
        assert max(slopes) == pytest.approx(60.0, abs=0.5)


# --- the two models ----------------------------------------------------------------------------------------------
def _scripted_motion(model, S=5, ticks=120):
    """The tail lifts both feet 6 cm (its body then hangs from segment S-1 through the intersegment joint and
    the glue constraint), swings its yaw by 0.2 sin and pitches by -0.1 while up; the head lifts its right foot
    5 cm; everything returns. Returns per tick (body poses (S,4,4), feet (S,2,3), joint positions)."""
    _, j0 = standing_configuration(ROBOT, S)
    out = []
    with World(ROBOT, S, model=model) as w:
        for k in range(ticks):
            t = k * w.control_dt
            lift_tail = 0.06 * np.sin(np.pi * np.clip((t - 0.2) / 1.2, 0, 1))
            lift_head = 0.05 * np.sin(np.pi * np.clip((t - 1.0) / 1.0, 0, 1))
            cmd = {}
            for s, side, dz in ((S, "R", lift_tail), (S, "L", lift_tail), (1, "R", lift_head)):
                jn = names.leg_joint_names(s, side)
                p = leg_fk(ROBOT, side, [j0[n] for n in jn]) + np.array([0.0, 0.0, dz])
                cmd.update(zip(jn, leg_ik(ROBOT, side, p).q))
            sw = np.clip((t - 0.4) / 0.8, 0, 1)
            cmd[f"seg{S}_yaw"] = 0.2 * np.sin(2 * np.pi * sw)
            cmd[f"seg{S}_pitch"] = -0.1 * np.sin(np.pi * sw)
            w.apply_commands(cmd)
            w.step_control_tick()
            out.append((w.body_poses(), w.foot_poses()[:, :, :3, 3],
                        np.concatenate([w.read_joint_states(s)[1] for s in range(1, S + 1)])))
    return out


def test_models_agree_on_scripted_motion():
    """per_segment vs single at S = 5 on the same scripted motion. Measured on this machine: bodies 0.8 mm and
    0.05 deg apart at most, feet 0.9 mm, joints 2.9 mrad. Tolerances: 2 mm, 0.15 deg, 2.5 mm, 10 mrad."""
    a, b = _scripted_motion("single"), _scripted_motion("per_segment")
    S = a[0][0].shape[0]
    dp = max(np.abs(x[0][:, :3, 3] - y[0][:, :3, 3]).max() for x, y in zip(a, b))
    da = max(angle_deg(x[0][s, :3, :3], y[0][s, :3, :3]) for x, y in zip(a, b) for s in range(S))
    df = max(np.abs(x[1] - y[1]).max() for x, y in zip(a, b))
    dq = max(np.abs(x[2] - y[2]).max() for x, y in zip(a, b))
    assert dp < 2e-3 and da < 0.15 and df < 2.5e-3 and dq < 0.01, (dp, da, df, dq)
    # it did move: the tail swung and came back
    yaw_idx = 6 * 4 + 2 * 3          # seg5_yaw in the concatenated joint vector (segments 1-4 come first)
    assert max(abs(x[2][yaw_idx]) for x in a) > 0.15


def test_same_inputs_give_identical_physics():
    """Determinism: two worlds, same commands -> bit-identical joint trajectories."""
    runs = [_scripted_motion("per_segment", ticks=60) for _ in range(2)]
    for x, y in zip(*runs):
        assert np.array_equal(x[2], y[2]) and np.array_equal(x[0], y[0])


# --- the virtual spring (Sec. 4.1) -----------------------------------------------------------------------------
def test_spring_force_law():
    a = np.array([1.0, 2.0, 0.015])
    f = spring_force(ROBOT, a + [0.002, -0.001, 0.0], a)
    assert f == pytest.approx([-60.0, 30.0, 0.0])                        # F = -k d, horizontal, k = 30000 N/m
    f = spring_force(ROBOT, a + [0.02, 0.0, 0.01], a)
    assert np.linalg.norm(f) == pytest.approx(300.0) and f[2] == 0.0   # clipped at 300 N, still horizontal
    assert not spring_force(ROBOT, a + [0.031, 0.0, 0.0], a).any()      # outside the 0.03 m hemisphere
    assert not spring_force(ROBOT, a + [0.0, 0.0, -0.02], a).any()      # below the ground under the anchor
    assert spring_force(ROBOT, a + [0.0, 0.0, 0.025], a) == pytest.approx([0, 0, 0])   # above it: zero pull


def test_spring_acts_on_anchored_foot_only_when_enabled():
    for enabled in (True, False):
        with World(ROBOT, 3, virtual_spring=enabled) as w:
            w.step_control_tick()
            foot = w.foot_position(2, "R")
            w.set_spring_anchor(2, "R", foot + [0.005, 0.0, 0.0])
            w.step_control_tick()
            f = w.spring_forces().get((2, "R"))
            if enabled:
                # F = k d with d the anchor's offset from the foot at the last step (the foot, on its compliant
                # pad, gives a little towards the anchor in the tick): k d = 30000 N/m * ~5 mm
                d = foot[0] + 0.005 - w.foot_position(2, "R")[0]
                assert f[0] == pytest.approx(30000.0 * d, rel=0.02) and 0.004 < d <= 0.005
                assert f[1] == pytest.approx(0.0, abs=5.0)
            else:
                assert f is None
            w.set_spring_anchor(2, "R", None)
            assert (2, "R") not in w.spring_anchors()


def test_gait_anchors_follow_the_hand_over():
    """Anchor of a leg entering mode 4 on CP j = the forward segment's foot standing on j (s >= 2), its own foot
    for the head; released on leaving mode 4; in lockstep only messages of earlier ticks are used."""
    with World(ROBOT, 3, virtual_spring=True) as w:
        w.step_control_tick()
        g = GaitAnchors(w, n_cps=10)
        g.push(0, 1, [4, 6, 4, 5])        # head: R on C6, L on C5
        g.push(1, 2, [4, 4, 4, 5])        # seg 2: L takes C5 from the head's left foot
        g.apply(before_tick=1)
        assert set(w.spring_anchors()) == {(1, "R"), (1, "L")}
        assert g.taken[5] == pytest.approx(w.foot_position(1, "R")) and np.isnan(g.taken[0, 0])
        g.apply(before_tick=2)
        anchors = w.spring_anchors()
        assert anchors[(2, "L")] == pytest.approx(w.foot_position(1, "L"))      # the forward foot on C5
        assert anchors[(2, "R")] == pytest.approx(w.foot_position(2, "R"))      # nobody forward on C4: own foot
        g.push(2, 2, [1, -1, 4, 5])
        g.apply()
        assert (2, "R") not in w.spring_anchors() and (2, "L") in w.spring_anchors()


# --- the plan's initial configuration -----------------------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["straight", "stairs"])
def test_plan_initial_configuration_stands_on_its_cps(scenario):
    """The bridge starts from the plan: S = 5 placed by make_plan stands 2 s with every foot on its initial CP
    (within 2 mm), no body on the ground."""
    robot = ROBOT.with_segments(5)
    scn = load_scenario(scenario)
    plan = make_plan(robot, scn)
    with World(robot, model="per_segment", terrain=scn.terrain) as w:
        w.set_initial_configuration(plan.initial_body_poses(), plan.initial_joint_positions())
        for _ in range(96):
            w.step_control_tick()
        assert w.body_ground_contacts() == []
        for s in range(1, 6):
            for col, side in enumerate(names.LEGS):
                cp = plan.cps[plan.initial_cp[s - 1, col] - 1]
                foot, force = w.foot_position(s, side), w.foot_contact_forces(s)[col]
                assert np.linalg.norm(foot[:2] - cp[:2]) < 2e-3
                # the compliant pad pressed in by its load F / k
                assert foot[2] == pytest.approx(cp[2] - force / ROBOT.foot_pad_stiffness, abs=2e-3)
                assert force > 20.0

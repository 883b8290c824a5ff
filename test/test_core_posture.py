"""Desired body postures and intersegment targets (eq. 18, 21-31), checked through the real joint kinematics.

The intersegment joint of kinematics.py is the ground truth here: ^{B_{s-1}}T_{B_s} = forward_to_rear(beta, gamma)
(rear body seen from the forward one) and ^{B_s}T_{B_{s-1}} = rear_to_forward(beta, gamma). A solved target is
accepted only when *moving the joint* to it (B_{s-1} still and B_s moved for s >= 3; B_2 still and B_1 moved for
s = 2) really points the moved body along the desired direction; the tests never re-use the formula under test.
"""
import numpy as np
import pytest

from fcp_common.cp_frames import cp_frame
from fcp_common.kinematics import forward_to_rear, intersegment_rotation, rear_to_forward
from fcp_common.robot import load_robot
from fcp_common.transforms import apply, homogeneous, invert, rot_x, rot_y, rot_z
from fcp_segment.posture import (
    desired_body_in_body,
    head_desired_posture,
    head_rotation,
    intersegment_targets,
    rear_desired_posture,
    roll_rotation,
    solve_head_angles,
    solve_intersegment_head,
    solve_intersegment_rear,
    stance_foot_target,
    tilt_angle,
    vertical_in_body,
)

ROBOT = load_robot()
N_RANDOM = 300


def angle_between(a, b) -> float:
    """Angle [rad] between two (3,) vectors, accurate near 0 (arccos of the dot product resolves only
    ~1.5e-8 rad there, too coarse for a 1e-9 test)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def random_rotation(rng):
    return rot_z(rng.uniform(-np.pi, np.pi)) @ rot_y(rng.uniform(-1.2, 1.2)) @ rot_x(rng.uniform(-np.pi, np.pi))


def random_pose(rng):
    return homogeneous(random_rotation(rng), rng.uniform(-3.0, 3.0, 3))


def random_joint(rng):
    """(beta, gamma) inside the intersegment joint limits."""
    return rng.uniform(-ROBOT.pitch_limit, ROBOT.pitch_limit), rng.uniform(-ROBOT.yaw_limit, ROBOT.yaw_limit)


def random_cp_frame(rng):
    """^G T_{C_i} from three random world CPs (eq. 8-10)."""
    while True:
        p = rng.normal(size=(3, 3))
        try:
            return cp_frame(*p)
        except ValueError:
            continue


# --- eq. 27-28 (s >= 3): B_{s-1} held still, B_s moved -----------------------------------------------------------
def test_eq27_28_targets_point_the_rear_body_along_the_desired_direction_through_the_joint():
    rng = np.random.default_rng(10)
    worst = 0.0
    for _ in range(N_RANDOM):
        T_prev = random_pose(rng)                              # ^G T_{B_{s-1}}, held still
        b, g = random_joint(rng)                               # present joint angles
        T_s = T_prev @ forward_to_rear(ROBOT, b, g)            # ^G T_{B_s} now
        T_c = random_cp_frame(rng)                             # ^G T_{C_i}
        bt, gt = random_joint(rng)                             # a pose the joint can reach ...
        d_world = (T_prev @ forward_to_rear(ROBOT, bt, gt))[:3, 0]     # ... gives the desired forward axis
        d_ci = T_c[:3, :3].T @ d_world                         # eq. 19: ^{C_i}e_{B_s* x}
        R_ci_bs = T_c[:3, :3].T @ T_s[:3, :3]                  # eq. 12: ^{C_i}_{B_s}R
        b_s, g_s = intersegment_targets(R_ci_bs, d_ci, b, g)   # eq. 27-28
        T_star = T_prev @ forward_to_rear(ROBOT, b_s, g_s)     # move the joint, B_{s-1} still
        err = angle_between(T_star[:3, 0], d_world)
        worst = max(worst, err)
        assert err < 1e-9
        # the branch |gamma| <= pi/2 is unique: the solution is the pose that generated the direction
        assert b_s == pytest.approx(bt, abs=1e-9) and g_s == pytest.approx(gt, abs=1e-9)
    assert worst < 1e-9


def test_eq27_28_with_arbitrary_forward_directions():
    """Any direction with a forward component is reachable by pitch + yaw; the moved body points along it."""
    rng = np.random.default_rng(11)
    for _ in range(N_RANDOM):
        w = rng.normal(size=3)
        w[0] = abs(w[0]) + 0.05
        w /= np.linalg.norm(w)
        b, g = solve_intersegment_rear(w)
        assert abs(g) <= np.pi / 2
        axis = forward_to_rear(ROBOT, b, g)[:3, 0]             # ^{B_{s-1}}e_{B_s x}
        assert angle_between(axis, w) < 1e-9


def test_eq27_28_known_case_rear_body_yawed_left_and_pitched():
    # the rear body must point 20 deg to the left of the forward body and, in the plane it then faces, 10 deg
    # down: ^{B_{s-1}}e_{B_s x} = R_y(10 deg) R_z(20 deg) e_x = [cb cg, sg, -sb cg]
    b0, g0 = np.radians(10.0), np.radians(20.0)
    w = np.array([np.cos(b0) * np.cos(g0), np.sin(g0), -np.sin(b0) * np.cos(g0)])
    b, g = solve_intersegment_rear(w)
    assert np.degrees(b) == pytest.approx(10.0, abs=1e-12) and np.degrees(g) == pytest.approx(20.0, abs=1e-12)
    assert angle_between(forward_to_rear(ROBOT, b, g)[:3, 0], w) < 1e-12
    # gamma > 0 swings the rear body's nose to the left: its centre goes to the right of the forward body's axis
    assert forward_to_rear(ROBOT, 0.0, g)[1, 3] < 0.0


def test_eq29_desired_posture_has_x_along_the_tangent_and_is_the_moved_body():
    rng = np.random.default_rng(12)
    for _ in range(N_RANDOM):
        T_prev = random_pose(rng)
        b, g = random_joint(rng)
        T_s = T_prev @ forward_to_rear(ROBOT, b, g)
        T_c = random_cp_frame(rng)
        bt, gt = random_joint(rng)
        d_world = (T_prev @ forward_to_rear(ROBOT, bt, gt))[:3, 0]
        d_ci = T_c[:3, :3].T @ d_world
        R_bs_ci = T_s[:3, :3].T @ T_c[:3, :3]                  # ^{B_s}_{C_i}R
        b_s, g_s = intersegment_targets(R_bs_ci.T, d_ci, b, g)
        R = rear_desired_posture(R_bs_ci, b, g, b_s, g_s)      # eq. 29: ^{B_s*}_{C_i}R
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert angle_between(R.T @ np.array([1.0, 0.0, 0.0]), d_ci) < 1e-9      # x of B_s* along eq. 19
        # and it is the orientation of the body the joint really moves to
        T_star = T_prev @ forward_to_rear(ROBOT, b_s, g_s)
        assert np.allclose(R, T_star[:3, :3].T @ T_c[:3, :3], atol=1e-12)


# --- eq. 30-31 (s = 2): B_2 held still, B_1 moved ----------------------------------------------------------------
def test_eq30_31_targets_point_the_head_along_the_desired_direction_through_the_joint():
    rng = np.random.default_rng(13)
    for _ in range(N_RANDOM):
        T_2 = random_pose(rng)                                 # ^G T_{B_2}, held still
        bt, gt = random_joint(rng)
        d_world = (T_2 @ rear_to_forward(ROBOT, bt, gt))[:3, 0]
        w = T_2[:3, :3].T @ d_world                            # ^{B_2}e_{B_1* x}
        b2, g2 = solve_intersegment_head(w)
        T_1 = T_2 @ rear_to_forward(ROBOT, b2, g2)             # move the joint, B_2 still
        assert angle_between(T_1[:3, 0], d_world) < 1e-9
        assert b2 == pytest.approx(bt, abs=1e-9) and g2 == pytest.approx(gt, abs=1e-9)


def test_eq30_31_through_a_cp_frame_like_the_controller():
    """The controller brings the head's tangent into Sigma_{B_2} through a CP frame of segment 2:
    w = ^{B_2}_{C_i}R ^{C_i}_G R ^G e. Moving the joint to the answer points B_1 along ^G e."""
    rng = np.random.default_rng(14)
    for _ in range(100):
        T_2 = random_pose(rng)
        T_c = random_cp_frame(rng)
        bt, gt = random_joint(rng)
        e_world = (T_2 @ rear_to_forward(ROBOT, bt, gt))[:3, 0]
        R_b2_c = T_2[:3, :3].T @ T_c[:3, :3]
        w = R_b2_c @ (T_c[:3, :3].T @ e_world)
        b2, g2 = solve_intersegment_head(w)
        assert angle_between((T_2 @ rear_to_forward(ROBOT, b2, g2))[:3, 0], e_world) < 1e-9


def test_eq30_must_be_read_transposed_the_literal_reading_turns_the_head_the_wrong_way():
    """As printed, eq. 30 is ^{B_1*}_{B_2}R = M(beta, gamma) (the eq. 26 matrix) and eq. 31 then asks
    ^{B_2}e_{B_1* x} = M^T e_x = first ROW of M = [cb cg, sg, -sb cg]. But with the joint that eq. 26 describes
    (^{B_2}_{B_1}R = M), the head's axis seen from B_2 is the first COLUMN of M = [cb cg, -cb sg, sb]: the
    literal solution mirrors yaw and pitch, so the head turns away from the tangent. Ours is exact."""
    rng = np.random.default_rng(15)
    literal_errors, ours = [], []
    for _ in range(N_RANDOM):
        bt, gt = rng.uniform(0.2, 0.8), rng.uniform(0.2, 0.8)
        bt *= rng.choice([-1, 1])
        gt *= rng.choice([-1, 1])
        w = rear_to_forward(ROBOT, bt, gt)[:3, 0]             # desired head axis in Sigma_{B_2}
        # literal: first row of eq. 30 = w  ->  gamma = asin(w_y), beta = atan2(-w_z, w_x)
        b_lit, g_lit = float(np.arctan2(-w[2], w[0])), float(np.arcsin(w[1]))
        literal_errors.append(angle_between(rear_to_forward(ROBOT, b_lit, g_lit)[:3, 0], w))
        b2, g2 = solve_intersegment_head(w)
        ours.append(angle_between(rear_to_forward(ROBOT, b2, g2)[:3, 0], w))
        # the literal reading flips the sign of both angles (to first order): the wrong way
        assert np.sign(g_lit) == -np.sign(gt) and np.sign(b_lit) == -np.sign(bt)
    assert max(ours) < 1e-9
    assert min(literal_errors) > np.radians(20.0)          # at least 2 * 0.2 rad minus curvature
    # a concrete case: the head should turn 30 deg left; the literal reading turns it 30 deg right
    w = rot_z(np.radians(30.0))[:, 0]
    b_lit, g_lit = float(np.arctan2(-w[2], w[0])), float(np.arcsin(w[1]))
    head_lit = rear_to_forward(ROBOT, b_lit, g_lit)[:3, 0]
    assert np.degrees(np.arctan2(head_lit[1], head_lit[0])) == pytest.approx(-30.0, abs=1e-9)
    b2, g2 = solve_intersegment_head(w)
    head = rear_to_forward(ROBOT, b2, g2)[:3, 0]
    assert np.degrees(np.arctan2(head[1], head[0])) == pytest.approx(30.0, abs=1e-9)


def test_the_two_solvers_are_not_interchangeable():
    """A wrong solver (rear formula for the head or vice versa) misses the direction: the test above has teeth."""
    w = np.array([np.cos(0.4) * np.cos(0.5), np.cos(0.4) * np.sin(0.5), np.sin(0.4)])
    b, g = solve_intersegment_rear(w)
    assert angle_between(rear_to_forward(ROBOT, b, g)[:3, 0], w) > 0.5
    b, g = solve_intersegment_head(w)
    assert angle_between(forward_to_rear(ROBOT, b, g)[:3, 0], w) > 0.5


# --- head (eq. 20-25) ---------------------------------------------------------------------------------------------
def test_eq23_head_rotation_is_the_transposed_roll_pitch_yaw_product():
    rng = np.random.default_rng(16)
    for _ in range(200):
        a, b, g = rng.uniform(-np.pi, np.pi, 3)
        R = head_rotation(a, b, g)
        assert np.allclose(R, (rot_x(a) @ rot_y(b) @ rot_z(g)).T, atol=1e-14)
        assert np.isclose(np.linalg.det(R), 1.0)
    # a pure yaw of +90 deg: ^{B_1*}_{B_1}R maps the old y axis onto the new x axis
    assert np.allclose(head_rotation(0.0, 0.0, np.pi / 2) @ [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("phi", [-0.5, -0.2, -0.05, 0.0, 0.1, 0.3, 0.6])
def test_eq21_tilt_of_a_rolled_body_is_minus_the_roll(phi):
    rng = np.random.default_rng(17)
    for _ in range(20):
        yaw, pitch = rng.uniform(-np.pi, np.pi), rng.uniform(-0.6, 0.6)
        R = rot_z(yaw) @ rot_y(pitch) @ rot_x(phi)        # ^G_{B_1}R: rolled by phi about its own x
        e_G = vertical_in_body(R)                          # eq. 20
        assert np.allclose(R @ e_G, [0.0, 0.0, 1.0], atol=1e-15)
        assert tilt_angle(e_G) == pytest.approx(-phi, abs=1e-12)      # eq. 21
        # rolling back by alpha = theta_tilt (the first factor of eq. 23) levels the lateral axis
        assert abs((R @ rot_x(tilt_angle(e_G)))[2, 1]) < 1e-12


def test_head_target_roll_cancels_a_measured_tilt():
    """The head rolled by phi (and pitched, yawed) aims along a horizontal tangent: the desired posture has x on
    the tangent and a horizontal lateral axis; without the roll term it would keep the tilt."""
    rng = np.random.default_rng(18)
    for _ in range(200):
        phi = rng.uniform(-0.5, 0.5)
        R_g_b1 = rot_z(rng.uniform(-np.pi, np.pi)) @ rot_y(rng.uniform(-0.4, 0.4)) @ rot_x(phi)
        T_c = random_cp_frame(rng)
        heading = np.arctan2(R_g_b1[1, 0], R_g_b1[0, 0]) + rng.uniform(-0.6, 0.6)
        d_world = np.array([np.cos(heading), np.sin(heading), 0.0])       # horizontal tangent
        R_b1_c = R_g_b1.T @ T_c[:3, :3]
        d_ci = T_c[:3, :3].T @ d_world
        R_star_c, (alpha, beta, gamma) = head_desired_posture(R_b1_c, d_ci, vertical_in_body(R_g_b1))
        assert alpha == pytest.approx(-phi, abs=1e-12)
        R_g_star = T_c[:3, :3] @ R_star_c.T                # ^G_{B_1*}R
        assert angle_between(R_g_star[:, 0], d_world) < 1e-9            # eq. 24-25: x on the tangent
        assert abs(R_g_star[2, 1]) < 1e-9                                # lateral axis horizontal
        # it is the head pose reached from B_1 by the eq. 23 angles
        assert np.allclose(R_g_star, R_g_b1 @ head_rotation(alpha, beta, gamma).T, atol=1e-12)
        if abs(phi) > 0.05:
            # the same aim without the roll correction keeps the body tilted
            b0, g0 = solve_head_angles(R_b1_c @ d_ci, 0.0)
            tilted = R_g_b1 @ head_rotation(0.0, b0, g0).T
            assert abs(tilted[2, 1]) > 0.5 * abs(np.sin(phi)) * np.cos(0.4)


def test_head_forward_axis_follows_a_sloped_tangent():
    """eq. 24-25 solve for the forward axis exactly for any tangent (stairs: pitched tangents)."""
    rng = np.random.default_rng(19)
    for _ in range(200):
        R_g_b1 = random_rotation(rng)
        T_c = random_cp_frame(rng)
        d_world = R_g_b1 @ (rot_z(rng.uniform(-0.8, 0.8)) @ rot_y(rng.uniform(-0.8, 0.8)))[:, 0]
        R_b1_c = R_g_b1.T @ T_c[:3, :3]
        R_star_c, _ = head_desired_posture(R_b1_c, T_c[:3, :3].T @ d_world, vertical_in_body(R_g_b1))
        assert angle_between((T_c[:3, :3] @ R_star_c.T)[:, 0], d_world) < 1e-9


def test_head_roll_residual_with_a_sloped_tangent_is_that_of_eq23_as_printed():
    """Documents a property of eq. 23 (yaw applied last, about the already pitched z axis): alpha = theta_tilt
    levels the lateral axis exactly when the tangent is horizontal (test above) or when no yaw is needed; for a
    sloped tangent d reached with a yaw correction gamma the lateral axis keeps the tilt asin(-d_z tan(gamma))
    (0.4 deg for a 7 deg stair slope and a 3 deg yaw)."""
    rng = np.random.default_rng(22)
    for _ in range(200):
        phi, psi, theta = rng.uniform(-0.4, 0.4), rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3)
        R_g_b1 = rot_z(psi) @ rot_y(theta) @ rot_x(phi)
        d_world = rot_z(psi + rng.uniform(-0.4, 0.4)) @ rot_y(rng.uniform(-0.3, 0.3)) @ np.array([1.0, 0, 0])
        T_c = random_cp_frame(rng)
        R_star_c, (alpha, beta, gamma) = head_desired_posture(R_g_b1.T @ T_c[:3, :3], T_c[:3, :3].T @ d_world,
                                                              vertical_in_body(R_g_b1))
        R_g_star = T_c[:3, :3] @ R_star_c.T
        assert angle_between(R_g_star[:, 0], d_world) < 1e-9
        assert R_g_star[2, 1] == pytest.approx(-d_world[2] * np.tan(gamma), abs=1e-12)
    # no yaw needed: level for any slope
    R_g_b1 = rot_z(0.5) @ rot_y(0.1) @ rot_x(0.3)
    d_world = rot_z(0.5) @ rot_y(-0.2) @ np.array([1.0, 0.0, 0.0])
    R_star_c, (_, _, gamma) = head_desired_posture(R_g_b1.T, d_world, vertical_in_body(R_g_b1))
    assert abs(gamma) < 1e-12 and abs(R_star_c.T[2, 1]) < 1e-12


# --- eq. 18 ------------------------------------------------------------------------------------------------------
def test_eq18_stance_foot_target_is_the_cp_in_the_desired_body_frame_known_layout():
    # desired body B_s*: centre (1.0, 0.5, 0.22), heading 30 deg left; a left-side CP on the ground
    T_star = homogeneous(rot_z(np.radians(30.0)), [1.0, 0.5, 0.22])
    c30, s30 = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    # the CP 0.05 m ahead of and 0.32 m left of the body centre, on the ground (foot centre at z = 0.015)
    cp = np.array([1.0, 0.5, 0.015]) + 0.05 * np.array([c30, s30, 0.0]) + 0.32 * np.array([-s30, c30, 0.0])
    nxt = cp + np.array([0.4 * c30 + 0.64 * s30, 0.4 * s30 - 0.64 * c30, 0.0])     # next CP, on the right
    T_c = cp_frame(cp, nxt, cp + 0.4 * np.array([c30, s30, 0.0]))                  # ^G T_{C_i}
    R_bstar_c = T_star[:3, :3].T @ T_c[:3, :3]                                      # ^{B_s*}_{C_i}R
    p_c_bstar = apply(invert(T_c), T_star[:3, 3])                                    # eq. 17
    x4 = stance_foot_target(R_bstar_c, p_c_bstar)                                   # eq. 18
    assert np.allclose(x4, [0.05, 0.32, 0.015 - 0.22], atol=1e-12)
    rng = np.random.default_rng(20)
    for _ in range(100):
        T_star, T_c = random_pose(rng), random_pose(rng)
        x4 = stance_foot_target(T_star[:3, :3].T @ T_c[:3, :3], apply(invert(T_c), T_star[:3, 3]))
        assert np.allclose(x4, apply(invert(T_star), T_c[:3, 3]), atol=1e-12)


def test_intersegment_rotation_is_the_joint_of_the_chain():
    """Sanity of the ground truth used above: eq. 26 is the rotation between the bodies forward_to_rear moves."""
    rng = np.random.default_rng(21)
    for _ in range(50):
        b, g = random_joint(rng)
        assert np.allclose(forward_to_rear(ROBOT, b, g)[:3, :3].T, intersegment_rotation(b, g), atol=1e-14)


# --- eq. 27-29 with the forward body held at a rolled reference (issue 9 item 2) -------------------------------
def test_eq27_29_with_a_rolled_forward_reference_turn_the_body_from_that_reference():
    """With the forward body held at B_ref = B_{s-1} rolled by a (^{B_{s-1}}_{B_ref}R = R_x(a)): the desired body
    faces along the tangent (eq. 27-28) and is B_ref turned by the target joint, checked against the joint's own
    kinematics (kinematics.rear_to_forward, not eq. 26): ^{B_s*}_{C_i}R ^{C_i}_{B_ref}R = ^{B_s}_{B_{s-1}}R at the
    target angles. a = 0 (or None) is the paper's literal reading."""
    rng = np.random.default_rng(91)
    worst_dir = worst_rel = 0.0
    for _ in range(N_RANDOM):
        R_ci_bs = random_rotation(rng)                         # ^{C_i}_{B_s}R
        b, g = random_joint(rng)
        a = rng.uniform(-0.3, 0.3)
        R_ref = rot_x(a)                                       # independent of roll_rotation
        np.testing.assert_allclose(roll_rotation(a), R_ref, atol=1e-15)
        R_ci_ref = R_ci_bs @ rear_to_forward(ROBOT, b, g)[:3, :3] @ R_ref   # ^{C_i}_{B_ref}R
        # a tangent that the joint can reach from B_ref (inside the limits)
        bt0, gt0 = 0.7 * np.array(random_joint(rng))
        d = R_ci_ref @ rear_to_forward(ROBOT, bt0, gt0)[:3, :3].T @ np.array([1.0, 0.0, 0.0])
        bt, gt = intersegment_targets(R_ci_bs, d, b, g, R_ref)
        R_bstar_ci = rear_desired_posture(R_ci_bs.T, b, g, bt, gt, R_ref)
        worst_dir = max(worst_dir, angle_between(R_bstar_ci.T @ np.array([1.0, 0.0, 0.0]), d))
        rel = R_bstar_ci @ R_ci_ref
        target = rear_to_forward(ROBOT, bt, gt)[:3, :3]
        worst_rel = max(worst_rel, float(np.abs(rel - target).max()))
        assert abs(bt - bt0) < 1e-9 and abs(gt - gt0) < 1e-9
    assert worst_dir < 1e-9 and worst_rel < 1e-12
    # None is the identity reference
    R_ci_bs = random_rotation(rng)
    d = R_ci_bs @ np.array([0.9, 0.3, -0.1])
    assert np.allclose(intersegment_targets(R_ci_bs, d, 0.1, 0.2),
                       intersegment_targets(R_ci_bs, d, 0.1, 0.2, np.eye(3)))
    np.testing.assert_allclose(rear_desired_posture(R_ci_bs.T, 0.1, 0.2, 0.3, -0.1),
                               rear_desired_posture(R_ci_bs.T, 0.1, 0.2, 0.3, -0.1, np.eye(3)), atol=1e-15)


def test_desired_body_in_body_inverts_eq18():
    """^{B_s}T_{B_s*} from the measured CP frame and the desired one: a known desired body and CP frame give back
    the desired body (eq. 18 gives x_4* = ^{B_s*}P_{C_i})."""
    rng = np.random.default_rng(93)
    for _ in range(N_RANDOM):
        T_b_bstar, T_b_c = random_pose(rng), random_pose(rng)
        T_bstar_c = invert(T_b_bstar) @ T_b_c
        got = desired_body_in_body(T_b_c[:3, :3], T_b_c[:3, 3], T_bstar_c[:3, :3], T_bstar_c[:3, 3])
        np.testing.assert_allclose(got, T_b_bstar, atol=1e-12)

"""Leg and intersegment kinematics, transforms and CP frames (eq. 3, 6-13, 26)."""
import numpy as np
import pytest

from fcp_common.cp_frames import CollinearCPError, cp_axes, cp_frame, cp_to_body
from fcp_common.errors import ConfigError
from fcp_common.kinematics import (
    forward_to_rear,
    in_reachable_area,
    intersegment_rotation,
    leg_fk,
    leg_ik,
    rear_to_forward,
)
from fcp_common.robot import load_robot
from fcp_common.transforms import (
    homogeneous,
    invert,
    matrix_to_quat,
    quat_to_matrix,
    rot_x,
    rot_y,
    rot_z,
    rotation_from_axes,
)

ROBOT = load_robot()


@pytest.mark.parametrize("side", ["R", "L"])
def test_ik_fk_round_trip_over_the_reachable_workspace(side):
    sg = 1.0 if side == "L" else -1.0
    n = 0
    for x in np.linspace(-0.40, 0.40, 17):
        for lat in np.linspace(0.08, 0.42, 9):
            for z in np.linspace(-0.34, -0.02, 7):
                p = np.array([x, sg * (ROBOT.leg.hip_y + lat), z])
                if not in_reachable_area(ROBOT, side, p):
                    continue
                ik = leg_ik(ROBOT, side, p)
                assert ik.reachable
                assert np.linalg.norm(leg_fk(ROBOT, side, ik.q) - p) < 1e-9
                assert ik.q[2] <= 0.0            # the configured knee-up branch
                n += 1
    assert n > 300                               # the grid really covers the area


@pytest.mark.parametrize("side", ["R", "L"])
def test_unreachable_targets_are_flagged_never_nan(side):
    sg = 1.0 if side == "L" else -1.0
    for p in ([0.0, sg * 2.0, -0.2], [0.0, sg * 0.1, 0.0], [1.5, sg * 0.3, -0.2], [0.0, sg * 0.4, 0.6]):
        ik = leg_ik(ROBOT, side, p)
        assert not ik.reachable
        assert np.all(np.isfinite(ik.q)) and np.all(np.isfinite(ik.foot))
        # the answer is a real pose of the leg
        assert np.linalg.norm(leg_fk(ROBOT, side, ik.q) - ik.foot) < 1e-12
    far = leg_ik(ROBOT, side, [0.0, sg * 2.0, -0.2])
    # nearest reachable point: on the way to the target, at full leg extension
    assert np.linalg.norm(far.foot - ROBOT.hip(side)) < 2.0
    assert far.foot[1] * sg > 0.5


def test_reachable_area_excludes_points_beyond_the_box():
    assert in_reachable_area(ROBOT, "L", [0.3, 0.32, -0.205])
    assert not in_reachable_area(ROBOT, "L", [0.44, 0.32, -0.205])    # beyond reach_x
    assert not in_reachable_area(ROBOT, "L", [0.0, 0.15, -0.205])     # too close to the hip laterally
    assert not in_reachable_area(ROBOT, "L", [0.0, -0.36, -0.205])    # the other side


def test_reachable_areas_of_neighbouring_feet_overlap():
    """A CP at the rear of one foot's area lies inside the area of the foot of the segment behind."""
    L = ROBOT.segment_pitch
    for side, sg in (("R", -1.0), ("L", 1.0)):
        for m in (0.01, 0.05, 0.1):
            p_front = np.array([-ROBOT.reach.reach_x + m, sg * ROBOT.foot_lateral, -0.205])
            assert in_reachable_area(ROBOT, side, p_front)
            p_rear = p_front + np.array([L, 0.0, 0.0])        # the same point seen from the body behind
            assert in_reachable_area(ROBOT, side, p_rear)


def test_eq26_is_the_composition_of_pitch_and_yaw():
    rng = np.random.default_rng(1)
    for _ in range(100):
        b, g = rng.uniform(-1.0, 1.0, 2)
        R = intersegment_rotation(b, g)
        assert np.allclose(R, (rot_y(b) @ rot_z(g)).T, atol=1e-15)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-14)
        # and it is the rotation part of ^{B_s}T_{B_{s-1}}: ^{B_s}_{B_{s-1}}R
        assert np.allclose(rear_to_forward(ROBOT, b, g)[:3, :3], R, atol=1e-14)


def test_joint_transform_geometry():
    T = forward_to_rear(ROBOT, 0.0, 0.0)
    assert np.allclose(T[:3, 3], [-ROBOT.segment_pitch, 0, 0])
    T = forward_to_rear(ROBOT, 0.0, np.pi / 2)
    h = ROBOT.segment_pitch / 2
    assert np.allclose(T[:3, 3], [-h, -h, 0.0])       # rear body swung to the right about the joint at -L/2
    assert np.allclose(invert(T) @ T, np.eye(4))


def test_transforms_eq6_eq7_and_quaternions():
    rng = np.random.default_rng(2)
    for _ in range(50):
        R = rot_z(rng.uniform(-3, 3)) @ rot_y(rng.uniform(-1.5, 1.5)) @ rot_x(rng.uniform(-3, 3))
        assert np.allclose(rotation_from_axes(R[:, 0], R[:, 1], R[:, 2]), R)
        assert np.allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)
        T = homogeneous(R, rng.normal(size=3))
        assert np.allclose(T @ invert(T), np.eye(4), atol=1e-12)


def test_cp_frames_are_orthonormal_right_handed_and_eq13_inverts_eq11():
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = rng.normal(size=(3, 3))
        try:
            ex, ey, ez = cp_axes(*p)
        except CollinearCPError:
            continue
        R = np.column_stack([ex, ey, ez])
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(R), 1.0)
        T_b_c = cp_frame(*p)
        T_c_b = cp_to_body(*p)                     # eq. 11-13
        assert np.allclose(T_c_b @ T_b_c, np.eye(4), atol=1e-12)
        # eq. 8: e_x bisects the directions to C_{i+1} and C_{i+2}
        a = (p[2] - p[0]) / np.linalg.norm(p[2] - p[0])
        b = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
        assert np.isclose(np.dot(ex, a), np.dot(ex, b))


def test_cp_frame_of_three_cps_on_flat_ground_has_a_vertical_z():
    # C_i left, C_{i+1} right, C_{i+2} left, on the ground: e_x, e_y in the ground plane, e_z along its normal,
    # e_x between the directions to C_{i+1} and C_{i+2} (eq. 8)
    ex, ey, ez = cp_axes([0.0, 0.36, 0.0], [0.2, -0.36, 0.0], [0.4, 0.36, 0.0])
    assert abs(ez[2]) > 1 - 1e-12 and abs(ex[2]) < 1e-12 and abs(ey[2]) < 1e-12
    to_1 = np.arctan2(-0.72, 0.2)
    assert to_1 < np.arctan2(ex[1], ex[0]) < 0.0


def test_collinear_cps_raise_naming_the_indices():
    with pytest.raises(CollinearCPError, match="C_7, C_8, C_9"):
        cp_axes([0, 0, 0], [1, 0, 0], [2, 0, 0], index=7)


def test_robot_description_is_checked():
    with pytest.raises(ConfigError, match="segments"):
        load_robot(segments=2)
    with pytest.raises(ConfigError, match="3 .. 40"):
        load_robot(segments=41)
    assert ROBOT.gait.forward_reference == "level"


def _robot_file_with(tmp_path, key: str, value) -> str:
    """config/robot.yaml with gait.<key> set to value, written to tmp_path."""
    import yaml

    from fcp_common import paths
    y = yaml.safe_load(open(paths.robot_yaml()))
    y["gait"][key] = value
    f = tmp_path / "robot.yaml"
    f.write_text(yaml.safe_dump(y))
    return str(f)


def test_a_bad_forward_reference_is_refused_naming_it(tmp_path):
    with pytest.raises(ConfigError, match="gait.forward_reference = 'desired': allowed 'level' or 'present'"):
        load_robot(_robot_file_with(tmp_path, "forward_reference", "desired"))
    assert ROBOT.segment_mass(2) == pytest.approx(30.5)


@pytest.mark.parametrize("value", [-0.01, 1.5])
def test_a_stance_ramp_out_of_range_is_refused_naming_it(tmp_path, value):
    with pytest.raises(ConfigError, match=rf"gait.stance_ramp = {value} is out of range: allowed 0 .. 1.0 s"):
        load_robot(_robot_file_with(tmp_path, "stance_ramp", value))
    assert ROBOT.gait.stance_ramp == 0.05


@pytest.mark.parametrize("value", [0.0, -0.5, 11.0])
def test_a_chain_turn_weight_out_of_range_is_refused_naming_it(tmp_path, value):
    with pytest.raises(ConfigError, match=rf"gait.chain_turn_weight = {value} is out of range: allowed "
                                          r"0 < weight <= 10.0"):
        load_robot(_robot_file_with(tmp_path, "chain_turn_weight", value))
    assert ROBOT.gait.chain_turn_weight == 0.03


def test_a_bad_body_spacing_is_refused_naming_it(tmp_path):
    with pytest.raises(ConfigError, match="gait.body_spacing = 'chord': allowed 'fit' or 'arc'"):
        load_robot(_robot_file_with(tmp_path, "body_spacing", "chord"))
    assert ROBOT.gait.body_spacing == "fit"

"""The plain-float leaf math (fcp_common.transforms, cp_frames, kinematics, trajectory; the bridge's springs)
against the numpy formulas it replaced, at random inputs.

Where the plain-float code does element by element what the numpy expression did (trajectory positions, leg
forward kinematics, rotation matrices of a unit quaternion's products) the bits are the same. Where numpy reduced
(np.dot, np.linalg.norm, matrix products: OpenBLAS, with fused multiply-adds on this CPU, so machine-dependent
itself) the results agree to rounding, 1e-15 relative; every discrete decision (reachable, collinear, spring on or
off) is the same."""
import numpy as np
import pytest

from fcp_common import cp_frames, transforms
from fcp_common.kinematics import in_reachable_area, leg_fk, leg_ik
from fcp_common.robot import load_robot, side_sign
from fcp_common.trajectory import Trajectory

N = 3000
TOL = 1e-14


# --- the numpy versions (as they were) ------------------------------------------------------------------------
def np_quat_to_matrix(q):
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def np_matrix_to_quat(R):
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def np_homogeneous(R, p):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def np_invert(T):
    R = T[:3, :3]
    return np_homogeneous(R.T, -R.T @ T[:3, 3])


def np_cp_axes(p_i, p_i1, p_i2):
    a, b = p_i2 - p_i, p_i1 - p_i
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    ex, ey = a + b, a - b
    ex, ey = ex / np.linalg.norm(ex), ey / np.linalg.norm(ey)
    return ex, ey, np.cross(ex, ey)


def np_leg_fk(robot, side, q):
    g = robot.leg
    sg = side_sign(side)
    q1, q2, q3 = q
    d = np.array([-sg * np.sin(q1), sg * np.cos(q1), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    knee = robot.hip(side) + g.coxa * d + g.femur * (np.cos(q2) * d + np.sin(q2) * z)
    return knee + g.tibia * (np.cos(q2 + q3) * d + np.sin(q2 + q3) * z)


def np_leg_ik(robot, side, foot, margin=0.0):
    g = robot.leg
    sg = side_sign(side)
    v = np.asarray(foot, dtype=float) - robot.hip(side)
    ok = True
    q1 = np.arctan2(-sg * v[0], sg * v[1])
    r = np.hypot(v[0], v[1]) - g.coxa
    zz = v[2]
    c3 = (r * r + zz * zz - g.femur ** 2 - g.tibia ** 2) / (2.0 * g.femur * g.tibia)
    lim = 1.0 - margin
    if c3 > lim or c3 < -lim:
        ok = False
        c3 = float(np.clip(c3, -lim, lim))
    q3 = -np.arccos(c3) if g.knee_up else np.arccos(c3)
    q2 = np.arctan2(zz, r) - np.arctan2(g.tibia * np.sin(q3), g.femur + g.tibia * np.cos(q3))
    q = np.array([q1, q2, q3])
    lo = np.array([a for a, _ in g.limits])
    hi = np.array([b for _, b in g.limits])
    clamped = np.clip(q, lo, hi)
    if np.any(np.abs(clamped - q) > 1e-12):
        ok = False
        q = clamped
    fk = np_leg_fk(robot, side, q)
    if ok and np.linalg.norm(fk - np.asarray(foot, dtype=float)) > 1e-6:
        ok = False
    return q, ok, fk


def np_spring_force(robot, foot, anchor):
    d = np.asarray(foot, dtype=float) - np.asarray(anchor, dtype=float)
    if np.linalg.norm(d) > robot.spring_distance or d[2] < -robot.leg.foot_radius:
        return np.zeros(3)
    f = np.array([-robot.spring_stiffness * d[0], -robot.spring_stiffness * d[1], 0.0])
    n = np.linalg.norm(f)
    if n > robot.spring_max_force:
        f *= robot.spring_max_force / n
    return f


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(13)


@pytest.fixture(scope="module")
def robot():
    return load_robot(segments=3)


def random_rotation(rng):
    q = rng.normal(size=4)
    return np_quat_to_matrix(q), q


def test_quaternions_and_transforms(rng):
    worst = 0.0
    for _ in range(N):
        R, q = random_rotation(rng)
        assert np.abs(transforms.quat_to_matrix(q) - np_quat_to_matrix(q)).max() < 10 * TOL
        worst = max(worst, np.abs(transforms.quat_to_matrix(q) - np_quat_to_matrix(q)).max())
        a, b = transforms.matrix_to_quat(R), np_matrix_to_quat(R)
        assert np.abs(a - b).max() < TOL and (a[3] >= 0) == (b[3] >= 0)
        T = np_homogeneous(R, rng.normal(size=3) * 3)
        assert np.array_equal(transforms.homogeneous(R, T[:3, 3]), T)
        assert np.abs(transforms.invert(T) - np_invert(T)).max() < 10 * TOL
        p = rng.normal(size=3)
        assert np.abs(transforms.apply(T, p) - (T[:3, :3] @ p + T[:3, 3])).max() < 10 * TOL
        assert np.abs(transforms.pose_to_matrix(T[:3, 3], q) - np_homogeneous(np_quat_to_matrix(q), T[:3, 3])
                      ).max() < TOL
        off = rng.normal(size=3) * 0.3
        assert np.abs(np.array(transforms.point_in_frame(T[:3, 3], q, off))
                      - (np_quat_to_matrix(q) @ off + T[:3, 3])).max() < 10 * TOL
    print(f"quat_to_matrix worst difference {worst:.1e}")
    # every branch of Shepperd's method
    for R in (np.eye(3), transforms.rot_x(np.pi - 1e-3), transforms.rot_y(np.pi - 1e-3), transforms.rot_z(np.pi)):
        assert np.abs(transforms.matrix_to_quat(R) - np_matrix_to_quat(R)).max() < TOL


def test_cp_frames(rng):
    worst = 0.0
    for _ in range(N):
        p0, p1, p2 = rng.normal(size=(3, 3))
        ref = np_cp_axes(p0, p1, p2)
        got = cp_frames.cp_axes(p0, p1, p2)
        d = max(np.abs(a - b).max() for a, b in zip(got, ref))
        worst = max(worst, d)
        assert d < 10 * TOL
        R = np.column_stack(ref)
        assert np.abs(cp_frames.cp_frame(p0, p1, p2) - np_homogeneous(R, p0)).max() < 10 * TOL
        assert np.abs(cp_frames.cp_to_body(p0, p1, p2) - np_homogeneous(R.T, -R.T @ p0)).max() < 10 * TOL
    print(f"cp_axes worst difference {worst:.1e}")
    with pytest.raises(cp_frames.CollinearCPError, match="C_4"):
        cp_frames.cp_axes([0, 0, 0], [1, 0, 0], [2, 0, 0], index=4)
    with pytest.raises(cp_frames.CollinearCPError, match="coincident"):
        cp_frames.cp_frame([0, 0, 0], [0, 0, 0], [2, 0, 0])


def test_leg_kinematics_same_bits_and_same_decisions(rng, robot):
    fk_same = ik_same = 0
    for _ in range(N):
        side = "R" if rng.random() < 0.5 else "L"
        q = rng.uniform(-1.5, 1.5, size=3)
        fk_same += np.array_equal(leg_fk(robot, side, q), np_leg_fk(robot, side, q))
        foot = robot.hip(side) + np.array([rng.uniform(-0.6, 0.6), side_sign(side) * rng.uniform(0, 0.7),
                                           rng.uniform(-0.5, 0.2)])
        got, (q_ref, ok_ref, fk_ref) = leg_ik(robot, side, foot), np_leg_ik(robot, side, foot)
        assert got.reachable == ok_ref
        ik_same += np.array_equal(got.q, q_ref) and np.array_equal(got.foot, fk_ref)
        assert np.abs(got.q - q_ref).max() < TOL and np.abs(got.foot - fk_ref).max() < TOL
        in_reachable_area(robot, side, foot)          # runs on plain floats too
    assert fk_same == N and ik_same == N, (fk_same, ik_same)


def test_trajectory_position_scalar_path_same_bits(rng):
    u = np.linspace(0, 3, 31)
    pos = np.column_stack([u, 0.3 * np.sin(u), 0.05 * u])
    tan = np.column_stack([np.ones_like(u), 0.3 * np.cos(u), 0.05 * np.ones_like(u)])
    tr = Trajectory(3.0, pos, tan)
    us = np.concatenate([rng.uniform(-2, 5, N), [0.0, 3.0, -0.0, 1.5]])
    vec = tr.position(us)                  # the vectorised path, untouched
    for i, v in enumerate(us):
        got = tr.position(float(v))
        if 0.0 <= v <= 3.0:
            # the old scalar path, as it was
            h = tr.du_grid
            k = min(int(v / h), len(tr.u_grid) - 2)
            s = (v - tr.u_grid[k]) / h
            s2, s3 = s * s, s * s * s
            ref = ((2 * s3 - 3 * s2 + 1) * tr.positions[k] + (s3 - 2 * s2 + s) * h * tr._deriv[k]
                   + (-2 * s3 + 3 * s2) * tr.positions[k + 1] + (s3 - s2) * h * tr._deriv[k + 1])
            assert np.array_equal(got, ref)
            assert np.abs(got - vec[i]).max() < TOL
        else:
            assert np.array_equal(got, vec[i])          # lead-in / lead-out: what the vectorised path gave
        assert np.array_equal(tr.position(np.float64(v)), got)


def test_trajectory_positions_and_tangents_same_bits(rng):
    """One evaluation for the chain's joint gaps (fcp_common.schedule.joint_gaps): bit for bit position() and
    tangents_at(), on f's samples, on the lead-in and lead-out, and at exactly 0 and u_end."""
    u = np.linspace(0, 3, 31)
    pos = np.column_stack([u, 0.3 * np.sin(u), 0.05 * u])
    tan = np.column_stack([np.ones_like(u), 0.3 * np.cos(u), 0.05 * np.ones_like(u)])
    tr = Trajectory(3.0, pos, tan)
    cases = [rng.uniform(0.01, 2.99, 10), rng.uniform(-2, 5, 10), rng.uniform(-2, -0.1, 4),
             np.array([0.0, 1.0, 3.0]), np.array([2.5, 3.5]), np.array([])]
    cases += [rng.uniform(-1, 4, 25) for _ in range(N // 25)]
    for us in cases:
        p, t = tr.positions_and_tangents(us)
        assert np.array_equal(p, tr.position(us).reshape(-1, 3)) and np.array_equal(t, tr.tangents_at(us))


def test_spring_force_plain_floats(rng, robot):
    from fcp_sim_bridge.world import spring_force, spring_force_xyz
    on = 0
    for _ in range(N):
        anchor = rng.normal(size=3)
        foot = anchor + rng.normal(size=3) * rng.choice([0.001, 0.01, 0.03])
        ref = np_spring_force(robot, foot, anchor)
        fx, fy = spring_force_xyz(robot.spring_stiffness, robot.spring_distance, robot.spring_max_force,
                                  robot.leg.foot_radius, foot.tolist(), anchor.tolist())
        assert (fx != 0 or fy != 0) == bool(ref.any())
        assert abs(fx - ref[0]) <= 1e-12 * max(1.0, abs(ref[0])) and abs(fy - ref[1]) <= 1e-12 * max(1.0, abs(ref[1]))
        assert np.array_equal(spring_force(robot, foot, anchor), ref)
        on += ref.any()
    assert 0 < on < N


def test_intersegment_transforms(rng, robot):
    from fcp_common.kinematics import forward_to_rear, rear_to_forward
    from fcp_common.transforms import rot_y, rot_z, translation
    h = robot.segment_pitch / 2.0
    for _ in range(N):
        b, g = rng.uniform(-1.2, 1.2, size=2)
        ref = translation(-h) @ np_homogeneous(rot_y(b) @ rot_z(g), np.zeros(3)) @ translation(-h)
        assert np.abs(forward_to_rear(robot, b, g) - ref).max() < 10 * TOL
        assert np.abs(rear_to_forward(robot, b, g) - np_invert(ref)).max() < 10 * TOL
        assert np.abs(rear_to_forward(robot, b, g) @ forward_to_rear(robot, b, g) - np.eye(4)).max() < 10 * TOL

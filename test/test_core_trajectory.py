"""The desired trajectory f(u) (eq. 14, 16, 17, 19) and how it is built from a scenario's path pieces."""
import numpy as np
import pytest

from fcp_common.cp_frames import cp_frame
from fcp_common.trajectory import Trajectory, body_rotation, curvature_profile, planar_path, u_of
from fcp_common.transforms import apply, homogeneous, rot_z

R_CIRCLE = 1.5


def circle_trajectory(n=301, radius=R_CIRCLE, angle=np.pi / 2, z=0.22):
    """A left quarter circle of `radius` about (0, radius), starting at the origin heading +x; u = arc length."""
    u_end = radius * angle
    u = np.linspace(0.0, u_end, n)
    th = u / radius
    pos = np.column_stack([radius * np.sin(th), radius * (1 - np.cos(th)), np.full(n, z)])
    tan = np.column_stack([np.cos(th), np.sin(th), np.zeros(n)])
    return Trajectory(u_end, pos, tan)


def ramp_trajectory(n=101, slope=0.25):
    """A straight ramp along +x rising at `slope`; u is the horizontal arc length."""
    u = np.linspace(0.0, 2.0, n)
    pos = np.column_stack([u, np.zeros(n), 0.2 + slope * u])
    tan = np.tile([1.0, 0.0, slope], (n, 1))
    return Trajectory(2.0, pos, tan)


def test_eq16_u_of_is_linear_in_time():
    assert u_of(-1.2, 0.03, 0.0) == -1.2
    assert u_of(-1.2, 0.03, 40.0) == pytest.approx(-1.2 + 1.2)
    assert u_of(0.4, 0.02, 12.5) == pytest.approx(0.65)
    # constant speed: equal increments for equal times
    us = [u_of(0.1, 0.04, t) for t in np.arange(0.0, 10.0, 0.5)]
    assert np.allclose(np.diff(us), 0.02)


def test_samples_are_interpolated_exactly_and_between_them_the_curve_is_the_circle():
    tr = circle_trajectory()
    assert np.allclose(tr.position(tr.u_grid), tr.positions, atol=1e-15)
    u = np.linspace(0.0, tr.u_end, 997)
    p = tr.position(u)
    r = np.hypot(p[:, 0], p[:, 1] - R_CIRCLE)
    assert np.max(np.abs(r - R_CIRCLE)) < 1e-9                 # cubic Hermite on a 5 mm grid
    th = u / R_CIRCLE
    assert np.max(np.linalg.norm(p[:, :2] - np.column_stack([R_CIRCLE * np.sin(th),
                                                              R_CIRCLE * (1 - np.cos(th))]), axis=1)) < 1e-8
    assert np.allclose(p[:, 2], 0.22)


def test_tangent_is_the_finite_difference_of_the_position():
    for tr in (circle_trajectory(n=61), ramp_trajectory()):
        h = 1e-6
        for u in np.linspace(0.013, tr.u_end - 0.013, 57):
            fd = (tr.position(u + h) - tr.position(u - h)) / (2 * h)
            assert np.allclose(tr.derivative(u), fd, atol=1e-7)
            t = tr.tangent(u)
            assert np.linalg.norm(t) == pytest.approx(1.0)
            assert np.allclose(t, fd / np.linalg.norm(fd), atol=1e-7)
    # u is HORIZONTAL arc length: on a ramp of slope 0.25, |d f / du| = sqrt(1 + 0.25^2)
    tr = ramp_trajectory()
    assert np.linalg.norm(tr.derivative(0.77)) == pytest.approx(np.sqrt(1 + 0.25 ** 2), abs=1e-12)
    assert np.allclose(tr.tangent(0.77), np.array([1.0, 0.0, 0.25]) / np.sqrt(1.0625), atol=1e-12)
    # and on the circle the horizontal speed is one: u is the arc length
    tr = circle_trajectory()
    assert np.linalg.norm(tr.derivative(1.1)[:2]) == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(tr.tangent(1.1), [np.cos(1.1 / R_CIRCLE), np.sin(1.1 / R_CIRCLE), 0.0], atol=1e-8)


def test_tangents_at_many_u_are_the_finite_difference_and_the_scalar_calls():
    for tr in (circle_trajectory(n=61), ramp_trajectory()):
        us = np.concatenate([[-0.5, 0.0], np.linspace(0.013, tr.u_end - 0.013, 57), [tr.u_end, tr.u_end + 0.4]])
        many = tr.tangents_at(us)
        assert many.shape == (len(us), 3)
        h = 1e-6
        for k, u in enumerate(us):
            fd = tr.position(u + h) - tr.position(u - h)
            assert np.allclose(many[k], fd / np.linalg.norm(fd), atol=1e-6)      # 1e-7 but at the ends
            assert np.allclose(many[k], tr.tangent(u), rtol=0.0, atol=1e-15)


def test_linear_extension_beyond_both_ends():
    tr = circle_trajectory()
    # before 0: the lead-in, straight along the start tangent (+x)
    assert np.allclose(tr.position(-1.2), [-1.2, 0.0, 0.22], atol=1e-15)
    assert np.allclose(tr.tangent(-0.5), [1.0, 0.0, 0.0])
    # after u_end: the lead-out along the end tangent (+y after a quarter circle)
    end = np.array([R_CIRCLE, R_CIRCLE, 0.22])
    assert np.allclose(tr.position(tr.u_end), end, atol=1e-12)
    assert np.allclose(tr.position(tr.u_end + 0.7), end + [0.0, 0.7, 0.0], atol=1e-12)
    assert np.allclose(tr.tangent(tr.u_end + 3.0), [0.0, 1.0, 0.0], atol=1e-12)
    # continuous at the joins (position and tangent)
    for u0 in (0.0, tr.u_end):
        assert np.allclose(tr.position(u0 - 1e-9), tr.position(u0 + 1e-9), atol=1e-8)
        assert np.allclose(tr.tangent(u0 - 1e-9), tr.tangent(u0 + 1e-9), atol=1e-7)
    # a ramp's extensions keep the slope per horizontal metre
    tr = ramp_trajectory()
    assert np.allclose(tr.position(-1.0), [-1.0, 0.0, 0.2 - 0.25], atol=1e-12)
    assert np.allclose(tr.position(3.0), [3.0, 0.0, 0.2 + 0.75], atol=1e-12)
    # vector and scalar evaluation agree, across the three regions
    us = np.array([-0.4, 0.3, 1.9, 2.6])
    assert np.allclose(tr.position(us), np.array([tr.position(u) for u in us]))


def test_nearest_on_known_geometry():
    tr = circle_trajectory()
    for ang, d in ((0.3, 0.2), (0.9, -0.3), (1.4, 0.05)):
        # a point d outside the circle (d < 0: inside) at polar angle ang about the centre
        p = np.array([(R_CIRCLE + d) * np.sin(ang), R_CIRCLE - (R_CIRCLE + d) * np.cos(ang), 0.22])
        u, q, t, dist = tr.nearest(p)
        assert u == pytest.approx(R_CIRCLE * ang, abs=1e-6)
        assert dist == pytest.approx(abs(d), abs=1e-8)
        assert np.allclose(t, [np.cos(ang), np.sin(ang), 0.0], atol=1e-6)
        # local search gives the same answer
        u2, _, _, dist2 = tr.nearest(p, u_guess=u + 0.2, window=0.5)
        assert u2 == pytest.approx(u, abs=1e-6) and dist2 == pytest.approx(dist, abs=1e-9)
    # behind the start: the lead-in is part of f
    u, q, _, dist = tr.nearest([-0.8, 0.1, 0.22])
    assert u == pytest.approx(-0.8, abs=1e-6) and dist == pytest.approx(0.1, abs=1e-8)
    # beyond the end: on the lead-out along +y
    u, q, _, dist = tr.nearest([R_CIRCLE + 0.25, R_CIRCLE + 0.6, 0.22])
    assert u == pytest.approx(tr.u_end + 0.6, abs=1e-6) and dist == pytest.approx(0.25, abs=1e-8)
    # height counts too
    u, q, _, dist = tr.nearest([-0.5, 0.0, 0.52])
    assert dist == pytest.approx(0.3, abs=1e-8)


def test_nearest_points_is_exact_on_the_hermite_curve_and_matches_the_scalar_call():
    """Between samples f is a cubic (not the chord): the nearest point is where the distance is stationary on the
    curve position() evaluates, for a batch as for one point; a window bounds u."""
    tr = circle_trajectory(n=41)                      # coarse: chord and curve differ by ~1 mm
    rng = np.random.default_rng(3)
    pts = tr.position(rng.uniform(-0.5, tr.u_end + 0.5, 200)) + rng.normal(0.0, 0.15, (200, 3))
    u, dist, tang = tr.nearest_points(pts)
    q = tr.position(u)
    assert np.allclose(np.linalg.norm(q - pts, axis=1), dist, atol=1e-12)
    assert np.allclose(tang, [tr.tangent(v) for v in u], atol=1e-9)
    for p, v, d in zip(pts, u, dist):
        grid = tr.position(np.linspace(v - 0.05, v + 0.05, 2001))
        assert d <= np.min(np.linalg.norm(grid - p, axis=1)) + 1e-12       # no point of f nearby is nearer
        one = tr.nearest(p)
        assert one[0] == pytest.approx(v, abs=1e-12) and one[3] == pytest.approx(d, abs=1e-12)
    # the window: searched on [u_guess - window, u_guess + window] only
    p = np.array([0.0, 2 * R_CIRCLE, 0.22])           # the circle's far side
    u_all = tr.nearest(p)[0]
    u_w = tr.nearest(p, u_guess=0.2, window=0.1)[0]
    assert u_all > 1.0 and u_w == pytest.approx(0.3, abs=1e-12)


def test_eq17_eq19_in_a_cp_frame_round_trip():
    tr = circle_trajectory()
    T = cp_frame([0.3, 0.6, 0.015], [0.7, -0.1, 0.015], [0.9, 0.9, 0.015])     # ^G T_{C_i}
    for u in (-0.3, 0.0, 0.4, 1.7, tr.u_end + 0.2):
        p_c = tr.position_in(T, u)             # eq. 17: ^{C_i}P_{B_s*}
        e_c = tr.tangent_in(T, u)              # eq. 19: ^{C_i}e_{B_s* x}
        assert np.allclose(apply(T, p_c), tr.position(u), atol=1e-12)
        assert np.allclose(T[:3, :3] @ e_c, tr.tangent(u), atol=1e-12)
        assert np.linalg.norm(e_c) == pytest.approx(1.0)
    # a known frame: C_i at (1, 1, 0) turned by 90 deg; f(0) = (0, 0, 0.22) heading +x
    T = homogeneous(rot_z(np.pi / 2), [1.0, 1.0, 0.0])
    assert np.allclose(tr.position_in(T, 0.0), [-1.0, 1.0, 0.22], atol=1e-12)
    assert np.allclose(tr.tangent_in(T, 0.0), [0.0, -1.0, 0.0], atol=1e-12)
    # eq. 19 in Sigma_{C_i} is the finite difference of eq. 17 in Sigma_{C_i}
    h = 1e-6
    fd = (tr.position_in(T, 0.8 + h) - tr.position_in(T, 0.8 - h)) / (2 * h)
    assert np.allclose(tr.tangent_in(T, 0.8), fd / np.linalg.norm(fd), atol=1e-7)


def test_body_pose_on_f_and_body_motion():
    tr = ramp_trajectory()
    T = tr.body_pose(0.5)
    assert np.allclose(T[:3, 3], [0.5, 0.0, 0.325])
    assert np.allclose(T[:3, 0], np.array([1.0, 0.0, 0.25]) / np.sqrt(1.0625))
    assert abs(T[2, 1]) < 1e-15                               # lateral axis horizontal, no roll
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3))
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    R = body_rotation([0.0, 2.0, 0.0])
    assert np.allclose(R, rot_z(np.pi / 2), atol=1e-15)
    # a world point seen from the body before and after moving 0.1 m along a straight f
    M = tr.body_motion(0.5, 0.6)
    p_world = np.array([0.9, 0.3, 0.0])
    p_old = np.linalg.solve(tr.body_pose(0.5), np.append(p_world, 1.0))[:3]
    p_new = np.linalg.solve(tr.body_pose(0.6), np.append(p_world, 1.0))[:3]
    assert np.allclose(apply(M, p_old), p_new, atol=1e-12)
    assert np.allclose(p_old - p_new, [0.1 * np.sqrt(1.0625), 0.0, 0.0], atol=1e-12)


# --- building f from path pieces ---------------------------------------------------------------------------------
def _circumradius(a, b, c):
    ab, bc, ca = np.linalg.norm(b - a), np.linalg.norm(c - b), np.linalg.norm(a - c)
    area2 = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    return ab * bc * ca / (2 * area2)


def test_curvature_profile_and_planar_path_of_a_pure_arc():
    h = 0.01
    # 90 deg to the left, radius 1.0, between two straights, no transitions
    pieces = [{"straight": 0.5}, {"arc": {"radius": 1.0, "angle_deg": 90}}, {"straight": 0.2}]
    u_end, kappa = curvature_profile(pieces, h)
    assert u_end == pytest.approx(0.5 + np.pi / 2 + 0.2, abs=h / 2)
    xy, th = planar_path(kappa, h)
    assert len(xy) == len(kappa) == len(th)
    n_straight = 50
    assert np.allclose(xy[: n_straight + 1, 1], 0.0) and np.allclose(th[: n_straight + 1], 0.0)
    assert xy[n_straight, 0] == pytest.approx(0.5, abs=1e-12)
    # the arc: a circle of radius 1 about (0.5, 1.0). The curvature steps from 0 to 1/R within one sample (no
    # transition): the trapezoid rule spreads the step over that sample, which offsets the circle by at most
    # half a grid step
    arc = xy[n_straight + 1: n_straight + 150]
    r = np.hypot(arc[:, 0] - 0.5, arc[:, 1] - 1.0)
    assert np.max(np.abs(r - 1.0)) < h / 2 + 1e-5
    assert _circumradius(*arc[[10, 60, 120]]) == pytest.approx(1.0, rel=1e-4)
    # the heading turns by 90 deg: exact up to rounding the arc length to the grid (half a step)
    assert np.degrees(th[-1]) == pytest.approx(90.0, abs=np.degrees(h / 2 / 1.0))
    # and the final straight heads along +y
    d = np.diff(xy[-15:], axis=0)
    assert np.allclose(d[:, 0], 0.0, atol=1e-3 * h) and np.all(d[:, 1] > 0)
    # an arc that ends the path without a transition loses half a sample of turn (the step back to zero
    # curvature is never integrated): still within one grid step of curvature
    _, k_end = curvature_profile(pieces[:2], h)
    _, th_end = planar_path(k_end, h)
    assert np.degrees(th_end[-1]) == pytest.approx(90.0, abs=np.degrees(h / 1.0))


def test_clothoid_transitions_keep_the_turning_angle_and_the_radius():
    h = 0.01
    R, ang, tr_len = 1.2, 60.0, 0.3
    u_end, kappa = curvature_profile([{"straight": 0.4}, {"arc": {"radius": R, "angle_deg": ang,
                                                                 "transition": tr_len}},
                                      {"straight": 0.3}], h)
    xy, th = planar_path(kappa, h)
    # curvature is continuous: no jump larger than one ramp step
    assert np.max(np.abs(np.diff(kappa))) <= (1 / R) / round(tr_len / h) + 1e-12
    assert kappa.max() == pytest.approx(1 / R)
    # the total turn is the arc's angle (within one grid step of curvature). Each transition turns half as much
    # as a piece of the arc of its length, so the bend is R * angle + transition long
    assert np.degrees(th[-1]) == pytest.approx(ang, abs=np.degrees(h / R))
    assert u_end == pytest.approx(0.4 + R * np.radians(ang) + tr_len + 0.3, abs=h)
    # in the constant-curvature part the path is a circle of radius R
    k_const = np.flatnonzero(np.isclose(kappa, 1 / R))
    mid = k_const[[0, len(k_const) // 2, -1]]
    assert _circumradius(*xy[mid]) == pytest.approx(R, rel=2e-4)
    # the straight after the arc is straight and heads at 60 deg
    tail = xy[-25:]
    d = np.diff(tail, axis=0)
    assert np.allclose(np.degrees(np.arctan2(d[:, 1], d[:, 0])), np.degrees(th[-1]), atol=1e-6)
    # a right bend turns the other way
    _, kr = curvature_profile([{"arc": {"radius": 1.6, "angle_deg": -45, "transition": 0.3}}], h)
    _, thr = planar_path(kr, h)
    assert np.degrees(thr[-1]) == pytest.approx(-45.0, abs=np.degrees(h / 1.6))
    # the flat_curve scenario's path: +60 then -45 deg
    pieces = [{"straight": 0.4}, {"arc": {"radius": 1.2, "angle_deg": 60, "transition": 0.3}}, {"straight": 0.3},
              {"arc": {"radius": 1.6, "angle_deg": -45, "transition": 0.3}}, {"straight": 0.4}]
    _, kf = curvature_profile(pieces, h)
    _, thf = planar_path(kf, h)
    assert np.degrees(thf.max()) == pytest.approx(60.0, abs=np.degrees(h / 1.2))
    assert np.degrees(thf[-1]) == pytest.approx(15.0, abs=np.degrees(h / 1.2) + np.degrees(h / 1.6))


def test_planar_path_integrates_exactly_where_it_should():
    """Heading by the trapezoid rule is exact for piecewise-linear curvature (clothoids); positions by Simpson's
    rule are accurate to O(h^4): a circle from constant curvature to 1e-9."""
    h = 0.01
    u = np.arange(0, 201) * h
    # clothoid: kappa = c u  ->  theta = c u^2 / 2 exactly
    c = 0.7
    _, th = planar_path(c * u, h)
    assert np.max(np.abs(th - c * u ** 2 / 2)) < 1e-12
    # circle: kappa = 1/R from the start, heading 0.3 rad, from (1, 2)
    R = 0.8
    xy, th = planar_path(np.full(len(u), 1 / R), h, start=(1.0, 2.0), heading=0.3)
    assert np.allclose(th, 0.3 + u / R, atol=1e-12)
    centre = np.array([1.0, 2.0]) + R * np.array([-np.sin(0.3), np.cos(0.3)])
    exact = centre + R * np.column_stack([np.sin(0.3 + u / R), -np.cos(0.3 + u / R)])
    assert np.max(np.linalg.norm(xy - exact, axis=1)) < 1e-9


def test_bad_path_pieces_are_refused():
    with pytest.raises(ValueError, match="shorter than its transitions"):
        curvature_profile([{"arc": {"radius": 0.2, "angle_deg": 10, "transition": 0.3}}], 0.01)
    with pytest.raises(ValueError, match="unknown path piece"):
        curvature_profile([{"spiral": 1.0}], 0.01)


def test_trajectory_rejects_inconsistent_samples():
    with pytest.raises(ValueError):
        Trajectory(1.0, [[0, 0, 0]], [[1, 0, 0]])
    with pytest.raises(ValueError):
        Trajectory(1.0, [[0, 0, 0], [1, 0, 0]], [[1, 0, 0]])
    # tangents are normalised on the way in
    tr = Trajectory(1.0, [[0, 0, 0], [1, 0, 0]], [[3, 0, 0], [2, 0, 0]])
    assert np.allclose(tr.tangents, [[1, 0, 0], [1, 0, 0]])
    assert np.allclose(tr.position(0.5), [0.5, 0, 0])


def test_contact_normal_of_the_terrain():
    """Terrain.contact_normal against the slope of Terrain.height (finite differences, not its own profile): e_z
    on flat ground and on a tread, perpendicular to a pi/3 face on it, and from an edge to a sphere beside it."""
    from fcp_common.terrain import Terrain
    assert Terrain().contact_normal(0.3, 0.003) == pytest.approx([0.0, 0.0, 1.0])
    t = Terrain(kind="stairs", start_x=1.0, rise=0.08, tread=0.3, steps_up=1, plateau=0.5, steps_down=1)
    x = 1.0 + 0.5 * t.face_run
    h = 1e-5
    slope = (float(t.height(x + h)) - float(t.height(x - h))) / (2 * h)
    n_fd = np.array([-slope, 0.0, 1.0]) / np.hypot(slope, 1.0)
    c = np.array([x, 0.0, float(t.height(x))]) + 0.003 * n_fd
    assert t.contact_normal(c[0], c[2]) == pytest.approx(n_fd, abs=1e-6)
    assert np.degrees(np.arccos(n_fd[2])) == pytest.approx(60.0, abs=1e-3)
    xt = 1.0 + t.face_run + 0.1                                   # on the tread
    assert t.contact_normal(xt, float(t.height(xt)) + 0.003) == pytest.approx([0.0, 0.0, 1.0])
    xe = 1.0 + t.face_run               # the top edge of the face; a sphere beside it, in the wedge between the
    d = np.array([-0.5, np.sqrt(0.75)])  # face's normal (60 deg from e_z) and the tread's (e_z), 30 deg from e_z
    c = np.array([xe, float(t.height(xe))]) + 0.002 * d
    assert t.contact_normal(c[0], c[1]) == pytest.approx([d[0], 0.0, d[1]], abs=1e-6)

"""The planner: f(u) and the CP plan from a scenario, its assumption checks and the scenario file checks."""
import numpy as np
import pytest
import yaml

from fcp_common import names
from fcp_common.cp_frames import cp_axes
from fcp_common.errors import ConfigError
from fcp_common.kinematics import in_reachable_area, leg_fk
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_common.transforms import apply, invert
from fcp_planner.plan import PlanError, fcp_wave_du_max, make_plan, reachable_travel

S = 5
ROBOT = load_robot(segments=S)
SCENARIOS = ["straight", "flat_curve", "stairs"]


@pytest.fixture(scope="module")
def plans():
    return {name: make_plan(ROBOT, load_scenario(name)) for name in SCENARIOS}


def _left_normal(t):
    n = np.array([-t[1], t[0]])
    return n / np.linalg.norm(n)


@pytest.mark.parametrize("name", SCENARIOS)
def test_cps_alternate_sides_odd_left_at_the_lateral_distance(plans, name):
    plan = plans[name]
    lateral = ROBOT.foot_lateral
    assert len(plan.cps) >= 2 * S + 2
    assert np.all(np.diff(plan.cp_u) > 0)                          # labelled in walking order
    for i in range(1, len(plan.cps) + 1):
        u = plan.cp_u[i - 1]
        off = plan.cps[i - 1][:2] - plan.trajectory.position(u)[:2]
        n = _left_normal(plan.trajectory.tangent(u))
        side = 1.0 if i % 2 == 1 else -1.0                          # odd left, even right
        assert np.dot(off, n) == pytest.approx(side * lateral, abs=1e-9), f"C_{i}"
        assert np.dot(off, plan.trajectory.tangent(u)[:2]) == pytest.approx(0.0, abs=1e-9), f"C_{i}"
        assert plan.side_of(i) == ("L" if i % 2 == 1 else "R")


@pytest.mark.parametrize("name", SCENARIOS)
def test_cp_heights_are_on_the_terrain_plus_the_foot_radius(plans, name):
    plan = plans[name]
    terrain = plan.scenario.terrain
    h = terrain.height(plan.cps[:, 0], plan.cps[:, 1])
    assert np.allclose(plan.cps[:, 2], h + ROBOT.leg.foot_radius, atol=1e-12)
    if terrain.kind == "flat":
        assert np.allclose(plan.cps[:, 2], ROBOT.leg.foot_radius)


def test_flat_stations_are_half_a_pitch_apart(plans):
    plan = plans["straight"]
    L = ROBOT.segment_pitch
    assert np.allclose(np.diff(plan.cp_u), L / 2)
    assert plan.cp_u[0] == pytest.approx(plan.u0[-1] - L / 4)
    # on the straight: C_i at x = u_i, y = +-0.32
    assert np.allclose(plan.cps[:, 0], plan.cp_u)
    assert np.allclose(plan.cps[0::2, 1], 0.32) and np.allclose(plan.cps[1::2, 1], -0.32)


def test_no_cp_on_a_stairs_face(plans):
    plan = plans["stairs"]
    t = plan.scenario.terrain
    r = ROBOT.leg.foot_radius
    treads = {round(k * t.rise, 9) for k in range(t.steps_up + 1)}
    on_stairs = 0
    for i, p in enumerate(plan.cps, start=1):
        # the foot sphere's whole footprint is on a flat tread
        for x in (p[0] - r, p[0], p[0] + r):
            assert t.slope_deg(x) < 1e-6, f"C_{i} at x = {p[0]:.3f} touches an inclined face"
        assert not t.on_face(p[0], r), f"C_{i}"
        assert round(float(t.height(p[0], p[1])), 9) in treads
        on_stairs += float(t.height(p[0], p[1])) > 0
    assert on_stairs >= 6                      # the plan really climbs: CPs on the raised treads
    assert max(plan.cps[:, 2]) == pytest.approx(t.steps_up * t.rise + r)
    # CPs moved off the faces are still in walking order and still paired left/right
    assert np.all(np.diff(plan.cp_u) > 0)


def test_cps_that_would_fall_on_a_face_are_moved_onto_a_tread(tmp_path):
    """The shipped stairs happen to put every station on a tread; with the stairs started at x = 0.69 m the
    stations at x = 0.7 (and others) fall on a face and must be moved along f, by the smallest shift."""
    with open(load_scenario("stairs").source) as f:
        data = yaml.safe_load(f)
    data["terrain"]["start_x"] = 0.69
    plan = make_plan(ROBOT, load_scenario(_write(tmp_path, "stairs_shifted", data)))
    t = plan.scenario.terrain
    r = ROBOT.leg.foot_radius
    grid = plan.u0[-1] - ROBOT.segment_pitch / 4 + (ROBOT.segment_pitch / 2) * np.arange(len(plan.cps))
    moved = np.flatnonzero(np.abs(plan.cp_u - grid) > 1e-9)
    assert len(moved) >= 4
    assert 12 in moved                              # C_13, station x = 0.70 on the first face [0.69, 0.719]
    for k in moved:
        shift = plan.cp_u[k] - grid[k]
        assert 0.0 < abs(shift) <= 0.12 + 1e-9
        # the station it left was on (or within the margin of) a face: the move was needed
        assert t.on_face(grid[k], r + 0.01)
    for i, p in enumerate(plan.cps, start=1):
        for x in (p[0] - r, p[0], p[0] + r):
            assert t.slope_deg(x) < 1e-6, f"C_{i} at x = {p[0]:.3f} touches an inclined face"
    assert np.all(np.diff(plan.cp_u) > 0)
    assert np.allclose(plan.cps[:, 2], t.height(plan.cps[:, 0]) + r)
    assert np.allclose(plan.cps[0::2, 1], 0.32) and np.allclose(plan.cps[1::2, 1], -0.32)


@pytest.mark.parametrize("name", SCENARIOS)
def test_initial_footholds_are_reachable_and_the_feet_stand_on_their_cps(plans, name):
    plan = plans[name]
    q0 = plan.initial_joint_positions()                   # raises PlanError if a foothold is out of reach
    poses = plan.initial_body_poses()
    # the tail stands on C_1 (left), C_2 (right); the head on C_{2S-1}, C_{2S}
    assert list(plan.initial_cp[-1]) == [2, 1] and list(plan.initial_cp[0]) == [2 * S, 2 * S - 1]
    for s in range(1, S + 1):
        T_b_g = invert(poses[s - 1])
        for col, side in enumerate(names.LEGS):
            i = int(plan.initial_cp[s - 1, col])
            assert plan.side_of(i) == side
            p_body = apply(T_b_g, plan.cps[i - 1])
            assert in_reachable_area(ROBOT, side, p_body), f"C_{i} of segment {s}"
            q = [q0[n] for n in names.leg_joint_names(s, side)]
            assert np.linalg.norm(leg_fk(ROBOT, side, q) - p_body) < 1e-9
    # the chain starts on f: every body centre on f at its u(s, 0)
    for s in range(1, S + 1):
        assert np.linalg.norm(poses[s - 1][:3, 3] - plan.trajectory.position(plan.u0[s - 1])) < 0.02


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_cp_stays_reachable_long_enough_for_the_hand_over(plans, name):
    plan = plans[name]
    L = ROBOT.segment_pitch
    for i in (1, len(plan.cps) // 2, len(plan.cps)):
        assert reachable_travel(plan, i) >= L + 0.04


@pytest.mark.parametrize("name", SCENARIOS)
def test_cp_frames_are_eq8_10_on_the_planned_cps(plans, name):
    plan = plans[name]
    n = len(plan.cps)
    for i in range(1, n - 1):
        j = min(i, n - 2)
        ex, ey, ez = cp_axes(plan.cps[j - 1], plan.cps[j], plan.cps[j + 1])
        assert np.allclose(plan.cp_frames[i - 1][:3, :3], np.column_stack([ex, ey, ez]), atol=1e-12)
        assert np.allclose(plan.cp_frames[i - 1][:3, 3], plan.cps[i - 1])


def test_flat_curve_trajectory_turns_left_then_right(plans):
    plan = plans["flat_curve"]
    tr = plan.trajectory
    heading = lambda u: np.degrees(np.arctan2(tr.tangent(u)[1], tr.tangent(u)[0]))
    assert heading(0.0) == pytest.approx(0.0, abs=1e-9)
    us = np.linspace(0, tr.u_end, 400)
    hs = np.array([heading(u) for u in us])
    assert hs.max() == pytest.approx(60.0, abs=0.5)                # the left bend of 60 deg
    # then the right bend; f is cut at u_end = 3.61 m, inside that bend's constant-curvature part (the pieces are
    # 0.4 + (1.2 * 60 deg + 0.5) + 0.3 + (1.6 * 45 deg + 0.5) = 4.21 m long; the bend's exit transition would
    # start at 3.71 m): 60 deg - 0.5 / (2 * 1.6) rad - (3.61 - 2.957) / 1.6 rad = 27.6 deg, what the curvature
    # profile gives at 3.61 m
    from fcp_common.trajectory import curvature_profile, planar_path
    _, kappa = curvature_profile(plan.scenario.path, plan.scenario.trajectory_spacing)
    _, th = planar_path(kappa, plan.scenario.trajectory_spacing)
    k_end = int(round(tr.u_end / plan.scenario.trajectory_spacing))
    assert heading(tr.u_end) == pytest.approx(np.degrees(th[k_end]), abs=0.05)
    assert 25.0 < heading(tr.u_end) < 30.0
    assert np.allclose(tr.positions[:, 2], ROBOT.body_height)


# --- refused plans -------------------------------------------------------------------------------------------------
def _write(tmp_path, name, data):
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


STRAIGHT = {"name": "t", "terrain": {"type": "flat"}, "path": [{"straight": 1.2}], "u_end": 1.2, "du": 0.04,
            "head_u0": 0.0}


def _listed_cps():
    """The auto plan's CPs of the straight scenario, hand-listed as [x, y]."""
    plan = make_plan(ROBOT, load_scenario("straight"))
    return [[round(float(x), 6), round(float(y), 6)] for x, y, _ in plan.cps]


def test_hand_listed_cps_are_accepted_when_they_are_a_good_plan(tmp_path):
    cps = _listed_cps()
    plan = make_plan(ROBOT, load_scenario(_write(tmp_path, "good", {**STRAIGHT, "contact_points": cps})))
    assert np.allclose(plan.cps[:, :2], cps)
    assert np.allclose(plan.cps[:, 2], ROBOT.leg.foot_radius)


def test_assumption4_collinear_cps_raise_naming_the_cp(tmp_path):
    cps = _listed_cps()
    # C_5 (left), C_6, C_7 on one line: C_6 pulled onto the segment between C_5 and C_7 moved to the right
    x5 = cps[4][0]
    cps[5] = [x5 + 0.2, 0.0]
    cps[6] = [x5 + 0.4, -0.32]
    path = _write(tmp_path, "collinear", {**STRAIGHT, "contact_points": cps})
    with pytest.raises(PlanError, match=r"C_5, C_6, C_7") as e:
        make_plan(ROBOT, load_scenario(path))
    assert "assumption 4" in str(e.value)


def test_too_few_hand_listed_cps_raise(tmp_path):
    path = _write(tmp_path, "few", {**STRAIGHT, "contact_points": _listed_cps()[:2 * S]})
    with pytest.raises(PlanError, match=r"2S \+ 2"):
        make_plan(ROBOT, load_scenario(path))


def test_too_wide_cp_lateral_raises_naming_the_reach(tmp_path):
    path = _write(tmp_path, "wide", {**STRAIGHT, "cp_lateral": 0.62})
    with pytest.raises(PlanError, match=r"C_1 .*reachable area") as e:
        make_plan(ROBOT, load_scenario(path))
    assert "L + 0.04" in str(e.value)
    # the same scenario with the robot's own lateral distance plans fine
    make_plan(ROBOT, load_scenario(_write(tmp_path, "ok", {**STRAIGHT, "cp_lateral": ROBOT.foot_lateral})))


@pytest.mark.parametrize("change, key", [
    ({"speed": 0.1}, "speed"),                                          # unknown key
    ({"du": 0.5}, "du"),                                                # out of range
    ({"du": 0.0}, "du"),
    ({"u_end": -1.0}, "u_end"),
    ({"u_end": 5.0}, "u_end"),                                          # longer than the path
    ({"trajectory_spacing": 0.2}, "trajectory_spacing"),
    ({"path": []}, "path"),
    ({"contact_points": [[0.0, 0.3, 0.0, 1.0]]}, "contact_points"),
    ({"terrain": {"type": "lava"}}, "terrain.type"),
    ({"terrain": {"type": "stairs", "rise": 0.05, "height": 1.0}}, "height"),
    ({"terrain": {"type": "stairs", "rise": 0.05, "face_angle_deg": 75}}, "face_angle_deg"),
    ({"terrain": {"type": "stairs", "rise": 0.3}}, "rise"),
    ({"terrain": {"type": "flat", "rise": 0.05}}, "rise"),
])
def test_bad_scenario_keys_and_values_raise_config_error_naming_the_key(tmp_path, change, key):
    path = _write(tmp_path, "bad", {**STRAIGHT, **change})
    with pytest.raises(ConfigError, match=key):
        make_plan(ROBOT, load_scenario(path))


@pytest.mark.parametrize("missing", ["path", "du", "u_end"])
def test_missing_required_keys_are_named(tmp_path, missing):
    data = {k: v for k, v in STRAIGHT.items() if k != missing}
    with pytest.raises(ConfigError, match=f"missing key '{missing}'"):
        load_scenario(_write(tmp_path, "missing", data))


def test_unknown_scenario_name_lists_the_available_ones():
    with pytest.raises(ConfigError, match="flat_curve"):
        load_scenario("no_such_scenario")


def test_delta_u_is_bounded_by_the_fcp_wave():
    """The lift-offs travel tail -> head one swing time a segment (assumption 1): the head's feet, starting L/4
    behind the hip, must still be in their reachable area when the wave reaches them (README: S = 13 .. 40
    fell at delta_u = 0.04 m/s with the never-lifted front feet 0.44-0.5 m behind their hips)."""
    robot = load_robot(segments=40)
    bounds = [fcp_wave_du_max(robot, S) for S in (3, 5, 10, 20, 40)]
    assert all(a > b for a, b in zip(bounds, bounds[1:]))
    assert fcp_wave_du_max(robot, 1) == float("inf")
    scn = load_scenario("straight")
    assert make_plan(load_robot(segments=5), scn).scenario.du == scn.du      # S = 5: unchanged
    with pytest.warns(UserWarning, match="FCP wave"):
        plan = make_plan(robot, scn)
    assert plan.scenario.du == pytest.approx(bounds[-1], abs=1e-6) and plan.scenario.du < scn.du
    # the head's foot (L/4 behind the hip) meets the wave within reach_x, T_sw ~ 0.96 s (measured 0.88-1.0 s)
    assert 0.005 < plan.scenario.du < 0.0115


def test_stairs_trajectory_slope_is_continuous():
    """f climbs the stairs along their mean slope without a kink: its pitch changes by less than 1 degree from one
    1 cm sample to the next (0.55 degrees at most; with one moving average of width L alone, the terrain's steps
    averaged into an 11 degree ramp, the tangent turned by up to 2.4 degrees a sample at the ramp's start and end),
    and on the flat before and after the obstacle f is at the body height above the ground."""
    plan = make_plan(ROBOT, load_scenario("stairs_faces"))
    tr = plan.trajectory
    h = plan.scenario.trajectory_spacing
    tang = np.array([tr.tangent(u) for u in np.arange(0.0, tr.u_end, h)])
    pitch = np.degrees(np.arctan2(tang[:, 2], np.hypot(tang[:, 0], tang[:, 1])))
    assert pitch.max() > 10.0 and pitch.min() < -10.0             # it climbs and descends ...
    assert np.abs(np.diff(pitch)).max() < 1.0                     # ... without a kink
    assert tr.position(0.0)[2] == pytest.approx(ROBOT.body_height, abs=1e-12)
    assert tr.position(tr.u_end)[2] == pytest.approx(ROBOT.body_height, abs=1e-12)

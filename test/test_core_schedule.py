"""fcp_common.schedule: u(s, t) of eq. 15-16, the bodies behind the head spaced so that the chain's joints meet.

Checked against geometry, not against the module's own formula: on a circle of radius R the joint points of
tangent bodies lie on the circle of radius sqrt(R^2 + L^2 / 4), atan(L / (2 R)) ahead of and behind each centre,
so bodies whose joints meet are 2 R atan(L / (2 R)) of arc apart (L - L^3 / (12 R^2) + ...), and their joint
points coincide in space; on a straight line nothing moves, bit for bit."""
import numpy as np
import pytest
from fixtures.planar import planar_f

from fcp_bringup.analysis.geometry import scheduled_u
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_common.schedule import FIT_PASSES, body_us, fitted_us, joint_gaps_along, spacing_for
from fcp_planner.plan import make_plan
from fcp_segment.controller import SegmentController

L = 0.40
R = 1.2
CIRCLE = [{"straight": 0.5}, {"arc": {"radius": R, "angle_deg": 330}}, {"straight": 0.5}]


def joint_points(f, us):
    """(front joint points, rear joint points) of tangent bodies centred on f at us."""
    c = np.array([f.position(u) for u in us])
    t = np.array([f.tangent(u) for u in us])
    return c + 0.5 * L * t, c - 0.5 * L * t


def test_on_a_circle_bodies_that_fit_are_2R_atan_L_over_2R_apart_and_their_joints_meet():
    f = planar_f(CIRCLE)
    u0 = 6.0 - L * np.arange(8)                  # the whole chain on the arc (it spans 0.5 .. 0.5 + 6.91 m)
    us = body_us(f, u0, 0.02, 0.0, L, "fit")
    assert us[0] == u0[0]                        # the head keeps eq. 16
    assert np.diff(-us) == pytest.approx(np.full(7, 2 * R * np.arctan(L / (2 * R))), abs=2e-6)
    front, rear = joint_points(f, us)
    assert np.linalg.norm(rear[:-1] - front[1:], axis=1).max() < 2e-6
    # eq. 16 leaves each joint L^3 / (12 R^2) open (3.7 mm), and the chain's tail 7 spacings behind
    front, rear = joint_points(f, u0)
    assert np.linalg.norm(rear[:-1] - front[1:], axis=1) == pytest.approx(np.full(7, L ** 3 / (12 * R ** 2)),
                                                                          rel=0.01)
    assert us[-1] - u0[-1] == pytest.approx(7 * (L - 2 * R * np.arctan(L / (2 * R))), abs=1e-5)


def test_on_a_straight_line_fit_is_eq16_bit_for_bit():
    f = planar_f([{"straight": 5.0}])
    u0 = 1.0 - L * np.arange(10)                 # partly before f's start: the straight continuation
    for t in (0.0, 3.7, 100.0):
        assert np.array_equal(body_us(f, u0, 0.03, t, L, "fit"), u0 + 0.03 * t)
        assert not joint_gaps_along(f, u0 + 0.03 * t, L).any()


def test_on_flat_curve_every_joint_meets_along_f_after_the_fit():
    """Along f: along the bisector of the two bodies' directions (what is left is across it, the clothoids' gap of
    L^3 kappa' / 12 that the bodies' turns close, fcp_segment.desired_direction); joint points from f's scalar
    calls, not the module's vectorised ones."""
    plan = make_plan(load_robot(segments=10), load_scenario("flat_curve"))
    f = plan.trajectory

    def worst_along(us):
        front, rear = joint_points(f, us)
        out = 0.0
        for k in range(len(us) - 1):
            b = f.tangent(us[k]) + f.tangent(us[k + 1])
            out = max(out, abs(float((rear[k] - front[k + 1]) @ (b / np.linalg.norm(b)))))
        return out
    worst_before = worst_after = 0.0
    for t in np.arange(0.0, 250.0, 5.0):
        us = body_us(f, plan.u0, plan.scenario.du, t, L, "fit")
        arc = body_us(f, plan.u0, plan.scenario.du, t, L, "arc")
        assert np.array_equal(arc, plan.u0 + plan.scenario.du * t)      # `arc` is eq. 16
        assert us[0] == arc[0]
        worst_after = max(worst_after, worst_along(us))
        worst_before = max(worst_before, worst_along(arc))
    assert worst_before > 3e-3                    # R = 1.2 m: L^3 / (12 R^2) = 3.7 mm
    assert worst_after < 2e-6


def test_two_passes_converge_and_the_head_never_moves():
    f = planar_f(CIRCLE)
    u0 = 4.0 - L * np.arange(6)
    once, twice, many = (fitted_us(f, u0, L, passes=n) for n in (1, FIT_PASSES, 6))
    # one pass leaves a quarter of a millimetre at the sixth body (each gap was measured at eq. 16's spacing), two
    # 3.5 um (each pass takes the rest down ~70 times)
    assert np.abs(once - many).max() > 1e-4 and np.abs(twice - many).max() < 5e-6
    assert once[0] == twice[0] == many[0] == u0[0]


def test_spacing_words():
    f = planar_f([{"straight": 2.0}])
    with pytest.raises(ValueError, match="body spacing 'chord': allowed fit, arc"):
        body_us(f, [0.0, -0.4], 0.02, 1.0, L, "chord")
    assert spacing_for("fit", "active") == "fit"
    assert spacing_for("fit", "passive") == "arc"          # the pure-FCP baseline keeps eq. 16


def test_the_controller_and_the_lag_metric_use_the_same_u():
    plan = make_plan(load_robot(segments=5), load_scenario("flat_curve"))
    t = np.array([0.0, 40.0, 80.0, 120.0])

    def ctrl(s, mode):
        return SegmentController(plan.robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                                 plan.initial_cp[s - 1], intersegment=mode, u0_all=plan.u0)
    table = scheduled_u(plan.trajectory, plan.u0, plan.scenario.du, t, L, "fit")
    for s in (1, 3, 5):
        c = ctrl(s, "active")
        for k, tk in enumerate(t):
            assert np.array_equal(c.us_at(float(tk)), table[k])
        p = ctrl(s, "passive")
        assert np.array_equal(p.us_at(80.0), plan.u0 + plan.scenario.du * 80.0)
    assert np.abs(table[2] - (plan.u0 + plan.scenario.du * 80.0)).max() > 5e-3    # on the bend they differ
    arc = scheduled_u(plan.trajectory, plan.u0, plan.scenario.du, t, L, "arc")
    assert np.allclose(arc, plan.u0[None, :] + plan.scenario.du * t[:, None], rtol=0, atol=1e-15)

"""The kinematic walk (issue 3): S controllers in one process, no physics, perfect tracking of the desired bodies,
stance feet pinned to where they touched down, neighbour messages one tick old.

The S = 10 curved walk takes about 2.5 minutes; it is run once (module fixture) and every claim is checked on
that one result. Run with -s to see the measured numbers.
"""
import time

import numpy as np
import pytest

from fcp_common import names
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_common.transforms import apply, invert, rot_y, rot_z
from fcp_planner.plan import make_plan
from fcp_segment.gait import DESCEND, STANCE
from fcp_segment.kinematic_walk import KinematicWalk, relative_joint_angles

LANDING_TOL = 1e-3          # [m] every foot on its planned CP
CONSISTENCY_TOL = 2.0       # [deg] commanded intersegment angles vs the relative posture of the desired bodies
LEFT_BEHIND_SLACK = 0.05    # [m] beyond reach_x behind the hip: a CP there cannot still be held


def _walk(scenario, S):
    plan = make_plan(load_robot(segments=S), load_scenario(scenario))
    walk = KinematicWalk(plan)
    t0 = time.monotonic()
    result = walk.run()
    elapsed = time.monotonic() - t0
    # the same walk for its first tick only: what the controllers cannot know before any message arrived
    first = KinematicWalk(plan)
    first_tick = first.run(max_time=1e-9)
    assert first_tick.ticks == 1
    res = dict(plan=plan, walk=walk, result=result, elapsed=elapsed, missing_tick0=first_tick.missing_cp_lookups)
    r = result
    print(f"\n[kinematic walk {scenario} S={S}] wall {elapsed:.1f} s, ticks {r.ticks}, sim {r.sim_time:.1f} s, "
          f"u_tail {r.u_tail:.4f} / {plan.scenario.u_end}, steps {r.steps}, "
          f"max landing error {1000 * max(r.landing_errors):.3f} mm, consistency {r.consistency_deg:.4f} deg, "
          f"unreachable {r.unreachable_targets}, min feet {r.min_feet_on_ground}, "
          f"missing CP lookups {r.missing_cp_lookups} (tick 0: {first_tick.missing_cp_lookups}), "
          f"body off f max {1000 * r.body_position_error_max:.2f} mm")
    return res


def expected_steps(plan, result, dt=names.CONTROL_DT):
    """Lower bound on the touch-downs, from the CP plan alone: at the end every leg of segment s (desired body on
    f at u(s, t_end)) must have stepped past each CP of its side that lies more than reach_x + slack behind its
    hip, and each step advances two CPs (C_j -> C_{j+2}). Returns ({(s, side): n}, total)."""
    r = plan.robot
    t_last = (result.ticks - 1) * dt
    per_leg = {}
    for s in range(1, plan.segments + 1):
        T_b_g = invert(plan.trajectory.body_pose(plan.u0[s - 1] + plan.scenario.du * t_last))
        for col, side in enumerate(names.LEGS):
            c0 = int(plan.initial_cp[s - 1, col])
            behind = [j for j in range(c0, len(plan.cps) + 1, 2)
                      if apply(T_b_g, plan.cps[j - 1])[0] < -(r.reach.reach_x + LEFT_BEHIND_SLACK)]
            per_leg[(s, side)] = (max(behind) + 2 - c0) // 2 if behind else 0
    return per_leg, sum(per_leg.values())


def touchdowns(result):
    """{(s, side): [CP indices in the order the leg touched down on them]} from the 3 -> 4 transitions."""
    out = {}
    for (tick, s, side, old, new, cp) in result.events:
        if old == DESCEND and new == STANCE:
            out.setdefault((s, side), []).append((tick, cp))
    return out


def check_walk(res, min_expected_total=None):
    """Every claim of issue 3 on one kinematic walk result. The schedule u(s, t) of eq. 16 runs on regardless of
    the feet, so `completed` alone cannot show a deadlock: a leg stuck in mode 2 or 3 shows as missing steps
    (expected_steps) and as unreachable stance feet once the bodies have moved on."""
    plan, r = res["plan"], res["result"]
    S = plan.segments
    # reaches u_end, no deadlock
    assert r.completed, f"stopped at u_tail = {r.u_tail:.3f} of {plan.scenario.u_end} after {r.sim_time:.1f} s"
    assert r.u_tail >= plan.scenario.u_end - plan.scenario.du * res["walk"].dt
    assert r.sim_time <= plan.tail_time() + 1.0          # no waiting beyond the schedule of eq. 16
    # Assumption 2 at every tick and segment
    assert r.min_feet_on_ground >= 1
    # every foot landed on its planned CP
    assert len(r.landing_errors) == r.steps > 0
    assert max(r.landing_errors) <= LANDING_TOL, f"max landing error {1000 * max(r.landing_errors):.3f} mm"
    # every IK target reachable (commanded targets and pinned stance feet)
    assert r.unreachable_targets == 0
    # the consistency claim
    assert r.consistency_deg <= CONSISTENCY_TOL, f"consistency {r.consistency_deg:.3f} deg"
    # every foot stepped, as often as the CP plan demands, on consecutive CPs of its side
    per_leg, total = expected_steps(plan, r, res["walk"].dt)
    downs = touchdowns(r)
    assert r.steps >= total
    if min_expected_total is not None:
        assert total >= min_expected_total           # the bound itself is not vacuous
    for s in range(1, S + 1):
        for col, side in enumerate(names.LEGS):
            seq = [cp for _, cp in downs.get((s, side), [])]
            c0 = int(plan.initial_cp[s - 1, col])
            assert len(seq) >= per_leg[(s, side)] >= 1, f"segment {s} {side}: {len(seq)} steps"
            assert seq == list(range(c0 + 2, c0 + 2 + 2 * len(seq), 2)), f"segment {s} {side}: {seq[:6]}"
            assert all(plan.side_of(cp) == side for cp in seq)
    # follow the contact point: each CP is taken by the segments in order 1, 2, 3, ... (front to rear)
    by_cp = {}
    for (s, _side), lst in downs.items():
        for tick, cp in lst:
            by_cp.setdefault(cp, []).append((tick, s))
    for cp, lst in by_cp.items():
        segs = [s for _, s in sorted(lst)]
        assert segs == list(range(segs[0], segs[0] + len(segs))), f"C_{cp} taken by segments {segs}"
    # a CP is looked up in vain only at tick 0 (no neighbour message yet), never later; at tick 0 only by the
    # segments 2..S (segment 2 perceives only CPs ahead of the head's legs: the head's own CPs reach it through
    # the head's frames from tick 1 on), at most once per leg
    assert r.missing_cp_lookups == res["missing_tick0"]
    assert r.missing_cp_lookups <= 2 * (S - 1)
    # the world stays one chain of 2-DoF joints: consecutive bodies differ by R_y(beta) R_z(gamma) and hang
    # L apart through the joint
    bodies = res["walk"].bodies
    for s in range(2, S + 1):
        b, g = relative_joint_angles(bodies[s - 2], bodies[s - 1])
        R_err = (rot_y(b) @ rot_z(g)).T @ bodies[s - 2][:3, :3].T @ bodies[s - 1][:3, :3]
        assert np.degrees(np.arccos(np.clip((np.trace(R_err) - 1) / 2, -1, 1))) < 1e-3
        assert abs(b) <= plan.robot.pitch_limit and abs(g) <= plan.robot.yaw_limit
        half = plan.robot.segment_pitch / 2
        joint_f = bodies[s - 2][:3, 3] - half * bodies[s - 2][:3, 0]
        joint_r = bodies[s - 1][:3, 3] + half * bodies[s - 1][:3, 0]
        assert np.linalg.norm(joint_f - joint_r) < 1e-9


@pytest.fixture(scope="module")
def curve10():
    return _walk("flat_curve", 10)


@pytest.fixture(scope="module")
def straight3():
    return _walk("straight", 3)


def test_s10_curve_completes(curve10):
    r, plan = curve10["result"], curve10["plan"]
    assert r.completed and r.u_tail >= plan.scenario.u_end - 0.001


def test_s10_curve_keeps_assumption2_at_every_tick(curve10):
    assert curve10["result"].min_feet_on_ground >= 1


def test_s10_curve_lands_every_foot_on_its_planned_cp(curve10):
    r = curve10["result"]
    print(f"\nS=10 curve: max landing error {1000 * max(r.landing_errors):.3f} mm over {len(r.landing_errors)} "
          f"touch-downs (mean {1000 * np.mean(r.landing_errors):.3f} mm)")
    assert max(r.landing_errors) <= LANDING_TOL
    assert r.unreachable_targets == 0


def test_s10_curve_consistency(curve10):
    r = curve10["result"]
    print(f"\nS=10 curve: consistency {r.consistency_deg:.4f} deg (bound {CONSISTENCY_TOL} deg)")
    assert r.consistency_deg <= CONSISTENCY_TOL


def test_s10_curve_every_foot_stepped(curve10):
    plan, r = curve10["plan"], curve10["result"]
    _, total = expected_steps(plan, r, curve10["walk"].dt)
    print(f"\nS=10 curve: {r.steps} steps, at least {total} required by the {len(plan.cps)} planned CPs")
    assert r.steps >= total >= 2 * plan.segments * 15


def test_s10_curve_all_claims(curve10):
    check_walk(curve10, min_expected_total=300)


def test_s10_bodies_follow_the_curve(curve10):
    """The desired bodies are on f (the head exactly; the chain hangs from it within the cut of a bend)."""
    r = curve10["result"]
    assert r.body_position_error_max < 0.03


def test_s3_straight_walk(straight3):
    check_walk(straight3, min_expected_total=20)
    r = straight3["result"]
    # on a straight line the chain is exactly on f and the commanded angles are those of the bodies
    assert r.body_position_error_max < 1e-9
    assert r.consistency_deg < 0.1
    assert max(r.landing_errors) < 1e-9


def test_stairs_s5_walk():
    """The stairs scenario (faces at pi/3): S = 5 completes with every claim of the curved walk."""
    res = _walk("stairs", 5)
    check_walk(res, min_expected_total=100)
    plan, r = res["plan"], res["result"]
    # the chain follows f over the stairs: no body farther than 2 mm from it (0.50 mm with the bodies tilted to close
    # the joints' vertical gaps; 13.4 mm when the tangent kept them, 14.4 mm with eq. 16's spacing besides;
    # 46.5 mm when f's slope had kinks where the climb and the descent begin and end, which bodies chained through
    # their joints cannot follow)
    assert r.body_position_error_max < 0.002, f"body off f by {1000 * r.body_position_error_max:.1f} mm"
    # it really climbed: the tail's last CPs are beyond the stairs, and feet landed on raised treads
    terrain = plan.scenario.terrain
    heights = [plan.cps[cp - 1][2] for lst in touchdowns(r).values() for _, cp in lst]
    assert max(heights) == pytest.approx(terrain.steps_up * terrain.rise + plan.robot.leg.foot_radius)

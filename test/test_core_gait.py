"""The FCP automaton (Fig. 4), its foot paths (Fig. 5) and Assumption 2 through the SegmentController."""
import itertools

import numpy as np
import pytest

from fcp_common import names
from fcp_common.kinematics import leg_fk, leg_ik, rear_to_forward
from fcp_common.perception import held_at_start, seen_indices
from fcp_common.robot import load_robot
from fcp_common.scenario import load_scenario
from fcp_common.transforms import homogeneous, invert, matrix_to_quat
from fcp_planner.plan import make_plan
from fcp_segment.controller import NeighbourMsg, SegmentController, SegmentInputs
from fcp_segment.gait import (
    DESCEND,
    MODES,
    STANCE,
    SWING_UP,
    WAIT,
    LegEvents,
    LegState,
    descend_path,
    point_along,
    stance_foot_command,
    step_automaton,
    swing_up_path,
)

FOOT = np.array([0.05, 0.32, -0.205])

# --- the automaton, table-driven ---------------------------------------------------------------------------------
# (present mode, events, expected new mode or None for "no transition")
TRANSITIONS = [
    # the four transitions of Fig. 4
    (SWING_UP, dict(reached_p_up=True), WAIT),
    (WAIT, dict(new_cp=7), DESCEND),
    (DESCEND, dict(touched=True), STANCE),
    (STANCE, dict(rear_on_my_cp=True, contralateral_stance=True), SWING_UP),
    # 4 -> 1 needs BOTH conditions (assumption 1 hand-over and assumption 2)
    (STANCE, dict(rear_on_my_cp=True), None),
    (STANCE, dict(contralateral_stance=True), None),
    (STANCE, dict(), None),
    # each event in a mode it does not belong to
    (SWING_UP, dict(new_cp=7), None),
    (SWING_UP, dict(touched=True), None),
    (SWING_UP, dict(rear_on_my_cp=True, contralateral_stance=True), None),
    (WAIT, dict(reached_p_up=True), None),
    (WAIT, dict(touched=True), None),
    (WAIT, dict(rear_on_my_cp=True, contralateral_stance=True), None),
    (DESCEND, dict(reached_p_up=True), None),
    (DESCEND, dict(new_cp=7), None),
    (DESCEND, dict(rear_on_my_cp=True, contralateral_stance=True), None),
    (STANCE, dict(reached_p_up=True), None),
    (STANCE, dict(new_cp=7), None),
    (STANCE, dict(touched=True), None),
    # no skipping of modes even with every event at once: exactly one step along the cycle
    (SWING_UP, dict(reached_p_up=True, new_cp=7, touched=True, rear_on_my_cp=True, contralateral_stance=True), WAIT),
    (WAIT, dict(reached_p_up=True, new_cp=7, touched=True, rear_on_my_cp=True, contralateral_stance=True), DESCEND),
    (DESCEND, dict(reached_p_up=True, new_cp=7, touched=True, rear_on_my_cp=True, contralateral_stance=True), STANCE),
    (STANCE, dict(reached_p_up=True, new_cp=7, touched=True, rear_on_my_cp=True, contralateral_stance=True),
     SWING_UP),
    # no event at all
    (SWING_UP, dict(), None),
    (WAIT, dict(), None),
    (DESCEND, dict(), None),
]


def _leg(mode):
    """A leg in `mode` with consistent bookkeeping: stance on C_5 / aiming at C_7 / coming from C_5."""
    cp = {STANCE: 5, DESCEND: 7}.get(mode, -1)
    return LegState(mode=mode, cp=cp, last_cp=5, t_mode=1.0, start=np.array([9.0, 9.0, 9.0]))


@pytest.mark.parametrize("mode, events, expected", TRANSITIONS)
def test_automaton_transition_table(mode, events, expected):
    leg = _leg(mode)
    before = (leg.mode, leg.cp, leg.last_cp, leg.t_mode, leg.start.copy())
    tr = step_automaton(leg, LegEvents(**events), 2.5, FOOT)
    if expected is None:
        assert tr is None
        assert (leg.mode, leg.cp, leg.last_cp, leg.t_mode) == before[:4]
        assert np.array_equal(leg.start, before[4])
        return
    assert tr == (mode, expected)
    assert leg.mode == expected
    assert leg.t_mode == 2.5                       # the mode's clock restarts
    assert np.array_equal(leg.start, FOOT)          # the next path starts at the present foot
    if expected == DESCEND:
        assert leg.cp == 7 and leg.last_cp == 5     # aims at the new CP
        assert leg.published_cp() == -1             # not yet standing on it
    elif expected == STANCE:
        assert leg.cp == 7 and leg.last_cp == 7     # holds the CP it touched
        assert leg.published_cp() == 7
    elif expected == SWING_UP:
        assert leg.cp == -1 and leg.last_cp == 5    # lets go of C_5, remembers it (next target C_7)
    elif expected == WAIT:
        assert leg.cp == -1 and leg.last_cp == 5


def test_automaton_exhaustive_against_fig4():
    """Every mode against every combination of the five events: a transition fires iff the event of Fig. 4
    for that mode holds, and it always goes to the next mode of the cycle 1 -> 2 -> 3 -> 4 -> 1."""
    nxt = {SWING_UP: WAIT, WAIT: DESCEND, DESCEND: STANCE, STANCE: SWING_UP}
    n_fired = 0
    for mode in MODES:
        for p_up, new, touched, rear, contra in itertools.product([False, True], repeat=5):
            ev = LegEvents(reached_p_up=p_up, new_cp=(9 if new else None), touched=touched, rear_on_my_cp=rear,
                           contralateral_stance=contra)
            should = {SWING_UP: p_up, WAIT: new, DESCEND: touched, STANCE: rear and contra}[mode]
            leg = _leg(mode)
            tr = step_automaton(leg, ev, 3.0, FOOT)
            if should:
                assert tr == (mode, nxt[mode])
                n_fired += 1
            else:
                assert tr is None and leg.mode == mode
    assert n_fired == 16 + 16 + 16 + 8


def test_a_full_cycle_steps_two_cps_ahead():
    leg = LegState(mode=STANCE, cp=3, last_cp=3)
    seq = [LegEvents(rear_on_my_cp=True, contralateral_stance=True), LegEvents(reached_p_up=True),
           LegEvents(new_cp=5), LegEvents(touched=True)]
    modes = []
    for k, ev in enumerate(seq):
        assert step_automaton(leg, ev, float(k), FOOT) is not None
        modes.append(leg.mode)
    assert modes == [SWING_UP, WAIT, DESCEND, STANCE]
    assert leg.cp == 5 and leg.last_cp == 5 and leg.published_cp() == 5


# --- foot paths (Fig. 5) -----------------------------------------------------------------------------------------
def test_swing_up_path_lifts_straight_up_then_goes_to_p_up():
    start = np.array([-0.25, 0.32, -0.205])
    p_up = np.array([0.08, 0.30, -0.10])
    path = swing_up_path(start, p_up, 0.06)
    assert path.shape == (3, 3)
    assert np.allclose(path[0], start)
    assert np.allclose(path[1], [-0.25, 0.32, -0.145])     # vertical lift by the clearance
    assert np.allclose(path[2], p_up)
    # a lift that would overshoot P_up's height is capped at it
    path = swing_up_path([-0.25, 0.32, -0.13], p_up, 0.06)
    assert np.allclose(path[1], [-0.25, 0.32, -0.10])


def test_descend_path_goes_above_the_cp_then_through_it():
    p_up = np.array([0.08, -0.30, -0.10])
    cp = np.array([0.30, -0.32, -0.205])
    path = descend_path(p_up, cp, 0.06, 0.03)
    assert path.ndim == 2 and path.shape[1] == 3 and len(path) >= 4
    assert np.allclose(path[0], p_up)
    assert np.allclose(path[1], [0.30, -0.32, -0.145])          # over the CP at the clearance height
    assert np.allclose(path[-2], cp)                              # through the CP ...
    assert np.allclose(path[-1], [0.30, -0.32, -0.235])         # ... to press_depth below it
    # from above the CP on, the foot comes straight down: same x, y as the CP, z never rising
    assert np.allclose(path[1:, :2], cp[:2])
    assert np.all(np.diff(path[1:, 2]) <= 1e-15)
    # the distance to the CP along the path: P_up -> over the CP -> down by the clearance
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    to_cp = float(np.sum(lengths[:-1]))
    assert to_cp == pytest.approx(np.linalg.norm([0.22, -0.02, -0.045]) + 0.06, abs=1e-12)
    assert np.allclose(point_along(path, to_cp), cp)


def test_descend_path_landing_zone_if_configured():
    """Newer core: a slow landing leg from `landing_zone` above the CP (kept as a vertex of the path)."""
    import inspect
    if "landing_zone" not in inspect.signature(descend_path).parameters:
        pytest.skip("descend_path has no landing_zone in this version of the core")
    cp = np.array([0.30, 0.32, -0.205])
    path = descend_path([0.08, 0.30, -0.10], cp, 0.06, 0.01, landing_zone=0.02)
    assert any(np.allclose(p, cp + [0, 0, 0.02]) for p in path)
    assert np.allclose(path[-2], cp) and np.allclose(path[-1], cp - [0, 0, 0.01])


def test_point_along_walks_the_polyline_by_arc_length():
    path = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.4, 0.0, 0.3], [0.4, 0.0, 0.3], [0.4, 0.0, 0.0]])
    assert np.allclose(point_along(path, 0.0), [0, 0, 0])
    assert np.allclose(point_along(path, 0.1), [0, 0, 0.1])
    assert np.allclose(point_along(path, 0.3), [0, 0, 0.3])           # at a vertex
    assert np.allclose(point_along(path, 0.5), [0.2, 0, 0.3])         # 0.2 into the second piece
    assert np.allclose(point_along(path, 0.8), [0.4, 0, 0.2])         # across a zero-length piece
    assert np.allclose(point_along(path, 1.0), [0.4, 0, 0.0])         # exactly the end
    assert np.allclose(point_along(path, 5.0), [0.4, 0, 0.0])         # beyond: the end
    for d in np.linspace(0.0, 1.0, 41):                                # never leaves the path, monotone progress
        p = point_along(path, d)
        assert np.isfinite(p).all()
    # the swing speed turns time into distance: equal steps along a straight piece
    a, b, c = (point_along(path, d) for d in (0.52, 0.56, 0.60))
    assert np.allclose(b - a, c - b) and np.linalg.norm(b - a) == pytest.approx(0.04)


# --- Assumption 2 through the SegmentController ------------------------------------------------------------------
def _setup(S, scenario="straight"):
    robot = load_robot(segments=S)
    plan = make_plan(robot, load_scenario(scenario))
    poses = plan.initial_body_poses()
    q0 = plan.initial_joint_positions()
    q = {s: np.array([q0[n] for n in names.segment_joint_names(s)]) for s in range(1, S + 1)}
    return robot, plan, poses, q


def _feet(robot, s, q):
    off = 2 if s >= 2 else 0
    return [leg_fk(robot, side, q[off + 3 * k: off + 3 * k + 3]) for k, side in enumerate(names.LEGS)]


def _msg(robot, s, q, gait, t):
    """What segment s publishes: its feet and ^{B_s}T_{B_{s-1}} in Sigma_{B_s}, and its gait."""
    fr, fl = _feet(robot, s, q)
    fwd = rear_to_forward(robot, float(q[1]), float(q[0])) if s >= 2 else np.eye(4)
    return NeighbourMsg(t, np.array([homogeneous(np.eye(3), fr), homogeneous(np.eye(3), fl), fwd]),
                        np.array(gait, dtype=np.int32))


def _stance_gait(plan, n):
    cr, cl = plan.initial_cp[n - 1]
    return [STANCE, cr, STANCE, cl]


def _seen(robot, plan, T_b_g):
    """Perception at t = 0: the CPs ahead of the head's initial CPs, in the body frame (assumption 5)."""
    idx = seen_indices(held_at_start(plan.initial_cp[0]), len(plan.cps), robot.perception.cps_per_leg)
    return {i: T_b_g[:3, :3] @ plan.cps[i - 1] + T_b_g[:3, 3] for i in idx}


def _inputs(robot, plan, poses, q, s, t, neighbours):
    T_b_g = invert(poses[s - 1])
    return SegmentInputs(
        t=t, q=q[s].copy(), foot_force=np.array([100.0, 100.0]),
        imu_orientation=matrix_to_quat(poses[0][:3, :3]) if s == 1 else None,
        perception=_seen(robot, plan, T_b_g) if s <= 2 else None,
        neighbours=neighbours)


@pytest.mark.parametrize("S, s", [(3, 1), (3, 2), (5, 3), (5, 4)])
def test_assumption2_only_one_leg_lifts_when_both_cps_are_handed_over(S, s):
    """The rear neighbour reports it stands on BOTH of this segment's CPs (both hand-overs done) in the same
    tick, and both of this segment's legs are in stance: exactly one leg leaves stance, and the other stays
    down for as long as the first is in the air."""
    robot, plan, poses, q = _setup(S)
    ctrl = SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                             plan.initial_cp[s - 1], u0_all=plan.u0)
    my_r, my_l = plan.initial_cp[s - 1]
    t = 0.0
    nb = {n: _msg(robot, n, q[n], _stance_gait(plan, n), t - 0.02) for n in (s - 2, s - 1) if n >= 1}
    nb[s + 1] = _msg(robot, s + 1, q[s + 1], [STANCE, my_r, STANCE, my_l], t - 0.02)   # both CPs taken over
    out = ctrl.step(_inputs(robot, plan, poses, q, s, t, nb))
    lifted = [side for (side, old, new, _) in out.diagnostics.transitions if old == STANCE and new == SWING_UP]
    assert len(lifted) == 1
    modes = {side: ctrl.legs[side].mode for side in names.LEGS}
    assert sorted(modes.values()) == [SWING_UP, STANCE]
    stay = "L" if lifted[0] == "R" else "R"
    # the published gait shows one leg in stance on its CP, the other in the air with cp = -1
    k_up, k_st = names.LEGS.index(lifted[0]), names.LEGS.index(stay)
    assert out.gait[2 * k_up] == SWING_UP and out.gait[2 * k_up + 1] == -1
    assert out.gait[2 * k_st] == STANCE and out.gait[2 * k_st + 1] == plan.initial_cp[s - 1][k_st]
    # the same hand-over messages again and again: the standing leg never lifts while the other is up
    off = 2 if s >= 2 else 0
    for k in range(1, 30):
        t = k * 0.02
        if k == 10:
            # the lifted foot arrives at P_up: mode 1 -> 2, and it waits there; still a single leg up
            q[s][off + 3 * k_up: off + 3 * k_up + 3] = leg_ik(robot, lifted[0], robot.p_up(lifted[0])).q
        nb = {n: NeighbourMsg(t - 0.02, m.frames, m.gait) for n, m in nb.items()}
        out = ctrl.step(_inputs(robot, plan, poses, q, s, t, nb))
        assert ctrl.legs[stay].mode == STANCE
        assert all(not (side == stay and old == STANCE) for (side, old, _, _) in out.diagnostics.transitions)
        if k >= 10:
            assert ctrl.legs[lifted[0]].mode == WAIT


def test_assumption2_at_the_tail_both_virtual_hand_overs_true():
    """The tail has no rear leg; its CPs count as handed over when a foot one pitch behind would reach them.
    With both feet far back in the body frame both would qualify: still only one lifts."""
    S = 3
    robot, plan, poses, q = _setup(S)
    s = S
    for k, side in enumerate(names.LEGS):
        sg = -1.0 if side == "R" else 1.0
        ik = leg_ik(robot, side, [-0.12, sg * 0.32, -0.205])
        assert ik.reachable
        q[s][2 + 3 * k: 5 + 3 * k] = ik.q
    ctrl = SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                             plan.initial_cp[s - 1], u0_all=plan.u0)
    nb = {n: _msg(robot, n, q[n], _stance_gait(plan, n), -0.02) for n in (s - 2, s - 1)}
    out = ctrl.step(_inputs(robot, plan, poses, q, s, 0.0, nb))
    lifted = [side for (side, old, new, _) in out.diagnostics.transitions if new == SWING_UP]
    assert len(lifted) == 1
    assert sum(leg.mode == STANCE for leg in ctrl.legs.values()) == 1


@pytest.mark.parametrize("handed", ["R", "L", None])
def test_a_leg_lifts_only_when_its_own_cp_is_handed_over(handed):
    S, s = 5, 3
    robot, plan, poses, q = _setup(S)
    ctrl = SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                             plan.initial_cp[s - 1], u0_all=plan.u0)
    my_r, my_l = plan.initial_cp[s - 1]
    rear_r, rear_l = plan.initial_cp[s]          # the rear segment's own CPs (two behind ours)
    gait = [STANCE, my_r if handed == "R" else rear_r, STANCE, my_l if handed == "L" else rear_l]
    nb = {n: _msg(robot, n, q[n], _stance_gait(plan, n), -0.02) for n in (s - 2, s - 1)}
    nb[s + 1] = _msg(robot, s + 1, q[s + 1], gait, -0.02)
    out = ctrl.step(_inputs(robot, plan, poses, q, s, 0.0, nb))
    lifted = [side for (side, old, new, _) in out.diagnostics.transitions if new == SWING_UP]
    assert lifted == ([handed] if handed else [])
    # a rear leg that is not in stance on the CP does not count as a hand-over
    ctrl2 = SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                              plan.initial_cp[s - 1], u0_all=plan.u0)
    nb[s + 1] = _msg(robot, s + 1, q[s + 1], [DESCEND, my_r, DESCEND, my_l], -0.02)
    out = ctrl2.step(_inputs(robot, plan, poses, q, s, 0.0, nb))
    assert out.diagnostics.transitions == []


@pytest.mark.parametrize("s", [1, 2])
def test_an_unloaded_stance_foot_is_not_taken_for_its_cp(s):
    """Assumption 1 says a stance foot stands on its CP; one that carries nothing (force below touch_force) may
    hang above it. Segments 1 and 2 then locate that CP through their perception and the plan (the true CP in
    Sigma_{B_s}), not through the foot's forward kinematics; a loaded foot is its CP as before."""
    S = 3
    robot, plan, poses, q = _setup(S)
    ctrl = SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                             plan.initial_cp[s - 1], u0_all=plan.u0)
    T_b_g = invert(poses[s - 1])
    feet = dict(zip(names.LEGS, _feet(robot, s, q[s])))
    lifted = dict(feet, R=feet["R"] + np.array([0.0, 0.0, 0.012]))       # the right foot 12 mm above its CP
    j = plan.initial_cp[s - 1][0]
    true_cp = T_b_g[:3, :3] @ plan.cps[j - 1] + T_b_g[:3, 3]
    assert np.linalg.norm(feet["R"] - true_cp) < 1e-3                    # the standing pose: feet on their CPs
    inp = _inputs(robot, plan, poses, q, s, 0.0, {})
    inp.foot_force = np.array([0.0, 100.0])
    p = ctrl._cp_position(j, lifted, {s: np.eye(4)}, inp)
    assert np.linalg.norm(p - true_cp) < 1e-6
    inp.foot_force = np.array([100.0, 100.0])
    p = ctrl._cp_position(j, lifted, {s: np.eye(4)}, inp)
    assert np.allclose(p, lifted["R"])


@pytest.mark.parametrize("head_perception", ["registered", "absolute"])
def test_the_heads_perceived_cps_are_registered_to_its_loaded_foot(head_perception):
    """The head's foremost stance foot (both its CPs ahead perceived) stands 30 mm behind and 20 mm left of its CP
    (it slid). `registered`: its CP frame (eq. 8-13) is the undisturbed one moved with the foot - the same
    orientation, and the desired body B_1* (eq. 17-25) moved by the same 30 / 20 mm, as every segment's frame
    follows its feet. `absolute` (the perceived CPs as seen): the frame turns towards the perceived CPs, by more
    than 2 deg (2.8)."""
    import dataclasses
    S = 3
    robot, plan, poses, q = _setup(S)
    robot = dataclasses.replace(robot, gait=dataclasses.replace(robot.gait, head_perception=head_perception))
    new = lambda: SegmentController(robot, 1, plan.trajectory, plan.cp_frames, plan.u0[0], plan.scenario.du,  # noqa
                                    plan.initial_cp[0], u0_all=plan.u0)
    side = "R" if plan.initial_cp[0][0] > plan.initial_cp[0][1] else "L"
    i = int(max(plan.initial_cp[0]))
    col = names.LEGS.index(side)
    delta = np.array([-0.03, 0.02, 0.0])
    slid = q[1].copy()
    foot = _feet(robot, 1, q[1])[col]
    slid[3 * col: 3 * col + 3] = leg_ik(robot, side, foot + delta).q
    ctrl = new()
    inp = _inputs(robot, plan, poses, q, 1, 0.0, {})
    ref = ctrl._stance_target(side, i, ctrl._sense(inp), inp)
    ctrl = new()
    inp_slid = _inputs(robot, plan, poses, {**q, 1: slid}, 1, 0.0, {})
    x = ctrl._sense(inp_slid)
    assert np.allclose(x.feet[side], foot + delta, atol=1e-9)
    st = ctrl._stance_target(side, i, x, inp_slid)
    turn = np.degrees(np.arccos(np.clip((np.trace(ref.R_b_c.T @ st.R_b_c) - 1) / 2, -1, 1)))
    if head_perception == "registered":
        assert turn < 1e-6
        assert np.allclose(st.T_b_bstar[:3, :3], ref.T_b_bstar[:3, :3], atol=1e-9)
        assert np.allclose(st.T_b_bstar[:3, 3], ref.T_b_bstar[:3, 3] + delta, atol=1e-9)
    else:
        assert turn > 2.0


def test_stance_foot_command_goes_from_the_landed_foot_to_x4_in_the_ramp_time():
    """0.1 s at 0.025 s a tick: the commands of the stance's first four ticks are 1/4, 2/4, 3/4 of the way on the
    straight line from the foot to x_4*, then x_4* itself (the very array); ramp 0 is x_4* from the first tick."""
    foot, x4 = np.array([0.10, 0.30, -0.22]), np.array([0.106, 0.292, -0.22])
    gap = np.linalg.norm(x4 - foot)
    for k, share in enumerate([0.25, 0.5, 0.75]):
        c = stance_foot_command(foot, x4, k * 0.025, 0.1, 0.025)
        assert np.linalg.norm(c - foot) == pytest.approx(share * gap, abs=1e-12)
        assert np.linalg.norm(x4 - c) == pytest.approx((1 - share) * gap, abs=1e-12)   # on the segment
    assert stance_foot_command(foot, x4, 3 * 0.025, 0.1, 0.025) is x4
    assert stance_foot_command(foot, x4, 2.0, 0.1, 0.025) is x4
    assert stance_foot_command(foot, x4, 0.0, 0.0, 0.025) is x4


@pytest.mark.parametrize("ramp", [0.0, 0.1])
def test_a_new_stance_foot_is_commanded_a_share_of_its_jump(ramp):
    """Segment 3 of 5 at its first stance tick (t = t_mode) with its right foot 8 mm off where eq. 18 wants it:
    the leg's joint targets put the foot control_dt / 0.1 s of the way (1/48 s a tick: 0.208) to x_4* with ramp
    0.1 s, all the way with 0."""
    import dataclasses
    S, s = 5, 3
    robot, plan, poses, q = _setup(S)
    robot = dataclasses.replace(robot, gait=dataclasses.replace(robot.gait, stance_ramp=ramp))
    ctrl = SegmentController(robot, s, plan.trajectory, plan.cp_frames, plan.u0[s - 1], plan.scenario.du,
                             plan.initial_cp[s - 1], u0_all=plan.u0)
    moved = q[s].copy()
    foot = _feet(robot, s, q[s])[0]
    moved[2:5] = leg_ik(robot, "R", foot + np.array([0.008, 0.0, 0.0])).q
    nb = {n: _msg(robot, n, q[n], _stance_gait(plan, n), 0.0) for n in (s - 2, s - 1, s + 1)}
    inp = _inputs(robot, plan, poses, {**q, s: moved}, s, 0.0, nb)
    x = ctrl._sense(inp)
    stance = ctrl._stance_targets(x, inp)
    x4 = stance["R"].x4
    jump = np.linalg.norm(x4 - x.feet["R"])
    assert jump > 0.007
    out = ctrl.step(_inputs(robot, plan, poses, {**q, s: moved}, s, 0.0, nb))
    cmd = leg_fk(robot, "R", out.q_target[2:5])
    share = 1.0 if ramp == 0.0 else (1.0 / 48.0) / 0.1
    assert ctrl.control_dt == 1.0 / 48.0
    assert np.linalg.norm(cmd - x.feet["R"]) == pytest.approx(share * jump, abs=1e-6)
    assert np.linalg.norm(x4 - cmd) == pytest.approx((1 - share) * jump, abs=1e-6)

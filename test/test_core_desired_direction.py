"""fcp_segment.desired_direction: eq. 19's direction turned (in plan view) and tilted (vertically) so that a chain of
bodies on f meets at its joints.

Checked against what it must achieve, not against its own formula: the joint gaps of a chain of rigid bodies
placed with it (centres on f, the joints half a pitch from each centre), and the second-order geometry of a
clothoid (two tangent bodies on it miss each other by L^3 kappa' / 12 across f, so every body must turn by
L^2 kappa' / 12; stood up into the x-z plane, tilt by it), on curves built by the planner's own integrator."""
import numpy as np
import pytest
from fixtures.planar import LONG_CLOTHOID as LONG
from fixtures.planar import planar_f, vertical_f

from fcp_common.trajectory import Trajectory
from fcp_segment.desired_direction import CHAIN_WINDOW, chain_direction, chain_tilts, chain_turns, desired_direction

L = 0.40
W = 0.03                                  # config/robot.yaml's gait.chain_turn_weight


def heading(v) -> float:
    return float(np.arctan2(v[1], v[0]))


def chain_gaps(traj: Trajectory, us, dirs) -> np.ndarray:
    """Across f: the forward body's rear joint point minus the rear body's front joint point, for bodies centred on
    f at us (head first) with directions dirs; the length of its part normal to f's tangent half way between the
    centres (in plan view and vertically)."""
    out = []
    for k in range(len(us) - 1):
        gap = (traj.position(us[k]) - 0.5 * L * dirs[k]) - (traj.position(us[k + 1]) + 0.5 * L * dirs[k + 1])
        t = traj.tangent(0.5 * (us[k] + us[k + 1]))
        out.append(np.linalg.norm(gap - float(gap @ t) * t))
    return np.array(out)


# flat_curve's left bend: a 0.5 m clothoid into R = 1.2 m and out of it
BEND = [{"straight": 1.0}, {"arc": {"radius": 1.2, "angle_deg": 60, "transition": 0.5}}, {"straight": 1.5}]


def test_on_a_straight_line_the_direction_is_the_tangent_bit_for_bit():
    f = planar_f([{"straight": 3.0}])
    for u in (-1.0, 0.3, 1.5, 2.9, 4.0):
        for s in (1, 3, 5):
            assert np.array_equal(chain_direction(f, u, L, s, 5, W), f.tangent(u))


def smooth_step_f(rise: float = 0.08, run: float = 0.4) -> Trajectory:
    """f climbing `rise` over `run` (a smoothstep from x = 1 m) and straight in plan view: the stairs' kind of f."""
    n = 2001
    x = np.linspace(0.0, 4.0, n)
    q = np.clip((x - 1.0) / run, 0.0, 1.0)
    z = 0.22 + rise * q ** 2 * (3 - 2 * q)
    pos = np.column_stack([x, np.zeros(n), z])
    dz = np.gradient(z, x)
    tan = np.column_stack([np.ones(n), np.zeros(n), dz]) / np.sqrt(1 + dz ** 2)[:, None]
    return Trajectory(4.0, pos, tan)


def test_on_a_path_straight_in_plan_view_nothing_turns_about_the_vertical_and_the_joints_meet():
    """The stairs: f climbs (its slope changes) but does not bend in plan view. The bodies only tilt: every
    direction stays in f's vertical plane (y exactly 0), and the chain's joints, which f's tangents leave millimetres
    apart where the slope changes, meet."""
    f = smooth_step_f()
    for u in np.arange(0.6, 1.8, 0.05):
        for s in (1, 2, 5):
            assert desired_direction("chain", f, float(u), L, s, 5, W)[1] == 0.0
    heads = np.arange(1.2, 3.2, 0.05)                 # a 5-body chain (1.6 m) walking over the climb (1.0 .. 1.4 m)
    tangent = walk_gaps(f, 5, heads, "tangent")
    chain = walk_gaps(f, 5, heads, "chain")
    assert tangent.max() > 0.05                       # measured 76 mm (z'' steps 0 -> 3 /m at the climb's ends)
    assert chain.max() < 0.1 * tangent.max()          # measured 2.1 mm
    assert chain.mean() < 0.15 * tangent.mean()        # measured 0.6 mm (of 9.9)


def test_on_a_vertical_clothoid_every_body_tilts_by_l2_kappa_prime_over_12():
    """The plan-view clothoid's geometry (below) stood up into the x-z plane: the slope's rate of change kappa' takes
    the place of the bend's, and every body of a four-body chain on it tilts, nose down against the growing climb,
    by L^2 kappa' / 12; nothing turns about the vertical."""
    f = vertical_f(LONG)
    kp = 1.0 / (1.2 * 1.6)
    expected = -L * L * kp / 12
    for head in (2.2, 2.4, 2.6):
        for s in range(1, 5):
            u = head - (s - 1) * L
            d, t = chain_direction(f, u, L, s, 4, W), f.tangent(u)
            assert d[1] == 0.0
            tilt = np.arctan2(d[2], d[0]) - np.arctan2(t[2], t[0])
            assert tilt == pytest.approx(expected, rel=0.05)


def test_on_flat_ground_nothing_tilts_exactly():
    """On flat ground the joints' vertical gaps are exactly zero: the bodies only turn (a flat walk's directions are
    the plan-view closure's bit for bit) and stay horizontal."""
    f = planar_f(BEND)
    turned = 0
    for head in np.arange(0.9, 3.9, 0.1):
        us = [head - k * L for k in range(10)]
        assert not chain_tilts(f, us, L, W).any()
        turned += int(chain_turns(f, us, L, W).any())
        for s in (1, 4, 10):
            assert chain_direction(f, us[s - 1], L, s, 10, W)[2] == 0.0
    assert turned > 20                                # the bend's chains turn (30 heads)


def test_on_an_arc_the_direction_is_the_tangent():
    """On a circle the tangent bodies' joint points miss each other along f, not across it: nothing to turn."""
    f = planar_f([{"straight": 0.5}, {"arc": {"radius": 1.2, "angle_deg": 170, "transition": 0.0}},
                  {"straight": 0.5}])
    for u in (1.5, 2.0, 2.5, 3.0):                 # well inside the arc (0.5 .. 4.06 m), the 3-body chain too
        d = chain_direction(f, u, L, 2, 3, W)
        assert abs(heading(d) - heading(f.tangent(u))) < 1e-4


def test_on_a_clothoid_every_body_turns_by_l2_kappa_prime_over_12():
    """Two bodies tangent to f at u and u + L miss each other by L^3 kappa' / 12 across f (Taylor, constant kappa');
    turning every body by L^2 kappa' / 12, against the bend's growth, closes it. A chain of four bodies, all on the
    clothoid: the fewest turns that close its three joints are those (with an odd number of bodies they alternate
    about it, one more body than joints)."""
    f = planar_f(LONG)
    kp = 1.0 / (1.2 * 1.6)
    expected = -L * L * kp / 12                    # -0.0069 rad
    for head in (2.2, 2.4, 2.6):                   # the 4-body chain (1.2 m) on the clothoid (1.0 .. 2.6)
        for s in range(1, 5):
            u = head - (s - 1) * L
            turn = heading(chain_direction(f, u, L, s, 4, W)) - heading(f.tangent(u))
            assert turn == pytest.approx(expected, rel=0.05)         # the Taylor terms of next order: 3 %


def walk_gaps(f: Trajectory, S: int, heads, mode: str, weight: float = W) -> np.ndarray:
    """Across-f joint gaps of S bodies on f at pitch L, head at each u of heads (all of them, one row a head u)."""
    rows = []
    for head_u in heads:
        us = [head_u - k * L for k in range(S)]
        dirs = [desired_direction(mode, f, u, L, s, S, weight) for s, u in enumerate(us, start=1)]
        rows.append(chain_gaps(f, us, dirs))
    return np.array(rows)


def test_on_a_long_clothoid_the_chain_meets_at_its_joints():
    f = planar_f(LONG)
    heads = np.arange(2.2, 2.61, 0.05)            # the whole 4-body chain (1.2 m) on the clothoid (1.0 .. 2.6 m)
    tangent = walk_gaps(f, 4, heads, "tangent")
    chain = walk_gaps(f, 4, heads, "chain")
    assert tangent.min() == pytest.approx(L ** 3 / (1.2 * 1.6) / 12, rel=0.05)     # 2.8 mm
    assert chain.max() < 0.05 * tangent.min()


def test_through_flat_curves_bend_the_chain_meets_at_its_joints():
    """On flat_curve's short clothoids (1.25 pitches) the bodies straddle the steps of kappa' at the clothoids' ends:
    the chain's least squares still closes every joint to a few tenths of a millimetre (measured: 8.9 -> 0.7 mm at
    worst, 1.6 -> 0.2 mm on average over the bend's walk; the local rule of commit a29769a, the mean of a body's
    two joints' gaps, left 4.6 mm)."""
    f = planar_f(BEND)
    heads = np.arange(0.9, 3.9, 0.05)              # a 10-body chain walking through the bend
    tangent = walk_gaps(f, 10, heads, "tangent")
    chain = walk_gaps(f, 10, heads, "chain")
    assert tangent.max() == pytest.approx(L ** 3 / (1.2 * 0.5) / 12, rel=0.1)       # 8.9 mm
    assert chain.max() < 0.1 * tangent.max()
    assert chain.mean() < 0.15 * tangent.mean()


def test_the_weight_trades_the_turns_for_the_gaps():
    """A larger gait.chain_turn_weight turns the bodies less and leaves wider gaps; towards 0 the joints close."""
    f = planar_f(BEND)
    heads = np.arange(0.9, 3.9, 0.05)
    chains = [[h - k * L for k in range(10)] for h in heads]
    gaps, turns = [], []
    for w in (0.01, 0.1, 1.0):
        gaps.append(walk_gaps(f, 10, heads, "chain", w).max())
        turns.append(max(float(np.abs(chain_turns(f, us, L, w)).max()) for us in chains))
    assert gaps[0] < gaps[1] < gaps[2] < walk_gaps(f, 10, heads, "tangent").max()
    assert turns[0] > turns[1] > turns[2] > 0.0
    assert gaps[0] < 0.5e-3                        # measured 0.26 mm


def test_a_long_chain_solves_its_window_and_a_short_one_the_whole_chain():
    """Every segment solves the bodies within CHAIN_WINDOW of its own: up to S = CHAIN_WINDOW + 1 that is the whole
    chain, so each segment's direction is the one of the whole chain's solution."""
    f = planar_f(BEND)
    S = CHAIN_WINDOW + 1
    head = 3.0 + 0.5 * L
    us = [head - k * L for k in range(S)]
    whole = chain_turns(f, us, L, W)
    for s in range(1, S + 1):
        d = chain_direction(f, us[s - 1], L, s, S, W)
        t = f.tangent(us[s - 1])
        assert heading(d) - heading(t) == pytest.approx(np.arctan(whole[s - 1]), abs=1e-12)


def test_the_head_closes_its_one_joint():
    f = planar_f(LONG)
    u = 2.2
    head = desired_direction("chain", f, u, L, 1, 5, W)
    seg2 = desired_direction("chain", f, u - L, L, 2, 5, W)
    tangent = chain_gaps(f, [u, u - L], [f.tangent(u), f.tangent(u - L)])[0]
    assert chain_gaps(f, [u, u - L], [head, seg2])[0] < 0.05 * tangent


def test_tangent_mode_is_eq_19_as_printed():
    f = planar_f(BEND)
    assert np.array_equal(desired_direction("tangent", f, 1.25, L, 3, 10, W), f.tangent(1.25))

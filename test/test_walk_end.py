"""fcp_common.walk_end: a walk is complete at the first tick whose tail has its nearest point on f at or beyond
u_end, the search following the tail along f (not jumping to another branch of f that passes near it)."""
import math

import numpy as np
from fixtures.planar import planar_f

from fcp_common.walk_end import WINDOW, TailWatch

# 1 m straight, a U-turn of radius 0.1 m, 1 m straight back: the two legs run 0.2 m apart
HAIRPIN = [{"straight": 1.0}, {"arc": {"radius": 0.1, "angle_deg": 180}}, {"straight": 1.0}]


def test_a_tail_walking_along_a_straight_f_completes_at_u_end_and_not_a_tick_before():
    f = planar_f([{"straight": 1.2}])
    watch = TailWatch(f, 1.2)
    xs = np.arange(-0.5, 1.3, 0.0008)           # a tail 0.8 mm a tick, 3 cm to the side of f (y = 0)
    reached = [watch.reached((x, 0.03, 0.0)) for x in xs]
    first = reached.index(True)
    assert xs[first] >= 1.2 and xs[first - 1] < 1.2
    assert all(reached[first:])                # on the lead-out beyond u_end it stays complete
    assert abs(watch.u - xs[-1]) < 1e-9        # u is the horizontal arc length along f


def test_the_watch_follows_the_tail_not_the_nearer_branch_of_a_hairpin():
    f = planar_f(HAIRPIN)
    turn = 1.0 + math.pi * 0.1
    u_end = turn + 0.3                          # the walk's end: 0.3 m down the return leg
    assert abs(f.u_end - (turn + 1.0)) < 1e-3
    watch = TailWatch(f, u_end)
    # the tail walks the first leg, drifting across to y = 0.11: nearer the return leg (y = 0.2) than its own
    path = [(x, 0.11 * x / 0.6, 0.0) for x in np.arange(0.0, 0.6, 0.002)]
    assert not any(watch.reached(p) for p in path)
    assert abs(watch.u - path[-1][0]) < 1e-6      # still on the first leg, u ~ x
    # the global nearest point of that last position is on the return leg, beyond u_end: a stateless rule would
    # have called the walk complete there
    assert f.nearest(path[-1])[0] > u_end
    assert WINDOW < u_end - path[-1][0]


def test_a_tail_that_jumps_further_than_the_window_is_searched_near_where_it_was():
    f = planar_f([{"straight": 3.0}])
    watch = TailWatch(f, 3.0)
    assert not watch.reached((0.2, 0.0, 0.0))
    assert not watch.reached((2.9, 0.0, 0.0))     # 2.7 m in one tick: u moves by the window only
    assert abs(watch.u - (0.2 + WINDOW)) < 1e-9

"""fcp_common.walk_end: a walk is complete at the first tick whose tail has its nearest point on f at or beyond
u_end, the search following the tail along f (not jumping to another branch of f that passes near it), started
when eq. 16 schedules the tail within WINDOW of u_end."""
import math

import numpy as np
from fixtures.planar import planar_f

from fcp_common.walk_end import WINDOW, TailWatch

DT = 5.0 / 240.0            # [s] a tick
# 1 m straight, a U-turn of radius 0.1 m, 1 m straight back: the two legs run 0.2 m apart
HAIRPIN = [{"straight": 1.0}, {"arc": {"radius": 0.1, "angle_deg": 180}}, {"straight": 1.0}]


def test_a_tail_walking_along_a_straight_f_completes_at_u_end_and_not_a_tick_before():
    f = planar_f([{"straight": 1.2}])
    u0, du = -0.5, 0.04
    watch = TailWatch(f, 1.2, u0, du)
    ticks = np.arange(0, int(2.0 / du / DT))
    xs = u0 + du * ticks * DT - 0.003                 # 3 mm behind its schedule, 3 cm to the side of f (y = 0)
    reached = [watch.reached((x, 0.03, 0.0), k * DT) for k, x in zip(ticks, xs)]
    first = reached.index(True)
    assert xs[first] >= 1.2 and xs[first - 1] < 1.2
    assert all(reached[first:])                       # on the lead-out beyond u_end it stays complete
    assert abs(watch.u - xs[-1]) < 1e-9               # u is the horizontal arc length along f


def test_the_watch_starts_when_the_schedule_brings_the_tail_near_u_end():
    f = planar_f([{"straight": 3.0}])
    watch = TailWatch(f, 3.0, 0.0, 0.1)
    assert not watch.reached((3.5, 0.0, 0.0), 0.0)     # scheduled at u = 0: not looked at (no search made)
    assert watch.u is None
    t_start = (3.0 - WINDOW) / 0.1
    assert not watch.reached((2.4, 0.0, 0.0), t_start - DT) and watch.u is None
    assert not watch.reached((2.45, 0.0, 0.0), t_start + DT)   # searched from the schedule's u on
    assert abs(watch.u - 2.45) < 1e-9


def test_the_watch_follows_the_tail_not_the_nearer_branch_of_a_hairpin():
    # f ends at (0, 0.2), 0.2 m from where it starts: the return leg's end lies beside the first leg's start
    f = planar_f(HAIRPIN)
    turn = 1.0 + math.pi * 0.1
    u_end = f.u_end
    assert abs(u_end - (turn + 1.0)) < 1e-3
    # the tail walks the return leg from x = 0.3 to -0.02 on its schedule (u = turn + 1 - x), drifting from f
    # (y = 0.2) to y = 0.09: by the end nearer the first leg (y = 0) than its own
    du = 0.04
    u0 = turn + 0.7
    watch = TailWatch(f, u_end, u0, du)
    ticks = np.arange(int(0.32 / du / DT) + 1)
    xs = 0.3 - du * ticks * DT
    path = [(x, 0.2 - 0.11 * min(1.0, (0.3 - x) / 0.3), 0.0) for x in xs]
    reached = [watch.reached(p, k * DT) for k, p in zip(ticks, path)]
    first = reached.index(True)
    x_end = f.position(u_end)[0]                              # where the return leg ends (x ~ 0): u_end
    assert abs(xs[first] - x_end) <= du * DT + 1e-4 and xs[first - 1] > x_end
    # a search without the tail's history takes the first leg's start (or the lead-in) there: never complete
    assert f.nearest(path[-1])[0] < 0.0 and f.nearest(path[first])[0] < 0.1


def test_a_tail_that_jumps_further_than_the_window_is_searched_near_where_it_was():
    f = planar_f([{"straight": 3.0}])
    watch = TailWatch(f, 3.0, 2.6, 0.0)               # the schedule within WINDOW of u_end: watched at once
    assert not watch.reached((2.6, 0.0, 0.0), 0.0)
    assert not watch.reached((1.0, 0.0, 0.0), DT)     # 1.6 m back in one tick: u moves by the window only
    assert abs(watch.u - (2.6 - WINDOW)) < 1e-9

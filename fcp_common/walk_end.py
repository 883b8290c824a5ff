"""When a walk is complete: the first tick whose ground truth has the tail's nearest point on f at or beyond u_end.

One rule, kept by the bridge (fcp_sim_bridge.node ends the walk at that tick, state "done" with completed true) and
by the in-process twin (fcp_bringup.inprocess, the same code on the same tick's poses): so a completed walk ends on
the same tick in both, and its recording, metrics and sim time are the same.

The nearest point is searched locally (Trajectory.nearest within WINDOW of a guess), so that it follows the tail
along f rather than jumping to another branch of a curve that comes back near itself. The first guess is where
eq. 16 schedules the tail, u(S, 0) + delta_u t, and the watch starts only when that is within WINDOW of u_end:
a nearest-point search costs the bridge ~0.3-1 ms (numpy on a few points: a quarter of a physics step at S = 10),
and before that a tail that follows its schedule within centimetres cannot be at u_end. Every later tick searches
around the last tick's u (the tail moves ~0.5 mm of u a tick).
"""
from typing import Optional

import numpy as np

from .trajectory import Trajectory

WINDOW = 0.5                # [m] of u: the local search's half width, and how near u_end the schedule starts the watch


def follow(f: Trajectory, p, u_last: Optional[float]):
    """Trajectory.nearest of a body at p (3,) followed along f tick by tick: searched within WINDOW of its last u,
    over all of f the first time (u_last None). Returns nearest's (u, point, tangent, distance)."""
    if u_last is None:
        return f.nearest(p)
    return f.nearest(p, u_guess=u_last, window=WINDOW)


class TailWatch:
    """Watches the tail, tick by tick: reached(p, t) is True from the first tick whose tail position p has its
    nearest-point u on f (Trajectory.nearest, lead-in and lead-out included) >= u_end, once the schedule has the
    tail within WINDOW of u_end (module docstring). u0_tail: u(S, 0) [m]; du: delta_u [m/s] (eq. 16)."""

    def __init__(self, f: Trajectory, u_end: float, u0_tail: float, du: float):
        self.f = f
        self.u_end = float(u_end)
        self.u0_tail = float(u0_tail)
        self.du = float(du)
        self.u: Optional[float] = None      # [m] the tail's u of the last tick watched (None: not started)

    def reached(self, tail_position, t: float) -> bool:
        """Whether the walk is complete at sim time t [s] with the tail at tail_position (3,)."""
        if self.u is None:
            u_sched = self.u0_tail + self.du * t                          # eq. 16
            if u_sched < self.u_end - WINDOW:
                return False
            guess = u_sched
        else:
            guess = self.u
        self.u = follow(self.f, np.asarray(tail_position, dtype=float), guess)[0]
        return self.u >= self.u_end

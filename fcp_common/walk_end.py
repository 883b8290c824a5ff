"""When a walk is complete: the first tick whose ground truth has the tail's nearest point on f at or beyond u_end.

One rule, kept by the bridge (fcp_sim_bridge.node ends the walk at that tick, state "done" with completed true) and
by the in-process twin (fcp_bringup.inprocess, the same code on the same tick's poses): so a completed walk ends on
the same tick in both, and its recording, metrics and sim time are the same. The search for the nearest point is
local after the first tick (within WINDOW of the last u; the tail moves ~0.5 mm of u a tick), so it follows the
tail along f rather than jumping to another branch of a curve that comes back near itself.
"""
from typing import Optional

import numpy as np

from .trajectory import Trajectory

WINDOW = 0.5                # [m] of u: the local search's half width around the last tick's u


class TailWatch:
    """Watches the tail, tick by tick: reached(p) is True from the first tick whose tail position p has its
    nearest-point u on f (Trajectory.nearest, lead-in and lead-out included) >= u_end."""

    def __init__(self, f: Trajectory, u_end: float):
        self.f = f
        self.u_end = float(u_end)
        self.u: Optional[float] = None      # [m] the tail's u of the last tick watched

    def reached(self, tail_position) -> bool:
        p = np.asarray(tail_position, dtype=float)
        if self.u is None:
            self.u = self.f.nearest(p)[0]
        else:
            self.u = self.f.nearest(p, u_guess=self.u, window=WINDOW)[0]
        return self.u >= self.u_end

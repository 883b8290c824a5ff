"""Virtual-spring anchors from the segments' gait messages (Sec. 4.1), and where the head took each CP.

The bridge reads the gait that ends each /segN/joint_commands ([mode_R, cp_R, mode_L, cp_L], walk_msgs.command_msg;
the tick in its stamp) for this only: a controller never gets ground truth back through it.
"""
from typing import Dict, List, Optional, Tuple

import numpy as np

from fcp_common import names

STANCE_MODE = names.STANCE


class GaitAnchors:
    """Tracks every leg's FCP mode and sets / releases the world's spring anchors.

    world: fcp_sim_bridge.world.World; n_cps: number of planned CPs (for `taken`, (n_cps, 3) world points where
    the head's foot touched down on C_i, nan until then)."""

    def __init__(self, world, n_cps: int = 0):
        self.world = world
        self.S = world.S
        self.state: Dict[int, List[int]] = {s: [0, -1, 0, -1] for s in range(1, self.S + 1)}
        self.queue: List[Tuple[int, int, List[int]]] = []
        self.taken = np.full((int(n_cps), 3), np.nan)
        self.listeners = []          # callables (s, gait) told of every message as it is applied, in order

    def push(self, tick: int, s: int, data) -> None:
        """Queue the gait message of segment s answering `tick`."""
        self.queue.append((int(tick), int(s), [int(v) for v in data]))

    def apply(self, before_tick: Optional[int] = None) -> bool:
        """Process the queued messages of ticks < before_tick (all when None) in (tick, segment, arrival) order,
        so that a lockstep run does not depend on when a message arrived. Returns True when `taken` changed.

        When leg (s, side) enters mode 4 on CP j, its anchor is the current foot point of the forward segment's
        foot that stands on j (s >= 2; by assumption 1 both feet are on j at the hand-over of mode 3), or, for
        the head or when no forward foot is on j, the leg's own foot point (its touch-down point). The anchor is
        released when the leg leaves mode 4."""
        if before_tick is None:
            ready, self.queue = self.queue, []
        else:
            ready = [g for g in self.queue if g[0] < before_tick]
            self.queue = [g for g in self.queue if g[0] >= before_tick]
        ready.sort(key=lambda g: (g[0], g[1]))
        changed = False
        w = self.world
        for _, s, data in ready:
            if not 1 <= s <= self.S:
                continue
            prev = self.state[s]
            for col, side in enumerate(names.LEGS):
                mode, cp = data[2 * col], data[2 * col + 1]
                was, was_cp = prev[2 * col], prev[2 * col + 1]
                if mode == STANCE_MODE and (was != STANCE_MODE or cp != was_cp):
                    own = w.foot_position(s, side)
                    anchor = None
                    if s >= 2:
                        fwd = self.state[s - 1]
                        for c2, side2 in enumerate(names.LEGS):
                            if fwd[2 * c2] == STANCE_MODE and fwd[2 * c2 + 1] == cp:
                                anchor = w.foot_position(s - 1, side2)
                    w.set_spring_anchor(s, side, own if anchor is None else anchor)
                    if s == 1 and 1 <= cp <= len(self.taken) and np.isnan(self.taken[cp - 1, 0]):
                        self.taken[cp - 1] = own
                        changed = True
                elif mode != STANCE_MODE and was == STANCE_MODE:
                    w.set_spring_anchor(s, side, None)
            self.state[s] = list(data)
            for listener in self.listeners:
                listener(s, data)
        return changed

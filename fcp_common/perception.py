"""The perception sensor of segments 1 and 2 (assumption 5), simulated: which CPs it sees and what it reports.

Assumption 5 of the paper: segments 1 and 2 "can perceive at least two CPs ahead on which the legs of the head
segment are going to contact". The sensor here sees, for each head leg, the next `cps_per_leg` CPs on that
leg's side after the CP the leg holds (mode 4) or last held: CPs alternate left and right, so these are
c + 2, c + 4, ... for a leg whose CP is c. Nothing behind the head's legs, nothing under them, no pose of the
robot: only the seen CPs' positions in the perceiving body's frame, each with its CP index (the plan's label of
that foothold), optionally with Gaussian noise and cut to a range.

The simulator knows where the CPs are in the world and where the body is; the message carries only what such a
sensor would: a few points ahead, in the body's own frame.
"""
from typing import Dict, Optional, Sequence

import numpy as np

from . import names

SEED_MAX = 2 ** 31 - 1     # the largest seed of the noise's generator (a ROS integer parameter's positive range)


def seen_indices(held: Dict[str, int], n_cps: int, cps_per_leg: int) -> list:
    """CP indices (1-based, ascending) seen when the head's right / left leg holds or last held held['R'] /
    held['L']: the next cps_per_leg same-side CPs after each, within 1 .. n_cps."""
    out = set()
    for side in names.LEGS:
        c = int(held[side])
        out.update(j for j in range(c + 2, c + 2 * cps_per_leg + 1, 2) if 1 <= j <= n_cps)
    return sorted(out)


class PerceptionSensor:
    """The sensor of segments 1 and 2. cp_positions (N, 3): the CPs in world; initial_held: {'R', 'L'} CP
    indices under the head's feet at t = 0; range_m: nothing farther from the body centre is seen; noise_sigma
    [m]: Gaussian noise on each coordinate, drawn from a generator seeded with `seed` (in tick order, so a
    lockstep run stays deterministic)."""

    def __init__(self, cp_positions, initial_held: Dict[str, int], cps_per_leg: int = 3, range_m: float = 2.0,
                 noise_sigma: float = 0.0, seed: int = 0):
        self.cps = np.asarray(cp_positions, dtype=float).reshape(-1, 3)
        self.held = {side: int(initial_held[side]) for side in names.LEGS}
        self.cps_per_leg = int(cps_per_leg)
        self.range = float(range_m)
        self.sigma = float(noise_sigma)
        self.rng = np.random.default_rng(int(seed))

    def head_gait(self, gait: Sequence[int]) -> None:
        """The head's gait [mode_R, cp_R, mode_L, cp_L]: a leg in stance holds its CP from now on."""
        for col, side in enumerate(names.LEGS):
            if int(gait[2 * col]) == names.STANCE and int(gait[2 * col + 1]) >= 1:
                self.held[side] = int(gait[2 * col + 1])

    def observe(self, T_world_body: np.ndarray) -> tuple:
        """(indices (n,), positions (n, 3) in the body's frame) of what a body at ^W T_B sees now."""
        idx = np.array(seen_indices(self.held, len(self.cps), self.cps_per_leg), dtype=int)
        if len(idx) == 0:
            return idx, np.zeros((0, 3))
        R, p = T_world_body[:3, :3], T_world_body[:3, 3]
        local = (self.cps[idx - 1] - p) @ R                    # ^B P = R^T (^W P - ^W P_B), row-wise
        keep = np.linalg.norm(local, axis=1) <= self.range
        idx, local = idx[keep], local[keep]
        if self.sigma > 0 and len(idx):
            local = local + self.rng.normal(0.0, self.sigma, size=local.shape)
        return idx, local


def held_at_start(initial_cp: Optional[Sequence[int]]) -> Dict[str, int]:
    """{'R': cp, 'L': cp} of the head from the plan's initial CPs [right, left]; without them, as if the legs
    stood just before C_1 (right, odd) and C_2 (left, even)."""
    if initial_cp is None:
        return {"R": -1, "L": 0}
    return {"R": int(initial_cp[0]), "L": int(initial_cp[1])}

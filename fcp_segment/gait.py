"""The FCP gait automaton of one leg (Fig. 4) and its swing foot path (Fig. 5).

Modes: 1 swing up (to P_up), 2 wait at P_up, 3 descend onto the new CP, 4 stance on a CP.
Events (computed by the controller from the leg's own sensors and the neighbours' messages):
    1 -> 2  the foot reached P_up
    2 -> 3  a new CP entered the leg's reachable area (the forward foot's CP; for the head, the next planned CP)
    3 -> 4  touch-down (the foot's contact force exceeds the threshold); the leg now holds that CP
    4 -> 1  the rear leg stands on this leg's CP (the CP is handed over, assumption 1) AND the contralateral leg
            is in stance (assumption 2). The tail has no rear leg: its CP counts as handed over once a virtual
            rear foot one segment pitch behind would reach it.
No other transition exists; an event that does not belong to the present mode is ignored.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from fcp_common.names import DESCEND, MODES, STANCE, SWING_UP, WAIT  # noqa: F401 - the modes on the wire


@dataclass
class LegEvents:
    reached_p_up: bool = False
    new_cp: Optional[int] = None          # index of a new CP now inside the reachable area
    touched: bool = False
    rear_on_my_cp: bool = False
    contralateral_stance: bool = False


@dataclass
class LegState:
    """State of one leg's automaton. `cp` is the CP held in stance (mode 4) or aimed at (mode 3), else -1;
    `last_cp` the last CP stood on; `t_mode` the sim time the mode was entered; `start` the foot position
    (Sigma_{B_s}) where the swing segment began."""
    mode: int = STANCE
    cp: int = -1
    last_cp: int = -1
    t_mode: float = 0.0
    start: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def in_stance(self) -> bool:
        return self.mode == STANCE

    def published_cp(self) -> int:
        """CP index for the gait of /segN/frames: the held CP in stance, -1 otherwise."""
        return self.cp if self.mode == STANCE else -1


def step_automaton(leg: LegState, ev: LegEvents, t: float, foot) -> Optional[tuple]:
    """Apply the events to the leg (Fig. 4). Returns (old_mode, new_mode) when a transition fired, else None.
    `foot` (3,) is the present foot position in Sigma_{B_s}; it becomes the start of the next swing segment."""
    old = leg.mode
    if old == SWING_UP and ev.reached_p_up:
        leg.mode = WAIT
    elif old == WAIT and ev.new_cp is not None:
        leg.mode = DESCEND
        leg.cp = int(ev.new_cp)
    elif old == DESCEND and ev.touched:
        leg.mode = STANCE
        leg.last_cp = leg.cp
    elif old == STANCE and ev.rear_on_my_cp and ev.contralateral_stance:
        leg.mode = SWING_UP
        leg.last_cp = leg.cp
        leg.cp = -1
    else:
        return None
    leg.t_mode = t
    leg.start = np.array(foot, dtype=float)
    return old, leg.mode


def point_along(path, distance: float) -> np.ndarray:
    """The point at arc length `distance` along a polyline path (k, 3); its end when beyond."""
    path = np.asarray(path, dtype=float)
    for a, b in zip(path[:-1], path[1:]):
        seg = np.linalg.norm(b - a)
        if distance <= seg:
            return a + (b - a) * (distance / seg if seg > 0 else 0.0)
        distance -= seg
    return path[-1].copy()


def swing_up_path(start, p_up, clearance: float):
    """Fig. 5, mode 1: straight up from the lift-off point by `clearance`, then to P_up. (3, 3) in Sigma_{B_s}."""
    start = np.asarray(start, dtype=float)
    lift = start + np.array([0.0, 0.0, clearance])
    if lift[2] > p_up[2]:
        lift[2] = p_up[2]
    return np.array([start, lift, p_up])


def descend_path(p_up, cp, clearance: float, press_depth: float, landing_zone: float = 0.0):
    """Fig. 5, mode 3: from P_up to a point `clearance` above the CP, straight down to `landing_zone` above it,
    then on through the CP to `press_depth` below it (so the foot meets the ground even if the CP sits lower
    than seen). (5, 3); the last two points are the slow landing leg."""
    cp = np.asarray(cp, dtype=float)
    z = np.array([0.0, 0.0, 1.0])
    return np.array([np.asarray(p_up, dtype=float), cp + clearance * z, cp + landing_zone * z, cp,
                     cp - press_depth * z])


def stance_foot_command(foot, x4, elapsed: float, ramp: float, control_dt: float) -> np.ndarray:
    """Mode 4: the foot's command in Sigma_{B_s} `elapsed` seconds after touch-down. Not in the paper: x_4* (eq. 18)
    is reached over `ramp` seconds, the command this tick (it acts until elapsed + control_dt) being the share
    (elapsed + control_dt) / ramp of the way from where the foot stands (`foot`, measured) to x_4*; from then on,
    and always with ramp = 0, x_4* itself. A new foot's x_4* differs from where it landed by the body's error in
    its CP frame; sent at once, the stiff servo pushed the foot across the ground before its load had built up
    (README, "The touch-down's step")."""
    if ramp <= 0.0:
        return x4
    share = (elapsed + control_dt) / ramp
    if share >= 1.0:
        return x4
    foot = np.asarray(foot, dtype=float)
    return foot + share * (np.asarray(x4, dtype=float) - foot)


def descend_distance(path, elapsed: float, speed: float, landing_speed: float) -> float:
    """Arc length travelled along a descend_path after `elapsed` seconds: at `speed` down to the landing zone,
    then at `landing_speed` (a soft touch-down for a stiff position servo)."""
    fast = float(np.sum(np.linalg.norm(np.diff(path[:3], axis=0), axis=1)))
    t_fast = fast / speed
    if elapsed <= t_fast:
        return speed * elapsed
    return fast + landing_speed * (elapsed - t_fast)

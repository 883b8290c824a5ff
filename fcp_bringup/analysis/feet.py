"""The feet of a walk from its gait messages and ground truth: touch-downs with their CP landing errors, and the
slip of every stance phase.

- a *step* is a mode 3 -> 4 transition of a leg in /segN/gait; its *landing error* is the distance between the
  ground-truth foot at the touch-down tick (stamp = tick * control_dt) and its planned CP;
- *stance slip* is the largest displacement of a foot from where its stance phase began (touch-down, or the first
  sample for a leg that starts in stance), over every stance phase.
"""
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from .series import WalkSeries


def resolve_control_dt(series: WalkSeries, meta: Optional[dict]) -> Optional[float]:
    """The control period [s] mapping gait ticks to ground-truth stamps (stamp = tick * control_dt).

    From the run description (``control_dt``), else from /bridge/status (its ``control_dt``, else sim time /
    tick), else the median spacing of the ground-truth feet stamps (right when ground truth comes every tick)."""
    if meta and isinstance(meta.get("control_dt"), (int, float)) and meta["control_dt"] > 0:
        return float(meta["control_dt"])
    if series.status_control_dt:
        return series.status_control_dt
    if series.status_ticks:
        ratios = [t / k for k, t in series.status_ticks if k > 0 and t > 0]
        if ratios:
            return float(np.median(ratios))
    if len(series.feet_t) >= 2:
        d = np.diff(series.feet_t)
        d = d[d > 0]
        if len(d):
            return float(np.median(d))
    return None


@dataclass
class FootEvents:
    """Touch-downs and stance phases of all legs: lists of dicts (segment, side, tick, cp, error_m / slip_m)."""
    touchdowns: List[dict]
    stances: List[dict]


def foot_events(series: WalkSeries, control_dt: Optional[float]) -> FootEvents:
    """Touch-downs (mode 3 -> 4) with their CP landing errors, and every stance phase's slip."""
    touch, stances = [], []
    M = len(series.feet_t)

    def feet_index(tick: int) -> Optional[int]:
        if control_dt is None or M == 0:
            return None
        t = tick * control_dt
        i = int(np.searchsorted(series.feet_t, t))
        best = None
        for j in (i - 1, i):
            if 0 <= j < M and (best is None or abs(series.feet_t[j] - t) < abs(series.feet_t[best] - t)):
                best = j
        if best is None or abs(series.feet_t[best] - t) > 0.5 * control_dt + 1e-9:
            return None
        return best

    for s, (ticks, data) in sorted(series.gait.items()):
        for side, (mi, ci, foot) in (("R", (0, 1, 2 * (s - 1))), ("L", (2, 3, 2 * (s - 1) + 1))):
            modes = data[:, mi]
            cps = data[:, ci]
            start = None           # (tick, feet index) where the open stance phase began
            for k in range(len(ticks)):
                mode, prev = int(modes[k]), (int(modes[k - 1]) if k else None)
                if mode == 4 and prev != 4:
                    tick = int(ticks[k])
                    fi = feet_index(tick)
                    start = (tick, fi)
                    if prev == 3:
                        cp = int(cps[k])
                        ev = {"segment": s, "side": side, "tick": tick, "cp": cp, "error_m": None}
                        if fi is not None and 1 <= cp <= len(series.cp_pos) and foot < series.feet_pos.shape[1]:
                            ev["error_m"] = float(np.linalg.norm(series.feet_pos[fi, foot] - series.cp_pos[cp - 1]))
                        touch.append(ev)
                elif mode != 4 and start is not None:
                    stances.append(_stance(series, s, side, foot, start, int(ticks[k]), control_dt))
                    start = None
            if start is not None:
                stances.append(_stance(series, s, side, foot, start, int(ticks[-1]) + 1, control_dt))
    return FootEvents(touch, stances)


def _stance(series, s, side, foot, start, end_tick, control_dt) -> dict:
    tick0, fi0 = start
    out = {"segment": s, "side": side, "tick": tick0, "end_tick": end_tick, "slip_m": None}
    if fi0 is None or control_dt is None or foot >= series.feet_pos.shape[1]:
        return out
    t_end = end_tick * control_dt - 0.5 * control_dt
    j1 = int(np.searchsorted(series.feet_t, t_end, side="left"))
    seg = series.feet_pos[fi0:max(j1, fi0 + 1), foot]
    out["slip_m"] = float(np.max(np.linalg.norm(seg - series.feet_pos[fi0, foot], axis=1)))
    return out

"""The feet of a walk from its gait messages and ground truth: touch-downs with their CP landing errors, and the
slip of every stance phase.

- a *step* is a mode 3 -> 4 transition of a leg in the gait of /segN/frames; its *landing error* is the distance
  between the ground-truth foot at the touch-down tick (stamp = tick * control_dt) and its planned CP;
- *stance slip* is the largest displacement of a foot from where its stance phase began (touch-down, or the first
  sample for a leg that starts in stance) in the plane of the contact, i.e. with its component along the contact
  normal at the start (fcp_common.terrain.Terrain.contact_normal: e_z on flat ground and treads) taken out: the
  foot sliding on the ground. That normal component (the compliant pad pressed in as the foot takes load, or
  the foot lifting) is reported on its own, as *stance normal*, the largest |displacement . normal|;
- a *step on a face*: a touch-down whose ground-truth foot sphere touches an inclined face of the terrain (its
  nearest surface point inside a face of the x-z profile, not on an edge, within the foot radius + FACE_TOL:
  fcp_common.terrain.Terrain.inclined_contact).
"""
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from .series import WalkSeries

FACE_TOL = 0.002        # [m] a foot centre up to foot radius + 2 mm from a face touches it (the pad is compliant)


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
    out = {"segment": s, "side": side, "tick": tick0, "end_tick": end_tick, "slip_m": None, "normal_m": None}
    if fi0 is None or control_dt is None or foot >= series.feet_pos.shape[1]:
        return out
    t_end = end_tick * control_dt - 0.5 * control_dt
    j1 = int(np.searchsorted(series.feet_t, t_end, side="left"))
    slide, along = stance_displacement(series.terrain, series.feet_pos[fi0, foot],
                                       series.feet_pos[fi0:max(j1, fi0 + 1), foot])
    out["slip_m"] = float(np.max(slide))
    out["normal_m"] = float(np.max(np.abs(along)))
    return out


def stance_displacement(terrain, p0, points) -> Tuple[np.ndarray, np.ndarray]:
    """(sliding (k,), displacement along the contact normal (k,)) [m] of the foot points (k, 3) from the stance's
    start point p0 (3,): the module docstring's split, with the contact normal of `terrain` at p0 (e_z without a
    terrain). Stance slip is the largest sliding, stance normal the largest |displacement along the normal|."""
    p0 = np.asarray(p0, dtype=float)
    n = terrain.contact_normal(p0[0], p0[2]) if terrain is not None else np.array([0.0, 0.0, 1.0])
    d = np.asarray(points, dtype=float).reshape(-1, 3) - p0
    along = d @ n
    return np.linalg.norm(d - along[:, None] * n, axis=1), along


def steps_on_faces(series: WalkSeries, events: FootEvents, foot_radius: Optional[float],
                   control_dt: Optional[float]) -> Optional[int]:
    """How many touch-downs put the foot on an inclined face (module docstring); None without a terrain, a foot
    radius or a control period; 0 on flat terrain."""
    t = series.terrain
    if t is None or foot_radius is None or control_dt is None:
        return None
    if t.kind == "flat":
        return 0
    n = 0
    for e in events.touchdowns:
        i = _nearest_feet_sample(series, e["tick"] * control_dt, control_dt)
        foot = 2 * (e["segment"] - 1) + (0 if e["side"] == "R" else 1)
        if i is None or foot >= series.feet_pos.shape[1]:
            continue
        x, _, z = series.feet_pos[i, foot]
        if t.inclined_contact(x, z, foot_radius, FACE_TOL) is not None:
            n += 1
    return n


def _nearest_feet_sample(series: WalkSeries, t: float, control_dt: float) -> Optional[int]:
    if len(series.feet_t) == 0:
        return None
    i = int(np.argmin(np.abs(series.feet_t - t)))
    return i if abs(series.feet_t[i] - t) <= 0.5 * control_dt + 1e-9 else None


def per_segment_feet(events: FootEvents, S: int) -> dict:
    """{s: {"steps", "cp_landing_error_mean_m", "cp_landing_error_max_m", "stance_slip_max_m",
    "stance_normal_max_m"}} per segment (unrounded floats; None where a segment has no value)."""
    out = {}
    for s in range(1, S + 1):
        land = [e["error_m"] for e in events.touchdowns if e["segment"] == s and e["error_m"] is not None]
        slip = [e["slip_m"] for e in events.stances if e["segment"] == s and e["slip_m"] is not None]
        normal = [e["normal_m"] for e in events.stances if e["segment"] == s and e["normal_m"] is not None]
        out[s] = {"steps": sum(1 for e in events.touchdowns if e["segment"] == s),
                  "cp_landing_error_mean_m": float(np.mean(land)) if land else None,
                  "cp_landing_error_max_m": float(np.max(land)) if land else None,
                  "stance_slip_max_m": float(np.max(slip)) if slip else None,
                  "stance_normal_max_m": float(np.max(normal)) if normal else None}
    return out

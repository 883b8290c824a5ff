"""The walk's metrics (docs/DESIGN.md section 6, the paper's Sec. 4.2) from a WalkSeries, as pure functions: the
metrics.json dict and its text.

Per segment, the mean and max of the position error, orientation error and tilt, the mean and the largest
magnitude of the lag (fcp_bringup.analysis.geometry) count only the samples where the segment is on f (null when
it never was); per segment also its steps, CP landing error mean/max, stance slip max and stance normal max
(fcp_bringup.analysis.feet, over the whole walk). u_reached head/tail is the nearest-point u of body 1 / body S at
the last sample; the feet are fcp_bringup.analysis.feet's. SI units, angles in degrees, floats rounded to
FLOAT_DIGITS decimals. worst_segments() picks the worst segment of each measure (the summary and the benchmarks).
"""
import json
import math
from typing import Optional, Tuple

import numpy as np

from fcp_common.inputs import merge_counts
from fcp_common.schedule import SPACINGS, spacing_for

from .feet import foot_events, per_segment_feet, resolve_control_dt, steps_on_faces
from .geometry import body_errors, lag, resolve_schedule, resolve_u_end, scheduled_u, trajectory
from .series import WalkSeries

FLOAT_DIGITS = 6            # metrics.json floats are rounded to 1e-6 (m, deg, s)


def _r(x) -> Optional[float]:
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, FLOAT_DIGITS)


def _stats(values: np.ndarray) -> Tuple[Optional[float], Optional[float]]:
    if len(values) == 0:
        return None, None
    return _r(np.mean(values)), _r(np.max(values))


def _segment_pitch(meta: dict) -> Optional[float]:
    return _robot_value(meta, ("segment_pitch_m", "segment_pitch"), lambda r: r.segment_pitch)


def _body_spacing(meta: dict) -> str:
    """u(s, t)'s spacing of the walk (fcp_common.schedule): the run description's, else config/robot.yaml's for an
    active walk; `arc` (eq. 16) for a passive one or when neither says."""
    if meta.get("body_spacing") in SPACINGS:
        return meta["body_spacing"]
    try:
        from fcp_common.robot import load_robot
        return spacing_for(load_robot().gait.body_spacing, meta.get("intersegment", "active"))
    except Exception:  # noqa: BLE001 - no robot description available: the paper's eq. 16
        return "arc"


def _foot_radius(meta: dict) -> Optional[float]:
    return _robot_value(meta, ("foot_radius_m",), lambda r: r.leg.foot_radius)


def _robot_value(meta: dict, keys, of_robot) -> Optional[float]:
    """A robot dimension from the run description, else from config/robot.yaml (None if neither)."""
    for k in keys:
        if isinstance(meta.get(k), (int, float)):
            return float(meta[k])
    try:
        from fcp_common.robot import load_robot
        return float(of_robot(load_robot()))
    except Exception:  # noqa: BLE001 - no robot description available: leave it out
        return None


def compute_metrics(series: WalkSeries, meta: Optional[dict] = None) -> dict:
    """The metrics.json dict of docs/DESIGN.md section 6 (plus ``recorder`` when the run description has it).

    meta: the run description from the launcher (scenario, segments, intersegment, mode, completed, reason,
    u_end, sim_time_s, wall_time_s, real_time_factor, segment_pitch_m, control_dt, recorder {dropped, ...}).
    Missing keys get neutral defaults; values computed from the series are never taken from meta except u_end,
    control_dt and segment_pitch_m.
    """
    meta = dict(meta or {})
    S = int(meta.get("segments") or series.segments)
    u_end = resolve_u_end(series, meta)
    per_segment = {}
    u_reached = {"head": None, "tail": None}
    u0, du = resolve_schedule(series, meta)
    if u_end is not None and len(series.traj) >= 2 and len(series.body_t):
        errs = body_errors(series, u_end)
        u_sched = None
        if u0 is not None and du is not None and len(u0) == S:
            u_sched = scheduled_u(trajectory(series, u_end), u0, du, series.body_t, _segment_pitch(meta),
                                  _body_spacing(meta))
        for s in range(1, S + 1):
            e = errs.get(s)
            if e is None:
                per_segment[str(s)] = _empty_segment()
                continue
            on = e.on_f
            pm, px = _stats(e.position[on])
            om, ox = _stats(e.orientation_deg[on])
            tm, tx = _stats(e.tilt_deg[on])
            lm_, lx_ = None, None
            if u_sched is not None and on.any():
                g = lag(e, u_sched[:, s - 1])[on]
                lm_, lx_ = _r(np.mean(g)), _r(g[np.argmax(np.abs(g))])
            per_segment[str(s)] = {"position_error_mean_m": pm, "position_error_max_m": px,
                                   "orientation_error_mean_deg": om, "orientation_error_max_deg": ox,
                                   "tilt_mean_deg": tm, "tilt_max_deg": tx, "lag_mean_m": lm_, "lag_max_m": lx_}
        if errs:
            u_reached = {"head": _r(errs[1].u[-1]), "tail": _r(errs[max(errs)].u[-1])}
    else:
        per_segment = {str(s): _empty_segment() for s in range(1, S + 1)}

    dt = resolve_control_dt(series, meta)
    ev = foot_events(series, dt)
    for s, f in per_segment_feet(ev, S).items():
        per_segment[str(s)].update({k: (_r(v) if isinstance(v, float) else v) for k, v in f.items()})
    land = np.array([e["error_m"] for e in ev.touchdowns if e["error_m"] is not None])
    slip = np.array([e["slip_m"] for e in ev.stances if e["slip_m"] is not None])
    normal = np.array([e["normal_m"] for e in ev.stances if e["normal_m"] is not None])
    lm, lx = _stats(land)

    sim_time = meta.get("sim_time_s")
    if sim_time is None:
        if series.clock_range is not None:
            sim_time = series.clock_range[1]
        elif len(series.body_t):
            sim_time = float(series.body_t[-1])
    wall = meta.get("wall_time_s")
    rtf = meta.get("real_time_factor")
    if rtf is None and sim_time is not None and wall:
        rtf = float(sim_time) / float(wall)

    out = {
        "scenario": str(meta.get("scenario", "")),
        "segments": S,
        "intersegment": str(meta.get("intersegment", "active")),
        "body_spacing": _body_spacing(meta),
        "mode": str(meta.get("mode", "lockstep")),
        "completed": bool(meta.get("completed", False)),
        "reason": str(meta.get("reason", "")),
        "u_end": _r(u_end),
        "u_reached": u_reached,
        "sim_time_s": _r(sim_time),
        "wall_time_s": _r(wall),
        "real_time_factor": _r(rtf),
        "falls": int(series.falls),
        "segment_pitch_m": _r(_segment_pitch(meta)),
        "per_segment": per_segment,
        "feet": {"steps": len(ev.touchdowns), "cp_landing_error_mean_m": lm, "cp_landing_error_max_m": lx,
                 "stance_slip_max_m": _r(np.max(slip)) if len(slip) else None,
                 "stance_normal_max_m": _r(np.max(normal)) if len(normal) else None,
                 "steps_on_faces": steps_on_faces(series, ev, _foot_radius(meta), dt)},
    }
    out["rejected_messages"] = merge_counts(series.rejected)
    out["intruders"] = list(meta.get("intruders") or [])
    if isinstance(meta.get("commands_fresh"), float):
        # real time: the share of (tick, segment) in which the joints held a command of the last two ticks (the
        # bridge's status): whether the segments kept up with the wall clock
        out["commands_fresh"] = _r(meta["commands_fresh"])
    for key in ("recorder", "recorder_failure"):
        if isinstance(meta.get(key), dict):
            out[key] = meta[key]
    if isinstance(meta.get("restarts"), list):       # fcp-walk: every segment process restarted (issue 12)
        out["restarts"] = meta["restarts"]
        if isinstance(meta.get("restart"), dict):
            out["restart"] = meta["restart"]
    return out


def _empty_segment() -> dict:
    return {"position_error_mean_m": None, "position_error_max_m": None, "orientation_error_mean_deg": None,
            "orientation_error_max_deg": None, "tilt_mean_deg": None, "tilt_max_deg": None, "lag_mean_m": None,
            "lag_max_m": None}


#: the per-segment measures worst_segments() ranks (by magnitude: lag_mean_m and lag_max_m are signed)
WORST_KEYS = ("position_error_mean_m", "position_error_max_m", "orientation_error_mean_deg",
              "orientation_error_max_deg", "tilt_max_deg", "lag_mean_m", "lag_max_m", "cp_landing_error_mean_m",
              "cp_landing_error_max_m", "stance_slip_max_m", "stance_normal_max_m")


def worst_segments(m: dict) -> dict:
    """{measure: (segment, value)} of the segment with the largest magnitude of each WORST_KEYS measure in
    metrics `m` (None when no segment has a value)."""
    out = {}
    for k in WORST_KEYS:
        vals = [(int(s), e.get(k)) for s, e in m["per_segment"].items() if e.get(k) is not None]
        out[k] = max(vals, key=lambda sv: (abs(sv[1]), -sv[0])) if vals else None
    return out


def metrics_json(metrics: dict) -> str:
    """metrics.json text (2-space indent, keys in contract order, trailing newline)."""
    return json.dumps(metrics, indent=2) + "\n"

"""The summary fcp-walk prints at the end: outcome, times, u reached, per-segment errors of the plotted segments,
the feet, the recorder, the timings and the files written."""
from typing import List, Optional

from ..analysis.metrics import worst_segments
from ..analysis.plots import plotted_segments


def summary(m: dict, out_dir: str, files: List[str], timings: Optional[dict] = None) -> str:
    """The summary text of metrics `m` (metrics.json's dict), the files written into out_dir, and the timings."""
    L = m.get("segment_pitch_m") or float("nan")
    lines = [f"fcp-walk: {m['scenario']}, S = {m['segments']}, {m['intersegment']}, {m['mode']}: "
             + ("completed" if m["completed"] else "ended by --duration (not completed)" if m["reason"] == "duration"
                else f"FAILED: {m['reason']}"),
             f"  sim {m['sim_time_s'] or 0:.2f} s, wall {m['wall_time_s'] or 0:.2f} s, real-time factor "
             f"{m['real_time_factor'] or 0:.2f}; u reached: head {_fmt(m['u_reached']['head'])}, tail "
             f"{_fmt(m['u_reached']['tail'])} of u_end {_fmt(m['u_end'])} m; falls {m['falls']}"]
    if m.get("commands_fresh") is not None:
        lines.append(f"  real time: the joints held a command of the last two ticks {100 * m['commands_fresh']:.1f} % "
                     "of the time (lower: the segments did not keep up with the wall clock)")
    for s in plotted_segments(int(m["segments"])):
        e = m["per_segment"].get(str(s), {})
        pm, px = e.get("position_error_mean_m"), e.get("position_error_max_m")
        if pm is None:
            lines.append(f"  segment {s:>2}: never on f")
            continue
        lines.append(f"  segment {s:>2}: position error mean {pm * 1000:6.1f} mm ({100 * pm / L:4.1f} % of L), "
                     f"max {px * 1000:6.1f} mm ({100 * px / L:4.1f} %); orientation mean "
                     f"{e['orientation_error_mean_deg']:5.2f} deg, max {e['orientation_error_max_deg']:5.2f}; "
                     f"tilt max {e['tilt_max_deg']:5.2f} deg")
    w = worst_segments(m)
    parts = []
    for key, label, scale, unit in (("lag_mean_m", "lag mean", 1000, "mm"), ("lag_max_m", "lag max", 1000, "mm"),
                                    ("tilt_max_deg", "tilt max", 1, "deg"),
                                    ("cp_landing_error_max_m", "landing max", 1000, "mm"),
                                    ("stance_slip_max_m", "slip max", 1000, "mm")):
        if w.get(key) is not None:
            s, v = w[key]
            parts.append(f"{label} {v * scale:.1f} {unit} (segment {s})")
    if parts:
        lines.append("  worst segment: " + ", ".join(parts))
    f = m["feet"]
    faces = f"; {f['steps_on_faces']} on inclined faces" if f.get("steps_on_faces") else ""
    if f["cp_landing_error_mean_m"] is not None:
        lines.append(f"  feet: {f['steps']} steps{faces}, CP landing error mean "
                     f"{f['cp_landing_error_mean_m'] * 1000:.1f} mm, max {f['cp_landing_error_max_m'] * 1000:.1f} mm; "
                     f"stance slip max {_fmt(f['stance_slip_max_m'], 1000, 'mm')} (normal to the ground "
                     f"{_fmt(f.get('stance_normal_max_m'), 1000, 'mm')})")
    else:
        lines.append(f"  feet: {f['steps']} steps{faces}")
    for r in m.get("restarts") or []:
        rec_s = r.get("recovered_after_s")
        lines.append(f"  restart: segment {r['segment']} at tick {r['tick']} ({r['cause']}); restarted after "
                     f"{r['restarted_after_s']:.2f} s, "
                     + (f"recovered after {rec_s:.2f} s" if rec_s is not None else "not recovered"))
    rec = m.get("recorder")
    if isinstance(rec, dict):
        lines.append(f"  recorder: {rec.get('received')} messages, dropped {rec.get('dropped')}")
    rej = m.get("rejected_messages") or {}
    if rej:
        lines.append("  rejected messages: " + ", ".join(f"{t} {n}" for t, n in rej.items()))
    for e in m.get("intruders") or []:
        lines.append(f"  intruder: node {e.get('node')} published on {e.get('topic')} (seen "
                     f"{e.get('detected_wall_s')} s after start)")
    fail = m.get("recorder_failure")
    if isinstance(fail, dict):
        lines.append(f"  recorder FAILED: {fail.get('error')} ({fail.get('path')}); metrics from the complete chunks")
    if timings:
        lines.append("  timings (wall): " + ", ".join(f"{k[:-2].replace('_', ' ')} {v:.1f} s"
                                                    for k, v in timings.items() if k != "launcher_cpu_s")
                     + (f"; fcp-walk's CPU time {timings['launcher_cpu_s']:.1f} s" if "launcher_cpu_s" in timings
                        else ""))
    lines.append(f"  wrote {', '.join(files)} in {out_dir}")
    return "\n".join(lines)


def _fmt(v, scale: float = 1.0, unit: str = "") -> str:
    """v (None: "n/a") with 3 decimals, or scaled with 1 decimal and its unit."""
    if v is None:
        return "n/a"
    return f"{v * scale:.3f}" + (f" {unit}" if unit else "") if scale == 1.0 else f"{v * scale:.1f} {unit}".strip()

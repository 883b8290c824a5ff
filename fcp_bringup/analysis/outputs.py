"""Writing a walk's outputs into a directory: metrics.json, errors.png and path.png (the same code for fcp-walk
and fcp-metrics)."""
import os
from typing import Optional

from .geometry import resolve_u_end
from .metrics import compute_metrics, metrics_json
from .plots import plot_errors, plot_path
from .series import WalkSeries


def write_outputs(series: WalkSeries, meta: Optional[dict], out_dir: str, plots: bool = True) -> dict:
    """Write out_dir/metrics.json (and errors.png, path.png) — the same code for fcp-walk and fcp-metrics.
    Returns the metrics dict."""
    os.makedirs(out_dir, exist_ok=True)
    m = compute_metrics(series, meta)
    tmp = os.path.join(out_dir, "metrics.json.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(metrics_json(m))
    os.replace(tmp, os.path.join(out_dir, "metrics.json"))
    if plots:
        u_end = resolve_u_end(series, meta)
        plot_errors(series, u_end, os.path.join(out_dir, "errors.png"), title=_title(m))
        plot_path(series, u_end, os.path.join(out_dir, "path.png"), title=_title(m))
    return m


def _title(m: dict) -> str:
    parts = [m.get("scenario") or "walk", f"S = {m['segments']}", m.get("intersegment", "")]
    return ", ".join(p for p in parts if p)

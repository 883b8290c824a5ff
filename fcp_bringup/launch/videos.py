"""walk.gif and walk.mp4 of a finished walk (fcp-walk and fcp-walk --inprocess share it)."""
import os
import time
from typing import Callable, Dict, List, Tuple

from ..analysis.mp4 import render_mp4
from ..analysis.video import render_gif
from .progress import ProgressBar


def render_videos(args, plan, series, note: Callable[[str], None]) -> Tuple[List[str], Dict[str, float]]:
    """Write DIR/walk.gif and DIR/walk.mp4 (`args.out`, `args.video_speedup`) from the walk's series; returns (the
    files written, their timings {gif_s, mp4_s}). A failure is a note, never an exception."""
    files: List[str] = []
    timings: Dict[str, float] = {}
    title = f"{plan.scenario.name} S={plan.segments}"
    try:
        t0 = time.monotonic()
        if render_gif(series, plan.robot, plan.scenario.terrain, os.path.join(args.out, "walk.gif"), title=title):
            files.append("walk.gif")
            timings["gif_s"] = round(time.monotonic() - t0, 3)
        else:
            note("no ground truth recorded: walk.gif not written")
    except Exception as exc:  # noqa: BLE001
        note(f"could not render walk.gif: {exc!r}")
    try:
        t0 = time.monotonic()
        bar = ProgressBar()
        info = render_mp4(series, plan.robot, plan.scenario.terrain, os.path.join(args.out, "walk.mp4"),
                          speedup=getattr(args, "video_speedup", 2.0), title=title,
                          u_end=float(plan.scenario.u_end), progress=bar.update)
        if info:
            bar.finish(1.0, f"walk.mp4: {info['frames']} frames, {info['size'][0]}x{info['size'][1]}, "
                            f"{info['fps']} fps, x{info['speedup']:g}")
            files.append("walk.mp4")
            timings["mp4_s"] = round(time.monotonic() - t0, 3)
    except Exception as exc:  # noqa: BLE001
        note(f"could not render walk.mp4: {exc!r}")
    return files, timings

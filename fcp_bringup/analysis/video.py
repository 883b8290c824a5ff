"""walk.gif: a small animation of a walk from its ground truth, for the README (320 x 240, at most 150 frames a
few tenths of a second of sim time apart, 10 frames a second).

Frames are drawn by the painter of walk.mp4 (fcp_bringup.analysis.mp4.painted_frames: bodies as shaded boxes,
legs as rods from the leg IK of the recorded feet, the CPs - red right, blue left - and f, a ground grid or the
stairs; the camera follows the robot). It replaced pybullet's TinyRenderer, which took 41.5 s for the GIF of a
30 s S = 10 walk on this (busy) machine, where the painter takes a few seconds. Nothing is simulated.
"""
import os
from typing import Optional, Tuple

import numpy as np

DEFAULT_SIZE = (320, 240)
MAX_FRAMES = 150
SAMPLE_DT = 0.25          # [s of sim time] between frames (a few fps), widened to keep <= max_frames
PLAYBACK_FPS = 10.0       # frames per second of the GIF


def frame_times(t: np.ndarray, sample_dt: float = SAMPLE_DT, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Indices into the sample times t (sorted) of the frames: every sample_dt of sim time, at most max_frames,
    the first and the last sample included."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    span = float(t[-1] - t[0])
    n = int(min(max_frames, max(1, np.floor(span / sample_dt) + 1)))
    targets = np.linspace(t[0], t[-1], n) if n > 1 else np.array([t[0]])
    idx = np.searchsorted(t, targets).clip(0, len(t) - 1)
    return np.unique(idx)


def render_gif(series, robot, terrain, path: str, size: Tuple[int, int] = DEFAULT_SIZE,
               max_frames: int = MAX_FRAMES, sample_dt: float = SAMPLE_DT, playback_fps: float = PLAYBACK_FPS,
               title: str = "") -> Optional[dict]:
    """Render a WalkSeries (fcp_bringup.analysis.series) to an animated GIF at `path`. robot:
    fcp_common.robot.Robot with the walk's number of segments; terrain: fcp_common.terrain.Terrain (None = flat).
    Returns {frames, seconds} or None when the series has no ground truth."""
    import time

    from PIL import Image

    from .mp4 import painted_frames
    if len(series.body_t) == 0 or series.body_pos.ndim != 3 or series.body_pos.shape[1] == 0:
        return None
    t0 = time.monotonic()
    idx = frame_times(series.body_t, sample_dt, max_frames)
    frames, palette = [], None
    for im in painted_frames(series, robot, terrain, idx, size, title, smooth_frames=7):
        if palette is None:      # one palette for all frames (the painter's colours), from the first frame
            palette = im.quantize(colors=96, method=Image.Quantize.FASTOCTREE)
        frames.append(im.quantize(palette=palette, dither=Image.Dither.NONE))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                   duration=int(round(1000.0 / playback_fps)), loop=0)
    os.replace(tmp, path)
    return {"frames": len(frames), "seconds": round(time.monotonic() - t0, 3)}

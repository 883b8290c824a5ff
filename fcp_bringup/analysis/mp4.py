"""walk.mp4: the walk at 960 x 540, 25 fps, from its ground truth, with a camera that follows the robot.

A small painter's-algorithm renderer in Pillow (pybullet's TinyRenderer, used for walk.gif, takes ~370 ms a
frame at this size on this machine; this one a few ms): a perspective camera at a fixed yaw and pitch looking at
the robot's smoothed centre; the ground as a grid of 0.5 m lines (the stairs as shaded treads and risers), f as a
line, the CPs as discs, each body as a shaded box (back faces culled, faces drawn far to near) and each leg as
three rods from the leg IK of its ground-truth foot (fcp_common.kinematics.leg_ik, the knee-up branch the robot
uses), as walk.gif does. Each frame shows the sim time and the head's u (the nearest point of f). Frames are
piped to the ffmpeg binary of ``imageio-ffmpeg`` (H.264, yuv420p).

Frame k shows sim time t_0 + k * speedup / fps (speedup 1 = real time); the last sample is the last frame.
"""
import os
from typing import Callable, Optional, Tuple

import numpy as np

from fcp_common import names
from fcp_common.kinematics import leg_ik
from fcp_common.transforms import quat_to_matrix

from ..viewer.frames import leg_points

SIZE = (960, 540)
FPS = 25
FOV_DEG = 45.0
YAW_DEG = -50.0             # camera azimuth about z (as walk.gif)
PITCH_DEG = -28.0           # camera elevation
GRID = 0.5                  # [m] ground grid spacing
GROUND = (214, 218, 208)
GRID_RGB = (186, 192, 180)
F_RGB = (40, 120, 220)
CP_RGB = {"R": (215, 40, 40), "L": (40, 75, 225)}
BODY_RGB = np.array([150.0, 155.0, 165.0])
HEAD_RGB = np.array([220.0, 95.0, 55.0])
LEG_RGB = (50, 75, 125)
LIGHT = np.array([0.4, -0.6, 1.0]) / np.linalg.norm([0.4, -0.6, 1.0])
# box faces as corner indices (corners: bit 0 = +x, bit 1 = +y, bit 2 = +z), with outward normals in the body
_FACES = [((1, 3, 7, 5), (1, 0, 0)), ((0, 4, 6, 2), (-1, 0, 0)), ((2, 6, 7, 3), (0, 1, 0)),
          ((0, 1, 5, 4), (0, -1, 0)), ((4, 5, 7, 6), (0, 0, 1)), ((0, 2, 3, 1), (0, 0, -1))]
_FACE_INDEX = np.array([f for f, _ in _FACES])
_FACE_NORMALS = np.array([n for _, n in _FACES], float)


class Camera:
    """A pinhole camera at `distance` from `target`, azimuth yaw and elevation pitch [deg], image size (w, h)."""

    def __init__(self, target, distance: float, yaw_deg: float, pitch_deg: float, size: Tuple[int, int]):
        yaw, pitch = np.radians(yaw_deg), np.radians(pitch_deg)
        # viewing direction (from the camera to the target)
        fwd = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        self.eye = np.asarray(target, float) - distance * fwd
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        self.R = np.vstack([right, -up, fwd])          # world -> camera (x right, y down, z forward)
        w, h = size
        self.f = (h / 2.0) / np.tan(np.radians(FOV_DEG) / 2.0)
        self.c = np.array([w / 2.0, h / 2.0])

    def cam(self, p) -> np.ndarray:
        return (np.asarray(p, float) - self.eye) @ self.R.T

    def project(self, p) -> Tuple[np.ndarray, np.ndarray]:
        """Pixels (n, 2) and depths (n,) of world points (n, 3)."""
        q = self.cam(np.asarray(p, float).reshape(-1, 3))
        z = np.maximum(q[:, 2], 1e-3)
        return self.c + self.f * q[:, :2] / z[:, None], q[:, 2]


def _leg_points(robot, side, foot_b) -> np.ndarray:
    return leg_points(robot, side, leg_ik(robot, side, foot_b).q)


def frame_samples(t: np.ndarray, speedup: float = 1.0, fps: float = FPS) -> np.ndarray:
    """Indices into the sorted sample times t of the frames: one every speedup / fps of sim time from t[0]
    (the sample at or after that time), the last sample the last frame."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    n = int(np.floor((t[-1] - t[0]) * fps / speedup + 1e-9)) + 1
    targets = t[0] + np.arange(n) * speedup / fps
    idx = np.searchsorted(t, targets - 1e-9).clip(0, len(t) - 1)
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    return idx


class _Painter:
    def __init__(self, robot, terrain, cps: np.ndarray, traj: np.ndarray, size):
        self.robot = robot
        self.terrain = terrain
        self.cps = np.asarray(cps, float).reshape(-1, 3)
        self.traj = np.asarray(traj, float).reshape(-1, 3)
        if len(self.traj) > 2:                      # f drawn through points ~5 cm apart
            step = max(1, int(0.05 / max(1e-6, float(np.linalg.norm(self.traj[1] - self.traj[0])))))
            self.f_line = np.vstack([self.traj[::step], self.traj[-1:]])
        else:
            self.f_line = self.traj
        self.size = size
        a, b, c = (float(v) / 2 for v in robot.body_size)
        self.corners = np.array([[(a if i & 1 else -a), (b if i & 2 else -b), (c if i & 4 else -c)]
                                 for i in range(8)])
        self.ground = self._ground_polys()

    def _ground_polys(self):
        """Stairs: (quad (4, 3), rgb) of every tread and riser across the walk's width; flat: none."""
        if self.terrain is None or self.terrain.kind == "flat" or not len(self.traj):
            return []
        from fcp_common.terrain import stairs_profile
        prof = stairs_profile(self.terrain)
        y0, y1 = self.traj[:, 1].min() - 1.5, self.traj[:, 1].max() + 1.5
        out = []
        for (x0, z0), (x1, z1) in zip(prof[:-1], prof[1:]):
            if x1 - x0 < 1e-9 and abs(z1 - z0) < 1e-9:
                continue
            rgb = (170, 164, 150) if abs(z1 - z0) > 1e-9 else (200, 196, 184)
            out.append((np.array([[x0, y0, z0], [x1, y0, z1], [x1, y1, z1], [x0, y1, z0]]), rgb))
        return out

    def draw(self, im, cam: Camera, body_pos, body_quat, feet, target) -> None:
        from PIL import ImageDraw
        d = ImageDraw.Draw(im)
        w, h = self.size
        # the ground: a grid around the target (z = 0), clipped to the camera's near side; the stairs' faces
        g0 = np.floor((np.asarray(target)[:2] - 8.0) / GRID) * GRID
        ticks = np.arange(0, 16.0 + 1e-9, GRID)
        n = len(ticks)
        a = np.zeros((2 * n, 3))
        b = np.zeros((2 * n, 3))
        a[:n, 0] = b[:n, 0] = g0[0] + ticks
        a[:n, 1], b[:n, 1] = g0[1], g0[1] + 16.0
        a[n:, 1] = b[n:, 1] = g0[1] + ticks
        a[n:, 0], b[n:, 0] = g0[0], g0[0] + 16.0
        for p, q in zip(*_clip_near(cam, a, b)):
            d.line([tuple(p), tuple(q)], fill=GRID_RGB, width=1)
        for quad, rgb in self.ground:
            px, z = cam.project(quad)
            if np.all(z > 0.05):
                d.polygon([tuple(v) for v in px], fill=rgb, outline=(150, 146, 136))
        # f and the CPs
        if len(self.f_line) >= 2:
            px, z = cam.project(self.f_line)
            pts = [tuple(v) for v, zz in zip(px, z) if zz > 0.05]
            if len(pts) >= 2:
                d.line(pts, fill=F_RGB, width=2)
        if len(self.cps):
            px, z = cam.project(self.cps)
            for i, (v, zz) in enumerate(zip(px, z), start=1):
                if zz <= 0.05:
                    continue
                r = max(2.0, cam.f * 0.03 / zz)
                colour = CP_RGB["L" if i % 2 else "R"]          # odd i left (fcp_planner.plan)
                d.ellipse([v[0] - r, v[1] - r * 0.6, v[0] + r, v[1] + r * 0.6], fill=colour)
        # the robot, far to near: box faces and leg rods
        items = []
        S = len(body_pos)
        for s in range(1, S + 1):
            R = quat_to_matrix(body_quat[s - 1])
            p0 = np.asarray(body_pos[s - 1], float)
            corners = p0 + self.corners @ R.T
            px, z = cam.project(corners)
            base = HEAD_RGB if s == 1 else BODY_RGB
            normals = _FACE_NORMALS @ R.T                        # (6, 3) in the world
            centres = corners[_FACE_INDEX].mean(axis=1)          # (6, 3)
            front = np.einsum("ij,ij->i", normals, centres - cam.eye) < 0
            depth = (centres - cam.eye) @ cam.R[2]
            shade = 0.55 + 0.45 * np.maximum(0.0, normals @ LIGHT)
            pts = px.tolist()
            for k in np.flatnonzero(front):
                rgb = tuple(int(v) for v in np.clip(base * shade[k], 0, 255))
                items.append((float(depth[k]), "poly", [tuple(pts[i]) for i in _FACE_INDEX[k]], rgb))
            if feet is None:
                continue
            for col, side in enumerate(names.LEGS):
                foot_b = R.T @ (np.asarray(feet[2 * (s - 1) + col], float) - p0)
                pts = p0 + _leg_points(self.robot, side, foot_b) @ R.T
                ppx, pz = cam.project(pts)
                for k in range(3):
                    depth = float((pz[k] + pz[k + 1]) / 2)
                    width = max(2, int(round(cam.f * 0.025 / max(depth, 0.1))))
                    items.append((depth, "line", [tuple(ppx[k]), tuple(ppx[k + 1])], (LEG_RGB, width)))
        items.sort(key=lambda it: -it[0])
        for depth, kind, pts, style in items:
            if depth <= 0.05:
                continue
            if kind == "poly":
                d.polygon(pts, fill=style, outline=(90, 90, 95))
            else:
                d.line(pts, fill=style[0], width=style[1])

def _clip_near(cam: Camera, a: np.ndarray, b: np.ndarray, near: float = 0.2):
    """Pixels of the segments a[k] - b[k] (world, (n, 3)) clipped to depth >= near (segments wholly behind are
    dropped)."""
    qa, qb = cam.cam(a), cam.cam(b)
    keep = (qa[:, 2] >= near) | (qb[:, 2] >= near)
    qa, qb = qa[keep], qb[keep]
    for q0, q1 in ((qa, qb), (qb, qa)):
        behind = q0[:, 2] < near
        t = (near - q0[behind, 2]) / (q1[behind, 2] - q0[behind, 2])
        q0[behind] = q0[behind] + t[:, None] * (q1[behind] - q0[behind])
    pa = cam.c + cam.f * qa[:, :2] / qa[:, 2:3]
    pb = cam.c + cam.f * qb[:, :2] / qb[:, 2:3]
    return pa, pb


def _font(size: int):
    from PIL import ImageFont
    try:
        return ImageFont.load_default(size=size)
    except TypeError:            # Pillow without FreeType sizes
        return ImageFont.load_default()


def painted_frames(series, robot, terrain, idx, size: Tuple[int, int], title: str = "",
                   u_end: Optional[float] = None, note: str = "", smooth_frames: int = FPS):
    """Pillow images (RGB, `size`) of the ground-truth samples `idx` of a WalkSeries: the camera follows the
    robot's centre smoothed over `smooth_frames` frames; sim time, the head's u and `note` on each."""
    from PIL import Image, ImageDraw
    w, h = size
    S = series.body_pos.shape[1]
    robot = robot.with_segments(S) if robot.segments != S else robot
    centre = series.body_pos[idx].mean(axis=1)
    k = min(len(centre), max(1, int(smooth_frames)))
    kernel = np.ones(k) / k
    pad = (k // 2, k - 1 - k // 2)
    smooth = np.column_stack([np.convolve(np.pad(centre[:, j], pad, mode="edge"), kernel, mode="valid")
                              for j in range(3)])
    distance = 0.8 * max(1.5, S * robot.segment_pitch) + 1.5
    head_u = None
    if len(series.traj) >= 2 and len(idx):
        from .geometry import horizontal_length, trajectory
        f = trajectory(series, u_end or horizontal_length(series.traj))
        head_u = f.nearest_points(series.body_pos[idx, 0, :])[0]
    painter = _Painter(robot, terrain, series.cp_pos, series.traj, size)
    font = _font(max(11, h // 30))
    for n, i in enumerate(idx):
        feet = None
        if len(series.feet_t):
            j = int(np.clip(np.searchsorted(series.feet_t, series.body_t[i]), 0, len(series.feet_t) - 1))
            feet = series.feet_pos[j] if series.feet_pos.shape[1] == 2 * S else None
        # at this pitch and field of view the horizon is above the image: the background is ground
        im = Image.new("RGB", (w, h), GROUND)
        cam = Camera(smooth[n], distance, YAW_DEG, PITCH_DEG, size)
        painter.draw(im, cam, series.body_pos[i], series.body_quat[i], feet, smooth[n])
        text = f"{title}   t = {series.body_t[i]:7.2f} s".strip()
        if head_u is not None:
            text += f"   u = {float(head_u[n]):6.3f} m (head)"
        ImageDraw.Draw(im).text((max(4, w // 80), max(3, h // 70)), text + note, fill=(20, 20, 20), font=font)
        yield im


def render_mp4(series, robot, terrain, path: str, size: Tuple[int, int] = SIZE, fps: int = FPS,
               speedup: float = 1.0, title: str = "", u_end: Optional[float] = None,
               progress: Optional[Callable[[float, str], None]] = None) -> Optional[dict]:
    """Render a WalkSeries to an H.264 MP4 at `path` (size (w, h), both even; fps; speedup x sim time).
    progress(fraction, text) is called as frames are written. Returns {frames, size, fps, speedup, seconds}
    or None when the series has no ground truth."""
    import time

    import imageio_ffmpeg
    w, h = size
    if w % 2 or h % 2:
        raise ValueError(f"size {size}: width and height must be even (H.264, yuv420p)")
    if len(series.body_t) == 0 or series.body_pos.ndim != 3 or series.body_pos.shape[1] == 0:
        return None
    t0 = time.monotonic()
    idx = frame_samples(series.body_t, speedup, fps)
    note = f"   x{speedup:g}" if speedup != 1.0 else ""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp.mp4"
    writer = imageio_ffmpeg.write_frames(tmp, (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                                         macro_block_size=2, ffmpeg_log_level="error",
                                         output_params=["-preset", "ultrafast", "-crf", "28"])
    writer.send(None)
    n = 0
    try:
        for n, im in enumerate(painted_frames(series, robot, terrain, idx, size, title, u_end, note), start=1):
            writer.send(np.asarray(im, dtype=np.uint8))
            if progress is not None:
                progress(n / len(idx), f"walk.mp4 frame {n}/{len(idx)}")
    finally:
        writer.close()
    os.replace(tmp, path)
    return {"frames": n, "size": [w, h], "fps": fps, "speedup": speedup,
            "seconds": round(time.monotonic() - t0, 3)}

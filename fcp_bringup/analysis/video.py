"""walk.gif: an offline rendering of a walk from its ground truth (pybullet's TinyRenderer + Pillow).

The robot is drawn with the bridge's per_segment URDFs (fcp_sim_bridge.urdf.segment_urdf) in a separate pybullet
DIRECT instance: each segment's base is put at the recorded /ground_truth/bodies pose, its legs at the angles that
place the feet at the recorded /ground_truth/feet points (leg IK, the knee-up branch the robot uses), its
intersegment joints at the angles of the relative pose of the bodies. The terrain of the scenario, the planned CPs
(red: right, blue: left) and samples of f (small grey dots) are drawn as visual shapes. Nothing is simulated.

Cost (measured, CPU time on this 2-core machine, 320 x 240, S = 10): 25 ms a frame on flat ground, 54 ms on the
stairs; 150 frames in 4 s / 8 s.
"""
import os
import tempfile
from typing import Optional, Tuple

import numpy as np

from fcp_common import names
from fcp_common.kinematics import leg_ik
from fcp_common.transforms import quat_to_matrix

DEFAULT_SIZE = (320, 240)
MAX_FRAMES = 150
SAMPLE_DT = 0.25          # [s of sim time] between frames (a few fps), widened to keep <= max_frames
PLAYBACK_FPS = 10.0       # frames per second of the GIF
TILE = 0.5                # [m] nominal checkerboard square of the flat floor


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


def _import_pybullet():
    """pybullet, imported with its build-time banner (written to fd 2) silenced."""
    import sys
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


class _Scene:
    def __init__(self, robot, S: int, terrain, cps: np.ndarray, traj: np.ndarray):
        pybullet = _import_pybullet()
        from fcp_sim_bridge import urdf
        self.pb = pybullet
        self.cid = pybullet.connect(pybullet.DIRECT)
        self.robot = robot
        self.S = S
        p = self._call
        self.uids = []
        for s in range(1, S + 1):
            fd, path = tempfile.mkstemp(suffix=".urdf", prefix="fcp_walk_video_")
            try:
                with os.fdopen(fd, "w") as f:
                    f.write(urdf.segment_urdf(robot, s, S))
                self.uids.append(p("loadURDF", path, [0.0, 0.0, 0.0], useFixedBase=True))
            finally:
                os.unlink(path)
        self.joint = []
        for uid in self.uids:
            m = {}
            for j in range(p("getNumJoints", uid)):
                info = p("getJointInfo", uid, j)
                m[info[1].decode()] = j
            self.joint.append(m)
        self._terrain(terrain, traj)
        self._markers(cps, traj)

    def _call(self, name, *args, **kw):
        return getattr(self.pb, name)(*args, physicsClientId=self.cid, **kw)

    def _terrain(self, terrain, traj) -> None:
        p = self._call
        pb = self.pb
        lo = traj[:, :2].min(axis=0) - 6.0 if len(traj) else np.array([-10.0, -10.0])
        hi = traj[:, :2].max(axis=0) + 6.0 if len(traj) else np.array([10.0, 10.0])
        c = (lo + hi) / 2
        half = (hi - lo) / 2
        if terrain is None or terrain.kind == "flat":
            # one box with a checkerboard texture (n x n squares; pybullet's box UV mapping makes them about
            # 1 m on screen): motion is visible against it, for 12 triangles
            size = 2 * float(max(half))
            n = max(2, int(round(size / TILE)))
            vs = p("createVisualShape", pb.GEOM_BOX, halfExtents=[size / 2, size / 2, 0.005],
                   rgbaColor=[1, 1, 1, 1])
            body = p("createMultiBody", baseMass=0, baseVisualShapeIndex=vs, basePosition=[c[0], c[1], -0.005])
            tex = self._checker_texture(n)
            if tex is not None:
                p("changeVisualShape", body, -1, textureUniqueId=tex)
            return
        from fcp_common.terrain import stairs_profile
        prof = stairs_profile(terrain)
        prof = prof[(prof[:, 0] > lo[0] - 1) & (prof[:, 0] < hi[0] + 1)] if len(prof) > 4 else prof
        prof = np.vstack([[lo[0], float(terrain.height(lo[0]))], prof, [hi[0], float(terrain.height(hi[0]))]])
        prof = prof[np.argsort(prof[:, 0], kind="stable")]
        w0, w1 = lo[1], hi[1]
        zb = float(prof[:, 1].min()) - 0.05
        for k, ((x0, z0), (x1, z1)) in enumerate(zip(prof[:-1], prof[1:])):
            if x1 - x0 < 1e-6:
                continue
            verts = [[x0, w0, zb], [x1, w0, zb], [x1, w0, z1], [x0, w0, z0],
                     [x0, w1, zb], [x1, w1, zb], [x1, w1, z1], [x0, w1, z0]]
            idx = [3, 2, 6, 3, 6, 7,        # top
                   0, 1, 2, 0, 2, 3, 4, 6, 5, 4, 7, 6, 0, 3, 7, 0, 7, 4, 1, 5, 6, 1, 6, 2]
            slope = abs(z1 - z0) > 1e-6
            colour = [0.62, 0.58, 0.52, 1] if slope else ([0.80, 0.78, 0.72, 1] if k % 2 else [0.74, 0.72, 0.66, 1])
            vs = p("createVisualShape", pb.GEOM_MESH, vertices=verts, indices=idx, rgbaColor=colour)
            p("createMultiBody", baseMass=0, baseVisualShapeIndex=vs, basePosition=[0, 0, 0])

    def _checker_texture(self, n: int):
        """A pybullet texture id: an n x n checkerboard (None if it cannot be made)."""
        from PIL import Image
        px = max(1, 1024 // n)
        k = (np.add.outer(np.arange(n * px) // px, np.arange(n * px) // px) % 2).astype(bool)
        img = np.where(k[..., None], np.array([168, 176, 163], np.uint8), np.array([199, 204, 194], np.uint8))
        fd, path = tempfile.mkstemp(suffix=".png", prefix="fcp_walk_checker_")
        os.close(fd)
        try:
            Image.fromarray(img.astype(np.uint8)).save(path)
            return self._call("loadTexture", path)
        except Exception:  # noqa: BLE001 - a plain floor then
            return None
        finally:
            os.unlink(path)

    def _markers(self, cps, traj) -> None:
        p = self._call
        pb = self.pb
        if len(cps):
            for side, colour in (("R", [0.85, 0.15, 0.15, 1]), ("L", [0.15, 0.3, 0.9, 1])):
                vs = p("createVisualShape", pb.GEOM_CYLINDER, radius=0.035, length=0.004, rgbaColor=colour)
                # C_i: odd i left, even i right (fcp_planner.plan.Plan.side_of)
                pts = [[float(q[0]), float(q[1]), float(q[2]) - self.robot.leg.foot_radius + 0.003]
                       for i, q in enumerate(cps, start=1) if (("L" if i % 2 else "R") == side)]
                if pts:
                    p("createMultiBody", baseMass=0, baseVisualShapeIndex=vs, batchPositions=pts)
        if len(traj) >= 2:
            step = max(1, int(round(0.2 / max(1e-6, np.linalg.norm(traj[1, :2] - traj[0, :2])))))
            vs = p("createVisualShape", pb.GEOM_SPHERE, radius=0.015, rgbaColor=[0.35, 0.35, 0.35, 1])
            pts = [[float(q[0]), float(q[1]), float(q[2]) - self.robot.body_height + 0.01] for q in traj[::step]]
            p("createMultiBody", baseMass=0, baseVisualShapeIndex=vs, batchPositions=pts)

    def pose(self, body_pos, body_quat, feet_pos) -> None:
        """Put the robot at one ground-truth sample: body_pos (S, 3), body_quat (S, 4), feet_pos (2S, 3) or None."""
        p = self._call
        R = [quat_to_matrix(q) for q in body_quat]
        for s in range(1, self.S + 1):
            uid, jm = self.uids[s - 1], self.joint[s - 1]
            p("resetBasePositionAndOrientation", uid, [float(v) for v in body_pos[s - 1]],
              [float(v) for v in body_quat[s - 1]])
            if s >= 2:
                w = R[s - 2].T @ R[s - 1][:, 0]          # ^{B_{s-1}} e_{B_s x} = [cb cg, sg, -sb cg]
                gamma = float(np.arcsin(np.clip(w[1], -1.0, 1.0)))
                beta = float(np.arctan2(-w[2], w[0]))
                yaw, pitch = names.intersegment_joint_names(s)
                p("resetJointState", uid, jm[yaw], gamma)
                p("resetJointState", uid, jm[pitch], beta)
            if feet_pos is None:
                continue
            for col, side in enumerate(names.LEGS):
                foot_b = R[s - 1].T @ (np.asarray(feet_pos[2 * (s - 1) + col]) - body_pos[s - 1])
                q = leg_ik(self.robot, side, foot_b).q
                for jn, v in zip(names.leg_joint_names(s, side), q):
                    p("resetJointState", uid, jm[jn], float(v))

    def image(self, target, size: Tuple[int, int], distance: float, yaw: float, pitch: float) -> np.ndarray:
        p = self._call
        pb = self.pb
        w, h = size
        view = p("computeViewMatrixFromYawPitchRoll", cameraTargetPosition=[float(v) for v in target],
                 distance=distance, yaw=yaw, pitch=pitch, roll=0.0, upAxisIndex=2)
        proj = p("computeProjectionMatrixFOV", fov=45.0, aspect=w / h, nearVal=0.05, farVal=60.0)
        img = p("getCameraImage", w, h, view, proj, renderer=pb.ER_TINY_RENDERER, shadow=0,
                lightDirection=[0.4, -0.6, 1.0])
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(h, w, 4)
        return rgba[:, :, :3]

    def close(self) -> None:
        if self.pb.isConnected(physicsClientId=self.cid):
            self.pb.disconnect(physicsClientId=self.cid)


def render_gif(series, robot, terrain, path: str, size: Tuple[int, int] = DEFAULT_SIZE,
               max_frames: int = MAX_FRAMES, sample_dt: float = SAMPLE_DT, playback_fps: float = PLAYBACK_FPS,
               title: str = "") -> Optional[dict]:
    """Render a WalkSeries (fcp_bringup.analysis.series) to an animated GIF at `path`. robot:
    fcp_common.robot.Robot with the walk's number of segments; terrain: fcp_common.terrain.Terrain (None = flat).
    Returns {frames, seconds} or None when the series has no ground truth."""
    import time

    from PIL import Image, ImageDraw
    if len(series.body_t) == 0 or series.body_pos.ndim != 3 or series.body_pos.shape[1] == 0:
        return None
    t0 = time.monotonic()
    S = series.body_pos.shape[1]
    robot = robot.with_segments(S) if robot.segments != S else robot
    scene = _Scene(robot, S, terrain, series.cp_pos, series.traj)
    frames = []
    try:
        idx = frame_times(series.body_t, sample_dt, max_frames)
        centre = series.body_pos[idx].mean(axis=1)                    # (F, 3)
        # a smoothed camera target; distance from the robot's length
        length = max(1.5, S * robot.segment_pitch)
        distance = 0.9 * length + 1.2
        kernel = np.ones(min(len(centre), 7)) / min(len(centre), 7)
        pad = (len(kernel) // 2, len(kernel) - 1 - len(kernel) // 2)
        smooth = np.column_stack([np.convolve(np.pad(centre[:, k], pad, mode="edge"), kernel, mode="valid")
                                  for k in range(3)])
        for n, i in enumerate(idx):
            feet = None
            if len(series.feet_t):
                j = int(np.clip(np.searchsorted(series.feet_t, series.body_t[i]), 0, len(series.feet_t) - 1))
                feet = series.feet_pos[j] if series.feet_pos.shape[1] == 2 * S else None
            scene.pose(series.body_pos[i], series.body_quat[i], feet)
            rgb = scene.image(smooth[n], size, distance, yaw=-50.0, pitch=-32.0)
            im = Image.fromarray(rgb)
            d = ImageDraw.Draw(im)
            d.text((4, 3), f"{title}  t = {series.body_t[i]:6.2f} s".strip(), fill=(20, 20, 20))
            frames.append(im.convert("P", palette=Image.ADAPTIVE, colors=96))
    finally:
        scene.close()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                   duration=int(round(1000.0 / playback_fps)), loop=0)
    os.replace(tmp, path)
    return {"frames": len(frames), "seconds": round(time.monotonic() - t0, 3)}

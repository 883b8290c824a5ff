"""Terrains of the scenarios, as height functions z = h(x, y) (pure numpy; the bridge builds them in pybullet).

flat:   h = 0.
stairs: a stairs-like obstacle across the world x axis (Fig. 9b): `steps_up` steps of height `rise` up, a
        plateau, `steps_down` steps down. Each step face is an inclined plane at `face_angle_deg` (<= 60 deg,
        the paper's maximum pi/3) from the horizontal; treads are flat and `tread` long.
"""
import math
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

TERRAIN_MARGIN = 100.0          # [m] flat run before and after the stairs (the built terrain and its profile)


@dataclass(frozen=True)
class Terrain:
    kind: str = "flat"
    start_x: float = 0.0
    rise: float = 0.0
    tread: float = 0.3
    steps_up: int = 0
    plateau: float = 0.0
    steps_down: int = 0
    face_angle_deg: float = 60.0

    @property
    def face_run(self) -> float:
        """Horizontal length of one inclined face [m]."""
        return self.rise / np.tan(np.radians(self.face_angle_deg)) if self.rise > 0 else 0.0

    @property
    def end_x(self) -> float:
        n = self.steps_up + self.steps_down
        return self.start_x + n * (self.face_run + self.tread) + self.plateau

    def height(self, x, y=0.0):
        """Terrain height [m] at world (x, y); x, y scalars or arrays."""
        x = np.asarray(x, dtype=float)
        if self.kind == "flat":
            return np.zeros_like(x)
        h = np.zeros_like(x)
        run = self.face_run
        # Each step: a face of length `run` rising by `rise`, then a tread.
        x0 = self.start_x
        for _ in range(self.steps_up):
            h = h + self.rise * np.clip((x - x0) / run, 0.0, 1.0)
            x0 += run + self.tread
        x0 += self.plateau - self.tread
        for _ in range(self.steps_down):
            h = h - self.rise * np.clip((x - x0) / run, 0.0, 1.0)
            x0 += run + self.tread
        return h

    def slope_deg(self, x, dx: float = 1e-4):
        """Inclination of the surface along x [deg] at x."""
        x = np.asarray(x, dtype=float)
        return np.degrees(np.arctan(np.abs(self.height(x + dx) - self.height(x - dx)) / (2 * dx)))

    def on_face(self, x, margin: float = 0.0) -> bool:
        """True when x lies on an inclined face (or within `margin` of one)."""
        return bool(np.any(self.slope_deg(np.array([x - margin, x, x + margin])) > 1.0))


def terrain_from_dict(d: dict) -> Terrain:
    """Terrain from the `terrain:` block of a scenario file; names the bad key in its error."""
    if d is not None and not isinstance(d, dict):
        raise ConfigError(f"terrain = {d!r}: expected a mapping such as {{type: flat}}")
    d = dict(d or {"type": "flat"})
    kind = d.pop("type", "flat")
    if kind == "flat":
        if d:
            raise ConfigError(f"terrain: flat takes no parameters, got {sorted(d)}")
        return Terrain()
    if kind != "stairs":
        raise ConfigError(f"terrain.type = {kind!r}: allowed 'flat' or 'stairs'")
    allowed = {"start_x", "rise", "tread", "steps_up", "plateau", "steps_down", "face_angle_deg"}
    bad = set(d) - allowed
    if bad:
        raise ConfigError(f"terrain: unknown keys {sorted(bad)}; allowed {sorted(allowed)}")
    vals = {}
    for k, v in d.items():
        try:
            x = float(v)
            if isinstance(v, bool) or not math.isfinite(x) or abs(x) > 1000.0:
                raise ValueError
            vals[k] = int(x) if k.startswith("steps") else x
        except (TypeError, ValueError):
            raise ConfigError(f"terrain.{k} = {v!r} is not a finite number within ±1000") from None
        if k.startswith("steps") and (x != int(x) or not 0 <= x <= 100):
            raise ConfigError(f"terrain.{k} = {v!r}: allowed an integer 0 .. 100")
    t = Terrain(kind="stairs", **vals)
    if not (0.0 < t.face_angle_deg <= 60.0 + 1e-9):
        raise ConfigError(f"terrain.face_angle_deg = {t.face_angle_deg}: allowed (0, 60]")
    if not (0.0 < t.rise <= 0.12):
        raise ConfigError(f"terrain.rise = {t.rise}: allowed (0, 0.12] m")
    if t.tread <= 0 or t.steps_up < 0 or t.steps_down < 0:
        raise ConfigError("terrain.tread must be > 0 and steps_up/steps_down >= 0")
    return t


def terrain_to_dict(t: Terrain) -> dict:
    """The `terrain:` block that terrain_from_dict turns back into t."""
    if t.kind == "flat":
        return {"type": "flat"}
    return {"type": t.kind, "start_x": t.start_x, "rise": t.rise, "tread": t.tread, "steps_up": t.steps_up,
            "plateau": t.plateau, "steps_down": t.steps_down, "face_angle_deg": t.face_angle_deg}


def stairs_profile(terrain: Terrain) -> np.ndarray:
    """(M, 2) the (x, z) corner points of the stairs' surface along world x, from terrain.height: the ends of
    every face and tread, with a flat run of TERRAIN_MARGIN before and after."""
    xs = [terrain.start_x]
    x0 = terrain.start_x
    run = terrain.face_run
    for _ in range(terrain.steps_up):
        xs += [x0 + run, x0 + run + terrain.tread]
        x0 += run + terrain.tread
    x0 += terrain.plateau - terrain.tread
    xs.append(x0)
    for _ in range(terrain.steps_down):
        xs += [x0 + run, x0 + run + terrain.tread]
        x0 += run + terrain.tread
    xs = np.unique(np.round(np.array(xs + [terrain.start_x - TERRAIN_MARGIN, max(xs) + TERRAIN_MARGIN]), 12))
    zs = terrain.height(xs)
    keep = [0]
    for i in range(1, len(xs) - 1):       # drop points inside a straight piece
        a, b, c = np.array([xs[keep[-1]], zs[keep[-1]]]), np.array([xs[i], zs[i]]), np.array([xs[i + 1], zs[i + 1]])
        if abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]) > 1e-12:
            keep.append(i)
    keep.append(len(xs) - 1)
    return np.column_stack([xs[keep], zs[keep]])

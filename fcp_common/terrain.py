"""Terrains of the scenarios, as height functions z = h(x, y) (pure numpy; the bridge builds them in pybullet).

flat:   h = 0.
stairs: a stairs-like obstacle across the world x axis (Fig. 9b): `steps_up` steps of height `rise` up, a
        plateau, `steps_down` steps down. Each step face is an inclined plane at `face_angle_deg` (<= 60 deg,
        the paper's maximum pi/3) from the horizontal; treads are flat and `tread` long.

A foot is a sphere: `rest_height` is the height of its centre resting on the surface above (x, y) (on a face at
angle theta: h + r / cos theta, not h + r), and `inclined_contact` tells whether a foot centre touches an inclined
face (the face the ground-truth metrics count as a step on a face).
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

    def faces(self):
        """[(x_start, x_end, slope_deg)] of every inclined face along x, in order (empty for flat)."""
        if self.kind == "flat" or self.rise <= 0:
            return []
        prof = stairs_profile(self)
        out = []
        for (x1, z1), (x2, z2) in zip(prof[:-1], prof[1:]):
            ang = float(np.degrees(np.arctan2(abs(z2 - z1), x2 - x1)))
            if ang > 1.0:
                out.append((float(x1), float(x2), ang))
        return out

    def rest_height(self, x, y=0.0, r: float = 0.0) -> float:
        """Height [m] of the centre of a sphere of radius r resting on the surface above world (x, y): h + r on a
        tread, h + r / cos(theta) on a face at theta, and the corner's circle near an edge (exact on the
        piecewise-linear x-z profile)."""
        x = float(x)
        h = float(self.height(x, y))
        if self.kind == "flat" or r <= 0:
            return h + r
        best = h + r if self.slope_deg(x) < 1e-6 else -np.inf
        prof = stairs_profile(self)
        for (x1, z1), (x2, z2) in zip(prof[:-1], prof[1:]):
            phi = np.arctan2(z2 - z1, x2 - x1)              # signed inclination of the piece
            px = x + r * np.sin(phi)                       # where the sphere would touch the piece's line
            if x1 <= px <= x2:
                best = max(best, z1 + (px - x1) * np.tan(phi) + r * np.cos(phi))
        for xc, zc in prof:                                # the edges (corners of the profile)
            if abs(x - xc) <= r:
                best = max(best, zc + np.sqrt(r * r - (x - xc) ** 2))
        return float(best)

    def _nearest_piece(self, x, z):
        """The straight piece of the stairs' x-z profile nearest to the point (x, z) (the first one on a tie):
        (distance, t, ab, q) with ab the piece's vector, t the unclamped parameter of the point's projection on
        it and q its nearest point (the projection clamped to the piece)."""
        prof = stairs_profile(self)
        c = np.array([float(x), float(z)])
        best = (np.inf, None, None, None)
        for a, b in zip(prof[:-1], prof[1:]):
            ab = b - a
            t = float(np.dot(c - a, ab) / np.dot(ab, ab))
            q = a + min(max(t, 0.0), 1.0) * ab
            d = float(np.linalg.norm(c - q))
            if d < best[0] - 1e-12:
                best = (d, t, ab, q)
        return best

    def inclined_contact(self, x, z, r: float, tol: float = 0.002):
        """The inclination [deg] of the face a sphere of radius r centred at (x, ., z) touches (its nearest
        surface point inside an inclined piece of the profile, not on an edge, within r + tol of the centre), or
        None (flat terrain, a tread, an edge, or not touching)."""
        if self.kind == "flat" or self.rise <= 0:
            return None
        d, t, ab, _ = self._nearest_piece(x, z)
        ang = float(np.degrees(np.arctan2(abs(ab[1]), ab[0])))
        return ang if (0.0 < t < 1.0 and ang > 1.0 and d <= r + tol) else None

    def contact_normal(self, x, z) -> np.ndarray:
        """(3,) unit normal of the contact of a foot sphere centred at (x, ., z) with the surface nearest to it:
        e_z on flat ground and treads, perpendicular to an inclined face on it, from an edge to the centre near an
        edge (a sphere's contact normal points from the touched surface point to its centre)."""
        if self.kind == "flat" or self.rise <= 0:
            return np.array([0.0, 0.0, 1.0])
        d, t, ab, q = self._nearest_piece(x, z)
        n = np.array([-ab[1], ab[0]]) / np.linalg.norm(ab)                # the profile runs in +x: up is to its left
        v = np.array([float(x), float(z)]) - q
        if not (0.0 < t < 1.0 or d < 1e-9 or np.dot(v, n) <= 0.0):        # at a corner, outside the surface
            n = v / d
        return np.array([n[0], 0.0, n[1]])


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

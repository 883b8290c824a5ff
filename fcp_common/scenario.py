"""Scenario files (config/scenarios/NAME.yaml): terrain, desired trajectory f(u), walking speed, CP plan."""
import math
import os
from dataclasses import dataclass, field
from typing import Optional

import yaml

from . import names, paths
from .errors import ConfigError
from .terrain import Terrain, terrain_from_dict

# bounds on every number of a scenario file (a bad one: ConfigError naming the key and the allowed range)
MAX_DU = 0.2                  # [m/s]
MAX_PATH_LENGTH = 1000.0      # [m] total length of the path pieces (and |u_end|, |head_u0|, CP coordinates)
MAX_TRAJECTORY_SAMPLES = 200000   # path length / trajectory_spacing
MAX_CPS = 5000                # explicit contact_points
MAX_CP_LATERAL = 2.0          # [m]
MAX_SIM_TIME = 1e7            # [s] (the bridge's duration range)
MIN_RADIUS = 0.1              # [m] an arc's radius
MAX_RADIUS = 1e4
MAX_ANGLE_DEG = 720.0         # |angle_deg| of one arc


def number(v, key: str, lo: float, hi: float, where: str, unit: str = "", low_open: bool = False) -> float:
    """v as a finite float within [lo, hi] ((lo, hi] with low_open); ConfigError naming `key` otherwise."""
    rng = f"{'(' if low_open else '['}{lo:g}, {hi:g}]" + (f" {unit}" if unit else "")
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ConfigError(f"{where}: {key} = {v!r} is not a number; allowed {rng}")
    try:
        x = float(v)
    except ValueError:
        raise ConfigError(f"{where}: {key} = {v!r} is not a number; allowed {rng}") from None
    if not math.isfinite(x) or x < lo or x > hi or (low_open and x == lo):
        raise ConfigError(f"{where}: {key} = {v!r} is out of range {rng}")
    return x


def check_path(pieces, where: str) -> list:
    """The path pieces, each {straight: length} or {arc: {radius, angle_deg[, transition]}}, checked; ConfigError
    naming the piece, its key and the allowed range (and the total length, at most MAX_PATH_LENGTH)."""
    if not isinstance(pieces, list) or not pieces:
        raise ConfigError(f"{where}: 'path' must be a non-empty list of pieces")
    out, total = [], 0.0
    for i, piece in enumerate(pieces):
        at = f"path[{i}]"
        if not (isinstance(piece, dict) and len(piece) == 1 and next(iter(piece)) in ("straight", "arc")):
            raise ConfigError(f"{where}: {at} = {piece!r} is not a path piece: use {{straight: LENGTH}} or "
                              "{arc: {radius: R, angle_deg: A, transition: T}}")
        if "straight" in piece:
            n = number(piece["straight"], f"{at}.straight", 0.0, MAX_PATH_LENGTH, where, "m", low_open=True)
            out.append({"straight": n})
            total += n
        else:
            a = piece["arc"]
            if not isinstance(a, dict) or set(a) - {"radius", "angle_deg", "transition"} or \
                    not {"radius", "angle_deg"} <= set(a):
                raise ConfigError(f"{where}: {at}.arc = {a!r}: needs radius and angle_deg (and optionally "
                                  "transition), nothing else")
            r = number(a["radius"], f"{at}.arc.radius", MIN_RADIUS, MAX_RADIUS, where, "m")
            ang = number(a["angle_deg"], f"{at}.arc.angle_deg", -MAX_ANGLE_DEG, MAX_ANGLE_DEG, where, "deg")
            if ang == 0:
                raise ConfigError(f"{where}: {at}.arc.angle_deg = 0: an arc must turn (use straight)")
            tr = number(a.get("transition", 0.0), f"{at}.arc.transition", 0.0, MAX_PATH_LENGTH, where, "m")
            if abs(math.radians(ang)) * r < tr:
                raise ConfigError(f"{where}: {at}.arc: radius {r:g} m and angle_deg {ang:g} make an arc of "
                                  f"{abs(math.radians(ang)) * r:.3f} m, shorter than its transition {tr:g} m")
            out.append({"arc": {"radius": r, "angle_deg": ang, "transition": tr}})
            total += abs(math.radians(ang)) * r
        if total > MAX_PATH_LENGTH:
            raise ConfigError(f"{where}: the path is longer than {MAX_PATH_LENGTH:g} m (at {at}); allowed at most "
                              f"{MAX_PATH_LENGTH:g} m in all")
    return out


def path_length(pieces) -> float:
    """[m] the total length of checked path pieces."""
    return sum(p["straight"] if "straight" in p else abs(math.radians(p["arc"]["angle_deg"])) * p["arc"]["radius"]
               for p in pieces)


KEYS = {"name", "description", "terrain", "path", "du", "u_end", "head_u0", "cp_lateral", "contact_points",
        "trajectory_spacing", "max_sim_time", "segments", "cp_faces"}
CP_FACES = ("avoid", "centre")       # planner: CPs moved off every inclined face | one CP onto the centre of each face


@dataclass(frozen=True)
class Scenario:
    name: str
    terrain: Terrain
    path: tuple                   # pieces: {"straight": m} | {"arc": {radius, angle_deg, transition}}
    du: float                     # delta_u of eq. 16 [m of u per s]
    u_end: float                  # f is given on [0, u_end]; the walk completes when the tail reaches it
    head_u0: float = 0.0          # u(1, 0)
    cp_lateral: Optional[float] = None      # CP distance from f; default: robot stance.foot_lateral
    contact_points: object = "auto"         # "auto" or a list of [x, y] (or [x, y, z]) world points
    trajectory_spacing: float = 0.01
    max_sim_time: Optional[float] = None    # default: time for the tail to reach u_end, plus 30 %
    description: str = ""
    cp_faces: str = "avoid"                 # CP_FACES (fcp_planner.plan)
    source: str = field(default="", compare=False)


def load_scenario(name_or_path: str) -> Scenario:
    """Load and validate a scenario by name or path; errors name the file and the bad key."""
    path = paths.scenario_yaml(name_or_path)
    if not os.path.isfile(path):
        raise ConfigError(f"scenario {name_or_path!r}: no file {path}; available: {', '.join(paths.scenario_names())}")
    try:
        with open(path) as f:
            y = yaml.safe_load(f)
    except yaml.YAMLError as e:
        raise ConfigError(f"scenario {path}: not valid YAML: {e}") from None
    if not isinstance(y, dict):
        raise ConfigError(f"scenario {path}: expected a mapping at the top level")
    bad = set(y) - KEYS
    if bad:
        raise ConfigError(f"scenario {path}: unknown keys {sorted(bad)}; allowed {sorted(KEYS)}")
    for key in ("path", "du", "u_end"):
        if key not in y:
            raise ConfigError(f"scenario {path}: missing key '{key}'")
    where = f"scenario {path}"
    du = number(y["du"], "du", 0.0, MAX_DU, where, "m/s", low_open=True)
    pieces = check_path(y["path"], where)
    length = path_length(pieces)
    u_end = number(y["u_end"], "u_end", 0.0, MAX_PATH_LENGTH, where, "m", low_open=True)
    head_u0 = number(y.get("head_u0", 0.0), "head_u0", -MAX_PATH_LENGTH, MAX_PATH_LENGTH, where, "m")
    cp_lateral = (number(y["cp_lateral"], "cp_lateral", 0.0, MAX_CP_LATERAL, where, "m", low_open=True)
                  if y.get("cp_lateral") is not None else None)
    max_sim_time = (number(y["max_sim_time"], "max_sim_time", 0.0, MAX_SIM_TIME, where, "s", low_open=True)
                    if y.get("max_sim_time") is not None else None)
    spacing = number(y.get("trajectory_spacing", 0.01), "trajectory_spacing", 0.001, 0.05, where, "m")
    if length / spacing > MAX_TRAJECTORY_SAMPLES:
        raise ConfigError(f"{where}: the path ({length:.1f} m) at trajectory_spacing = {spacing} m would be "
                          f"{length / spacing:.0f} samples; allowed at most {MAX_TRAJECTORY_SAMPLES}")
    cps = y.get("contact_points", "auto")
    if cps != "auto":
        if not (isinstance(cps, list) and all(isinstance(p, list) and len(p) in (2, 3) for p in cps)):
            raise ConfigError(f"{where}: contact_points must be 'auto' or a list of [x, y] (or [x, y, z]) points")
        if len(cps) > MAX_CPS:
            raise ConfigError(f"{where}: {len(cps)} contact_points; allowed at most {MAX_CPS}")
        cps = [[number(v, f"contact_points[{i}]", -MAX_PATH_LENGTH, MAX_PATH_LENGTH, where, "m") for v in p]
               for i, p in enumerate(cps)]
    if "segments" in y and y["segments"] is not None:
        n = number(y["segments"], "segments", names.MIN_SEGMENTS, names.MAX_SEGMENTS, where, "")
        if n != int(n):
            raise ConfigError(f"{where}: segments = {y['segments']!r} must be an integer")
    cp_faces = y.get("cp_faces", "avoid")
    if cp_faces not in CP_FACES:
        raise ConfigError(f"{where}: cp_faces = {cp_faces!r}: allowed {' | '.join(CP_FACES)}")
    try:
        terrain = terrain_from_dict(y.get("terrain"))
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    return Scenario(
        name=str(y.get("name", os.path.splitext(os.path.basename(path))[0])), terrain=terrain,
        path=tuple(pieces), du=du, u_end=u_end, head_u0=head_u0, cp_lateral=cp_lateral,
        contact_points=cps, trajectory_spacing=spacing, max_sim_time=max_sim_time,
        description=str(y.get("description", "")), cp_faces=cp_faces, source=path)

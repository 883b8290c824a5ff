"""Scenario files (config/scenarios/NAME.yaml): terrain, desired trajectory f(u), walking speed, CP plan."""
import os
from dataclasses import dataclass, field
from typing import Optional

import yaml

from . import paths
from .errors import ConfigError
from .terrain import Terrain, terrain_from_dict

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
    du = float(y["du"])
    if not (0.0 < du <= 0.2):
        raise ConfigError(f"scenario {path}: du = {du} is out of range (0, 0.2] m/s")
    u_end = float(y["u_end"])
    if not u_end > 0:
        raise ConfigError(f"scenario {path}: u_end = {u_end} must be > 0")
    if not isinstance(y["path"], list) or not y["path"]:
        raise ConfigError(f"scenario {path}: 'path' must be a non-empty list of pieces")
    cps = y.get("contact_points", "auto")
    if cps != "auto" and not (isinstance(cps, list) and all(len(p) in (2, 3) for p in cps)):
        raise ConfigError(f"scenario {path}: contact_points must be 'auto' or a list of [x, y] points")
    spacing = float(y.get("trajectory_spacing", 0.01))
    if not (0.001 <= spacing <= 0.05):
        raise ConfigError(f"scenario {path}: trajectory_spacing = {spacing} out of range [0.001, 0.05] m")
    cp_faces = str(y.get("cp_faces", "avoid"))
    if cp_faces not in CP_FACES:
        raise ConfigError(f"scenario {path}: cp_faces = {cp_faces!r}: allowed {' | '.join(CP_FACES)}")
    try:
        terrain = terrain_from_dict(y.get("terrain"))
    except ConfigError as e:
        raise ConfigError(f"scenario {path}: {e}") from None
    return Scenario(
        name=str(y.get("name", os.path.splitext(os.path.basename(path))[0])), terrain=terrain,
        path=tuple(y["path"]), du=du, u_end=u_end, head_u0=float(y.get("head_u0", 0.0)),
        cp_lateral=(float(y["cp_lateral"]) if y.get("cp_lateral") is not None else None),
        contact_points=cps, trajectory_spacing=spacing,
        max_sim_time=(float(y["max_sim_time"]) if y.get("max_sim_time") is not None else None),
        description=str(y.get("description", "")), cp_faces=cp_faces, source=path)

"""The robot description: one dataclass loaded from config/robot.yaml, used by the core, the bridge and the planner."""
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np
import yaml

from . import names, paths
from .errors import ConfigError
from .schedule import SPACINGS


@dataclass(frozen=True)
class LegGeometry:
    hip_y: float
    coxa: float
    femur: float
    tibia: float
    link_masses: Tuple[float, float, float]
    foot_radius: float
    limits: Tuple[Tuple[float, float], ...]
    knee_up: bool = True


@dataclass(frozen=True)
class Reach:
    reach_x: float
    lateral_min: float
    lateral_max: float
    z_min: float
    z_max: float
    knee_margin: float


@dataclass(frozen=True)
class GaitParams:
    p_up: Tuple[float, float, float]
    swing_speed: float
    clearance: float
    p_up_tolerance: float
    touch_force: float
    press_depth: float
    landing_zone: float
    landing_speed: float
    forward_reference: str = "level"   # eq. 27-31: the neighbour body held still rolled level / at its present posture
    head_perception: str = "registered"   # the head's stance CP frames: perceived CPs registered to its foot / as seen
    stance_ramp: float = 0.05          # [s] a new stance foot's command reaches x_4* (eq. 18) over this time
    desired_direction: str = "chain"   # eq. 19's d: turned so that the chain's joints meet / f's tangent
    chain_turn_weight: float = 0.03    # `chain`: the weight of the turns against the joints' gaps (least squares)
    body_spacing: str = "fit"          # eq. 15-16's u(s, t): bodies behind the head spaced so that the joints meet
                                       # along f / one pitch of arc length apart (eq. 16); fcp_common.schedule


STANCE_RAMP_MAX = 1.0                  # [s] gait.stance_ramp's upper bound (a stance lasts several seconds)
CHAIN_TURN_WEIGHT_MAX = 10.0           # gait.chain_turn_weight's upper bound (at 10 the joints hardly close)
# the gait parameters that take a word, and the words allowed
GAIT_CHOICES = {"forward_reference": ("level", "present"), "head_perception": ("registered", "absolute"),
                "desired_direction": ("chain", "tangent"), "body_spacing": SPACINGS}


@dataclass(frozen=True)
class PerceptionParams:
    """Assumption 5: segments 1 and 2 see the next `cps_per_leg` CPs on each head leg's side beyond the CP that
    leg holds or last held, within `range` [m] of the perceiving body's centre."""
    cps_per_leg: int = 3
    range: float = 2.0


@dataclass(frozen=True)
class Robot:
    """Geometry, masses and servo parameters of the segmented robot (SI units)."""
    segments: int
    segment_pitch: float
    body_size: Tuple[float, float, float]
    body_mass: float
    link_mass: float
    yaw_limit: float
    pitch_limit: float
    leg: LegGeometry
    max_torque: float
    position_gain: float
    velocity_gain: float
    max_velocity: float
    foot_friction: float
    foot_pad_stiffness: float
    foot_pad_damping: float
    ground_friction: float
    body_height: float
    foot_lateral: float
    reach: Reach
    gait: GaitParams
    spring_distance: float
    spring_stiffness: float
    spring_max_force: float
    imu_position: Tuple[float, float, float]
    perception: PerceptionParams = PerceptionParams()
    source: str = field(default="", compare=False)

    # -- derived quantities -------------------------------------------------------------------------------
    def hip(self, side: str) -> np.ndarray:
        """(3,) hip (coxa yaw axis) position of leg `side` in Sigma_{B_s}."""
        return np.array([0.0, self.leg.hip_y * side_sign(side), 0.0])

    def p_up(self, side: str) -> np.ndarray:
        """(3,) P_up of leg `side` in Sigma_{B_s} (mode 1/2 target of the FCP automaton)."""
        x, y, z = self.gait.p_up
        return np.array([x, abs(y) * side_sign(side), z])

    def segment_mass(self, s: int) -> float:
        """Total mass of segment s: body + legs + intersegment link (the head has no link; its body carries it)."""
        return self.body_mass + self.link_mass + 2 * sum(self.leg.link_masses)

    def with_segments(self, n: int) -> "Robot":
        check_segments(n)
        return Robot(**{**self.__dict__, "segments": n})


def side_sign(side: str) -> float:
    """+1 for the left leg (y > 0), -1 for the right leg."""
    if side == "L":
        return 1.0
    if side == "R":
        return -1.0
    raise ValueError(f"leg side must be 'R' or 'L', got {side!r}")


def check_segments(n: int) -> None:
    if not (names.MIN_SEGMENTS <= int(n) <= names.MAX_SEGMENTS):
        raise ConfigError(f"segments (num_segments) = {n} is out of range: allowed "
                          f"{names.MIN_SEGMENTS} .. {names.MAX_SEGMENTS}")


def _perception(d: dict) -> PerceptionParams:
    n = d.get("cps_per_leg", PerceptionParams.cps_per_leg)
    if not (isinstance(n, int) and 2 <= n <= 3):
        raise ConfigError(f"perception.cps_per_leg = {n!r}: allowed 2 .. 3 (at least two CPs ahead of each head leg, "
                          "assumption 5; at most 6 in all)")
    r = d.get("range", PerceptionParams.range)
    if not (isinstance(r, (int, float)) and 0.5 <= float(r) <= 10.0):
        raise ConfigError(f"perception.range = {r!r}: allowed 0.5 .. 10.0 m")
    unknown = set(d) - {"cps_per_leg", "range"}
    if unknown:
        raise ConfigError(f"perception: unknown keys {sorted(unknown)}; allowed cps_per_leg, range")
    return PerceptionParams(cps_per_leg=n, range=float(r))


def _non_finite(obj, prefix: str = "") -> Optional[tuple]:
    """(field path, value) of the first non-finite number in a (nested) dataclass of the description, or None."""
    import dataclasses
    import math
    if isinstance(obj, bool):
        return None
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (prefix, obj)
    if isinstance(obj, (tuple, list)):
        for i, v in enumerate(obj):
            r = _non_finite(v, f"{prefix}[{i}]")
            if r:
                return r
        return None
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            r = _non_finite(getattr(obj, f.name), f"{prefix}.{f.name}" if prefix else f.name)
            if r:
                return r
    return None


def _choice(v, key: str, allowed) -> str:
    if v not in allowed:
        raise ConfigError(f"gait.{key} = {v!r}: allowed {' or '.join(repr(a) for a in allowed)}")
    return v


def _positive(d: dict, key: str, where: str) -> float:
    try:
        v = float(d[key])
    except KeyError:
        raise ConfigError(f"{where}.{key} is missing") from None
    if not v > 0:
        raise ConfigError(f"{where}.{key} = {v} must be > 0")
    return v


def load_robot(path: str = None, segments: int = None) -> Robot:
    """Load the robot description from YAML (default config/robot.yaml); `segments` overrides the file."""
    path = path or paths.robot_yaml()
    try:
        with open(path) as f:
            y = yaml.safe_load(f)
    except OSError as e:
        raise ConfigError(f"robot file {path}: {e.strerror or e}") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"robot file {path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(y, dict):
        raise ConfigError(f"robot file {path}: expected a mapping of the robot's description, got {type(y).__name__}")
    try:
        leg = y["leg"]
        lim = tuple(tuple(float(a) for a in pair) for pair in leg["limits"])
        robot = Robot(
            segments=int(segments if segments is not None else y["segments"]),
            segment_pitch=_positive(y, "segment_pitch", "robot"),
            body_size=(float(y["body"]["length"]), float(y["body"]["width"]), float(y["body"]["height"])),
            body_mass=_positive(y["body"], "mass", "body"),
            link_mass=_positive(y["intersegment"], "link_mass", "intersegment"),
            yaw_limit=_positive(y["intersegment"], "yaw_limit", "intersegment"),
            pitch_limit=_positive(y["intersegment"], "pitch_limit", "intersegment"),
            leg=LegGeometry(hip_y=float(leg["hip_y"]), coxa=_positive(leg, "coxa", "leg"),
                            femur=_positive(leg, "femur", "leg"), tibia=_positive(leg, "tibia", "leg"),
                            link_masses=tuple(float(m) for m in leg["link_masses"]),
                            foot_radius=_positive(leg, "foot_radius", "leg"), limits=lim,
                            knee_up=(leg.get("knee", "up") == "up")),
            max_torque=_positive(y["servo"], "max_torque", "servo"),
            position_gain=_positive(y["servo"], "position_gain", "servo"),
            velocity_gain=float(y["servo"]["velocity_gain"]),
            max_velocity=_positive(y["servo"], "max_velocity", "servo"),
            foot_friction=_positive(y["friction"], "foot", "friction"),
            foot_pad_stiffness=float(y.get("foot_pad", {}).get("stiffness", 0.0)),
            foot_pad_damping=float(y.get("foot_pad", {}).get("damping", 0.0)),
            ground_friction=_positive(y["friction"], "ground", "friction"),
            body_height=_positive(y["stance"], "body_height", "stance"),
            foot_lateral=_positive(y["stance"], "foot_lateral", "stance"),
            reach=Reach(**{k: float(v) for k, v in y["reach"].items()}),
            gait=GaitParams(p_up=tuple(float(a) for a in y["gait"]["p_up"]),
                            **{k: (_choice(v, k, GAIT_CHOICES[k]) if k in GAIT_CHOICES else float(v))
                               for k, v in y["gait"].items() if k != "p_up"}),
            spring_distance=_positive(y["virtual_spring"], "distance", "virtual_spring"),
            spring_stiffness=_positive(y["virtual_spring"], "stiffness", "virtual_spring"),
            spring_max_force=_positive(y["virtual_spring"], "max_force", "virtual_spring"),
            imu_position=tuple(float(a) for a in y["imu"]["position"]),
            perception=_perception(y.get("perception", {})),
            source=path,
        )
    except KeyError as e:
        raise ConfigError(f"{path}: missing key {e}") from None
    except (TypeError, ValueError) as e:
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(f"{path}: a value has the wrong type or form ({e})") from None
    if not 0.0 <= robot.gait.stance_ramp <= STANCE_RAMP_MAX:
        raise ConfigError(f"{path}: gait.stance_ramp = {robot.gait.stance_ramp} is out of range: allowed 0 .. "
                          f"{STANCE_RAMP_MAX} s")
    if not 0.0 < robot.gait.chain_turn_weight <= CHAIN_TURN_WEIGHT_MAX:
        raise ConfigError(f"{path}: gait.chain_turn_weight = {robot.gait.chain_turn_weight} is out of range: allowed "
                          f"0 < weight <= {CHAIN_TURN_WEIGHT_MAX}")
    check_segments(robot.segments)
    bad = _non_finite(robot)
    if bad:
        raise ConfigError(f"robot file {path}: {bad[0]} = {bad[1]} is not a finite number")
    if len(robot.leg.limits) != 3 or any(lo >= hi for lo, hi in robot.leg.limits):
        raise ConfigError("leg.limits must be three [low, high] pairs with low < high")
    return robot

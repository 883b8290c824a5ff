"""What a node checks before it trusts a message of the walk (issue 12, "no input is trusted blindly"): pure
functions, no ROS. Each check raises :class:`Rejected` with the reason; :class:`RejectCounter` counts the
rejections per topic and rate-limits their warnings. The nodes (fcp_segment.node, fcp_sim_bridge.node) call these
before a message can reach a buffer, so that a bad message never overwrites a good one of the same tick.

The rules:
- ticks: a message for a tick that is already answered (or applied), a second message for a tick already held,
  or one more than ``MAX_TICKS_AHEAD`` ticks ahead of the tick being worked on is rejected (the first message of a
  tick wins: this rclpy gives no publisher identity per message);
- every float must be finite; sizes must be the topic's layout;
- frames: unit quaternions (within ``QUAT_TOLERANCE``), translations within ``MAX_FRAME_DISTANCE`` of the body;
- gait: modes 1..4, CP index -1 (not in stance) or 1..number of planned CPs;
- joint commands: every target within the joint's limits of the robot description (``LIMIT_TOLERANCE``).
"""
import math
import time
from typing import Callable, Dict, Iterable, Mapping, Optional, Tuple

import numpy as np

from .names import MODES

MAX_TICKS_AHEAD = 20          # a lockstep message more ticks ahead than this is implausible (neighbours: <= 2)
MAX_FRAME_DISTANCE = 3.0      # [m] a foot or a neighbour body this far from a body cannot be (legs reach < 1 m)
MAX_PERCEPTION_DISTANCE = 10.0  # [m] a perceived CP (the sensor's range is 2 m)
QUAT_TOLERANCE = 1e-3         # | |q| - 1 | of a pose's quaternion
LIMIT_TOLERANCE = 1e-6        # [rad] a joint target this far outside its limits is out of range
MAX_FORCE = 1e6               # [N] a contact force
WARN_PERIOD = 5.0             # [s wall] between two warnings of one topic (the count says how many in between)


class Rejected(ValueError):
    """A message that must not be used; the text says why."""


def check_tick(tick: int, lowest: Optional[int], highest: Optional[int], held: Iterable[int] = ()) -> None:
    """A message of `tick` is usable when lowest <= tick <= highest (None: unbounded) and no message of that tick
    is held yet (`held`: the ticks buffered)."""
    if lowest is not None and tick < lowest:
        raise Rejected(f"tick {tick} is already answered (working on {lowest})")
    if highest is not None and tick > highest:
        raise Rejected(f"tick {tick} is implausibly far ahead (at most {highest})")
    if tick in held:
        raise Rejected(f"a second message for tick {tick} (the first one is kept)")


def check_finite(values, what: str = "values") -> np.ndarray:
    """The values as a float array; Rejected when one is not finite."""
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise Rejected(f"non-finite {what}: {a.ravel()[~np.isfinite(a.ravel())][:3].tolist()}")
    return a


def check_size(n: int, expected: int, what: str) -> None:
    if n != expected:
        raise Rejected(f"{n} {what}, expected {expected}")


def check_quaternion(q, what: str = "quaternion") -> np.ndarray:
    """A finite unit quaternion (x, y, z, w)."""
    a = check_finite(q, what)
    n = float(np.linalg.norm(a))
    if abs(n - 1.0) > QUAT_TOLERANCE:
        raise Rejected(f"{what} of norm {n:.6g} is not a unit quaternion")
    return a


def _unit_quaternions(qs: np.ndarray) -> bool:
    """Every row of qs (n, 4) finite and a unit quaternion, with a margin: True only where check_quaternion accepts
    each row (a row within 1e-12 of the tolerance is left to it)."""
    if not np.isfinite(qs).all():
        return False
    return bool((np.abs(np.sqrt(np.einsum("ij,ij->i", qs, qs)) - 1.0) <= QUAT_TOLERANCE - 1e-12).all())


def check_poses(positions, quaternions, max_distance: float = MAX_FRAME_DISTANCE, what: str = "pose") -> None:
    """Poses in a body frame: finite, unit quaternions, translations within max_distance [m]."""
    p = check_finite(positions, f"{what} position").reshape(-1, 3)
    qs = np.asarray(quaternions, dtype=float).reshape(-1, 4)
    if not _unit_quaternions(qs):                 # find the first bad one for the message
        for i, q in enumerate(qs):
            check_quaternion(q, f"{what} {i} orientation")
    d = np.linalg.norm(p, axis=1) if len(p) else np.zeros(0)
    if len(d) and float(d.max()) > max_distance:
        raise Rejected(f"{what} {int(d.argmax())} is {float(d.max()):.3g} m away (at most {max_distance:g} m)")


def check_frames(positions, quaternions) -> None:
    """/segN/frames: three poses (right foot, left foot, forward body) in the body frame."""
    check_size(len(np.asarray(positions).reshape(-1, 3)), 3, "poses")
    check_poses(positions, quaternions, MAX_FRAME_DISTANCE, "frame")


def check_gait(gait, n_cps: Optional[int] = None) -> None:
    """A gait (on /segN/frames) [mode_R, cp_R, mode_L, cp_L]: modes 1..4; CP -1 or 1..n_cps."""
    g = list(gait)
    check_size(len(g), 4, "gait values")
    for side, mode, cp in (("R", g[0], g[1]), ("L", g[2], g[3])):
        if int(mode) not in MODES:
            raise Rejected(f"mode_{side} = {mode} is not one of {MODES}")
        if int(cp) != -1 and (int(cp) < 1 or (n_cps is not None and int(cp) > n_cps)):
            raise Rejected(f"cp_{side} = {cp} is not -1 or a planned CP 1 .. {n_cps}")


def check_targets(targets: Mapping[str, float], limits: Mapping[str, Tuple[float, float]]) -> None:
    """Joint targets {name: rad}: finite and within each joint's [low, high] (± LIMIT_TOLERANCE)."""
    for name, q in targets.items():
        if not math.isfinite(q):
            raise Rejected(f"non-finite target {q} for {name}")
        lim = limits.get(name)
        if lim is not None and not (lim[0] - LIMIT_TOLERANCE <= q <= lim[1] + LIMIT_TOLERANCE):
            raise Rejected(f"target {q:.6g} rad for {name} is outside its limits [{lim[0]:g}, {lim[1]:g}]")


def check_forces(forces, n: int = 2) -> None:
    """The foot contacts of /segN/joint_states: n finite forces within ±MAX_FORCE [N]."""
    f = check_finite(forces, "force")
    check_size(len(f.ravel()), n, "forces")
    if len(f) and float(np.abs(f).max()) > MAX_FORCE:
        raise Rejected(f"force {float(np.abs(f).max()):.3g} N is implausible (at most {MAX_FORCE:g} N)")


def check_perception(points: Mapping[int, np.ndarray], n_cps: Optional[int] = None) -> None:
    """/seg1|2/perception {CP index: position in the body frame}: indices 1..n_cps, finite positions within
    MAX_PERCEPTION_DISTANCE."""
    for i, p in points.items():
        if i < 1 or (n_cps is not None and i > n_cps):
            raise Rejected(f"perceived CP index {i} is not a planned CP 1 .. {n_cps}")
        a = check_finite(p, f"position of C_{i}")
        if float(np.linalg.norm(a)) > MAX_PERCEPTION_DISTANCE:
            raise Rejected(f"perceived C_{i} is {float(np.linalg.norm(a)):.3g} m away")


class RejectCounter:
    """Rejections per topic and their rate-limited warnings: reject() counts one and returns the warning text when
    one is due (the first of a topic, then at most one every `period` s), else None."""

    def __init__(self, period: float = WARN_PERIOD, clock: Callable[[], float] = time.monotonic):
        self.period = period
        self.clock = clock
        self.counts: Dict[str, int] = {}
        self._last_warn: Dict[str, float] = {}
        self._since_warn: Dict[str, int] = {}
        self.changed = False

    def reject(self, topic: str, reason: str) -> Optional[str]:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self._since_warn[topic] = self._since_warn.get(topic, 0) + 1
        self.changed = True
        now = self.clock()
        last = self._last_warn.get(topic)
        if last is not None and now - last < self.period:
            return None
        n = self._since_warn.pop(topic)
        self._last_warn[topic] = now
        more = f" ({n} rejected since the last warning, {self.counts[topic]} in all)" if n > 1 else \
            f" ({self.counts[topic]} rejected on this topic)"
        return f"{topic}: message rejected: {reason}{more}"

    def total(self) -> int:
        return sum(self.counts.values())


def merge_counts(per_node: Mapping[str, Mapping[str, int]]) -> Dict[str, int]:
    """{topic: rejections summed over the nodes} of {node: {topic: n}}, topics sorted, zeros left out."""
    out: Dict[str, int] = {}
    for counts in per_node.values():
        for t, n in counts.items():
            out[t] = out.get(t, 0) + int(n)
    return {t: out[t] for t in sorted(out) if out[t]}


# --- the graph: topics with exactly one publisher --------------------------------------------------------------
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"     # how the graph lists a writer whose participant it has not matched yet


def find_intruders(publishers: Mapping[str, Iterable[Tuple[str, str]]], expected: Mapping[str, str],
                   namespace: str = "/", restarting: Iterable[str] = (), unnamed_pending: Iterable[str] = ()) -> list:
    """[(topic, node)] of the publishers that must not be there: on a topic of `expected` ({topic: the one node
    that may publish it}), every publisher node other than the expected one (in `namespace`), and a second
    publisher of the expected name. `publishers`: {topic: [(node namespace, node name)]} as the graph lists them.
    On the topics `restarting` (those of a segment the launcher has just restarted) a second publisher of the
    expected name and a not yet named one are the old and the new process, not intruders. On the topics
    `unnamed_pending` a publisher the graph does not name yet (UNKNOWN_NODE) is not judged until it is named."""
    out = []
    excused = set(restarting) | set(unnamed_pending)
    restarting = set(restarting)
    for topic, nodes in publishers.items():
        want = expected.get(topic)
        if want is None:
            continue
        own = 0
        for ns, name in nodes:
            full = (ns.rstrip("/") or "") + "/" + name
            if topic in excused and name == UNKNOWN_NODE:
                continue
            if name == want and (ns or "/") == namespace:
                own += 1
                if own == 1 or topic in restarting:
                    continue
                out.append((topic, f"{full} (a second publisher of that name)"))
            else:
                out.append((topic, full))
    return out


def other_walk_nodes(nodes: Iterable[Tuple[str, str]], namespace: str, names_of_a_walk: Iterable[str],
                     own: Mapping[str, int]) -> list:
    """The nodes of another walk present on the graph: in `namespace`, named like one of a walk's nodes, more of
    them than this process has itself (`own`: {name: how many of this process})."""
    want = set(names_of_a_walk)
    count: Dict[str, int] = {}
    for name, ns in nodes:
        if name in want and (ns or "/") == namespace:
            count[name] = count.get(name, 0) + 1
    return sorted(n for n, c in count.items() if c > own.get(n, 0))

"""The desired direction of a body on f (eq. 19's d): the tangent, or the direction that lets a chain of bodies
on f meet at its joints.

Eq. 17 puts the centre of every desired body B_s* on f at u(s, t), and eq. 19 its x axis along f's tangent there.
A real chain cannot take those postures where f's curvature changes: two bodies tangent to f at centres one
pitch L apart have their joint points (L/2 ahead of the rear body's centre, L/2 behind the forward body's) a
distance L^3 kappa' / 12 apart across f (kappa' = d kappa / du; 9 mm on the 0.5 m clothoids of `flat_curve`,
L = 0.40 m), and at a step of the curvature (where f ends inside a bend and goes on straight) more. The legs of
neighbouring segments then push the bodies towards postures the joints cannot reach together, and the new stance
feet slide by the difference (README, "Bodies that fit the chain").

`chain_turns` keeps eq. 17's centres on f and turns the bodies in plan view so that the gaps close: a body turned
by the small angle a (about the vertical) moves its front joint point by a L/2 and its rear one by -a L/2 across
f, so the gap g at the joint between body k and the body k + 1 behind it (the forward body's rear joint point
minus the rear body's front joint point, across f) closes when a_k + a_{k+1} = 2 g / L. These are S - 1
conditions on S turns; the turns solve them in the least-squares sense with `weight` * sum a^2 added, which picks
the smallest turns among those that close the joints (weight -> 0) and damps the alternating turns a step of
kappa' would otherwise set off along the whole chain (the closing of one joint undoes its neighbour's). A body's
turn depends on the gaps along the chain, not only on its own joints': each segment solves the chain's system
itself, from f and the bodies' u(s, t) alone (fcp_common.schedule, plan data and t), over the `CHAIN_WINDOW`
bodies on either side of its own (the influence of a gap falls by (1 + weight / 2 - sqrt(weight + weight^2 / 4))
per body: 0.84 for weight 0.03, 0.12 over the window).

`chain_tilts` does the same for the gaps' vertical part (where f's slope changes: the stairs), with the bodies
tilted about their horizontal y axes (a tilt v moves the front joint point by v L/2 along the body's vertical
normal). Closed with eq. 16's spacing, the S = 10 `stairs_faces` walk fell; with the bodies spaced to fit the chain
(fcp_common.schedule) it cut the stairs' stance slip from 22.0 to 3.4 mm and stairs_faces' from 41.9 to 7.6 mm
(README, "Bodies that fit the chain"). On a straight line and on an arc (where the gap lies along f, not across
it) the direction is the tangent; on flat ground the vertical part is exactly zero, so a flat walk's directions
are the plan-view closure's bit for bit; on a path straight in plan view (the stairs) nothing turns about the
vertical: the direction stays in f's vertical plane.
"""
import math

import numpy as np

from fcp_common.schedule import GAP_TINY, joint_gaps
from fcp_common.trajectory import Trajectory

CHAIN_WINDOW = 12       # bodies on either side of a segment's own that its system includes (S <= 13: the whole chain)


def _side(t: np.ndarray) -> np.ndarray:
    """(3,) e_z x t normalised (a body's horizontal y axis when its x axis is t), or zeros for a vertical t."""
    x, y = float(t[0]), float(t[1])
    n = math.hypot(x, y)
    return np.array([-y / n, x / n, 0.0]) if n >= GAP_TINY else np.zeros(3)


def _closing(g: np.ndarray, pitch: float, weight: float) -> np.ndarray:
    """(n,) turns [rad] of n bodies that close the n - 1 joint gaps g [m] (each along the direction a turn moves the
    joint points) in the least-squares sense with weight * sum a^2 (module docstring); zeros (exactly) where every
    gap is zero."""
    n = len(g) + 1
    if not g.any():
        return np.zeros(n)
    b = 2.0 * g / pitch
    # the normal equations (A^T A + weight I) a = A^T b of A a = b, A's row k having ones at k and k + 1:
    # A^T A is tridiagonal, 1 2 ... 2 1 on its diagonal and ones beside it
    M = np.diag(np.full(n, 2.0 + weight)) + np.eye(n, k=1) + np.eye(n, k=-1)
    M[0, 0] = M[-1, -1] = 1.0 + weight
    rhs = np.zeros(n)
    rhs[:-1] += b
    rhs[1:] += b
    return np.linalg.solve(M, rhs)


def gaps_across(gaps: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """(n - 1,) joint_gaps across f: along the horizontal normal of the two bodies' mean direction (0 below
    GAP_TINY)."""
    norm = np.hypot(mean[:, 0], mean[:, 1])
    g = (gaps[:, 1] * mean[:, 0] - gaps[:, 0] * mean[:, 1]) / np.where(norm >= GAP_TINY, norm, 1.0)
    g[(norm < GAP_TINY) | (np.abs(g) < GAP_TINY)] = 0.0
    return g


def gaps_up(gaps: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """(n - 1,) joint_gaps along the vertical normal of the two bodies' mean direction m, (e_z - m_z m) / |...|
    (0 below GAP_TINY, and where m is vertical)."""
    m = mean / np.linalg.norm(mean, axis=1)[:, None]
    horizontal = np.hypot(m[:, 0], m[:, 1])                  # |e_z - m_z m|
    up_dot = gaps[:, 2] - m[:, 2] * np.einsum("ij,ij->i", gaps, m)
    g = up_dot / np.where(horizontal >= GAP_TINY, horizontal, 1.0)
    g[(horizontal < GAP_TINY) | (np.abs(g) < GAP_TINY)] = 0.0
    return g


def chain_turns(traj: Trajectory, us, pitch: float, weight: float) -> np.ndarray:
    """(n,) plan-view turns [rad] of the n bodies centred on f at `us` (foremost first), counted
    about the vertical from each body's tangent, that close the joints' gaps across f (module docstring); zeros
    (exactly) where no gap is as large as GAP_TINY. weight > 0."""
    if len(us) < 2:
        return np.zeros(len(us))
    return _closing(gaps_across(*joint_gaps(traj, us, pitch)), pitch, weight)


def chain_tilts(traj: Trajectory, us, pitch: float, weight: float) -> np.ndarray:
    """(n,) tilts [rad] of the n bodies centred on f at `us` (foremost first), counted about each body's horizontal
    y axis from its tangent (positive: nose up), that close the joints' vertical gaps (module docstring); zeros
    (exactly) on flat ground and wherever no gap is as large as GAP_TINY. weight > 0."""
    if len(us) < 2:
        return np.zeros(len(us))
    return _closing(gaps_up(*joint_gaps(traj, us, pitch)), pitch, weight)


def chain_direction(traj: Trajectory, u: float, pitch: float, s: int, S: int, weight: float,
                    us_all=None) -> np.ndarray:
    """(3,) unit: the direction of segment s (1 = head) of S, its centre on f at u, in a chain on f whose joints
    meet (chain_turns and chain_tilts over the CHAIN_WINDOW bodies either side of s); the bodies' centres at
    `us_all` ((S,), u(n, t) of every segment: fcp_common.schedule), or one `pitch` apart along f when it is None."""
    first, last = max(1, s - CHAIN_WINDOW), min(S, s + CHAIN_WINDOW)
    if us_all is None:
        us = [u + (s - k) * pitch for k in range(first, last + 1)]
    else:
        us = np.asarray(us_all, dtype=float)[first - 1:last]
    t = traj.tangent(u)
    if len(us) < 2:
        return t
    gaps, mean = joint_gaps(traj, us, pitch)
    a = _closing(gaps_across(gaps, mean), pitch, weight)[s - first]
    v = _closing(gaps_up(gaps, mean), pitch, weight)[s - first]
    if a == 0.0 and v == 0.0:
        return t
    side = _side(t)
    if not side.any():
        return t                                              # f vertical: no horizontal axis to turn about
    d = t + a * side                                          # turned by a (small) about the vertical
    if v != 0.0:
        h = math.hypot(float(t[0]), float(t[1]))
        d = d + v * np.array([-t[2] * t[0] / h, -t[2] * t[1] / h, h])     # tilted by v: (e_z - t_z t) / h
    return d / np.linalg.norm(d)


def desired_direction(mode: str, traj: Trajectory, u: float, pitch: float, s: int, S: int,
                      weight: float, us_all=None) -> np.ndarray:
    """Eq. 19's desired direction of segment s (1 = head) of S at u: `tangent` (the paper's, f's tangent) or
    `chain` (chain_direction with the turn weight `weight`, gait.chain_turn_weight, the bodies at `us_all`)."""
    if mode == "tangent":
        return traj.tangent(u)
    return chain_direction(traj, u, pitch, s, S, weight, us_all)

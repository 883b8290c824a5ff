"""The desired direction of a body on f (eq. 19's d): the tangent, or the direction that lets a chain of bodies
on f meet at its joints.

Eq. 17 puts the centre of every desired body B_s* on f at u(s, t), and eq. 19 its x axis along f's tangent there.
A real chain cannot take those postures where f's curvature changes: two bodies tangent to f at centres one
pitch L apart have their joint points (L/2 ahead of the rear body's centre, L/2 behind the forward body's) a
distance L^3 kappa' / 12 apart across f (kappa' = d kappa / du; 9 mm on the 0.5 m clothoids of `flat_curve`,
L = 0.40 m), and at a step of the curvature (where f ends inside a bend and goes on straight) more. The legs of
neighbouring segments then push the bodies towards postures the joints cannot reach together, and the new stance
feet slide by the difference (README, "Bodies that fit the chain").

`chain_direction` keeps eq. 17's centres on f and turns each body's direction so that the gaps close: a body
turned by the small rotation w moves its front joint point by w x (L/2) t and its rear one by -w x (L/2) t, so
that, all bodies turning alike, the gap g at a joint (the forward body's rear joint point minus the rear body's
front joint point, across f) closes when w x t = g / L. Each body takes the mean of the gaps at the joints it
has (one for the head and for the tail), measured between bodies tangent to f at u - L, u and u + L: a function
of f, u and L alone, which every segment computes for itself. Only the plan-view part is closed (the gap along
the body's horizontal y axis, by a turn about the vertical): f's bends. The vertical part (where f's slope changes
on stairs) is left to the tangent: closed as well, the S = 10 `stairs_faces` walk fell (README, "Bodies that fit
the chain"). On a straight line, on an arc (where the gap lies along f, not across it) and on a path straight in
plan view (the stairs) the direction is the tangent, bit for bit on the last.
"""
import numpy as np

from fcp_common.trajectory import Trajectory

_TINY = 1e-12           # [m] a gap across f below this is none (a straight f stays exact)


def joint_gap(traj: Trajectory, u_rear: float, pitch: float) -> np.ndarray:
    """(3,) The forward body's rear joint point minus the rear body's front joint point, for two bodies tangent to
    f at u_rear and u_rear + pitch (their centres on f), the joints half a pitch from each centre."""
    u_fwd = u_rear + pitch
    rear_front = traj.position(u_rear) + 0.5 * pitch * traj.tangent(u_rear)
    fwd_rear = traj.position(u_fwd) - 0.5 * pitch * traj.tangent(u_fwd)
    return fwd_rear - rear_front


def chain_direction(traj: Trajectory, u: float, pitch: float, has_front: bool, has_rear: bool) -> np.ndarray:
    """(3,) unit: the direction of the body at u of a chain on f at spacing `pitch` (module docstring).
    has_front: a body ahead (every segment but the head); has_rear: a body behind (every segment but the tail)."""
    t = traj.tangent(u)
    gaps = []
    if has_front:
        gaps.append(joint_gap(traj, u, pitch))
    if has_rear:
        gaps.append(joint_gap(traj, u - pitch, pitch))
    if not gaps:
        return t
    g = sum(gaps) / len(gaps)
    side = np.array([-t[1], t[0], 0.0])                      # e_z x t: the body's y axis (no roll), horizontal
    n = float(np.linalg.norm(side))
    if n < _TINY:
        return t                                              # f vertical: no plan-view direction
    side = side / n
    g_side = float(g @ side)                                  # across f in plan view: what a turn about z closes
    if abs(g_side) < _TINY:
        return t
    d = t + (g_side / pitch) * side                           # w x t = g / L
    return d / np.linalg.norm(d)


def desired_direction(mode: str, traj: Trajectory, u: float, pitch: float, s: int, S: int) -> np.ndarray:
    """Eq. 19's desired direction of segment s (1 = head) of S at u: `tangent` (the paper's, f's tangent) or
    `chain` (chain_direction)."""
    if mode == "tangent":
        return traj.tangent(u)
    return chain_direction(traj, u, pitch, has_front=s > 1, has_rear=s < S)

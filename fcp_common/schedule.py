"""u(s, t) (eq. 15-16): where on f the desired body of each segment is at time t.

Eq. 16, the paper's example for bodies that move "on the trajectory at constant speed delta_u", is
u(s, t) = u(s, 0) + t delta_u: the desired bodies' centres stay one pitch L apart in arc length along f. A chain of
rigid bodies cannot take those positions on a bend: its joints are points L/2 ahead of and behind each body's
centre, and bodies tangent to f at centres L apart in arc length on a circle of radius R have the rear body's
front joint point and the forward body's rear joint point L^3 / (12 R^2) apart along f (the arc is longer than its
chords; 3.7 mm at R = 1.2 m, L = 0.40 m), so a chain of S bodies on a bend asks for up to (S - 1) times that more
length than it has. Every segment's stance legs (eq. 18) push its body towards its B_s*, the joints hold the
bodies together, and the difference goes into the feet: the chain's front lagged its schedule and its rear ran
ahead, and the new stance feet slid (README, "Bodies spaced to fit the chain").

Eq. 15 leaves u(s, t) open. `fit` (gait.body_spacing) keeps the head on eq. 16 and moves each body behind it along
f until its front joint point meets its forward body's rear joint point along the two bodies' mean tangent:
u(s, t) = eq. 16's + the sum of the gaps of the joints ahead of it. A segment computes it from f, the plan's
u(n, 0), delta_u and t, as it computes eq. 16 (no message, no measurement). Where f is straight every gap is zero
and the values are eq. 16's bit for bit. `arc` is eq. 16 as printed.
"""
import numpy as np

from .trajectory import Trajectory

SPACINGS = ("fit", "arc")
FIT_PASSES = 2          # each pass closes the gaps the one before left, to ~1/70: a few um after two (R = 1.2 m)
GAP_TINY = 1e-12        # [m] a joint gap below this is none (a straight f stays bit for bit eq. 16, and exact
                        # in fcp_segment.desired_direction)


def joint_gaps(traj: Trajectory, us, pitch: float):
    """((n - 1, 3), (n - 1, 3)) for n bodies centred on f at `us` (foremost first), tangent to f, their joints half a
    pitch from each centre along its tangent: at each joint the forward body's rear joint point minus the rear
    body's front joint point, and the sum of the two bodies' tangents (their mean direction, not normalised).
    The along-f part is closed here (fitted_us), the part across f by the bodies' turns
    (fcp_segment.desired_direction.chain_turns)."""
    us = np.asarray(us, dtype=float)
    c, t = traj.positions_and_tangents(us)                           # (n, 3) each
    return (c[:-1] - 0.5 * pitch * t[:-1]) - (c[1:] + 0.5 * pitch * t[1:]), t[:-1] + t[1:]


def joint_gaps_along(traj: Trajectory, us, pitch: float) -> np.ndarray:
    """(n - 1,) [m] at each joint of n bodies centred on f at `us` (foremost first), tangent to f: joint_gaps along
    the two bodies' mean tangent (positive: the joint points are apart, the rear body is too far back); exactly 0
    where it is below GAP_TINY."""
    gaps, mean = joint_gaps(traj, us, pitch)
    norm = np.sqrt(np.einsum("ij,ij->i", mean, mean))
    g = np.einsum("ij,ij->i", gaps, mean) / np.where(norm >= GAP_TINY, norm, 1.0)
    g[(norm < GAP_TINY) | (np.abs(g) < GAP_TINY)] = 0.0
    return g


def fitted_us(traj: Trajectory, us, pitch: float, passes: int = FIT_PASSES) -> np.ndarray:
    """(n,) the bodies' u with the foremost one's kept and every one behind moved along f so that the joint gaps
    along f close (joint_gaps_along); `us` itself where every gap is zero."""
    us = np.asarray(us, dtype=float)
    for _ in range(passes):
        if len(us) < 2:
            break
        g = joint_gaps_along(traj, us, pitch)
        if not g.any():
            break
        us = us.copy()
        us[1:] += np.cumsum(g)
    return us


def body_us(traj: Trajectory, u0_all, du: float, t: float, pitch: float, spacing: str) -> np.ndarray:
    """(S,) u(s, t) of every segment s = 1..S at time t: eq. 16 (`arc`), or with the bodies behind the head spaced
    to fit the chain (`fit`, module docstring)."""
    us = np.asarray(u0_all, dtype=float) + t * du             # eq. 16 (u_of) for every segment at once, the same bits
    if spacing == "arc":
        return us
    if spacing != "fit":
        raise ValueError(f"body spacing {spacing!r}: allowed {', '.join(SPACINGS)}")
    return fitted_us(traj, us, pitch)


def spacing_for(body_spacing: str, intersegment: str) -> str:
    """The spacing a walk uses: gait.body_spacing with active joints; eq. 16 (`arc`) with passive ones (pure FCP,
    ref. [6] of the paper, is the baseline and keeps the paper's schedule)."""
    return body_spacing if intersegment == "active" else "arc"

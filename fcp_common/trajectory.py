"""The desired body trajectory f(u) (eq. 14-17, 19) and the walking schedule u(s, t) (eq. 15-16).

u is the horizontal arc length along f [m]. f is stored as samples on a uniform grid u_k = k * du_grid,
0 <= u <= u_end, with positions (3,) and unit tangents (3,) in the world frame; in between it is a cubic Hermite
curve, beyond [0, u_end] it continues straight along the end tangents (the robot starts with its rear part on
the lead-in and ends with its front part on the lead-out). The same samples are published on /plan/trajectory,
so every segment evaluates exactly the planner's f.
"""
import numpy as np

from .transforms import apply, homogeneous, invert


def _hermite_position(s, p0, m0, p1, m1):
    """The cubic Hermite segments from p0 to p1 (m0, m1: the segment length times the slopes d f / du there) at the
    fractions s (n,) of them, (n, 3) points: f's vectorised evaluation (position's scalar path spells it out)."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1)[:, None] * p0 + (s3 - 2 * s2 + s)[:, None] * m0
            + (-2 * s3 + 3 * s2)[:, None] * p1 + (s3 - s2)[:, None] * m1)


def _hermite_derivative(s, p0, m0, p1, m1, h):
    """d/du of the cubic Hermite segment of length h from p0 to p1 (m0, m1: h times the slopes d f / du there) at
    the fraction s of it; s a float with (3,) points, or (n, 1) with (n, 3) points."""
    return ((6 * s * s - 6 * s) * p0 + (3 * s * s - 4 * s + 1) * m0
            + (-6 * s * s + 6 * s) * p1 + (3 * s * s - 2 * s) * m1) / h


class Trajectory:
    """^G f(u) (eq. 14) from uniform samples.

    u_end: float, positions: (n, 3) world, tangents: (n, 3) world unit vectors d f / du normalised.
    """

    def __init__(self, u_end: float, positions, tangents):
        self.positions = np.asarray(positions, dtype=float)
        t = np.asarray(tangents, dtype=float)
        self.tangents = t / np.linalg.norm(t, axis=1, keepdims=True)
        n = len(self.positions)
        if n < 2 or self.tangents.shape != self.positions.shape:
            raise ValueError("trajectory needs >= 2 samples of positions and tangents of equal shape")
        if not u_end > 0:
            raise ValueError(f"u_end = {u_end} must be > 0 m")
        self.u_end = float(u_end)
        self.du_grid = self.u_end / (n - 1)
        self.u_grid = np.linspace(0.0, self.u_end, n)
        # Hermite derivative scale: |d f/du| = sqrt(1 + (dz/du)^2) because u is horizontal arc length.
        horiz = np.linalg.norm(self.tangents[:, :2], axis=1)
        self._deriv = self.tangents / np.maximum(horiz, 1e-9)[:, None]
        # plain-float copies for the scalar path of position() (the controller's, several calls a tick)
        self._pos_l = self.positions.tolist()
        self._der_l = self._deriv.tolist()
        self._grid_l = self.u_grid.tolist()

    # -- eq. 14 ----------------------------------------------------------------------------------------
    def position(self, u) -> np.ndarray:
        """eq. 14: ^G f(u), (3,) for a scalar u or (n, 3) for an array."""
        if isinstance(u, (float, int, np.floating, np.integer)) and u == u:
            # scalar fast path (the controller's) in plain floats: one Hermite segment, or the straight lead-in /
            # lead-out; element by element the same operations in the same order as the numpy expressions it
            # replaces, so the same bits (test_fast_math)
            u = float(u)
            if u < 0.0:
                p, d = self._pos_l[0], self._der_l[0]
                return np.array([p[0] + u * d[0], p[1] + u * d[1], p[2] + u * d[2]])
            if u > self.u_end:
                p, d, v = self._pos_l[-1], self._der_l[-1], u - self.u_end
                return np.array([p[0] + v * d[0], p[1] + v * d[1], p[2] + v * d[2]])
            h = self.du_grid
            k = min(int(u / h), len(self._grid_l) - 2)
            s = (u - self._grid_l[k]) / h
            s2, s3 = s * s, s * s * s
            a, b, c, e = 2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, -2 * s3 + 3 * s2, (s3 - s2) * h
            p0, m0, p1, m1 = self._pos_l[k], self._der_l[k], self._pos_l[k + 1], self._der_l[k + 1]
            return np.array([a * p0[i] + b * m0[i] + c * p1[i] + e * m1[i] for i in range(3)])
        u = np.asarray(u, dtype=float)
        scalar = u.ndim == 0
        u = np.atleast_1d(u)
        out = np.empty((len(u), 3))
        lo = u < 0.0
        hi = u > self.u_end
        mid = ~(lo | hi)
        self._straight_ends(u, lo, hi, out)
        if np.any(mid):
            out[mid] = _hermite_position(*self._cells(u[mid]))
        return out[0] if scalar else out

    def _cells(self, u: np.ndarray):
        """(s, p0, m0, p1, m1) of the Hermite segment of f's grid that holds each u (0 <= u <= u_end): the fraction s
        (n,) of it, its end samples and h times their slopes, (n, 3) each."""
        h = self.du_grid
        k = np.minimum((u / h).astype(int), len(self.u_grid) - 2)
        return ((u - self.u_grid[k]) / h, self.positions[k], self._deriv[k] * h, self.positions[k + 1],
                self._deriv[k + 1] * h)

    def _straight_ends(self, u: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray) -> None:
        """out[lo], out[hi] = f on its straight lead-in (u < 0) and lead-out (u > u_end)."""
        out[lo] = self.positions[0] + np.outer(u[lo], self._deriv[0])
        out[hi] = self.positions[-1] + np.outer(u[hi] - self.u_end, self._deriv[-1])

    def derivative(self, u) -> np.ndarray:
        """d ^G f / du at u, (3,) (eq. 19 before normalisation)."""
        u = float(u)
        if u <= 0.0:
            return self._deriv[0].copy()
        if u >= self.u_end:
            return self._deriv[-1].copy()
        h = self.du_grid
        k = min(int(u / h), len(self.u_grid) - 2)
        s = (u - self.u_grid[k]) / h
        return _hermite_derivative(s, self.positions[k], self._deriv[k] * h, self.positions[k + 1],
                                   self._deriv[k + 1] * h, h)

    def tangent(self, u) -> np.ndarray:
        """eq. 19 in the world frame: unit tangent ^G e of f at u, (3,)."""
        d = self.derivative(u)
        return d / np.linalg.norm(d)

    def tangents_at(self, us) -> np.ndarray:
        """(n, 3): tangent() at each of the n values `us` in one vectorised evaluation (equal to it to rounding)."""
        u = np.asarray(us, dtype=float)
        d = np.empty((len(u), 3))
        lo, hi = u <= 0.0, u >= self.u_end
        mid = ~(lo | hi)
        d[lo] = self._deriv[0]
        d[hi] = self._deriv[-1]
        if np.any(mid):
            s, p0, m0, p1, m1 = self._cells(u[mid])
            d[mid] = _hermite_derivative(s[:, None], p0, m0, p1, m1, self.du_grid)
        return d / np.linalg.norm(d, axis=1)[:, None]

    def positions_and_tangents(self, us):
        """((n, 3), (n, 3)): position(us) and tangents_at(us), the same bits (the same operations on the same
        elements), with the grid cells and their samples gathered once; the two calls where a u is exactly 0 or
        u_end (there the two part the samples differently)."""
        u = np.asarray(us, dtype=float)
        if len(u) == 0 or np.any((u == 0.0) | (u == self.u_end)):
            return self.position(u), self.tangents_at(u)
        if u.min() > 0.0 and u.max() < self.u_end:       # all on f's samples (most of a walk): no masks
            return self._both_on_samples(u, unit=True)
        pos, d = np.empty((len(u), 3)), np.empty((len(u), 3))
        lo, hi = u < 0.0, u > self.u_end
        mid = ~(lo | hi)
        self._straight_ends(u, lo, hi, pos)
        d[lo] = self._deriv[0]
        d[hi] = self._deriv[-1]
        if mid.any():
            pos[mid], d[mid] = self._both_on_samples(u[mid], unit=False)
        return pos, d / np.linalg.norm(d, axis=1)[:, None]

    def _both_on_samples(self, u: np.ndarray, unit: bool):
        """Positions and derivatives (unit tangents if `unit`) at u, 0 < u < u_end, from one _cells gathering."""
        s, p0, m0, p1, m1 = self._cells(u)
        d = _hermite_derivative(s[:, None], p0, m0, p1, m1, self.du_grid)
        return _hermite_position(s, p0, m0, p1, m1), (d / np.linalg.norm(d, axis=1)[:, None] if unit else d)

    # -- eq. 17 and eq. 19 in a CP frame ---------------------------------------------------------------
    def position_in(self, T_world_cp: np.ndarray, u: float) -> np.ndarray:
        """eq. 17: ^{C_i}P_{B_s*} = ^{C_i}T_G ^G f(u), (3,), with T_world_cp = ^G T_{C_i} (4, 4)."""
        return apply(invert(T_world_cp), self.position(u))

    def tangent_in(self, T_world_cp: np.ndarray, u: float) -> np.ndarray:
        """eq. 19: ^{C_i}e_{B_s* x}, the unit tangent of f at u in Sigma_{C_i}, (3,)."""
        return T_world_cp[:3, :3].T @ self.tangent(u)

    # -- desired body poses ----------------------------------------------------------------------------
    def body_pose(self, u: float) -> np.ndarray:
        """(4, 4) ^G T of a body placed on f at u: centre f(u), x along the tangent, y horizontal (no roll).
        The last few answers are cached: a controller asks for the same u several times a tick."""
        u = float(u)
        cache = self.__dict__.setdefault("_pose_cache", {})
        T = cache.get(u)
        if T is None:
            if len(cache) > 64:
                cache.clear()
            T = cache[u] = homogeneous(body_rotation(self.tangent(u)), self.position(u))
            T.flags.writeable = False        # shared by the cache: callers must not edit it in place
        return T

    def body_motion(self, u_from: float, u_to: float) -> np.ndarray:
        """(4, 4) ^{B(u_to)}T_{B(u_from)}: how a body moving along f from u_from to u_to sees its old frame;
        maps a world-fixed point's coordinates in the old body frame to the new one."""
        return invert(self.body_pose(u_to)) @ self.body_pose(u_from)

    # -- the nearest point of f -----------------------------------------------------------------------
    def nearest(self, p, u_guess: float = None, window: float = None):
        """Nearest point of f (lead-in and lead-out included) to a world point p (3,): :meth:`nearest_points`
        for one point. With u_guess the search is local: u_guess - window <= u <= u_guess + window (window
        1 m unless given).

        Returns (u, point (3,), unit tangent (3,), distance [m]).
        """
        if u_guess is None:
            lo, hi = -np.inf, np.inf
        else:
            w = window if window is not None else 1.0
            lo, hi = u_guess - w, u_guess + w
        u, dist, tang = self.nearest_points(np.asarray(p, dtype=float).reshape(1, 3), lo, hi)
        u = float(u[0])
        return u, self.position(u), tang[0], float(dist[0])

    def nearest_points(self, pts, u_min: float = -np.inf, u_max: float = np.inf):
        """Nearest points of f, the straight lead-in and lead-out included, to world points (m, 3), over
        u_min <= u <= u_max.

        Exact on the curve :meth:`position` evaluates: the chord polyline of the samples picks each point's
        sample interval; Newton's method on the Hermite pieces of that interval and its two neighbours, and the
        projections on the two straight extensions, give the nearest point. Returns u (m,) [m], distance (m,)
        [m], unit tangent (m, 3) there.
        """
        pts = np.asarray(pts, dtype=float).reshape(-1, 3)
        h = self.du_grid
        nseg = len(self.positions) - 1
        # 1. the chord polyline, each interval restricted to [u_min, u_max]: which interval is nearest
        s_lo = np.clip((u_min - self.u_grid[:-1]) / h, 0.0, 1.0)
        s_hi = np.clip((u_max - self.u_grid[:-1]) / h, 0.0, 1.0)
        empty = ((self.u_grid[1:] < u_min) | (self.u_grid[:-1] > u_max))
        a = self.positions[:-1]
        d = self.positions[1:] - a
        len2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        k = np.empty(len(pts), dtype=int)
        step = max(1, 500_000 // nseg)          # ~50 MB of temporaries at most
        for i0 in range(0, len(pts), step):
            rel = pts[i0:i0 + step, None, :] - a[None, :, :]                      # (b, nseg, 3)
            t = np.clip(np.einsum("bkj,kj->bk", rel, d) / len2, s_lo, s_hi)
            off = rel - t[:, :, None] * d[None, :, :]
            d2 = np.where(empty, np.inf, np.einsum("bkj,bkj->bk", off, off))
            k[i0:i0 + step] = np.argmin(d2, axis=1)
        # 2. candidates: the Hermite pieces k - 1, k, k + 1 (Newton from the chord's foot point, and both ends),
        #    all in one batch of 3 m rows (row by row the same operations as one piece at a time); the first
        #    smallest distance in the order (k - 1, k, k + 1) x (Newton, lo, hi) wins
        m = len(pts)
        j = np.clip(np.concatenate([k - 1, k, k + 1]), 0, nseg - 1)
        p3 = np.concatenate([pts, pts, pts])
        lo, hi = s_lo[j], s_hi[j]
        s0 = np.clip(np.einsum("ij,ij->i", p3 - a[j], d[j]) / len2[j], lo, hi)
        s = self._newton(j, s0, lo, hi, p3)
        jj = np.concatenate([j, j, j])
        sc = np.concatenate([s, lo, hi])
        c, c1, _ = self._hermite(jj, sc)
        r = c - np.concatenate([p3, p3, p3])
        r2 = np.where(np.concatenate([empty[j]] * 3), np.inf, np.einsum("ij,ij->i", r, r))
        # candidate order per point: piece-major, then (Newton, lo, hi): rows (q * 3 + piece) * m + i for
        # q = which parameter -> reorder to (piece * 3 + q)
        order = np.array([q * 3 + piece for piece in range(3) for q in range(3)])
        r2c = r2.reshape(9, m)[order]
        best = np.argmin(r2c, axis=0)
        rows = order[best] * m + np.arange(m)
        best_d2 = r2c[best, np.arange(m)]
        best_u = self.u_grid[jj[rows]] + sc[rows] * h
        best_t = c1[rows] / np.linalg.norm(c1[rows], axis=1, keepdims=True)
        none = ~np.isfinite(best_d2)                  # every candidate interval outside [u_min, u_max]
        best_t[none] = self.tangents[0]
        best_u[none] = 0.0
        # 3. the straight extensions: position(u) = positions[0] + u deriv[0] (u < 0), positions[-1] + ...
        for end, u_a, u_b, base in ((0, u_min, min(u_max, 0.0), 0.0), (-1, max(u_min, self.u_end), u_max,
                                                                         self.u_end)):
            if u_a > u_b:
                continue
            D = self._deriv[end]
            rel = pts - self.positions[end]
            ue = np.clip(base + rel @ D / (D @ D), u_a, u_b)
            off = rel - np.outer(ue - base, D)
            r2 = np.einsum("ij,ij->i", off, off)
            take = r2 < best_d2
            best_d2[take] = r2[take]
            best_u[take] = ue[take]
            best_t[take] = self.tangents[end]
        return best_u, np.sqrt(best_d2), best_t

    def _hermite(self, k: np.ndarray, s: np.ndarray):
        """Points (m, 3), d/ds and d2/ds2 of the Hermite pieces k (m,) at local parameters s (m,) in [0, 1]."""
        h = self.du_grid
        p0, p1 = self.positions[k], self.positions[k + 1]
        m0, m1 = self._deriv[k] * h, self._deriv[k + 1] * h
        s = s[:, None]
        s2, s3 = s * s, s * s * s
        c = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        c1 = (6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1 + (3 * s2 - 2 * s) * m1
        c2 = (12 * s - 6) * p0 + (6 * s - 4) * m0 + (-12 * s + 6) * p1 + (6 * s - 2) * m1
        return c, c1, c2

    def _newton(self, k, s, lo, hi, pts, iterations: int = 8) -> np.ndarray:
        """Local parameters s (m,) in [lo, hi] where |piece k (s) - pts| is stationary, from Newton's method on
        its derivative (a Gauss-Newton step where the distance is not convex)."""
        for _ in range(iterations):
            c, c1, c2 = self._hermite(k, s)
            r = c - pts
            g = np.einsum("ij,ij->i", c1, r)
            gn = np.einsum("ij,ij->i", c1, c1)
            gp = np.einsum("ij,ij->i", c2, r) + gn
            s = np.clip(s - g / np.where(gp > 0, gp, gn), lo, hi)
        return s

    @classmethod
    def from_samples(cls, u_end, positions, tangents) -> "Trajectory":
        return cls(u_end, positions, tangents)


def body_rotation(tangent) -> np.ndarray:
    """(3, 3) ^G_B R of a body whose x axis is the tangent (3,) and whose y axis is horizontal (no roll):
    e_y = z x e_x / |z x e_x|, e_z = e_x x e_y (written out: this sits on the controller's hot path)."""
    x, y, z = (float(v) for v in tangent)
    n = (x * x + y * y + z * z) ** 0.5
    x, y, z = x / n, y / n, z / n
    h = (x * x + y * y) ** 0.5
    ey = (-y / h, x / h, 0.0)
    ez = (y * ey[2] - z * ey[1], z * ey[0] - x * ey[2], x * ey[1] - y * ey[0])
    return np.array([[x, ey[0], ez[0]], [y, ey[1], ez[1]], [z, ey[2], ez[2]]])


def u_of(u0: float, du: float, t: float) -> float:
    """eq. 16: u(s, t) = u(s, 0) + t * delta_u (delta_u in m of u per second of sim time)."""
    return u0 + t * du


# --- building f from a scenario -----------------------------------------------------------------------------
def curvature_profile(pieces, spacing: float):
    """Curvature kappa(u) [1/m] on a uniform grid from a list of path pieces.

    pieces: dicts {straight: length} or {arc: {radius, angle_deg, transition}}; an arc of signed angle (left
    positive) is entered and left through linear-curvature transitions (clothoids) of length `transition`, so
    that kappa, and with it f, is continuous (f is C^2). Returns (u_end, kappa (n,)).
    """
    ks = [0.0]
    for piece in pieces:
        if "straight" in piece:
            n = max(int(round(float(piece["straight"]) / spacing)), 1)
            ks.extend([0.0] * n)
        elif "arc" in piece:
            a = piece["arc"]
            radius = float(a["radius"])
            ang = np.radians(float(a["angle_deg"]))
            tr = float(a.get("transition", 0.0))
            k_arc = np.sign(ang) / radius
            # the transitions turn by tr * k / 2 each; the constant part makes up the rest
            const_len = abs(ang) * radius - tr
            if const_len < 0:
                raise ValueError(f"arc of radius {radius} and angle {a['angle_deg']} deg is shorter than its "
                                 f"transitions ({tr} m)")
            nt = int(round(tr / spacing))
            for j in range(1, nt + 1):
                ks.append(k_arc * j / nt)
            ks.extend([k_arc] * max(int(round(const_len / spacing)), 0))
            for j in range(nt - 1, -1, -1):
                ks.append(k_arc * j / nt)
        else:
            raise ValueError(f"unknown path piece {piece!r}: use 'straight' or 'arc'")
    kappa = np.array(ks)
    return spacing * (len(kappa) - 1), kappa


def planar_path(kappa, spacing: float, start=(0.0, 0.0), heading: float = 0.0):
    """Integrate heading and position of a planar curve from its curvature samples (trapezoid rule on the
    heading, Simpson's rule on the position). Returns xy (n, 2), heading (n,)."""
    theta = heading + np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * spacing)])
    th_m = 0.5 * (theta[:-1] + theta[1:])
    dx = spacing * (np.cos(theta[:-1]) + 4 * np.cos(th_m) + np.cos(theta[1:])) / 6.0
    dy = spacing * (np.sin(theta[:-1]) + 4 * np.sin(th_m) + np.sin(theta[1:])) / 6.0
    xy = np.column_stack([np.concatenate([[start[0]], start[0] + np.cumsum(dx)]),
                          np.concatenate([[start[1]], start[1] + np.cumsum(dy)])])
    return xy, theta

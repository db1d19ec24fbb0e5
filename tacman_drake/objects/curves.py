"""The playboard's groove geometry (numpy/scipy, no Drake): the Bézier curve, the groove centre
line extended past both ends by arc length, random control points, and the train's placement
along the groove. Frames and conventions: :mod:`.playboard`."""

import math
from math import comb

import numpy as np

__all__ = ["BezierCurve", "GroovePath", "sample_control_points"]

# 16-point Gauss–Legendre rule (exact for polynomials of degree ≤ 31 on each sub-interval).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


# =============================================================================================
# 1. Pure geometry.
# =============================================================================================


def _bernstein(pts: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Σ_i C(m, i) u^i (1−u)^(m−i) pts[i] for every u (shape (k,)); returns (k, 2)."""
    m = pts.shape[0] - 1
    k = np.arange(m + 1)
    coef = np.array([comb(m, i) for i in range(m + 1)], float)
    basis = coef * u[:, None] ** k * (1.0 - u[:, None]) ** (m - k)
    return basis @ pts


class BezierCurve:
    """A planar Bézier curve B(u) = Σ C(n,i) u^i (1−u)^(n−i) P_i, u ∈ [0, 1], of order n.

    Args:
        ctrl: (n + 1, 2) control points [m], n ≥ 1.

    Arc lengths are computed with a 16-point Gauss–Legendre rule on each of 1024 equal u
    intervals (a polynomial speed would be integrated exactly; |B'| is smooth, and the measured
    error on a quadratic is < 1e-12 m). Scalar arguments give scalar (or (2,)) results; array
    arguments give arrays.
    """

    _N_TABLE = 1024

    def __init__(self, ctrl):
        ctrl = np.array(ctrl, dtype=float)
        if ctrl.ndim != 2 or ctrl.shape[1] != 2 or ctrl.shape[0] < 2:
            raise ValueError(f"ctrl must be an (n + 1 >= 2, 2) array, got shape {ctrl.shape}")
        if not np.all(np.isfinite(ctrl)):
            raise ValueError("ctrl must be finite")
        self.ctrl = ctrl
        self.order = ctrl.shape[0] - 1
        n = self.order
        self._d1 = n * np.diff(ctrl, axis=0)  # control points of B'
        self._d2 = (n - 1) * np.diff(self._d1, axis=0) if n >= 2 else np.zeros((1, 2))
        self._u_tab = np.linspace(0.0, 1.0, self._N_TABLE + 1)
        seg = self._gauss(self._u_tab[:-1], self._u_tab[1:])
        self._s_tab = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self._s_tab[-1])
        """Total arc length L [m]."""

    # -- evaluation ----------------------------------------------------------------------
    def point(self, u):
        """B(u) [m]."""
        uu = np.atleast_1d(np.asarray(u, float))
        out = _bernstein(self.ctrl, uu)
        return out[0] if np.ndim(u) == 0 else out

    def derivative(self, u, k: int = 1):
        """d^k B / du^k at u (k = 1 or 2) [m]."""
        pts = {1: self._d1, 2: self._d2}[k]
        uu = np.atleast_1d(np.asarray(u, float))
        out = _bernstein(pts, uu)
        return out[0] if np.ndim(u) == 0 else out

    def tangent(self, u):
        """Unit tangent B'/|B'| at u."""
        d = np.atleast_2d(self.derivative(np.atleast_1d(u)))
        t = d / np.linalg.norm(d, axis=1, keepdims=True)
        return t[0] if np.ndim(u) == 0 else t

    def curvature(self, u):
        """Signed curvature κ = (x'y'' − y'x'') / |B'|³ [1/m] (> 0 turning left); ±inf at a cusp."""
        uu = np.atleast_1d(np.asarray(u, float))
        d1, d2 = _bernstein(self._d1, uu), _bernstein(self._d2, uu)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        speed3 = np.linalg.norm(d1, axis=1) ** 3
        with np.errstate(divide="ignore", invalid="ignore"):
            kappa = np.where(speed3 > 1e-300, cross / np.maximum(speed3, 1e-300), np.inf)
        return kappa[0] if np.ndim(u) == 0 else kappa

    # -- arc length ----------------------------------------------------------------------
    def _gauss(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        half, mid = 0.5 * (b - a), 0.5 * (b + a)
        u = mid[:, None] + half[:, None] * _GL_X[None, :]
        speed = np.linalg.norm(_bernstein(self._d1, u.ravel()), axis=1).reshape(u.shape)
        return half * (speed @ _GL_W)

    def arc_length(self, u):
        """Arc length from B(0) to B(u) [m], u clipped to [0, 1]."""
        uu = np.clip(np.atleast_1d(np.asarray(u, float)), 0.0, 1.0)
        k = np.clip(np.searchsorted(self._u_tab, uu, side="right") - 1, 0, self._N_TABLE - 1)
        s = self._s_tab[k] + self._gauss(self._u_tab[k], uu)
        return float(s[0]) if np.ndim(u) == 0 else s

    def u_at_arc_length(self, s):
        """Inverse of :meth:`arc_length`: the u at arc length s [m] (s clipped to [0, L])."""
        ss = np.clip(np.atleast_1d(np.asarray(s, float)), 0.0, self.length)
        k = np.clip(np.searchsorted(self._s_tab, ss, side="right") - 1, 0, self._N_TABLE - 1)
        lo, hi = self._u_tab[k], self._u_tab[k + 1]
        u = np.interp(ss, self._s_tab, self._u_tab)
        for _ in range(8):  # Newton, safeguarded to the table bracket
            f = self._s_tab[k] + self._gauss(lo, u) - ss
            speed = np.linalg.norm(_bernstein(self._d1, u), axis=1)
            step = np.where(speed > 1e-12, f / np.maximum(speed, 1e-12), 0.0)
            u = np.clip(u - step, lo, hi)
            if np.max(np.abs(f)) < 1e-13:
                break
        return float(u[0]) if np.ndim(s) == 0 else u

    # -- projection ----------------------------------------------------------------------
    def closest_u(self, p_xy) -> float:
        """The u of the point of B closest to p_xy (global search, then Newton refinement)."""
        from scipy.optimize import minimize_scalar

        p = np.asarray(p_xy, float).reshape(2)
        pts = _bernstein(self.ctrl, self._u_tab)
        i = int(np.argmin(np.sum((pts - p) ** 2, axis=1)))
        lo = self._u_tab[max(i - 1, 0)]
        hi = self._u_tab[min(i + 1, self._N_TABLE)]
        res = minimize_scalar(lambda u: float(np.sum((self.point(u) - p) ** 2)),
                              bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12})
        return float(res.x)

    def closest_arc_length(self, p_xy) -> float:
        """Arc length [m] of the projection of p_xy onto B (the closest point of the curve)."""
        return self.arc_length(self.closest_u(p_xy))

    def distance(self, p_xy) -> float:
        """Distance [m] from p_xy to the curve."""
        return float(np.linalg.norm(self.point(self.closest_u(p_xy)) - np.asarray(p_xy, float)))

    # -- shape checks ----------------------------------------------------------------------
    def min_radius_of_curvature(self) -> float:
        """min over u of 1/|κ(u)| [m]; 0 at a cusp, inf for a straight curve."""
        from scipy.optimize import minimize_scalar

        if self.order < 2:
            return math.inf
        kappa = np.abs(self.curvature(self._u_tab))
        i = int(np.argmax(kappa))
        if not np.isfinite(kappa[i]):
            return 0.0
        lo = self._u_tab[max(i - 1, 0)]
        hi = self._u_tab[min(i + 1, self._N_TABLE)]
        res = minimize_scalar(lambda u: -abs(float(self.curvature(u))), bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-12})
        k_max = max(kappa[i], -res.fun)
        if not np.isfinite(k_max):
            return 0.0
        return 1.0 / k_max if k_max > 0 else math.inf

    def self_intersects(self, padding: float,
                        extensions: tuple[float, float] = (0.0, 0.0)) -> bool:
        """True if two parts of the curve far apart *along* it come within ``padding`` [m].

        "Far apart along the curve" = arc-length separation > (π/2)·padding, the arc length of a
        semicircle of diameter ``padding``: a straight line never triggers, a U-turn of diameter
        ≥ padding does not either, while two legs closer than ``padding`` (or a loop) do. An
        actual crossing is the special case distance 0. ``extensions`` = lengths [m] of
        straight extensions along the end tangents before B(0) and after B(1) (the groove's
        run-outs) included in the check.

        Discretisation: points every padding/16 of arc length; the minimum distance between
        two sampled legs over-estimates the true one by ≤ (padding/32)²/padding ≈ 0.1 % of
        ``padding``.
        """
        if not padding > 0:
            raise ValueError(f"padding must be > 0, got {padding!r}")
        path = GroovePath(self, *extensions)
        ds = padding / 16.0
        n = max(math.ceil((path.s_max - path.s_min) / ds), 2) + 1
        s = np.linspace(path.s_min, path.s_max, n)
        p = path.point(s)
        gap = 0.5 * math.pi * padding
        # Only pairs j > i with s_j − s_i > gap; do it in chunks to bound memory.
        chunk = 512
        for i0 in range(0, n, chunk):
            si, pi = s[i0:i0 + chunk], p[i0:i0 + chunk]
            d2 = np.sum((pi[:, None, :] - p[None, :, :]) ** 2, axis=2)
            far = (s[None, :] - si[:, None]) > gap
            if np.any(far & (d2 < padding ** 2)):
                return True
        return False


class GroovePath:
    """The groove centre line by arc length: B extended by straight lines past both ends.

    c(s) = B(0) + s·t(0) for s < 0, B(u(s)) for 0 ≤ s ≤ L, B(1) + (s − L)·t(1) for s > L,
    with t the unit tangent. ``s_min = −ext_start`` and ``s_max = L + ext_end`` bound the
    groove, but evaluation is valid for any s (the extensions are analytic).

    For speed the path is tabulated every ``_DS`` = 0.25 mm of arc length with exact points,
    unit tangents, curvatures and the unwrapped heading; in-between values are linear
    interpolations (position error ≤ _DS²·κ/8 ≈ 2e-10 m at κ = 1/35 mm).
    """

    _DS = 2.5e-4  # [m]

    def __init__(self, curve: BezierCurve, ext_start: float = 0.0, ext_end: float = 0.0,
                 table_margin: float = 0.0):
        if not (ext_start >= 0 and ext_end >= 0):
            raise ValueError("extensions must be >= 0")
        self.curve = curve
        self.length = curve.length
        self.s_min = -float(ext_start)
        self.s_max = curve.length + float(ext_end)
        lo, hi = self.s_min - table_margin, self.s_max + table_margin
        n = max(math.ceil((hi - lo) / self._DS), 2) + 1
        self._s = np.linspace(lo, hi, n)
        self._p, self._t, self._k = self._exact(self._s)
        self._phi = np.unwrap(np.arctan2(self._t[:, 1], self._t[:, 0]))

    def _exact(self, s: np.ndarray):
        c, L = self.curve, self.length
        u = c.u_at_arc_length(np.clip(s, 0.0, L))
        p = c.point(u)
        t = c.tangent(u)
        k = c.curvature(u)
        t0, t1 = c.tangent(0.0), c.tangent(1.0)
        before, after = s < 0.0, s > L
        p[before] = c.point(0.0) + s[before, None] * t0
        p[after] = c.point(1.0) + (s[after, None] - L) * t1
        t[before], t[after] = t0, t1
        k = np.where(before | after, 0.0, k)
        return p, t, k

    def _interp(self, s, table):
        ss = np.atleast_1d(np.asarray(s, float))
        return np.stack([np.interp(ss, self._s, table[:, j]) for j in range(table.shape[1])],
                        axis=1)

    def point(self, s):
        """c(s) [m] (exact on the straight extensions beyond the table)."""
        ss = np.atleast_1d(np.asarray(s, float))
        out = self._interp(ss, self._p)
        outside = (ss < self._s[0]) | (ss > self._s[-1])
        if np.any(outside):
            out[outside] = self._exact(ss[outside])[0]
        return out[0] if np.ndim(s) == 0 else out

    def tangent(self, s):
        """Unit tangent at s (interpolated, renormalised)."""
        out = self._interp(s, self._t)
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        return out[0] if np.ndim(s) == 0 else out

    def normal(self, s):
        """Left unit normal z × t at s."""
        t = np.atleast_2d(self.tangent(np.atleast_1d(s)))
        n = np.stack([-t[:, 1], t[:, 0]], axis=1)
        return n[0] if np.ndim(s) == 0 else n

    def heading(self, s):
        """Unwrapped tangent angle φ(s) = atan2(t_y, t_x) + 2πk, continuous in s [rad]."""
        ss = np.atleast_1d(np.asarray(s, float))
        out = np.interp(ss, self._s, self._phi)
        return float(out[0]) if np.ndim(s) == 0 else out

    def curvature(self, s):
        """Signed curvature [1/m] (0 on the extensions)."""
        ss = np.atleast_1d(np.asarray(s, float))
        out = np.interp(ss, self._s, self._k, left=0.0, right=0.0)
        return float(out[0]) if np.ndim(s) == 0 else out

    def project(self, p_xy):
        """Arc length [m] of the point of the path closest to each p_xy ((2,) or (k, 2)).

        Global search on every 16th table point (4 mm apart), then the exact closest point on
        the table segments within ±8 mm of it (legs of a sampled curve are ≥ ``padding`` apart,
        so the coarse search cannot pick the wrong leg for a point within a few mm of the
        path). Past the table ends the straight extensions are used.
        """
        P = np.atleast_2d(np.asarray(p_xy, float))
        stride = 16
        coarse = self._p[::stride]
        d2 = np.sum((P[:, None, :] - coarse[None, :, :]) ** 2, axis=2)
        i = np.minimum(np.argmin(d2, axis=1) * stride, len(self._s) - 1)
        ds = self._s[1] - self._s[0]
        out = self.project_near(P, self._s[i], np.full(len(P), 2 * stride * ds))
        lo, hi = out <= self._s[0] + 1e-15, out >= self._s[-1] - 1e-15
        if np.any(lo):
            out[lo] = self._s[0] + np.minimum(0.0, (P[lo] - self._p[0]) @ self._t[0])
        if np.any(hi):
            out[hi] = self._s[-1] + np.maximum(0.0, (P[hi] - self._p[-1]) @ self._t[-1])
        return float(out[0]) if np.ndim(p_xy) == 1 else out

    def project_near(self, P, s_guess, half_window):
        """Vectorised local projection: for each row of P (k, 2), the arc length of the closest
        point of the tabulated path within s_guess ± half_window (arrays of k, metres)."""
        P = np.atleast_2d(np.asarray(P, float))
        s, pts = self._s, self._p
        ds = s[1] - s[0]
        w = math.ceil(float(np.max(half_window)) / ds) + 2
        i_c = np.clip(np.rint((np.asarray(s_guess) - s[0]) / ds).astype(int), 0, len(s) - 1)
        cols = np.clip(i_c[:, None] + np.arange(-w, w + 1)[None, :], 0, len(s) - 2)
        a = pts[cols]                      # (k, m, 2) segment starts
        ab = pts[cols + 1] - a             # segment vectors
        ap = P[:, None, :] - a
        lam = np.clip(np.sum(ap * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-300),
                      0.0, 1.0)
        d2 = np.sum((a + lam[:, :, None] * ab - P[:, None, :]) ** 2, axis=2)
        j = np.argmin(d2, axis=1)
        rows = np.arange(len(P))
        out = s[cols[rows, j]] + lam[rows, j] * ds
        # The foot point on the chord polyline is off by up to ds·δ·κ for a point δ off the
        # path (tens of µm for δ = 5 mm): two Newton steps on f(s) = (p − c(s))·t(s) = 0, with
        # f' = −1 + κ (p − c)·n, make it exact to the table's interpolation accuracy.
        for _ in range(2):
            inside = (out > s[0]) & (out < s[-1])
            c = np.stack([np.interp(out, s, pts[:, 0]), np.interp(out, s, pts[:, 1])], axis=1)
            t = np.stack([np.interp(out, s, self._t[:, 0]), np.interp(out, s, self._t[:, 1])],
                         axis=1)
            t /= np.linalg.norm(t, axis=1, keepdims=True)
            k = np.interp(out, s, self._k)
            r = P - c
            f = np.sum(r * t, axis=1)
            fp = -1.0 + k * (r[:, 1] * t[:, 0] - r[:, 0] * t[:, 1])
            step = np.where(np.abs(fp) > 0.1, f / np.where(np.abs(fp) > 0.1, fp, 1.0), 0.0)
            step = np.clip(step, -ds, ds)
            out = np.where(inside, out - step, out)
        return out

    def distance(self, p_xy):
        """Distance [m] from each p_xy to the path."""
        P = np.atleast_2d(np.asarray(p_xy, float))
        d = np.linalg.norm(np.atleast_2d(self.point(self.project(P))) - P, axis=1)
        return float(d[0]) if np.ndim(p_xy) == 1 else d

    def table(self):
        """(s, p, t, κ) arrays of the tabulation."""
        return self._s, self._p, self._t, self._k


def sample_control_points(order: int, seed: int, H: float = 0.40, W: float = 0.60,
                          padding: float = 0.04, min_radius: float = 0.035,
                          end_extension: float = 0.0, max_tries: int = 2000,
                          return_attempts: bool = False):
    """Random control points of an order-``order`` Bézier curve in an H × W area [m].

    n_ctrl = order + 1 points are drawn uniformly in the unit square with
    ``numpy.random.default_rng([order, seed])`` and scaled per axis so that they span exactly
    [−H/2, H/2] (world x) × [−W/2, W/2] (world y): the curve, inside their convex hull, fits
    the area. A draw is rejected and redrawn (same generator) while

    * the curve self-intersects with padding ``padding`` (see
      :meth:`BezierCurve.self_intersects`; straight run-outs of ``end_extension`` [m] at both
      ends included), or
    * its minimum radius of curvature is below ``min_radius`` [m]. The groove is 2·r_pin + c
      wide; on the inside of a bend the wall's radius is R − (r_pin + c/2), and the pin can only
      roll round it cleanly if that is ≥ r_pin, i.e. R ≥ 2·r_pin + c/2 = 31.5 mm for the
      paper's r_pin = 15 mm and c = 3 mm. The default 35 mm adds 3.5 mm margin.
      (:class:`PlayboardParams` enforces this bound.)

    Returns the (order + 1, 2) points relative to the area centre (and, with
    ``return_attempts``, the number of draws used). Raises ValueError after ``max_tries``.

    Measured with the defaults and ``end_extension = PlayboardParams().max_run_out()``
    (0.05 m), seeds 0–99: draws per accepted curve 1.34 / 2.75 / 5.65 / 10.3 (rejection rate
    25 / 64 / 82 / 90 %) for orders 2 / 3 / 4 / 5, at most 41 draws; on 2000 raw draws per
    order the curvature bound alone rejects 31 / 65 / 80 / 90 % and the padding check alone
    15 / 39 / 54 / 66 %. 0.04–0.12 s per accepted curve.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng([int(order), int(seed)])
    for attempt in range(1, max_tries + 1):
        raw = rng.uniform(size=(order + 1, 2))
        lo, hi = raw.min(axis=0), raw.max(axis=0)
        if np.any(hi - lo < 1e-6):
            continue
        ctrl = ((raw - lo) / (hi - lo) - 0.5) * np.array([H, W])
        curve = BezierCurve(ctrl)
        if curve.min_radius_of_curvature() < min_radius:
            continue
        if curve.self_intersects(padding, (end_extension, end_extension)):
            continue
        return (ctrl, attempt) if return_attempts else ctrl
    raise ValueError(
        f"no admissible order-{order} curve for seed {seed} in {max_tries} draws "
        f"(padding {padding} m, min_radius {min_radius} m)")


# =============================================================================================
# 3. Train placement along the groove (pure geometry again).
# =============================================================================================


class TrainTable:
    """Train poses along the groove, tabulated by the rear pin's arc length a.

    For each a (every GroovePath._DS): the front pin at the first b > a with |c(b) − c(a)| =
    pin_spacing, the reference point m = (c(a) + c(b))/2, its arc-length position s = the
    projection of m, and the heading ψ of c(b) − c(a), unwrapped to within π of the path
    heading at s. s(a) must increase; any non-increasing entries (only possible on a curve too
    tight for the pins, e.g. a noisy baseline model) are dropped.
    """

    def __init__(self, path: GroovePath, d: float, a_lo: float, a_hi: float):
        s_tab, p_tab, _, _ = path.table()
        ds = s_tab[1] - s_tab[0]
        i_lo = max(int(np.searchsorted(s_tab, a_lo)) - 1, 0)
        i_hi = min(int(np.searchsorted(s_tab, a_hi)) + 1, len(s_tab) - 1)
        win = math.ceil(0.5 * math.pi * d / ds) + 2  # arc ≤ (π/2)·chord for R ≥ d/2
        idx = np.arange(i_lo, i_hi + 1)
        offs = np.arange(1, win + 1)
        cols = np.minimum(idx[:, None] + offs[None, :], len(s_tab) - 1)
        chord = np.linalg.norm(p_tab[cols] - p_tab[idx][:, None, :], axis=2)
        reach = chord >= d
        ok = reach.any(axis=1)
        first = np.argmax(reach, axis=1)  # first column with chord >= d
        idx, first, chord = idx[ok], first[ok], chord[ok]
        rows = np.arange(len(idx))
        c1 = chord[rows, first]
        c0 = np.where(first > 0, chord[rows, np.maximum(first - 1, 0)], 0.0)
        lam = (d - c0) / np.maximum(c1 - c0, 1e-300)
        a = s_tab[idx]
        b = s_tab[idx] + (first + lam) * ds
        # Exact points at the interpolated front-pin arc lengths.
        pa, pb = path.point(a), path.point(b)
        mid = 0.5 * (pa + pb)
        s = path.project_near(mid, 0.5 * (a + b), 0.5 * (b - a))
        chord = pb - pa
        psi = np.arctan2(chord[:, 1], chord[:, 0])
        phi = path.heading(s)
        psi = psi + 2.0 * math.pi * np.round((phi - psi) / (2.0 * math.pi))
        running_max = np.maximum.accumulate(s)
        keep = np.concatenate([[True], s[1:] > running_max[:-1]])
        self.s, self.a, self.b = s[keep], a[keep], b[keep]
        self.xy, self.psi = mid[keep], psi[keep]

    def at(self, s: float):
        """(reference point xy, heading ψ, rear arc a, front arc b) at arc-length position s."""
        if not self.s[0] - 1e-12 <= s <= self.s[-1] + 1e-12:
            raise ValueError(f"s = {s} outside the tabulated range [{self.s[0]}, {self.s[-1]}]")
        xy = np.array([np.interp(s, self.s, self.xy[:, 0]), np.interp(s, self.s, self.xy[:, 1])])
        return (xy, float(np.interp(s, self.s, self.psi)), float(np.interp(s, self.s, self.a)),
                float(np.interp(s, self.s, self.b)))

    def s_at_front(self, b: float) -> float:
        """Arc-length position s when the front pin is at arc length b."""
        return float(np.interp(b, self.b, self.s))

"""A running model of the mechanism from the gripper's own motion — pure numpy, no Drake.

The servo (tacman_drake.servo) keeps the poses X_WG* its tactile feedback says the grasp frame
should have (the measured gripper pose composed with the motion that restores the reference
contact: the handle's grasp frame) and fits the simplest mechanism that explains them:

* ``prismatic``: the orientation did not change (< ``min_angle``) and the points lie on a line:
  the axis is the line's direction, oriented along the motion;
* ``revolute``: the relative rotations R_i·R_0ᵀ share one axis a (their rotation vectors are
  collinear) and the points, projected on the plane ⊥ a, lie on a circle: the hinge axis a through
  the circle's centre, the radius its radius (a geometric least-squares circle, Gauss–Newton from
  the algebraic Kåsa fit), and stay in one plane ⊥ a (the residual counts the spread along a);
* ``other``: neither fits within its residual bound (a screw, a coupled slide-and-tilt, a
  Bézier groove): the mean curvature θ/L (rad/m) of the path so far;
* ``unknown``: fewer than ``min_samples`` samples or less than ``min_travel`` of travel.

Uncertainties are one standard deviation from the fit's own residuals: the axis's angle (rad)
from the slope covariance of the line (prismatic) or the rotation vectors' scatter about their
axis (revolute); the radius (m) from the Gauss–Newton normal equations of the circle fit.

This is §VI's "accumulated insight into the object's kinematics", made explicit. It reads
nothing but poses the robot itself measured.
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

KINDS = ("unknown", "prismatic", "revolute", "other")
"""Estimate kinds, in the order of their code on the ``articulation`` port."""

PORT_SIZE = 15
"""Length of :meth:`ArticulationEstimate.as_vector`."""


@dataclass
class ArticulationEstimate:
    """One fit. Lengths in m, angles in rad, curvature in rad/m; NaN where a kind has no value."""

    kind: str = "unknown"
    axis_W: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    """Prismatic: unit direction of the motion. Revolute: unit hinge axis, the motion a positive
    rotation about it (right hand)."""
    point_W: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    """Revolute: the point of the hinge axis nearest the first sample."""
    radius: float = float("nan")
    """Revolute: distance of the grasp point from the hinge axis, m."""
    curvature: float = float("nan")
    """Total rotation over path length, rad/m (every kind with travel)."""
    axis_std: float = float("nan")
    radius_std: float = float("nan")
    residual: float = float("nan")
    """RMS distance of the samples from the fitted line or circle, m."""
    travel: float = 0.0
    """Path length of the samples, m."""
    angle: float = 0.0
    """Rotation between the first and last sample, rad."""
    n: int = 0

    def as_vector(self) -> np.ndarray:
        """[kind code, axis_W (3), point_W (3), radius, curvature, axis_std, radius_std, residual,
        travel, angle, n] — the ``articulation`` port's layout (PORT_SIZE entries)."""
        return np.concatenate([[KINDS.index(self.kind)], self.axis_W, self.point_W,
                               [self.radius, self.curvature, self.axis_std, self.radius_std, self.residual,
                                self.travel, self.angle, self.n]])

    @classmethod
    def from_vector(cls, v) -> "ArticulationEstimate":
        v = np.asarray(v, dtype=float)
        if v.shape != (PORT_SIZE,):
            raise ValueError(f"an articulation vector has {PORT_SIZE} entries, got {v.shape}")
        return cls(KINDS[int(v[0])], v[1:4].copy(), v[4:7].copy(), *map(float, v[7:14]), n=int(v[14]))

    def to_record(self) -> dict:
        """JSON-ready, rounded (mm, degrees where a person reads them)."""
        def r(x, k=4):
            return None if not np.isfinite(x) else round(float(x), k)

        out = {"kind": self.kind, "n": self.n, "travel_mm": r(1e3 * self.travel, 2),
               "angle_deg": r(np.degrees(self.angle), 3), "residual_mm": r(1e3 * self.residual, 3),
               "axis_W": None if not np.all(np.isfinite(self.axis_W)) else [r(x, 5) for x in self.axis_W],
               "axis_std_deg": r(np.degrees(self.axis_std), 3)}
        if self.kind == "revolute":
            out.update(point_W=[r(x, 5) for x in self.point_W], radius_mm=r(1e3 * self.radius, 2),
                       radius_std_mm=r(1e3 * self.radius_std, 2))
        if self.kind == "other":
            out["curvature_per_m"] = r(self.curvature, 4)
        return out


def _fit_circle_2d(q: np.ndarray):
    """Geometric least-squares circle through 2-D points: (centre, radius, rms, radius_std)."""
    x, y = q[:, 0], q[:, 1]
    A = np.column_stack([x, y, np.ones(len(q))])
    b = x ** 2 + y ** 2
    (a0, a1, a2), *_ = np.linalg.lstsq(A, b, rcond=None)  # Kåsa: x²+y² = a0·x + a1·y + a2
    c = np.array([a0 / 2, a1 / 2])
    rho = float(np.sqrt(max(a2 + c @ c, 0.0)))
    for _ in range(10):  # Gauss–Newton on r_i = |q_i − c| − ρ
        d = q - c
        dist = np.linalg.norm(d, axis=1)
        dist = np.where(dist > 1e-12, dist, 1e-12)
        res = dist - rho
        J = np.column_stack([-d / dist[:, None], -np.ones(len(q))])
        step, *_ = np.linalg.lstsq(J, -res, rcond=None)
        c, rho = c + step[:2], rho + step[2]
        if np.linalg.norm(step) < 1e-10:
            break
    d = q - c
    dist = np.linalg.norm(d, axis=1)
    res = dist - rho
    dof = max(len(q) - 3, 1)
    sigma2 = float(res @ res) / dof
    J = np.column_stack([-d / np.maximum(dist, 1e-12)[:, None], -np.ones(len(q))])
    try:
        cov = sigma2 * np.linalg.inv(J.T @ J)
        rho_std = float(np.sqrt(max(cov[2, 2], 0.0)))
    except np.linalg.LinAlgError:
        rho_std = float("inf")
    return c, float(abs(rho)), float(np.sqrt(np.mean(res ** 2))), rho_std


def estimate_articulation(R_WG, p_WG, *, min_samples: int = 5, min_travel: float = 0.01,
                          min_angle: float = np.radians(3.0), line_tolerance: float = 2e-3,
                          circle_tolerance: float = 2e-3, axis_tolerance: float = np.radians(5.0),
                          ) -> ArticulationEstimate:
    """Fits a prismatic or revolute joint to a sequence of grasp-frame poses (module docstring).

    ``R_WG``: (n, 3, 3) rotations; ``p_WG``: (n, 3) positions, m, in time order.
    ``line_tolerance``, ``circle_tolerance``: largest RMS residual of a line / circle that still
    counts as one, m. ``axis_tolerance``: largest RMS angle of the rotation vectors about their
    common axis (scaled by the rotation) for a revolute fit, rad.
    """
    R = np.asarray(R_WG, dtype=float)
    p = np.asarray(p_WG, dtype=float)
    if R.ndim != 3 or R.shape[1:] != (3, 3) or p.shape != (len(R), 3):
        raise ValueError(f"estimate_articulation needs (n, 3, 3) rotations and (n, 3) positions, got "
                         f"{R.shape} and {p.shape}")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
        raise ValueError("estimate_articulation got non-finite poses")
    n = len(p)
    travel = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if n > 1 else 0.0
    if n < min_samples or travel < min_travel:
        return ArticulationEstimate(travel=travel, n=n)
    rel = Rotation.from_matrix(R) * Rotation.from_matrix(R[0]).inv()  # R_i·R_0ᵀ, world frame
    w = rel.as_rotvec()
    angle = float(np.linalg.norm(w[-1]))
    curvature = angle / travel

    # Line: principal direction of the points.
    centroid = p.mean(axis=0)
    _, sv, Vt = np.linalg.svd(p - centroid)
    u = Vt[0] * np.sign(Vt[0] @ (p[-1] - p[0]) or 1.0)
    along = (p - centroid) @ u
    line_res = float(np.sqrt(np.mean(np.sum((p - centroid - np.outer(along, u)) ** 2, axis=1))))
    if angle < min_angle and line_res <= line_tolerance:
        spread = float(np.std(along))
        axis_std = float(np.arctan2(line_res, spread * np.sqrt(n))) if spread > 0 else float("inf")
        return ArticulationEstimate("prismatic", u, np.full(3, np.nan), float("nan"), curvature, axis_std,
                                    float("nan"), line_res, travel, angle, n)

    if angle >= min_angle:
        # Hinge axis: the common direction of the rotation vectors, weighted by their size.
        _, _, Vw = np.linalg.svd(w)
        a = Vw[0] * np.sign(Vw[0] @ w[-1] or 1.0)
        theta = w @ a
        off_axis = w - np.outer(theta, a)
        axis_rms = float(np.sqrt(np.mean(np.sum(off_axis ** 2, axis=1)) / max(np.mean(theta ** 2), 1e-12)))
        # Circle in the plane ⊥ a.
        e1 = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(e1) < 0.5:
            e1 = np.cross(a, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        q = np.column_stack([(p - p[0]) @ e1, (p - p[0]) @ e2])
        c, rho, circle_res, rho_std = _fit_circle_2d(q)
        # A hinge keeps the points in one plane ⊥ a; a screw or a slide-and-tilt does not.
        axial = (p - p[0]) @ a
        circle_res = float(np.sqrt(circle_res ** 2 + np.mean((axial - axial.mean()) ** 2)))
        point = p[0] + c[0] * e1 + c[1] * e2
        if circle_res <= circle_tolerance and axis_rms <= axis_tolerance:
            axis_std = axis_rms / np.sqrt(n)
            return ArticulationEstimate("revolute", a, point, rho, curvature, float(axis_std), rho_std,
                                        circle_res, travel, angle, n)
        return ArticulationEstimate("other", a, np.full(3, np.nan), float("nan"), curvature,
                                    float(axis_rms), float("nan"), circle_res, travel, angle, n)
    return ArticulationEstimate("other", u, np.full(3, np.nan), float("nan"), curvature, float("nan"),
                                float("nan"), line_res, travel, angle, n)


def axis_angle_error(a, b, *, signed: bool = True) -> float:
    """Angle between two directions, rad; ``signed=False`` ignores their sense (a line)."""
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    b = np.asarray(b, dtype=float) / np.linalg.norm(b)
    c = float(np.clip(a @ b, -1.0, 1.0))
    return float(np.arccos(c if signed else abs(c)))

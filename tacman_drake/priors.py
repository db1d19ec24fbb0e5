"""Kinematic priors for the pre-planned baseline: the true model, corrupted as in §V-B.

The paper corrupts the ideal model with ξ ~ N(0, σ²), σ² = 0.01 (σ = 0.1), in the model's own
units:

* revolute (doors): the handle's trajectory radius, r_m = r_gt + ξ [m];
* prismatic (drawers): the opening direction's angle, θ_m = θ_gt + ξ [rad] (a yaw about world z);
* Bézier playboards: every control point but the start, p_m = p_gt + [ξ, ξ]ᵀ [m].

The imperfect-prior experiment (Fig. 8) instead scales the radius by a known factor (+10 %).
The ice machine and the vise have no noise model in the paper; their prior is the true one.

A prior is a path s ↦ X_WH(s) (handle frame in world, s in the object's progress units) plus
the progress ``s_end`` the planner aims for and ``handle_speed`` |dp_WH/ds| at the start (m per
unit of s), which turns a handle speed in m/s into ds/dt.
"""

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from tacman_drake.objects import ObjectKinematics
from tacman_drake.objects.params import ObjectParams, hinge_line, joint_type

#: σ of the paper's ξ: variance 0.01 → standard deviation 0.1 (m or rad).
PAPER_XI_STD = 0.1
#: Smallest |radius| of a corrupted revolute prior, m (a draw closer to 0 is floored here).
MIN_RADIUS = 1e-3


@dataclass
class Prior:
    """A model of the handle's path: ``X_WH(s)``, the target ``s_end`` and |dp/ds| at s = 0."""

    X_WH: Callable[[float], RigidTransform]
    s_end: float
    handle_speed: float
    description: str


def _rotation_about(axis, angle: float) -> RotationMatrix:
    from pydrake.common.eigen_geometry import AngleAxis

    return RotationMatrix(AngleAxis(angle, np.asarray(axis, dtype=float) / np.linalg.norm(axis)))


def revolute_prior(params: ObjectParams, *, radius_error: float = 0.0,
                   radius_scale: float = 1.0, s_end: float) -> Prior:
    """A circular arc about the true hinge axis whose radius is ``scale·r + error`` [m]: the
    hinge point is moved along the handle-to-hinge line so that the handle starts where it is."""
    p_WO, a = hinge_line(params)
    a = np.asarray(a, dtype=float)
    X_WH0 = ObjectKinematics(params).X_WH(0.0)
    p_WH0 = X_WH0.translation()
    r_vec = p_WH0 - np.asarray(p_WO)
    r_vec = r_vec - a * (a @ r_vec)  # perpendicular to the axis
    r_gt = float(np.linalg.norm(r_vec))
    r_m = radius_scale * r_gt + radius_error
    # §V-B does not clip the radius: a negative r_m is an arc of radius |r_m| with the same
    # initial tangent, bending the other way (its hinge on the other side of the handle, turning
    # the other way). Only |r_m| → 0 is degenerate: it is floored at 1 mm.
    if abs(r_m) < MIN_RADIUS:
        r_m = MIN_RADIUS if r_m >= 0 else -MIN_RADIUS
    p_WOm = p_WH0 - r_vec / r_gt * r_m

    sense = 1.0 if r_m > 0 else -1.0  # a hinge on the other side turns the other way

    def X_WH(s: float) -> RigidTransform:
        R = _rotation_about(a, sense * s)  # the handle frame turns with the door
        return RigidTransform(R @ X_WH0.rotation(), p_WOm + R.multiply(p_WH0 - p_WOm))

    return Prior(X_WH, s_end, abs(r_m), f"arc r_m = {r_m:.4f} m (true {r_gt:.4f} m)")


def prismatic_prior(params: ObjectParams, *, angle_error: float = 0.0, s_end: float) -> Prior:
    """A straight line along the true opening direction yawed by ``angle_error`` [rad] about z."""
    kin = ObjectKinematics(params)
    X_WH0 = kin.X_WH(0.0)
    h = 1e-4
    d = (kin.X_WH(h).translation() - X_WH0.translation()) / h
    d_m = _rotation_about([0, 0, 1], angle_error).multiply(d)

    def X_WH(s: float) -> RigidTransform:
        return RigidTransform(X_WH0.rotation(), X_WH0.translation() + s * d_m)

    return Prior(X_WH, s_end, float(np.linalg.norm(d)),
                 f"line yawed by {math.degrees(angle_error):.2f} deg")


def true_prior(params: ObjectParams, *, s_end: float) -> Prior:
    kin = ObjectKinematics(params)
    h = 1e-4
    speed = float(np.linalg.norm(kin.X_WH(h).translation() - kin.X_WH(0.0).translation()) / h)
    return Prior(kin.X_WH, s_end, speed, "true model")


def make_prior(params: ObjectParams, *, xi_std: float = 0.0, radius_scale: float = 1.0,
               rng: np.random.Generator | None = None) -> Prior:
    """The pre-planned baseline's model of ``params``: the true kinematics corrupted by one draw
    of ξ ~ N(0, xi_std²) per corrupted quantity (see module docstring); ``radius_scale``
    multiplies a revolute radius (the imperfect-prior experiment: 1.1)."""
    if not xi_std >= 0:
        raise ValueError(f"xi_std must be >= 0, got {xi_std}")
    if not radius_scale > 0:
        raise ValueError(f"radius_scale must be > 0, got {radius_scale}")
    rng = np.random.default_rng(0) if rng is None else rng
    kin = ObjectKinematics(params)
    jt = joint_type(params.kind)
    if jt == "curve":
        board = kin.board
        model = board.perturbed(xi_std, rng) if xi_std > 0 else board
        return Prior(model.X_WH, float(model.target), 1.0,
                     f"Bézier with control points + N(0, {xi_std}²)")
    target = kin.target
    if jt == "prismatic":
        s_end = min(1.1 * target, params.travel)
        return prismatic_prior(params, angle_error=rng.normal(0.0, xi_std) if xi_std else 0.0,
                               s_end=s_end)
    if jt == "revolute":
        return revolute_prior(params, radius_error=rng.normal(0.0, xi_std) if xi_std else 0.0,
                              radius_scale=radius_scale, s_end=min(1.1 * target, params.max_angle))
    s_end = 1.1 * target if jt == "screw" else min(1.1 * target, params.travel)
    return true_prior(params, s_end=s_end)

"""The articulation estimate on synthetic gripper paths with known joints (pure numpy)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacman_drake.articulation import (
    PORT_SIZE,
    ArticulationEstimate,
    axis_angle_error,
    estimate_articulation,
)

RNG = np.random.default_rng(3)


def hinge_path(axis, point, p0, angles, noise=0.0):
    """Poses of a grasp frame turned about a hinge (axis through point) by each angle."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    R0 = Rotation.from_rotvec([0.1, -0.2, 0.3])
    R, p = [], []
    for a in angles:
        rot = Rotation.from_rotvec(a * axis)
        R.append((rot * R0).as_matrix())
        p.append(point + rot.apply(np.asarray(p0) - point) + RNG.normal(0, noise, 3))
    return np.array(R), np.array(p)


def test_prismatic_axis_from_a_noisy_line():
    d = np.array([-0.9, 0.3, 0.1])
    d /= np.linalg.norm(d)
    s = np.linspace(0, 0.25, 120)
    p = np.array([0.7, 0.0, 0.35]) + np.outer(s, d) + RNG.normal(0, 0.2e-3, (len(s), 3))
    R = np.repeat(np.eye(3)[None], len(s), axis=0)
    est = estimate_articulation(R, p)
    assert est.kind == "prismatic"
    assert np.degrees(axis_angle_error(est.axis_W, d)) < 0.3  # signed: the sense of the motion too
    assert 0 < est.axis_std < np.radians(0.3)
    assert est.travel > 0.25 and est.residual < 0.5e-3


def test_revolute_axis_and_radius_from_a_60_degree_arc():
    axis, point = np.array([0.0, 0.0, -1.0]), np.array([0.75, 0.2, 0.35])
    p0 = np.array([0.72, 0.0, 0.35])  # 0.2022 m from the axis
    R, p = hinge_path(axis, point, p0, np.linspace(0, np.radians(60), 150), noise=0.2e-3)
    est = estimate_articulation(R, p)
    assert est.kind == "revolute"
    assert np.degrees(axis_angle_error(est.axis_W, axis)) < 0.5
    radius = np.linalg.norm((p0 - point)[:2])
    assert abs(est.radius - radius) < 1e-3
    assert 0 < est.radius_std < 1e-3
    d = est.point_W - point  # the fitted axis passes through the true one
    assert np.linalg.norm(d - (d @ axis) * axis) < 1e-3
    assert est.angle == pytest.approx(np.radians(60), abs=1e-6)


def test_short_arc_has_a_larger_radius_uncertainty_than_a_long_one():
    axis, point, p0 = np.array([0, 1.0, 0]), np.zeros(3), np.array([0.3, 0, 0])
    short = estimate_articulation(*hinge_path(axis, point, p0, np.linspace(0, 0.1, 40), 0.3e-3))
    long = estimate_articulation(*hinge_path(axis, point, p0, np.linspace(0, 1.0, 40), 0.3e-3))
    assert short.kind == long.kind == "revolute"
    assert short.radius_std > 3 * long.radius_std


def test_a_screw_is_other_not_revolute():
    # Turning about z while advancing along it: the points leave the plane ⊥ the axis.
    angles = np.linspace(0, np.pi / 2, 60)
    R, p = hinge_path([0, 0, 1.0], np.zeros(3), [0.1, 0, 0], angles)
    p[:, 2] += 0.10 / (2 * np.pi) * angles * 4  # a 0.4 m/turn helix: 0.1 m over the quarter turn
    est = estimate_articulation(R, p)
    assert est.kind == "other"
    assert est.curvature == pytest.approx(est.angle / est.travel)


def test_too_little_travel_is_unknown():
    p = np.array([[0, 0, 0], [0.001, 0, 0], [0.002, 0, 0], [0.003, 0, 0], [0.004, 0, 0.0]])
    est = estimate_articulation(np.repeat(np.eye(3)[None], 5, axis=0), p)
    assert est.kind == "unknown" and est.travel == pytest.approx(0.004)


def test_bad_input_is_an_error():
    with pytest.raises(ValueError, match="rotations"):
        estimate_articulation(np.zeros((3, 3)), np.zeros((3, 3)))
    p = np.zeros((6, 3))
    p[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        estimate_articulation(np.repeat(np.eye(3)[None], 6, axis=0), p)


def test_vector_round_trip():
    R, p = hinge_path([0, 0, 1.0], np.zeros(3), [0.2, 0, 0], np.linspace(0, 1, 30))
    est = estimate_articulation(R, p)
    v = est.as_vector()
    assert v.shape == (PORT_SIZE,)
    back = ArticulationEstimate.from_vector(v)
    assert back.kind == est.kind and back.n == est.n == 30
    assert back.radius == pytest.approx(est.radius) and np.allclose(back.axis_W, est.axis_W)
    with pytest.raises(ValueError, match="entries"):
        ArticulationEstimate.from_vector(v[:-1])
    rec = back.to_record()
    assert rec["kind"] == "revolute" and rec["radius_mm"] == pytest.approx(200.0, abs=0.01)

"""tacman_drake.path_motion against the analytic arc and line."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacman_drake.path_motion import chord_direction_mid, path_curvature


def _on_hinge(theta: float, radius: float, axis_W=(0.0, 0.0, 1.0), R_H0=None) -> np.ndarray:
    """X_WH of a frame rigidly on a door of ``radius`` (m) about ``axis_W`` through the origin,
    turned by theta (rad); at theta = 0 it sits at (radius, 0, 0) with orientation R_H0."""
    R = Rotation.from_rotvec(theta * np.asarray(axis_W)).as_matrix()
    R_H0 = np.eye(3) if R_H0 is None else R_H0
    X = np.eye(4)
    X[:3, :3] = R @ R_H0
    X[:3, 3] = R @ np.array([radius, 0.0, 0.0])
    return X


@pytest.mark.parametrize("radius", [0.2, 0.5, 1.3])
def test_hinge_curvature_is_one_over_the_radius_about_the_axis(radius):
    a, b = _on_hinge(0.3, radius), _on_hinge(0.3 + 0.04, radius)
    chord = 2 * radius * np.sin(0.02)  # the chord, not the arc: κ = θ / |chord|
    np.testing.assert_allclose(path_curvature(a, b), [0.0, 0.0, 0.04 / chord], rtol=1e-12)
    np.testing.assert_allclose(path_curvature(b, a), [0.0, 0.0, -0.04 / chord], rtol=1e-12)


def test_chord_in_the_midway_frame_is_the_tangent_seen_by_the_handle():
    R_H0 = Rotation.from_euler("xyz", [0.3, -0.5, 1.1]).as_matrix()  # any grasp orientation
    tangent_H = R_H0.T @ np.array([0.0, 1.0, 0.0])  # the tangent at theta = 0, in H
    for theta, span in [(0.0, 0.01), (0.7, 0.2), (1.2, 0.5)]:
        a, b = _on_hinge(theta, 0.5, R_H0=R_H0), _on_hinge(theta + span, 0.5, R_H0=R_H0)
        np.testing.assert_allclose(chord_direction_mid(a, b), tangent_H, atol=1e-12)
        # in the newer frame the same chord lags the tangent by half the turn
        d = b[:3, 3] - a[:3, 3]
        lagged = b[:3, :3].T @ d / np.linalg.norm(d)
        assert np.degrees(np.arccos(lagged @ tangent_H)) == pytest.approx(np.degrees(span / 2), rel=1e-9)


def test_a_line_has_no_curvature_and_its_own_direction():
    R = Rotation.from_rotvec([0.2, 0.1, -0.4]).as_matrix()
    a, b = np.eye(4), np.eye(4)
    a[:3, :3] = b[:3, :3] = R
    a[:3, 3], b[:3, 3] = [0.1, 0.2, 0.3], [0.1, 0.2 + 0.006, 0.3 - 0.008]
    np.testing.assert_allclose(path_curvature(a, b), 0.0, atol=1e-15)
    np.testing.assert_allclose(chord_direction_mid(a, b), R.T @ np.array([0.0, 0.6, -0.8]), atol=1e-12)


def test_coincident_positions():
    a = _on_hinge(0.2, 0.5)
    np.testing.assert_array_equal(chord_direction_mid(a, a), np.zeros(3))
    with pytest.raises(ValueError, match="same position"):
        path_curvature(a, a)

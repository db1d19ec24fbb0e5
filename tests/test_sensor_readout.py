"""The sensor's geometric readout (depth_under_markers) against hand-built contact surfaces."""

import numpy as np
import pytest

from tacman_drake.sensor import depth_under_markers

GRID = np.array([[y, z] for z in (-0.009, 0.0, 0.009) for y in (-0.009, 0.0, 0.009)])


def _flat_patch(depth, y0, y1, z0, z1):
    """Two triangles at x = depth covering [y0, y1] × [z0, z1] (pad frame P)."""
    p = np.array([[depth, y0, z0], [depth, y1, z0], [depth, y1, z1], [depth, y0, z1]])
    return p, np.array([[0, 1, 2], [0, 2, 3]])


def test_flat_patch_reads_its_depth_and_pressure_only_under_it():
    p, tris = _flat_patch(1e-3, -0.012, 0.012, -0.004, 0.004)  # covers the middle row
    pressure = np.full(4, 5.0e4)
    d, pr = depth_under_markers(p, pressure, tris, GRID)
    middle = np.isclose(GRID[:, 1], 0.0)
    np.testing.assert_allclose(d[middle], 1e-3, rtol=1e-12)
    np.testing.assert_allclose(pr[middle], 5.0e4, rtol=1e-12)
    assert np.all(d[~middle] == 0) and np.all(pr[~middle] == 0)


def test_tilted_patch_interpolates_linearly():
    # depth grows linearly with y: x = 1 mm + 0.05·y
    p = np.array([[1e-3 + 0.05 * y, y, z] for y, z in [(-0.012, -0.012), (0.012, -0.012),
                                                        (0.012, 0.012), (-0.012, 0.012)]])
    d, _ = depth_under_markers(p, np.zeros(4), np.array([[0, 1, 2], [0, 2, 3]]), GRID)
    np.testing.assert_allclose(d, 1e-3 + 0.05 * GRID[:, 0], rtol=1e-9)


@pytest.mark.parametrize("tilt", [1e-9, -1e-9, 1e-7, -1e-7])
def test_edge_on_wall_never_reads_far_from_itself(tilt):
    # A handle's side wall inside the gel: the plane z = −7.5 mm from x = 0 to 1 mm, slightly
    # tilted (as the real contact surface is). It must not report depth at markers 1.5 mm away
    # (regression: a sliver's barycentric tolerance once covered the whole grid).
    p = np.array([[0.0, -0.012, -0.0075], [0.0, 0.012, -0.0075], [1e-3, 0.012, -0.0075 + tilt],
                  [1e-3, -0.012, -0.0075 + tilt]])
    d, pr = depth_under_markers(p, np.full(4, 5e4), np.array([[0, 1, 2], [0, 2, 3]]), GRID)
    assert np.all(d == 0) and np.all(pr == 0)


def test_deepest_surface_wins():
    shallow, tris = _flat_patch(0.4e-3, -0.012, 0.012, -0.012, 0.012)
    deep, _ = _flat_patch(1.2e-3, -0.012, 0.012, -0.012, 0.012)
    p = np.vstack([shallow, deep])
    tris = np.vstack([tris, tris + 4])
    d, _ = depth_under_markers(p, np.zeros(8), tris, GRID)
    np.testing.assert_allclose(d, 1.2e-3)


@pytest.mark.parametrize("n_tris", [0])
def test_no_surface_reads_zero(n_tris):
    d, pr = depth_under_markers(np.zeros((0, 3)), np.zeros(0), np.zeros((n_tris, 3), dtype=int), GRID)
    assert np.all(d == 0) and np.all(pr == 0)


def test_recorded_grasp_surface_reads_only_under_the_bar():
    """A real contact surface (pad frame) recorded from the drawer grasp at rest.

    It holds the bar's flat face and its two side walls inside the gel. The bar spans
    z ∈ [−7.5, 7.5] mm, so rows z = ±9 mm must read 0 and rows |z| ≤ 6 mm the bar's depth. Before
    the wall filter, an edge-on wall sliver made marker 6 (z = −9 mm) flicker to 1.05 mm.
    Regenerate: simulate the drawer grasp (tests/test_station.py fixture) and save
    contact_surface_in_pad(...) of the left pad with np.savez(p=..., tris=..., pr=...).
    """
    from tacman_drake.gripper import GelParams

    data = np.load(__file__.replace("test_sensor_readout.py", "data/grasp_surface_with_walls.npz"))
    yz = GelParams().marker_positions()[:, 1:]
    d, _ = depth_under_markers(data["p"], data["pr"], data["tris"], yz)
    outside = np.abs(yz[:, 1]) > 0.0075
    assert np.all(d[outside] == 0)
    np.testing.assert_allclose(d[~outside], 1.0468e-3, rtol=0.02)


def test_fan_triangles_of_mixed_polygons():
    """A triangle, a quad and a pentagon: (v_0, v_k, v_{k+1}) face by face; no faces, none."""
    from tacman_drake.sensor import fan_triangles

    data = np.array([3, 0, 1, 2, 4, 3, 4, 5, 6, 5, 7, 8, 9, 10, 11])
    assert fan_triangles(data).tolist() == [[0, 1, 2], [3, 4, 5], [3, 5, 6], [7, 8, 9], [7, 9, 10],
                                            [7, 10, 11]]
    assert fan_triangles(np.zeros(0, dtype=int)).shape == (0, 3)

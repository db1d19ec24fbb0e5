"""The rigid pad's readout helpers give bit-identical results to their plain reference forms.

``fan_triangles``, ``depth_under_markers``, the lazy pressure of ``contact_surface_in_pad`` and
``_transform_to_array`` are written for speed (a Python scan on a list, coordinate-major corners
gathered at once, depths interpolated only where a marker is inside, a mask in place of
``np.unique``, one pybind call for a pose); closed-loop records are compared field by field, so
each must return exactly what the straightforward version below returns: the same values, the
same signs of zero, the same NaNs, the same tie-breaking.
"""

import numpy as np
import pytest
from pydrake.geometry import PolygonSurfaceMesh
from pydrake.math import RigidTransform, RollPitchYaw

from tacman_drake.gripper import GelParams
from tacman_drake.sensor import (
    _fan_triangles_cached,
    _transform_to_array,
    contact_surface_in_pad,
    depth_under_markers,
    fan_triangles,
)

YZ = GelParams().marker_positions()[:, 1:]  # the 7 × 7 grid, 3 mm pitch


# --- The reference forms (the readout as first written) -------------------------------------------

def _fan_reference(face_data):
    out, i = [], 0
    while i < len(face_data):
        n = int(face_data[i])
        out += [[face_data[i + 1], face_data[i + 1 + k], face_data[i + 2 + k]] for k in range(1, n - 1)]
        i += n + 1
    return np.array(out, dtype=int).reshape(-1, 3)


def _depth_reference(p_PV, pressure, tris, yz_markers):
    if not callable(pressure):
        pressure = np.asarray(pressure, dtype=float).__getitem__
    m = len(yz_markers)
    depth, press = np.zeros(m), np.zeros(m)
    if len(tris) == 0:
        return depth, press
    a, b, c = p_PV[tris[:, 0]], p_PV[tris[:, 1]], p_PV[tris[:, 2]]
    ab, ac = b - a, c - a
    n_x = ab[:, 1] * ac[:, 2] - ab[:, 2] * ac[:, 1]
    n_y = ab[:, 2] * ac[:, 0] - ab[:, 0] * ac[:, 2]
    n_z = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    facing = n_x * n_x > (0.2**2) * (n_x * n_x + n_y * n_y + n_z * n_z)
    lo, hi = yz_markers.min(axis=0), yz_markers.max(axis=0)
    tri_hi = np.maximum(np.maximum(a[:, 1:], b[:, 1:]), c[:, 1:])
    tri_lo = np.minimum(np.minimum(a[:, 1:], b[:, 1:]), c[:, 1:])
    keep = (facing & (np.abs(n_x) > 1e-14) & (tri_hi[:, 0] >= lo[0]) & (tri_hi[:, 1] >= lo[1])
            & (tri_lo[:, 0] <= hi[0]) & (tri_lo[:, 1] <= hi[1]))
    if not np.any(keep):
        return depth, press
    a, b, c, tk, det = a[keep], b[keep], c[keep], tris[keep], n_x[keep]
    e1, e2 = b[:, 1:] - a[:, 1:], c[:, 1:] - a[:, 1:]
    dy = yz_markers[:, 0:1] - a[None, :, 1]
    dz = yz_markers[:, 1:2] - a[None, :, 2]
    inv = 1.0 / det
    l1 = (dy * e2[:, 1] - dz * e2[:, 0]) * inv
    l2 = (dz * e1[:, 0] - dy * e1[:, 1]) * inv
    l0 = 1.0 - l1 - l2
    inside = (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
    x = np.where(inside, l0 * a[:, 0] + l1 * b[:, 0] + l2 * c[:, 0], -np.inf)
    best = np.argmax(x, axis=1)
    rows = np.arange(m)
    x_best = x[rows, best]
    hit = np.isfinite(x_best)
    if np.any(hit):
        r, k = rows[hit], best[hit]
        weights = np.stack([l0[r, k], l1[r, k], l2[r, k]], axis=1)
        depth[hit] = np.maximum(x_best[hit], 0.0)
        press[hit] = np.maximum(np.sum(weights * pressure(tk[best[hit]]), axis=1), 0.0)
    return depth, press


def _identical(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return (a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
            and np.array_equal(np.signbit(a), np.signbit(b)))


# --- Inputs ---------------------------------------------------------------------------------------

def _random_surface(rng, nt):
    """A triangle soup over and around the grid: tilted, flat, edge-on, sliver, duplicated and
    grid-aligned triangles (vertices on markers: ties between neighbours), vertices shared."""
    nv = 3 * nt
    p = np.empty((nv, 3))
    p[:, 0] = rng.choice([0.0, 1e-3, -2e-4]) + rng.normal(0, 5e-4, nv) * rng.integers(0, 2)
    p[:, 1:] = rng.uniform(-0.014, 0.014, (nv, 2))
    snap = rng.random(nv) < 0.3  # on the marker lattice
    p[snap, 1:] = np.round(p[snap, 1:] / 0.003) * 0.003
    tris = rng.integers(0, nv, (nt, 3))
    if nt > 2:
        tris[1] = tris[0]  # a duplicate: the first of equal depths must win
        tris[2] = tris[0][::-1]
    walls = rng.random(nv) < 0.1  # nearly edge-on: y-z collapsed to a line
    p[walls, 2] = p[walls, 1] * 0.5
    slivers = rng.random(nv) < 0.05
    p[slivers, 1:] = p[0, 1:] + rng.normal(0, 1e-9, (slivers.sum(), 2))
    return p, tris


def _cases():
    rng = np.random.default_rng(7)
    data = np.load(__file__.replace("test_sensor_speed_equivalence.py", "data/grasp_surface_with_walls.npz"))
    yield data["p"], data["pr"], data["tris"]
    for _ in range(300):
        p, tris = _random_surface(rng, int(rng.integers(1, 60)))
        pressure = rng.uniform(-1e3, 6e4, len(p))
        pressure[rng.random(len(p)) < 0.05] = 0.0
        yield p, pressure, tris
    p, tris = _random_surface(rng, 30)
    p[3] = np.nan
    p[7, 0] = np.inf
    p[11, 1] = -np.inf
    yield p, rng.uniform(0, 1e4, len(p)), tris  # non-finite vertices
    p, tris = _random_surface(rng, 20)
    p[:, 1] += 1.0
    yield p, np.ones(len(p)), tris  # nothing over the grid
    yield np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3), dtype=int)


@pytest.mark.parametrize("with_bounds", [False, True])
def test_depth_under_markers_matches_the_reference(with_bounds):
    bounds = (YZ.min(axis=0), YZ.max(axis=0)) if with_bounds else None
    with np.errstate(invalid="ignore", over="ignore"):  # the non-finite vertices' case
        _check_depth_cases(bounds)


def _check_depth_cases(bounds):
    for p, pressure, tris in _cases():
        want = _depth_reference(p, pressure, tris, YZ)
        got = depth_under_markers(p, pressure, tris, YZ, bounds)
        assert _identical(got[0], want[0]) and _identical(got[1], want[1])
        calls = []

        def lazy(v, values=np.asarray(pressure, dtype=float)):
            calls.append(v.shape)
            return values[v]

        got = depth_under_markers(p, lazy, tris, YZ, bounds)
        assert _identical(got[0], want[0]) and _identical(got[1], want[1])
        assert all(len(s) == 2 and s[1] == 3 for s in calls)


def test_fan_triangles_matches_the_reference_and_the_cache_is_read_only():
    rng = np.random.default_rng(3)
    for _ in range(200):
        data = []
        for _ in range(int(rng.integers(0, 30))):
            n = int(rng.integers(3, 9))
            data += [n] + rng.integers(0, 500, n).tolist()
        want = _fan_reference(data)
        got = fan_triangles(np.asarray(data, dtype=int))
        assert got.dtype == want.dtype and np.array_equal(got, want)
        cached = _fan_triangles_cached(tuple(data))
        assert np.array_equal(cached, want) and not cached.flags.writeable
        assert _fan_triangles_cached(tuple(data)) is cached


class _Field:
    """A stand-in for the pressure field: known values, and a log of the vertices asked for."""

    def __init__(self, values):
        self.values, self.asked = values, []

    def EvaluateAtVertex(self, v):
        self.asked.append(v)
        return float(self.values[v])


class _Surface:
    def __init__(self, mesh, field):
        self._mesh, self._field = mesh, field

    def is_triangle(self):
        return False

    def poly_mesh_W(self):
        return self._mesh

    def poly_e_MN(self):
        return self._field


def test_contact_surface_in_pad_pressure_asks_each_needed_vertex_once():
    rng = np.random.default_rng(11)
    vertices = [rng.normal(0, 0.01, 3) for _ in range(40)]
    face_data = []
    for _ in range(12):
        n = int(rng.integers(3, 7))
        face_data += [n] + rng.choice(40, n, replace=False).tolist()
    field = _Field(rng.uniform(0, 5e4, 40))
    X_PW = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.1, -0.4, 0.25])
    p_PV, pressure, tris = contact_surface_in_pad(_Surface(PolygonSurfaceMesh(face_data, vertices), field),
                                                  X_PW)
    p_WV = np.array(vertices)
    assert _identical(p_PV, p_WV @ X_PW.rotation().matrix().T + X_PW.translation())
    assert np.array_equal(tris, _fan_reference(face_data))
    ask = tris[rng.integers(0, len(tris), 9)]
    got = pressure(ask)
    assert got.shape == ask.shape and _identical(got, field.values[ask])
    assert field.asked == sorted(set(ask.ravel().tolist()))


def test_transform_to_array_is_rotation_then_translation():
    rng = np.random.default_rng(5)
    for _ in range(50):
        X = RigidTransform(RollPitchYaw(*rng.uniform(-3, 3, 3)), rng.normal(0, 1, 3))
        want = np.concatenate([X.rotation().matrix().ravel(), X.translation()])
        assert _identical(_transform_to_array(X), want)

"""Pure math of the distributed (segmented) gel pad: tacman_drake/gel_field.py (numpy only), the
scenario field gripper.gel.shear_model, and the brush model's stick fraction."""

import numpy as np
import pytest

from tacman_drake.gel_field import (
    cattaneo_mindlin_stick_ratio,
    cell_centres,
    interpolation_matrix,
    lattice_links,
    lattice_stiffness_matrix,
    layer_response_matrix,
    layer_stiffness,
    stuck_patch_field,
)
from tacman_drake.gripper import (GelParams, GripperParams, make_gripper_sdf, pad_body_names,
                                  reference_pad_body_name)
from tacman_drake.catalog import load_scenario
from tacman_drake.scenario import ScenarioError
from tacman_drake.studies.partial_slip import brush_stick_fraction

W = L = 0.024
H = 0.004
G = 6.9e4


def test_cell_centres_and_links():
    c = cell_centres(W, L, 3)
    assert c.shape == (9, 2)
    assert np.allclose(c[4], 0.0) and np.allclose(c[0], [-0.008, -0.008]) and np.allclose(c[1], [0.0, -0.008])
    links = lattice_links(3)
    assert sum(k == "edge" for *_, k in links) == 12 and sum(k == "diagonal" for *_, k in links) == 8


def test_layer_stiffness_units():
    k_f, k_e, k_d = layer_stiffness(G, H, W, L, 7)
    assert k_f == pytest.approx(G * (W / 7) ** 2 / H)  # N/m: the column under a cell
    assert 49 * k_f == pytest.approx(G * W * L / H)  # the whole face
    assert k_d == pytest.approx(G * H) and k_e == pytest.approx(2 * k_d)
    assert layer_stiffness(G, H, W, L, 7, H / 3)[2] == pytest.approx(G * H / 3)


def test_interpolation_is_exact_at_centres_and_partitions_unity():
    n = 7
    c = cell_centres(W, L, n)
    assert np.allclose(interpolation_matrix(W, L, n, c), np.eye(n * n))
    pts = np.random.default_rng(0).uniform(-0.012, 0.012, (50, 2))
    Wm = interpolation_matrix(W, L, n, pts)
    assert np.allclose(Wm.sum(axis=1), 1.0) and (Wm >= -1e-15).all()
    # A linear field is reproduced inside the centre hull.
    inside = pts[np.all(np.abs(pts) <= c.max(), axis=1)]
    f = lambda p: 2.0 * p[:, 0] - 3.0 * p[:, 1] + 0.5  # noqa: E731
    assert np.allclose(interpolation_matrix(W, L, n, inside) @ f(c), f(inside))


def test_lattice_is_isotropic_in_uniform_strain_and_free_in_translation():
    n = 5
    k_f, k_e, k_d = layer_stiffness(G, H, W, L, n)
    K0 = lattice_stiffness_matrix(W, L, n, 0.0, k_e, k_d)
    c = cell_centres(W, L, n)
    shift = np.tile([1e-4, -2e-4], n * n)
    assert np.allclose(K0 @ shift, 0.0)  # a rigid translation stretches no spring
    # A uniform shift of every cell maps to itself through the layer response.
    M = layer_response_matrix(W, L, n, G, H, c)
    assert np.allclose(M @ shift, shift)


def test_stuck_patch_falloff_is_ordered_centre_ring_corner():
    gel = GelParams()
    n = 7
    k = layer_stiffness(G, H, W, L, n)
    K = lattice_stiffness_matrix(W, L, n, *k)
    c = cell_centres(W, L, n)
    stuck = (np.abs(c[:, 0]) < 0.0075) & (np.abs(c[:, 1]) < 0.0075)  # the 15 mm plate
    u = stuck_patch_field(K, stuck, [2.0, 0.0])
    rest = gel.marker_positions()[:, 1:]
    dS = np.linalg.norm(interpolation_matrix(W, L, n, rest) @ u, axis=1)
    ring = (np.abs(rest) > 0.008).any(axis=1)
    corner = (rest[:, 0] < -0.008) & (np.abs(rest[:, 1]) > 0.008)
    assert dS[24] > dS[ring].mean() > dS[corner].mean() > 0
    # coupling stiffens: the stuck patch under its 2 N is stiffer than its cells' own foundation
    assert 2.0 / u[stuck][0, 0] > k[0] * stuck.sum()


def test_cattaneo_mindlin_and_brush():
    assert cattaneo_mindlin_stick_ratio(0.0, 10.0, 0.5) == pytest.approx(1.0)
    assert cattaneo_mindlin_stick_ratio(5.0, 10.0, 0.5) == pytest.approx(0.0)
    assert cattaneo_mindlin_stick_ratio(2.5, 10.0, 0.5) == pytest.approx(0.5 ** (1 / 3))
    depths = np.array([1.0, 0.8, 0.6, 0.4, 0.2]) * 1e-3
    f = brush_stick_fraction([0.0, 0.3, 0.6, 0.9, 0.999], depths, 600.0, 200.0, 0.8)
    assert f[0] == 1.0 and np.all(np.diff(f) <= 0) and f[-1] < f[0]
    # Uniform depth: a brush under a flat punch sticks everywhere until gross slip.
    assert brush_stick_fraction([0.5, 0.99], np.full(4, 1e-3), 600.0, 200.0, 0.8).tolist() == [1.0, 1.0]


def test_shear_model_field_and_errors():
    s = load_scenario(data="gripper: {gel: {shear_model: distributed, cells: 5}}")
    assert s.gel.distributed and s.gel.cells == 5
    assert load_scenario("drawer").gel.shear_model == "rigid"
    with pytest.raises(ScenarioError, match="gripper.gel.shear_model"):
        load_scenario(data="gripper: {gel: {shear_model: brush}}")
    with pytest.raises(ScenarioError, match="gripper.gel.cells"):
        load_scenario(data="gripper: {gel: {shear_model: distributed, cells: 1}}")
    with pytest.raises(ScenarioError, match="gripper.gel.shear_modulus"):
        load_scenario(data="gripper: {gel: {shear_modulus: -1.0}}")


def test_distributed_sdf_names_and_mass():
    gp = GripperParams()
    gp.gel.shear_model = "distributed"
    sdf = make_gripper_sdf(gp)
    names = pad_body_names(gp.gel, "left")
    assert len(names) == 49 and all(f'<link name="{n}">' in sdf for n in names)
    assert reference_pad_body_name(gp.gel, "left") == "left_cell_24"
    assert "left_pad" not in sdf and "drake:collision_filter_group" in sdf
    assert gp.total_mass() == pytest.approx(gp.base_mass + 2 * (gp.finger_mass + 2 * 49 * gp.gel.cell_mass))
    rigid = GripperParams()
    assert make_gripper_sdf(rigid) == make_gripper_sdf(GripperParams())  # the default is untouched
    assert reference_pad_body_name(rigid.gel, "right") == "right_pad"

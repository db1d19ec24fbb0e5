"""The elastic layer's marker field (tacman_drake.gel_layer): the influence functions against the
bonded layer's closed forms, the contact problem's equilibrium and Coulomb limits, and the rigid
pad's markers read through it in the plant."""

import numpy as np
import pytest

from tacman_drake.gel_layer import LayerGeometry, LayerReadout, influence_matrix, solve_contact
from tacman_drake.gripper import GelParams

E, NU, H, W = 2.0e5, 0.45, 0.004, 0.024
GEOMETRY = LayerGeometry(W, W, H, 0.003, NU)


@pytest.fixture(scope="module")
def C():
    return influence_matrix(GEOMETRY, E)


def _uniform(grid, fx=0.0, fy=0.0):
    """Forces of a uniform traction over the whole face (N per node, by each node's hat area)."""
    ny, nz = GEOMETRY.nodes()
    iy, iz = np.arange(len(grid)) % ny, np.arange(len(grid)) // ny
    area = np.where((iy == 0) | (iy == ny - 1), 0.5, 1.0) * np.where((iz == 0) | (iz == nz - 1), 0.5, 1.0)
    area /= area.sum()
    return np.stack([fx * area, fy * area, np.zeros(len(grid))], axis=1)


def test_uniform_shear_at_the_centre_is_the_bonded_layers_simple_shear(C):
    # τ over the whole face of an infinitely wide layer: u = τ·H/G. The 24 mm block's free edges
    # let it shear more; at its centre, 6 thicknesses from every edge, within 8 %.
    grid = GEOMETRY.grid()
    u = (C @ _uniform(grid, fy=1.0).ravel()).reshape(-1, 3)
    centre = np.argmin(np.sum(grid**2, axis=1))
    G = E / (2 * (1 + NU))
    assert u[centre, 1] == pytest.approx(1.0 / W**2 * H / G, rel=0.08)
    # no normal or sideways motion but the mesh's: its tetrahedra are not mirror-symmetric (1 %)
    assert abs(u[centre, 0]) < 1e-2 * u[centre, 1] and abs(u[centre, 2]) < 1e-2 * u[centre, 1]


def test_uniform_pressure_lies_between_the_free_and_the_confined_layer(C):
    # Uniaxial stress (edges free to bulge) is the softest, uniaxial strain (confined) the stiffest.
    grid = GEOMETRY.grid()
    u = (C @ _uniform(grid, fx=1.0).ravel()).reshape(-1, 3)
    centre = np.argmin(np.sum(grid**2, axis=1))
    p = 1.0 / W**2
    confined = p * H * (1 + NU) * (1 - 2 * NU) / (E * (1 - NU))
    assert confined < u[centre, 0] < p * H / E


def test_the_influence_is_symmetric_under_the_pads_mirror(C):
    # Mirror y → −y: a y-force at (y, z) answers as minus a y-force at (−y, z) does.
    grid = GEOMETRY.grid()
    ny, _ = GEOMETRY.nodes()
    mirror = (np.arange(len(grid)) // ny) * ny + (ny - 1 - np.arange(len(grid)) % ny)
    j = 10  # a node off every axis of symmetry
    u = C[:, 3 * j + 1].reshape(-1, 3)
    v = C[:, 3 * mirror[j] + 1].reshape(-1, 3)[mirror]
    np.testing.assert_allclose(u[:, 1], v[:, 1], atol=2e-2 * np.abs(u).max())  # the mesh's asymmetry
    np.testing.assert_allclose(u[:, 0], -v[:, 0], atol=2e-2 * np.abs(u).max())


def _plate(grid, half=0.0075):
    return (np.abs(grid[:, 0]) <= half + 1e-9) & (np.abs(grid[:, 1]) <= half + 1e-9)


def test_a_stuck_plate_carries_its_forces_and_moves_as_one(C):
    grid = GEOMETRY.grid()
    depth = np.where(_plate(grid), 7e-4, -1.0)
    sol = solve_contact(C, grid, depth, 0.8, 8.0, np.array([2.0, -0.5]), 1e-3)
    f = sol.force
    assert f[:, 0].sum() == pytest.approx(8.0, abs=1e-9)
    assert f[:, 1].sum() == pytest.approx(2.0, abs=1e-9) and f[:, 2].sum() == pytest.approx(-0.5, abs=1e-9)
    assert np.sum(grid[:, 0] * f[:, 2] - grid[:, 1] * f[:, 1]) == pytest.approx(1e-3, abs=1e-12)
    assert np.all(f[~sol.contact] == 0.0) and np.all(f[sol.contact, 0] >= 0.0)
    # every contact node within its Coulomb limit; the stuck ones on one rigid motion
    assert np.all(np.linalg.norm(f[:, 1:], axis=1) <= 0.8 * f[:, 0] * (1 + 1e-6) + 1e-12)
    stuck = sol.contact & ~sol.slipping
    dy, dz, th = sol.rigid
    expected = np.stack([dy - th * grid[stuck, 1], dz + th * grid[stuck, 0]], axis=1)
    np.testing.assert_allclose(sol.displacement[stuck, 1:], expected, atol=1e-12)
    # the normal displacement is the contact's shape: the same under a flat plate
    assert np.ptp(sol.displacement[sol.contact, 0]) < 1e-12
    # and the shear falls off outside it (ahead of the plate the layer's outward flow under the
    # squeeze adds to it, as on the FEM pad): less on average, under half at the trailing corner
    centre = np.argmin(np.sum(grid**2, axis=1))
    assert sol.displacement[~sol.contact, 1].mean() < 0.5 * sol.displacement[centre, 1]
    trailing = np.argmin(grid[:, 0] + grid[:, 1])
    assert sol.displacement[trailing, 1] < 0.5 * sol.displacement[centre, 1]


def test_the_slip_spreads_in_from_the_rim_as_the_shear_grows(C):
    # Cattaneo–Mindlin's picture: the stuck fraction falls as Q/μN grows, and at Q ≥ μN none is.
    grid = GEOMETRY.grid()
    # a sphere-like contact: penetration falling off from the centre
    r2 = np.sum(grid**2, axis=1)
    depth = 5e-4 - r2 / (2 * 0.02)
    fractions = []
    for q in (0.1, 0.3, 0.5, 0.7, 0.9):
        sol = solve_contact(C, grid, depth, 0.8, 6.0, np.array([q * 0.8 * 6.0, 0.0]), 0.0)
        assert np.linalg.norm(sol.force[:, 1:], axis=1).max() <= 0.8 * sol.force[:, 0].max() + 1e-9
        fractions.append(sol.stuck_fraction)
    assert all(a >= b for a, b in zip(fractions, fractions[1:])) and fractions[0] > fractions[-1]
    gross = solve_contact(C, grid, depth, 0.8, 6.0, np.array([6.0, 0.0]), 0.0)
    assert gross.stuck_fraction == 0.0
    # friction gives μN, no more: every node at its limit (along the pull, and the squeeze's flow)
    assert np.linalg.norm(gross.force[:, 1:], axis=1).sum() == pytest.approx(0.8 * 6.0, rel=1e-4)
    assert 0.95 * 0.8 * 6.0 < gross.force[:, 1].sum() <= 0.8 * 6.0


def test_no_contact_reads_the_rest_field(C):
    grid = GEOMETRY.grid()
    sol = solve_contact(C, grid, np.full(len(grid), -1.0), 0.8, 0.0, np.zeros(2), 0.0)
    assert not sol.contact.any() and np.all(sol.displacement == 0.0) and sol.stuck_fraction == 1.0


def test_the_readout_needs_the_markers_on_its_grid():
    assert len(LayerReadout(GelParams(marker_field="layer")).marker_nodes) == 49
    with pytest.raises(ValueError, match="whole number of marker pitches"):
        LayerReadout(GelParams(marker_field="layer", width=0.025))
    with pytest.raises(ValueError, match="marker_field layer reads the rigid pad"):
        GelParams(marker_field="layer", shear_model="distributed").validate()
    with pytest.raises(ValueError, match="poissons_ratio"):
        GelParams(poissons_ratio=0.5).validate()
    with pytest.raises(ValueError, match="gripper.gel.marker_field must be one of rigid, layer"):
        GelParams(marker_field="fem").validate()


def test_a_committed_layer_field_episode_reproduces_in_the_plant():
    """The layer readout in the loop: Tac-Man's `revolute_0` of docs/results/eval_smoke_layer.jsonl
    (9bc7ba6: the layer field with ε floor 0.08 mm; `contact_lost` at 2 %), rerun through the
    station's sensors, equal in every outcome and marker field (the file's other episodes take
    minutes; this one 1.8 s simulated). A sign error in the shear handed to the layer (which on a
    2 s servo drawer run opens it 18 mm instead of 155 mm) passed every other layer test; here it
    moves SR_W and the slip in their fourth digit."""
    import json
    from pathlib import Path

    from tacman_drake.batch.suite import episodes, run_suite_episode

    path = Path(__file__).resolve().parents[1] / "docs" / "results" / "eval_smoke_layer.jsonl"
    (ref,) = [r for r in map(json.loads, path.read_text().splitlines())
              if r["scenario"] == "revolute_0" and r["method"] == "tacman"]
    overlay = {"controller.epsilon_floor": 8e-05, "gripper.gel.marker_field": "layer"}
    (spec,) = episodes("smoke", ["tacman"], only=["revolute_0"], overlay=overlay)
    assert spec["key"] == ref["key"]
    got = run_suite_episode(spec)
    for field in ("success", "termination", "sim_time_s", "cycles", "sr_w", "progress", "max_slip_mm",
                  "max_twist_slip_deg", "max_dN_mm", "max_dS_mm", "initial_contact"):
        assert got[field] == ref[field], (field, got[field], ref[field])
    assert (ref["termination"], ref["sim_time_s"]) == ("contact_lost", 1.8)


def test_the_layers_partial_slip_is_as_committed_and_as_gel_md_reads_it():
    """docs/results/layer_partial_slip.json (diagrams/layer_partial_slip.py): the 8 N run
    recomputed row by row, and gel.md's reading of all three runs (under Cattaneo–Mindlin
    everywhere, within 0.1 at 14 of 27 loads, all at q ≥ 0.4) and of the rim at q = 0.1."""
    import json
    import math
    from pathlib import Path

    from tacman_drake.studies.partial_slip import layer_stuck_fractions

    from doc_pages import page_text

    path = Path(__file__).resolve().parents[1] / "docs" / "results" / "layer_partial_slip.json"
    runs = {r["normal_force"]: r for r in json.loads(path.read_text())["runs"]}
    assert layer_stuck_fractions(GelParams(), 8.0) == runs[8.0]
    diffs = {(P, row["q"]): row["difference"] for P, r in runs.items() for row in r["rows"]}
    within = [k for k, d in diffs.items() if abs(d) <= 0.1]
    lo, hi = -max(diffs.values()), -min(diffs.values())
    lifted = runs[4.0]["pressed_nodes"] - min(row["contact_nodes"] for row in runs[4.0]["rows"])
    # the rim at 8 N, q = 0.1: which nodes slip, how far out
    gel = GelParams()
    readout = LayerReadout(gel)
    d0 = math.sqrt(8.0 * gel.thickness / (math.pi * gel.hydroelastic_modulus * 0.02))
    depth = d0 - np.sum(readout.grid**2, axis=1) / (2 * 0.02)
    sol = solve_contact(readout.C, readout.grid, depth, gel.mu, 8.0, np.array([0.64, 0.0]), 0.0)  # q 0.1
    r = 1e3 * np.linalg.norm(readout.grid[sol.slipping], axis=1)
    text = page_text("gel.md")
    for claim in (f"under (c/a)² at every one of the {len(diffs)} loads, by {lo:.2f}–{hi:.2f}",
                  f"within 0.1 at {len(within)} of them, all at q ≥ {min(q for _, q in within):g}, "
                  "and at none below",
                  f"{int(sol.slipping.sum())} of the {runs[8.0]['pressed_nodes']} pressed nodes slip, all "
                  f"{r.min():.1f}–{r.max():.1f} mm from the centre of an "
                  f"{runs[8.0]['contact_radius_mm']:.1f} mm contact",
                  f"({lifted} of {runs[4.0]['pressed_nodes']} at 4 N)"):
        assert claim in text, claim
    assert all(d < 0 for d in diffs.values()) and all(q >= 0.4 for _, q in within)
    assert not any(abs(d) <= 0.1 for (_, q), d in diffs.items() if q < 0.4)
    assert np.all(r > 0.8 * runs[8.0]["contact_radius_mm"])  # the rim's ring

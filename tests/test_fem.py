"""The FEM cross-check (tacman_drake/studies/fem.py, diagrams/fem_crosscheck.py, analysis/plot_fem.py).

Mesh tests are pure geometry (expected values from the block's dimensions); the smoke test runs
the real script with ``--smoke`` (4×4×1 cells, 30 ms per load) and checks the outputs are finite
and complete, not that the physics is converged (README "FEM cross-check" has the real run).
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tacman_drake.studies.fem import (
    LOADS,
    FemParams,
    LoadParams,
    covered_mask,
    make_gel_mesh,
    parse_resolution,
    run_crosscheck,
    summarize,
)
from tacman_drake.gripper import GelParams

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "diagrams" / "fem_crosscheck.py"
TABLE = ROOT / "analysis" / "fem_table.py"
PLOT = ROOT / "analysis" / "plot_fem.py"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _faces(tets):
    f = np.concatenate([tets[:, [0, 1, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 3]], tets[:, [1, 2, 3]]])
    return np.unique(np.sort(f, axis=1), axis=0, return_counts=True)


@pytest.mark.parametrize("resolution", [(12, 12, 3), (8, 8, 2), (4, 5, 1), (3, 2, 2)])
@pytest.mark.parametrize("split", ["mirrored", "kuhn"])
def test_mesh_counts_volumes_and_faces(resolution, split):
    gel = GelParams()
    ny, nz, nx = resolution
    mesh = make_gel_mesh(gel, resolution, split)
    assert mesh.tets.shape == (6 * ny * nz * nx, 4)
    assert mesh.vertices.shape == ((ny + 1) * (nz + 1) * (nx + 1), 3)
    assert mesh.tets.min() == 0 and mesh.tets.max() == len(mesh.vertices) - 1
    # Every tetrahedron positive (Drake's orientation) and the block's volume exactly filled.
    cell = (gel.width / ny) * (gel.length / nz) * (gel.thickness / nx)
    vol = mesh.volumes()
    np.testing.assert_allclose(vol, cell / 6.0, rtol=1e-9)
    assert math.isclose(vol.sum(), gel.width * gel.length * gel.thickness, rel_tol=1e-12)
    # Bounding box: 0 ≤ x ≤ H (front face at S x = 0), centred in y and z.
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    np.testing.assert_allclose(lo, [0.0, -gel.width / 2, -gel.length / 2], atol=1e-15)
    np.testing.assert_allclose(hi, [gel.thickness, gel.width / 2, gel.length / 2], atol=1e-15)
    # Conforming: interior faces shared by exactly two tetrahedra, boundary faces lie on the box.
    faces, counts = _faces(mesh.tets)
    assert set(np.unique(counts)) <= {1, 2}
    boundary = mesh.vertices[faces[counts == 1]]  # (f, 3 corners, 3)
    on_box = np.zeros(len(boundary), bool)
    for axis, bounds in ((0, (0.0, gel.thickness)), (1, (-gel.width / 2, gel.width / 2)),
                         (2, (-gel.length / 2, gel.length / 2))):
        for b in bounds:
            on_box |= np.all(np.isclose(boundary[:, :, axis], b, atol=1e-12), axis=1)
    assert on_box.all()
    expected_boundary = 2 * 2 * (ny * nz + ny * nx + nz * nx)  # two triangles per cell face
    assert len(boundary) == expected_boundary


def test_back_and_front_face_vertex_sets():
    gel = GelParams()
    mesh = make_gel_mesh(gel, (12, 12, 3))
    n_face = 13 * 13
    assert len(mesh.back) == n_face and len(mesh.front) == n_face
    np.testing.assert_array_equal(mesh.back, np.nonzero(np.isclose(mesh.vertices[:, 0], gel.thickness))[0])
    np.testing.assert_array_equal(mesh.front, np.nonzero(mesh.vertices[:, 0] == 0.0)[0])
    assert not set(mesh.back) & set(mesh.front)
    # The fixed-constraint slab (0.2 mm thick around x = H) selects exactly the back face:
    # the next layer of vertices is a whole cell (1.33 mm) away.
    in_slab = np.nonzero(np.abs(mesh.vertices[:, 0] - gel.thickness) < 0.1e-3)[0]
    np.testing.assert_array_equal(in_slab, mesh.back)
    # The back face's vertices span the full 24 × 24 mm grid.
    yz = mesh.vertices[mesh.back, 1:]
    np.testing.assert_allclose(np.sort(np.unique(np.round(yz[:, 0], 12))),
                               np.linspace(-gel.width / 2, gel.width / 2, 13), atol=1e-12)


def test_drake_accepts_the_mesh():
    mesh = make_gel_mesh(GelParams(), (4, 4, 2))
    vm = mesh.to_volume_mesh()
    assert vm.num_elements() == len(mesh.tets) and vm.num_vertices() == len(mesh.vertices)
    assert min(vm.CalcTetrahedronVolume(e) for e in range(vm.num_elements())) > 0
    assert math.isclose(vm.CalcVolume(), 0.024 * 0.024 * 0.004, rel_tol=1e-12)
    text = mesh.vtk_text()
    assert f"POINTS {len(mesh.vertices)} double" in text
    assert f"CELLS {len(mesh.tets)} {5 * len(mesh.tets)}" in text
    assert text.count("\n10") == len(mesh.tets)


@pytest.mark.parametrize("resolution", [(12, 12, 3), (8, 8, 2), (5, 7, 1)])
def test_markers_interpolate_on_the_front_face(resolution):
    gel = GelParams()
    mesh = make_gel_mesh(gel, resolution)
    rest = gel.marker_positions()
    tet, w = mesh.barycentric(rest)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert np.all(w >= 0)
    p = np.einsum("kj,kjd->kd", w, mesh.vertices[mesh.tets[tet]])
    np.testing.assert_allclose(p, rest, atol=1e-12)
    # Only front-face vertices carry weight: a marker moves with the surface, not the interior.
    carried = mesh.tets[tet][w > 1e-12]
    assert set(carried.tolist()) <= set(mesh.front.tolist())
    with pytest.raises(ValueError):
        mesh.barycentric([[-1e-3, 0.0, 0.0]])


def test_summary_of_a_rigid_motion():
    """A rigid shift + twist of the marker grid: Kabsch recovers it, ΔS is uniform for a shift."""
    gel = GelParams()
    lp = LoadParams()
    rest = gel.marker_positions()
    theta, shift = 0.01, np.array([0.5e-3, 0.2e-3, -0.1e-3])
    c, s = math.cos(theta), math.sin(theta)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    loaded = rest @ R.T + shift
    run = {"markers": loaded, "rest": rest, "loader_q": np.array([0.5e-3, 0, 0, theta]),
           "loader_force": np.array([4.0, 0.0, 0.0, 0.002])}
    out = summarize(run, "twist", gel, lp)
    np.testing.assert_allclose(out["kabsch_t"], shift, atol=1e-12)
    assert math.isclose(out["kabsch_rot_deg"], math.degrees(theta), rel_tol=1e-9)
    assert math.isclose(out["kabsch_rotvec_deg"][0], math.degrees(theta), rel_tol=1e-9)
    assert out["kabsch_rms"] < 1e-12
    assert math.isclose(out["k_twist"], 0.002 / theta, rel_tol=1e-9)
    assert abs(out["slip"]) < 1e-12
    assert math.isclose(out["dN_mean"], shift[0], rel_tol=1e-12)
    # Covered markers: the 5 × 5 under the 15 mm plate; the press covers rows 4..6.
    assert covered_mask("shear", gel, lp).sum() == 25
    assert covered_mask("press", gel, lp).sum() == 21


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, run_script):
    out = tmp_path_factory.mktemp("fem") / "fem.npz"
    proc = run_script(SCRIPT, "--smoke", "--out", str(out), timeout=120)
    return proc, out


def test_smoke_run_is_finite_and_complete(smoke):
    # No wall-clock bound: speed is the benchmarks' (the subprocess timeout only catches a hang).
    proc, out = smoke
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(summary["fem_crosscheck"]) == set(LOADS)
    assert summary["fem_real_time_factor"] > 0
    for load in LOADS:
        row = summary["fem_crosscheck"][load]
        assert row["errors"] == {}
        for model in ("fem", "hydro"):
            for key in ("dN_max", "dN_mean", "dS_max", "dS_mean", "dS_centre", "dS_edge",
                        "kabsch_t", "kabsch_rot_deg", "normal_force", "real_time_factor"):
                assert np.all(np.isfinite(row[model][key])), (load, model, key)
        assert np.isfinite(row["compare"]["rms_dN_diff"])
    for load in LOADS:
        assert f"[{load}]" in proc.stdout
    assert "FEM real-time factor" in proc.stdout
    with np.load(out) as d:
        assert list(d["loads"]) == list(LOADS)
        assert d["rest"].shape == (49, 3)
        for load in LOADS:
            for model in ("fem", "hydro"):
                m = d[f"{load}_{model}_markers"]
                assert m.shape == (49, 3) and np.all(np.isfinite(m))
                assert np.all(np.isfinite(d[f"{load}_{model}_series"]))
            assert np.all(np.isfinite(d[f"{load}_fem_vertices"]))
        assert d["mesh_tets"].shape == (6 * 4 * 4 * 1, 4)
    assert not list(out.parent.glob(".*.tmp"))  # atomic write left no temporary behind


def test_plot_fem_draws_the_smoke_run(smoke, tmp_path, run_script):
    proc, out = smoke
    assert proc.returncode == 0
    png = tmp_path / "fem.png"
    r = run_script(PLOT, str(out), "-o", str(png), timeout=120)
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == PNG_MAGIC
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    r = run_script(PLOT, str(bad), "-o", str(tmp_path / "b.png"), timeout=120)
    assert r.returncode == 1 and "missing" in r.stderr
    assert not (tmp_path / "b.png").exists()


def test_cli_rejects_bad_arguments(run_script):
    for args in (["--loads", "press,poke"], ["--resolution", "12x12"], ["--resolution", "0x4x4"]):
        r = run_script(SCRIPT, *args, timeout=60)
        assert r.returncode == 2, (args, r.stderr)


def test_distributed_pad_against_a_reused_fem_run(smoke, tmp_path, run_script):
    proc, out = smoke
    assert proc.returncode == 0
    out2 = tmp_path / "fem_distributed.npz"
    r = run_script(SCRIPT, "--smoke", "--shear_model", "distributed", "--fem_from", str(out),
                   "--out", str(out2), timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["params"]["gel"]["shear_model"] == "distributed"
    with np.load(out) as a, np.load(out2) as b:
        for load in LOADS:  # the FEM side is the earlier run's, the pad under test is new
            assert np.array_equal(a[f"{load}_fem_markers"], b[f"{load}_fem_markers"])
            assert not np.array_equal(a[f"{load}_hydro_markers"], b[f"{load}_hydro_markers"])
            assert np.isfinite(summary["fem_crosscheck"][load]["compare"]["rms_dS_diff"])


def test_fem_table_reads_the_committed_kind_of_files(smoke, tmp_path, run_script):
    """analysis/fem_table.py on the smoke runs: its cells are the files' fields, the rigid pad's
    shear is one translation (centre = ring = corner, no under-read), and a bad file is named."""
    proc, out = smoke
    assert proc.returncode == 0
    out2 = tmp_path / "fem_distributed.npz"
    r = run_script(SCRIPT, "--smoke", "--shear_model", "distributed", "--fem_from", str(out),
                   "--out", str(out2), timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    md = tmp_path / "fem.md"
    r = run_script(TABLE, str(out), str(out2), "--out", str(md), timeout=120)
    assert r.returncode == 0, r.stderr
    text = md.read_text()
    assert text.splitlines()[0] == f"### FEM cross-check: from {out.name}, {out2.name}"
    rows, load = {}, None
    for line in text.splitlines()[4:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        load = cells[0] or load
        rows[(load, cells[1])] = cells
    summary = json.loads(proc.stdout.strip().splitlines()[-1])["fem_crosscheck"]
    centre = rows[("shear", "ΔS centre (mm)")]
    assert centre[2] == f"{1e3 * summary['shear']['fem']['dS_centre']:.3f}"
    assert centre[3] == f"{1e3 * summary['shear']['hydro']['dS_centre']:.3f}"
    rigid = [rows[("shear", q)][3]
             for q in ("ΔS centre (mm)", "ΔS edge ring (mm)", "ΔS trailing corner (mm)")]
    assert rigid[0] == rigid[1] == rigid[2]
    assert rows[("shear", "Kabsch translation under-read (%)")][3] == "0.0"
    met = [cells[-1] for cells in rows.values() if cells[-2]]
    assert len(met) == 8 and set(met) <= {"yes", "**no**"}
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    r = run_script(TABLE, str(bad), timeout=60)
    assert r.returncode == 1 and "bad.npz" in r.stderr and "missing" in r.stderr


def test_fem_pad_shears_like_the_analytic_layer():
    """The FEM pad against an analytic case (issue 22): a rigid plate covering the whole front face
    (30 mm square, past the 24 mm pad) pressed with 4 N and pulled along S +y with 1 N, stuck by
    friction (1 N < μ·4 N = 3.2 N), on a coarse 6 × 6 × 2 mesh (432 tetrahedra, 0.2 s, ≈ 3 s wall).

    Analytic: a layer of thickness H, face area A, back face fixed and the front face carried
    rigidly shears by ΔS = F·H/(G·A), G = E/(2(1 + ν)): k = G·A/H = 9931 N/m (README "FEM
    cross-check": "G·A_pad/H would be 9930 N/m for traction on the whole face"). That uniform
    shear is a linear displacement field, so it lies in the linear-tetrahedron space and is
    admissible for the block: by minimum potential energy the FEM stiffness cannot exceed G·A/H;
    the block's traction-free side faces (w/H = 6) and its bending (≈ 1 %) make it softer.
    Measured k/(G·A/H): 0.952 (4 × 4 × 1), 0.946 (6 × 6 × 2, this test), 0.943 (8 × 8 × 2),
    0.939 (12 × 12 × 3, the cross-check's mesh): the coarse mesh is ≈ 1 % stiff, the finite
    block ≈ 6 % soft. Tolerance: 0.90 ≤ k/(G·A/H) ≤ 1.00, i.e. −10 %/+0 %; a wrong modulus
    (E for G: ×2.9), a factor 2 in G, or the pad at ν = 0.3 instead of the README's 0.45 (G +11.5 %,
    measured 1.057) fails it; ν = 0.49 (G −2.7 %, measured 0.917) would not."""
    from tacman_drake.studies.fem import FemParams, FemRig, analytic, run_rig

    gel = GelParams()
    fem = FemParams(resolution=(6, 6, 2))
    lp = LoadParams(plate_size=0.030, normal_force=4.0, shear_force=1.0)
    # The README's material and block (E = 2·10⁵ Pa, ν = 0.45, 24 × 24 × 4 mm), not the code's
    # defaults, so that a changed default fails here too.
    E, nu, H, A = 2.0e5, 0.45, 0.004, 0.024 * 0.024
    k_layer = E / (2 * (1 + nu)) * A / H  # computed here, independently of studies.fem
    assert k_layer == pytest.approx(9930, abs=5)  # the README's figure (3 significant figures)
    assert analytic(gel, fem, lp)["k_s_fem_full_face"] == pytest.approx(k_layer, rel=1e-12)

    T = 0.2
    rig = FemRig(gel, fem, "shear", lp, T)
    run = run_rig(rig, T, samples=10)
    dS = run["markers"][:, 1:] - run["rest"][:, 1:]
    force_y = float(run["loader_force"][1])
    assert force_y == pytest.approx(lp.shear_force, rel=1e-3)  # quasi-static: the load is all in the gel
    # The plate stuck (plate travel − gel travel < 1 µm) and the run settled (< 5 µm over the
    # last 20 %): the front face moved as one, so every marker shears alike (measured ±1 %).
    assert abs(run["loader_q"][1] - dS[:, 0].mean()) < 1e-6
    assert np.linalg.norm(run["series"][-1] - run["series"][-3], axis=1).max() < 5e-6
    assert np.ptp(dS[:, 0]) < 0.05 * dS[:, 0].mean()
    assert np.abs(dS[:, 1]).max() < 0.02 * dS[:, 0].mean()
    ratio = force_y / dS[:, 0].mean() / k_layer
    print(f"\nFEM shear stiffness {force_y / dS[:, 0].mean():.0f} N/m = {ratio:.3f} × G·A/H")
    assert 0.90 <= ratio <= 1.00, ratio


@pytest.mark.parametrize("change, field", [
    (dict(resolution=(4, 4)), r"FemParams\.resolution must be three"),
    (dict(resolution=(4, 0, 1)), r"FemParams\.resolution\[1\]"),
    (dict(youngs_modulus=-1.0), r"FemParams\.youngs_modulus"),
    (dict(poissons_ratio=0.5), r"FemParams\.poissons_ratio"),
    (dict(mass_density=0.0), r"FemParams\.mass_density"),
    (dict(time_step=float("nan")), r"FemParams\.time_step"),
    (dict(stiffness_damping=-0.1), r"FemParams\.stiffness_damping"),
    (dict(material="jelly"), r"FemParams\.material must be one of"),
])
def test_fem_params_name_the_bad_field(change, field):
    FemParams().validate()  # the defaults are valid
    with pytest.raises(ValueError, match=field):
        FemParams(**change).validate()
    with pytest.raises(ValueError, match=field.replace("FemParams", "X\\.fem")):
        FemParams(**change).validate("X.fem.")
    with pytest.raises(ValueError, match=field):  # the cross-check checks before building
        run_crosscheck(("shear",), fem=FemParams(**change))


@pytest.mark.parametrize("text, expected", [("12x12x3", (12, 12, 3)), ("4,5,1", (4, 5, 1)),
                                            ("8X8X2", (8, 8, 2))])
def test_the_scripts_resolution_argument(text, expected):
    assert parse_resolution(text) == expected
    for bad, message in (("12x12", "NYxNZxNX cells >= 1"), ("0x4x4", "NYxNZxNX cells >= 1"),
                         ("4xax1", "must be integers")):
        with pytest.raises(ValueError, match=message):
            parse_resolution(bad)

"""The distributed (segmented) gel pad in Drake: the FEM rig's shear falloff and the closed loop on
the drawer (README "FEM cross-check",
"The δ0 slip test"; issue 13)."""

from pathlib import Path

import numpy as np
import pytest

from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.gripper import GripperParams
from tacman_drake.studies.fem import HydroRig, LoadParams, outer_ring, run_rig, summarize

from scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
FEM_RUN = ROOT / "docs" / "results" / "fem.npz"
DISTRIBUTED_RUN = ROOT / "docs" / "results" / "fem_distributed.npz"  # this pad in the same rig
FEM_TABLE = load_script(ROOT / "analysis" / "fem_table.py")


def _distributed() -> GripperParams:
    gp = GripperParams()
    gp.gel.shear_model = "distributed"
    return gp


def test_shear_falls_off_from_the_contact_centre_to_the_trailing_corner():
    gp = _distributed()
    g, lp = gp.gel, LoadParams()
    run = run_rig(HydroRig(gp, "shear", lp, 0.5), 0.5, 5)
    rest = g.marker_positions()
    dS = np.linalg.norm(run["markers"][:, 1:] - rest[:, 1:], axis=1)
    ring = outer_ring(g)
    corner = (rest[:, 1] < -0.008) & (np.abs(rest[:, 2]) > 0.008)
    centre, edge, trailing = dS[24], dS[ring].mean(), dS[corner].mean()
    assert centre > 1.5 * edge and edge > 1.2 * trailing > 0  # rigid pad: all equal
    # Within 20 % of the FEM pad's centre and trailing corner, read from the committed FEM run
    # (docs/results/fem.npz, the FEM cross-check's table), not from a copy of its numbers.
    fem = FEM_TABLE.metrics(FEM_TABLE.load_run(FEM_RUN), "shear", "fem")
    assert centre == pytest.approx(1e-3 * fem["dS_centre"], rel=0.2)  # the target
    assert trailing == pytest.approx(1e-3 * fem["dS_corner"], rel=0.2)
    # and the committed distributed-pad run itself (fem.md's column), to its quoted 0.001 mm: the
    # rig is deterministic (a 15 % stiffer cell foundation moves the centre by 0.04 mm)
    committed = FEM_TABLE.metrics(FEM_TABLE.load_run(DISTRIBUTED_RUN), "shear", "hydro")
    assert centre == pytest.approx(1e-3 * committed["dS_centre"], abs=5e-7)
    assert trailing == pytest.approx(1e-3 * committed["dS_corner"], abs=5e-7)
    s = summarize(run, "shear", g, lp)
    assert s["kabsch_t"][1] < 0.85 * s["kabsch_covered_t"][1]  # Kabsch over all markers under-reads
    assert s["drift"] < 5e-6


def test_servo_opens_the_drawer_with_the_distributed_pad():
    scenario = load_scenario("drawer")
    scenario.gripper.gel.shear_model = "distributed"
    record = run_episode(scenario, "servo", stop_on_success=True, simulation_time=5.0)
    assert record["success"] and record["termination"] == "success"
    assert record["max_slip_mm"] < 1.0
    assert record["initial_contact"]["n_markers_left"] >= 8


def test_partial_slip_comes_before_gross_slip():
    from tacman_drake.gel_field import cell_centres
    from tacman_drake.studies.partial_slip import PartialSlipParams, run_partial_slip

    gp = _distributed()
    r = run_partial_slip(PartialSlipParams(gripper=gp, ramp_time=0.3, q_max=1.2))
    q = r.Q / r.cells_limit(gp.gel)
    frac = r.stuck_fraction()
    ramp = r.t > r.t_ramp
    assert r.contact.sum() >= 9
    assert frac[ramp & (q < 0.2)].min() == 1.0  # all stuck at a light load
    mid = ramp & (q > 0.5) & (q < 0.8)
    assert np.all((frac[mid] > 0.2) & (frac[mid] < 0.8))  # a stuck centre and a slipping annulus
    k = int(np.nonzero(mid)[0][-1])
    radius = np.linalg.norm(cell_centres(0.024, 0.024, gp.gel.cells), axis=1)
    stuck, touching = r.stuck()[k], r.touching[k]
    assert radius[stuck].max() < radius[touching & ~stuck].max()
    assert radius[stuck].mean() < radius[touching & ~stuck].mean()  # the centre sticks, the rim slips
    g = r.gross_slip_index()
    assert g >= 0 and q[g] > 0.9  # gross slip only after partial slip, near the friction limit

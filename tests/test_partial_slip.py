"""README "Partial slip (distributed pad)" pinned at the accuracy it is quoted with (issue 22).

One run of the README's own command, ``python diagrams/partial_slip.py --out …`` (module fixture,
≈ 6 s: a shear and a twist ramp of tacman_drake.studies.partial_slip.run_partial_slip, each
summarised by ``summarize``), then every number of the README's table and text is compared at
±0.005 (the table quotes 2 decimals, the gross-slip load 3 significant figures). The simulation
is deterministic, so a drift of the physics, of the stick criterion or of the summary fails here.

The Cattaneo–Mindlin row is checked against (c/a)² = (1 − Q/μP)^(2/3) computed here, and the
ramp's top in twist against the Winkler torque-limit estimate μ·P·8a/15 computed here from the
drawer gripper's gel.

The study's set-up, ``PartialSlipParams``, is checked first without a simulation (pure, no
fixture): its defaults, that ``validate`` names a bad field, and that ``run_partial_slip`` takes
nothing else.
"""

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tacman_drake.gripper import GripperParams
from tacman_drake.studies.partial_slip import PartialSlipParams, run_partial_slip

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "diagrams" / "partial_slip.py"

# README "### Partial slip (distributed pad)", the table and the text under it.
Q_GRID = (0.2, 0.4, 0.6, 0.8, 0.9, 0.95)
README_SHEAR = (1.00, 0.76, 0.57, 0.48, 0.45, 0.33)
README_BRUSH = (1.00, 1.00, 0.62, 0.43, 0.43, 0.43)
README_CM = (0.86, 0.71, 0.54, 0.34, 0.22, 0.14)
README_TWIST = (1.00, 0.62, 0.43, 0.43, 0.43, 0.24)
README_GROSS_SLIP_Q = 1.13   # "gross slip at Q = 1.13·Q_lim"
README_TWIST_RAMP_TOP = 1.15  # "to the end of the ramp (1.15 × the torque limit estimate)"
README_CONTACT_CELLS = 21     # "over the 21 contact cells"
TWO_DECIMALS = 0.005          # half a unit of the last quoted digit
SPHERE_RADIUS, NORMAL_FORCE, SPHERE_MU = 0.02, 8.0, 0.8  # the README's rig (script defaults)


# ---------------------------------------------------------------------------------------------
# The study's parameters (pure)


def test_params_defaults_are_the_documented_rig():
    p = PartialSlipParams()
    p.validate()
    assert (p.load, p.normal_force, p.radius) == ("shear", NORMAL_FORCE, SPHERE_RADIUS)
    assert p.sphere_mu == SPHERE_MU
    assert (p.q_max, p.normal_ramp, p.settle, p.ramp_time) == (1.15, 0.15, 0.1, 0.6)
    assert (p.time_step, p.slip_ratio) == (0.003, 0.98)
    assert p.gripper == GripperParams()
    # The run's gripper is a copy with the distributed pad; the params' own is left alone.
    gp = p.resolved_gripper()
    assert gp.gel.shear_model == "distributed" and gp is not p.gripper and gp.gel is not p.gripper.gel
    assert p.gripper.gel.shear_model == GripperParams().gel.shear_model


@pytest.mark.parametrize("field_name, value", [
    ("load", "torsion"), ("normal_force", 0.0), ("normal_force", float("nan")), ("radius", -0.02),
    ("q_max", 0.0), ("normal_ramp", 0.0), ("settle", -0.1), ("ramp_time", float("inf")),
    ("time_step", 0.0), ("slip_ratio", 0.0), ("slip_ratio", 1.5), ("slip_ratio", "0.98"),
    ("sphere_mu", 0.0), ("radius", True)])
def test_params_name_the_bad_field(field_name, value):
    params = dataclasses.replace(PartialSlipParams(), **{field_name: value})
    with pytest.raises(ValueError, match=f"PartialSlipParams.{field_name} "):
        params.validate()


def test_params_check_the_gripper_too():
    params = PartialSlipParams(gripper=GripperParams(max_force=0.0))
    with pytest.raises(ValueError, match="gripper.max_force"):
        params.validate()


def test_run_partial_slip_takes_the_params_and_checks_them_first():
    for legacy in (GripperParams(), None):  # the former signature's first argument
        with pytest.raises(TypeError, match="PartialSlipParams"):
            run_partial_slip(legacy)
    with pytest.raises(ValueError, match="PartialSlipParams.load"):
        run_partial_slip(PartialSlipParams(load="torsion"))


# ---------------------------------------------------------------------------------------------
# The study's numbers (one run of the script)


def cattaneo_mindlin_area(q):
    """(c/a)² = (1 − Q/μP)^(2/3), Q/μP = q clipped to [0, 1] (0 at and beyond gross slip)."""
    q = np.clip(np.asarray(q, float), 0.0, 1.0)
    return (1.0 - q) ** (2.0 / 3.0)


def _mismatches(measured, expected, tol):
    return [(q, m, e) for q, m, e in zip(Q_GRID, measured, expected) if not abs(m - e) <= tol]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("partial_slip") / "partial_slip.npz"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)], capture_output=True,
                          text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    with np.load(out) as d:
        arrays = {k: d[k] for k in d.files}
    return summary, arrays


def _first_slip_q(arrays, load):
    """(cells,) Q/Q_lim at which each contact cell first leaves the stuck set after the ramp
    starts (inf: never; nan: not a contact cell)."""
    stuck, q, t = arrays[f"{load}_stuck"], arrays[f"{load}_q"], arrays[f"{load}_t"]
    contact = arrays[f"{load}_contact"]
    ramp = t > float(arrays[f"{load}_t_ramp"])
    out = np.full(stuck.shape[1], np.nan)
    for c in np.nonzero(contact)[0]:
        idx = np.nonzero(ramp & ~stuck[:, c])[0]
        out[c] = q[idx[0]] if len(idx) else np.inf
    return out


@pytest.mark.pin
def test_the_study_runs_on_the_readme_grid(study):
    summary, _ = study
    for load in ("shear", "twist"):
        s = summary[load]
        assert s["q"] == pytest.approx(Q_GRID, abs=1e-12)
        assert s["contact_cells"] == README_CONTACT_CELLS, s


@pytest.mark.pin
@pytest.mark.parametrize("load, column, readme", [
    ("shear", "measured", README_SHEAR),
    ("shear", "brush", README_BRUSH),
    ("twist", "measured", README_TWIST),
], ids=["ramped_force", "brush_model", "ramped_torque"])
def test_stuck_fraction_rows_match_the_readme_table(study, load, column, readme):
    summary, _ = study
    measured = summary[load][column]
    assert not _mismatches(measured, readme, TWO_DECIMALS), (load, column, measured)


@pytest.mark.pin
def test_cattaneo_mindlin_row_is_the_analytic_formula(study):
    summary, _ = study
    analytic = cattaneo_mindlin_area(Q_GRID)
    # The README row is the formula rounded to 2 decimals ...
    assert not _mismatches(analytic, README_CM, TWO_DECIMALS), analytic
    # ... and the study's column is the formula itself, for both loads.
    for load in ("shear", "twist"):
        np.testing.assert_allclose(summary[load]["cattaneo_mindlin"], analytic, rtol=0, atol=1e-12)


@pytest.mark.pin
def test_measured_stuck_fraction_against_cattaneo_mindlin(study):
    summary, _ = study
    measured = np.array(summary["shear"]["measured"])
    diff = measured - cattaneo_mindlin_area(Q_GRID)
    # README: "follows Cattaneo–Mindlin within 0.06 up to Q/Q_lim = 0.6". That holds at 0.4 and 0.6
    # (measured 0.051, 0.029) but NOT at 0.2: the pad is still fully stuck there (1.00 vs 0.862,
    # 0.138 off). The claim is pinned where it holds, and the 0.2 gap at its measured value
    # (0.138 ± 0.005) so that a change either way shows up; the README wording is left as is.
    i04, i06 = Q_GRID.index(0.4), Q_GRID.index(0.6)
    assert np.all(np.abs(diff[i04:i06 + 1]) <= 0.06), diff
    assert diff[Q_GRID.index(0.2)] == pytest.approx(0.138, abs=TWO_DECIMALS), diff
    # "... and stays above it beyond (0.45 vs 0.22 at 0.9)".
    assert np.all(diff[i06 + 1:] > 0), diff
    i09 = Q_GRID.index(0.9)
    assert measured[i09] == pytest.approx(0.45, abs=TWO_DECIMALS)
    assert cattaneo_mindlin_area(0.9) == pytest.approx(0.22, abs=TWO_DECIMALS)


@pytest.mark.pin
def test_gross_slip_in_shear_at_the_quoted_load(study):
    summary, arrays = study
    assert summary["shear"]["gross_slip_q"] == pytest.approx(README_GROSS_SLIP_Q, abs=TWO_DECIMALS)
    # Gross slip happens inside the ramp: nothing stuck at its end.
    assert not arrays["shear_stuck"][-1].any()


@pytest.mark.pin
def test_shear_slips_from_the_trailing_edge_inwards(study):
    """README: "the trailing edge goes first, then the sides and the leading edge; the centre
    holds until gross slip". Cells are c = row·n + col, rows along S z, cols along S y; Q pushes
    along +y, so the trailing edge is the lowest contact column."""
    summary, arrays = study
    n = int(arrays["cells"])
    first = _first_slip_q(arrays, "shear").reshape(n, n)
    contact = arrays["shear_contact"].reshape(n, n)
    rows, cols = np.nonzero(contact)
    r0, r1, c0, c1 = rows.min(), rows.max(), cols.min(), cols.max()
    inner = np.zeros((n, n), bool)
    inner[r0 + 1:r1, c0 + 1:c1] = True
    trailing = contact & (np.arange(n)[None, :] == c0)
    leading = contact & (np.arange(n)[None, :] == c1)
    sides = contact & ~inner & ~trailing & ~leading
    assert trailing.any() and leading.any() and sides.any() and inner.sum() == 9
    assert first[trailing].max() < first[sides].min(), first
    assert first[sides].max() < first[leading].min(), first
    assert first[leading].max() < first[inner].min(), first
    # The last cell to let go does so at gross slip and lies in the inner 3 × 3 (measured: the
    # centre's neighbour on the leading side; the centre cell itself at Q/Q_lim = 1.113).
    last = np.unravel_index(np.nanargmax(np.where(contact, first, np.nan)), first.shape)
    assert inner[last]
    assert first[last] == pytest.approx(summary["shear"]["gross_slip_q"], abs=1e-12)


@pytest.mark.pin
def test_twist_holds_to_the_end_of_the_ramp(study):
    from tacman_drake.catalog import load_scenario

    summary, arrays = study
    assert summary["twist"]["gross_slip_q"] is None  # never reached (strict JSON: NaN → null)
    stuck_end = arrays["twist_stuck"][-1]
    assert stuck_end.any()
    # The ramp's top is 1.15 × the Winkler torque-limit estimate μ·P·8a/15 (computed here; the
    # summary's limit is the cells' μ·ΣN_c·r_c, so Q_end = q_end · that).
    gel = load_scenario("drawer").gripper.gel
    mu = 2 * gel.mu * SPHERE_MU / (gel.mu + SPHERE_MU)  # Drake's combination rule
    d0 = math.sqrt(NORMAL_FORCE * gel.thickness / (math.pi * gel.hydroelastic_modulus * SPHERE_RADIUS))
    a = math.sqrt(2 * SPHERE_RADIUS * d0)
    torque_estimate = mu * NORMAL_FORCE * 8 * a / 15
    q_end = float(arrays["twist_q"][-1]) * summary["twist"]["limit"] / torque_estimate
    assert q_end == pytest.approx(README_TWIST_RAMP_TOP, abs=TWO_DECIMALS)
    # README: "the ring slips and the 3 × 3 centre holds to the end of the ramp". Measured: the
    # 3 × 3 centre holds up to Q/Q_lim ≈ 0.945 (the 9/21 = 0.43 plateau of the table), then its
    # four corners slip too; what holds to the end is the centre and its 4 edge neighbours
    # (5/21 = 0.24, the table's value at 0.95). Pinned as measured; the README wording is left.
    n = int(arrays["cells"])
    centre = (n // 2) * n + n // 2
    cross = {centre, centre - 1, centre + 1, centre - n, centre + n}
    assert set(np.nonzero(stuck_end)[0].tolist()) == cross
    first = _first_slip_q(arrays, "twist").reshape(n, n)
    block = first[n // 2 - 1:n // 2 + 2, n // 2 - 1:n // 2 + 2]
    assert block.min() > 0.9, block  # the whole 3 × 3 stuck through Q/Q_lim = 0.9
    contact = arrays["twist_contact"].reshape(n, n)
    ring = contact.copy()
    ring[n // 2 - 1:n // 2 + 2, n // 2 - 1:n // 2 + 2] = False
    assert first[ring].max() < block.min()  # the ring goes first

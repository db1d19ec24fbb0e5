"""The δ0 slip test: pure math (fit, friction combination, prediction), one real trial through
diagrams/slip_test.py, and analysis/plot_slip.py on its output.

Expected values are hand-computed (fractions, the gel's datasheet numbers), never the code's own
output. The one simulated trial (8 N on a μ 0.4 block, ≈ 1 s of simulation, ≈ 4 s wall with the
pydrake import) is run once per session by the ``slip_run`` fixture through the script, so the
script's smoke test and the physics checks share it.

Run: make test   (or: PYTHONPATH=. MPLBACKEND=Agg python -m pytest tests/test_slip.py -q)
"""

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from tacman_drake.gripper import GelParams
from tacman_drake.studies.slip import (
    SlipTrial,
    SlipTrialParams,
    combine_mu,
    contact_area_of,
    fit_delta0,
    predicted_delta0,
    run_slip_trial,
)

from scripts import load_script  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "diagrams" / "slip_test.py"
PLOT = ROOT / "analysis" / "plot_slip.py"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FORCE = 8.0       # N per pad
BLOCK_MU = 0.4    # combined with the gel's 0.8: 2·0.8·0.4/1.2 = 8/15
A_BAR = 0.015 * 0.024  # m², the drawer bar's contact on the pad


# ----------------------------------------------------------------------------------------------
# Pure math
# ----------------------------------------------------------------------------------------------

def test_fit_exact_data_gives_delta0_and_r2_one():
    dN = np.linspace(0.1e-3, 1.2e-3, 25)
    delta0, r2 = fit_delta0(dN, 2.5 * dN)
    assert delta0 == pytest.approx(2.5, rel=1e-12)
    assert r2 == pytest.approx(1.0, abs=1e-12)


def test_fit_noisy_data_within_tolerance():
    rng = np.random.default_rng(7)
    dN = np.repeat(np.linspace(0.2e-3, 0.9e-3, 6), 70)  # six trials × 70 markers
    dM = 1.8 * dN * (1.0 + rng.normal(0.0, 0.02, dN.size))
    delta0, r2 = fit_delta0(dN, dM)
    assert delta0 == pytest.approx(1.8, rel=0.005)
    assert 0.95 < r2 < 1.0


def test_fit_r2_matches_hand_computation():
    # δ0 = Σxy/Σx² = (2 + 6 + 21)/14 = 29/14; residuals −1/14, −16/14, 11/14 → SS_res = 27/14;
    # mean δM = 4 → SS_tot = 4 + 1 + 9 = 14; R² = 1 − 27/196 = 169/196.
    delta0, r2 = fit_delta0([1.0, 2.0, 3.0], [2.0, 3.0, 7.0])
    assert delta0 == pytest.approx(29 / 14, rel=1e-12)
    assert r2 == pytest.approx(169 / 196, rel=1e-12)
    # Data far from any line through the origin: R² about the mean goes negative.
    _, r2 = fit_delta0([1.0, 2.0, 3.0], [5.0, 4.0, 3.0])
    assert r2 < 0
    # One point: exact fit, SS_tot = 0 → 1.
    assert fit_delta0([2.0], [3.0]) == (1.5, 1.0)


@pytest.mark.parametrize("dN,dM", [([], []), ([1.0, 2.0], [1.0]), ([0.0, 0.0], [1.0, 2.0]),
                                   ([1.0, np.nan], [1.0, 2.0])])
def test_fit_rejects_bad_input(dN, dM):
    with pytest.raises(ValueError):
        fit_delta0(dN, dM)


def test_combine_mu_is_drakes_harmonic_rule():
    assert combine_mu(0.8, 0.8) == pytest.approx(0.8)
    assert combine_mu(0.8, 0.4) == pytest.approx(8 / 15)
    assert combine_mu(0.4, 0.8) == combine_mu(0.8, 0.4)
    assert combine_mu(0.0, 0.5) == 0.0
    assert combine_mu(0.0, 0.0) == 0.0
    with pytest.raises(ValueError):
        combine_mu(-0.1, 0.5)


def test_predicted_delta0_hand_computed():
    gel = GelParams()  # E = 2e5 Pa, H = 4 mm, k_s = 5000 N/m
    # k_n = E·A/H = 2e5 · 3.6e-4 / 0.004 = 18 000 N/m; μ·k_n/k_s = 0.8 · 3.6 = 2.88
    assert predicted_delta0(gel, 0.8, A_BAR) == pytest.approx(2.88, rel=1e-12)
    assert predicted_delta0(gel, 8 / 15, A_BAR) == pytest.approx(1.92, rel=1e-12)
    assert predicted_delta0(gel, gel.mu, A_BAR) == pytest.approx(gel.slip_ratio(A_BAR), rel=1e-12)
    assert contact_area_of(gel, (0.015, 0.024, 0.02)) == pytest.approx(A_BAR)
    assert contact_area_of(gel, (0.015, 0.120, 0.02)) == pytest.approx(A_BAR)  # the pad is 24 mm wide
    with pytest.raises(ValueError):
        predicted_delta0(gel, 0.8, 0.0)


# ----------------------------------------------------------------------------------------------
# The trial's parameters
# ----------------------------------------------------------------------------------------------

def test_trial_params_defaults_are_the_drawer_bar_on_the_station():
    p = SlipTrialParams(grasp_force=FORCE)
    p.validate()
    assert (p.block_mu, p.block_mass, p.pull_speed, p.gap) == (0.4, 0.5, 0.005, 0.001)
    assert contact_area_of(p.resolved_gripper().gel, p.block_size) == pytest.approx(A_BAR)
    assert (p.time_step, p.sensor_period, p.pull_stiffness, p.onset_speed, p.plant_config) == (None,) * 5
    # gel replaces gripper.gel on a copy; the params' own gripper is left alone.
    soft = GelParams(shear_stiffness=2500.0)
    q = dataclasses.replace(p, gel=soft)
    assert q.resolved_gripper().gel is soft and q.gripper.gel == GelParams()


@pytest.mark.parametrize("field_name, value", [
    ("grasp_force", 0.0), ("grasp_force", 41.0), ("grasp_force", float("nan")), ("block_mu", -0.1),
    ("block_mass", 0.0), ("pull_speed", -0.005), ("time_step", 0.0), ("sensor_period", -1.0),
    ("squeeze_time", 0.0), ("settle_time", -0.1), ("gap", -1e-3), ("contact_fraction", 1.5),
    ("block_size", (0.015, 0.0, 0.02)), ("block_size", (0.015, 0.024))])
def test_trial_params_name_the_bad_field(field_name, value):
    params = dataclasses.replace(SlipTrialParams(grasp_force=FORCE), **{field_name: value})
    with pytest.raises(ValueError, match=f"SlipTrialParams.{field_name}"):
        params.validate()


def test_run_slip_trial_takes_the_params_and_checks_them_first():
    with pytest.raises(TypeError, match="SlipTrialParams"):
        run_slip_trial(FORCE)
    with pytest.raises(ValueError, match="SlipTrialParams.block_mu"):
        run_slip_trial(SlipTrialParams(grasp_force=FORCE, block_mu=-0.1))


# ----------------------------------------------------------------------------------------------
# One real trial, through the script
# ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def slip_run(tmp_path_factory, run_script):
    out = tmp_path_factory.mktemp("slip") / "slip.npz"
    proc = run_script(SCRIPT, "--forces", f"{FORCE:g}", "--block_mu", f"{BLOCK_MU:g}",
                "--simulation_time", "1.0", "--out", str(out), timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    record = json.loads(proc.stdout.strip().splitlines()[-1])
    with np.load(out) as data:
        trial = SlipTrial.from_arrays(data, "trial0_")
        files = set(data.files)
    return {"out": out, "record": record, "trial": trial, "files": files, "stdout": proc.stdout}


def test_script_writes_npz_and_json(slip_run):
    rec, out = slip_run["record"], slip_run["out"]
    assert out.exists()
    assert not list(out.parent.glob("*.tmp"))  # atomic write left nothing behind
    assert {"meta", "n_trials", "dN_all", "dM_all", "trial_of_point", "trial0_dS"} <= slip_run["files"]
    assert rec["n_trials"] == 1 and rec["failures"] == []
    assert rec["n_points"] == 70  # 5 rows × 7 columns under the 15 mm block, both pads
    assert rec["delta0_predicted"] == pytest.approx(1.92)
    trial = slip_run["trial"]
    delta0, r2 = fit_delta0(trial.dN_onset, trial.dM)
    assert rec["delta0_fit"] == pytest.approx(delta0, abs=1e-4)
    assert rec["r2"] == pytest.approx(r2, abs=1e-4)
    assert rec["trials"][0]["dN_mean_mm"] == pytest.approx(trial.dN_onset.mean() * 1e3, abs=1e-4)
    assert rec["paper_delta0_is_lower_bound"] is True
    assert "fit δ^M = δ0·ΔN" in slip_run["stdout"]


def test_block_sticks_until_the_predicted_ratio_then_slips(slip_run):
    trial = slip_run["trial"]
    gel = GelParams()
    mu = 8 / 15
    predicted = mu * gel.hydroelastic_modulus * A_BAR / (gel.thickness * gel.shear_stiffness)  # 1.92
    assert trial.slipped
    k0 = trial.pull_index
    ratio, slip = trial.ratio, np.abs(trial.slip).max(axis=1)
    pulling = np.arange(len(trial.t)) >= k0

    # Stuck while ΔS/ΔN < 0.85 × predicted: the block moves with the pads (SAP's creep only).
    held = pulling & (ratio < 0.85 * predicted)
    assert held.sum() > 20
    assert slip[held].max() < 1e-4, slip[held].max()
    # … and no onset before that.
    assert trial.onset_index > np.nonzero(held)[0][-1]

    # The slip comes when ΔS/ΔN reaches the predicted ratio: observed ratio at onset within 15 %.
    observed = float(trial.dM.mean() / trial.dN_onset.mean())
    print(f"\nslip at {FORCE} N: δM/ΔN = {observed:.3f} vs predicted {predicted:.3f} "
          f"({100 * (observed / predicted - 1):+.1f} %), onset {trial.onset_time:.3f} s after the pull, "
          f"stuck slip ≤ {slip[held].max() * 1e6:.1f} µm, creep ≤ {trial.max_stuck_speed * 1e3:.2f} mm/s")
    assert abs(observed / predicted - 1) < 0.15
    assert abs(ratio[trial.peak_index] / predicted - 1) < 0.15

    # Then it slides: relative speed beyond the threshold and growing slip to the end.
    assert np.abs(trial.rel_speed[trial.onset_index]).max() > trial.onset_speed
    assert slip[-1] > 0.3e-3, slip[-1]

    # The pieces of the ratio: ΔN = F·H/(E·A), δM = μF/k_s, friction/normal = μ (10 %, 10 %, 5 %).
    dN_expected = FORCE * gel.thickness / (gel.hydroelastic_modulus * A_BAR)
    np.testing.assert_allclose(trial.dN_onset.mean(), dN_expected, rtol=0.10)
    np.testing.assert_allclose(trial.dM.mean(), mu * FORCE / gel.shear_stiffness, rtol=0.10)
    s = trial.summary()
    np.testing.assert_allclose(s["friction_force"] / s["normal_force"], mu, rtol=0.05)
    np.testing.assert_allclose(s["normal_force"], FORCE, rtol=0.05)

    # Contact markers: the 5 rows × 7 columns under the 15 mm block on each pad.
    rest = trial.markers_rest
    under = np.abs(rest[:, 2]) < 0.0075
    np.testing.assert_array_equal(trial.contact, np.stack([under, under]))


def test_sensor_reading_is_in_step_with_the_ground_truth(slip_run):
    """With the sensor at the plant step, the markers' ΔS at sample k is the pad's shear joint at
    sample k (what SlipTrial.peak_index relies on)."""
    trial = slip_run["trial"]
    assert trial.sensor_period == trial.time_step
    for p in range(2):
        dS = trial.dS[: trial.onset_index, p][:, trial.contact[p]].mean(axis=1)
        assert np.abs(dS - np.abs(trial.pad_shear[: trial.onset_index, p])).max() < 1e-6


def test_script_rejects_bad_arguments(capsys):
    script = load_script(SCRIPT, "slip_test_script")
    for bad in (["--forces", "8,abc"], ["--forces", "8,-1"], ["--block_mu", "-0.1"]):
        with pytest.raises(SystemExit) as e:
            script.main(bad)
        assert e.value.code == 2
        assert bad[0] in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# analysis/plot_slip.py
# ----------------------------------------------------------------------------------------------

def test_plot_slip_draws_a_small_png(slip_run, tmp_path):
    png = tmp_path / "slip.png"
    plot = load_script(PLOT, "plot_slip")
    assert plot.main([str(slip_run["out"]), str(slip_run["out"]), "-o", str(png)]) == 0
    data = png.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert 10_000 < len(data) < 300_000
    assert not list(tmp_path.glob("*.tmp"))


def test_plot_slip_rejects_missing_and_foreign_files(tmp_path, capsys):
    plot = load_script(PLOT, "plot_slip")
    png = tmp_path / "x.png"
    assert plot.main([str(tmp_path / "none.npz"), "-o", str(png)]) == 1
    assert "no such file" in capsys.readouterr().err
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, t=np.zeros(3))
    assert plot.main([str(foreign), "-o", str(png)]) == 1
    assert "missing keys: meta, n_trials" in capsys.readouterr().err
    (tmp_path / "text.npz").write_text("not a zip")
    assert plot.main([str(tmp_path / "text.npz"), "-o", str(png)]) == 1
    assert "not an .npz file" in capsys.readouterr().err
    assert not png.exists()


# ----------------------------------------------------------------------------------------------
# The README's δ0 tables, pinned: the whole study (six forces, 4 → 14 N) through the script
# ----------------------------------------------------------------------------------------------

# README, "δ0 slip test": δ0 fit and R² as quoted (3 decimals): a deterministic simulation, so each
# is pinned to half a unit of the last quoted digit. The distributed pad's 1.218 < 1.5 is the one
# result saying the paper's bound is unsafe on a pad.
DELTA0_TABLE = [
    # pad, block μ, δ0 fit, R²
    ("rigid", 0.4, 1.849, 0.995),
    ("rigid", 0.8, 2.789, 0.997),
    ("distributed", 0.4, 1.218, 0.985),
    ("distributed", 0.8, 1.929, 0.907),
]


@pytest.mark.pin
@pytest.mark.parametrize("pad, block_mu, delta0, r2", DELTA0_TABLE)
def test_delta0_study_gives_the_readme_table(pad, block_mu, delta0, r2, tmp_path, run_script):
    args = ["--quiet", "--block_mu", str(block_mu), "--out", str(tmp_path / "slip.npz")]
    if pad == "distributed":
        args += ["--scenario", str(ROOT / "docs" / "scenarios" / "drawer_distributed.yaml")]
    out = run_script(SCRIPT, *args, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    record = json.loads(out.stdout.strip().splitlines()[-1])
    assert record["n_trials"] == 6 and not record["failures"], record
    assert record["delta0_fit"] == pytest.approx(delta0, abs=5e-4), record
    assert record["r2"] == pytest.approx(r2, abs=5e-4), record
    assert record["paper_delta0_is_lower_bound"] == (delta0 > 1.5)

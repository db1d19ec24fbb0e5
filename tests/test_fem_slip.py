"""The δ0 slip test on the FEM pad (tacman_drake/studies/fem_slip.py, diagrams/fem_slip_test.py).

The pure readout is checked against slip.py's own (a synthetic two-pad SlipTrial read both
ways) and on exact data; the parameters' checks name their field; the smoke test runs the real
script with ``--smoke`` (4×4×1 cells, 4 and 8 N on μ 0.4, a few seconds) and checks the physics
that could fail at any resolution: nothing moves the plate along the gel before the ramp, it is
held while the ramp is well below μ·N, it slides away after onset, the onset comes near the
Coulomb limit and the solver's friction then reaches Drake's combined μ. Converged numbers are
the real run's (docs/results/fem_slip.md), not asserted here.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tacman_drake.gripper import GelParams
from tacman_drake.studies.fem import FemParams
from tacman_drake.studies.fem_slip import (
    FemSlipParams,
    FemSlipTrial,
    contact_markers,
    fit_trials,
    held_index,
    onset_threshold,
    peak_shear,
    run_fem_slip_trial,
    slip_onset_index,
)
from tacman_drake.studies.slip import SlipTrial, combine_mu
from tests.scripts import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "diagrams" / "fem_slip_test.py"


# ----------------------------------------------------------------------------------------------
# Pure readout
# ----------------------------------------------------------------------------------------------

def test_onset_is_the_first_pull_sample_above_the_threshold():
    t = np.arange(1, 11) * 0.01
    v = np.array([9.0, 0, 0, 0.1, 0.2, 0.3, 0.6, 0.2, 0.9, 1.0]) * 1e-3
    assert slip_onset_index(t, v, t_pull=0.03, onset_speed=0.5e-3) == 6  # the 9 before the pull is ignored
    assert slip_onset_index(t, v, t_pull=0.0, onset_speed=0.5e-3) == 0
    assert slip_onset_index(t, v, t_pull=0.03, onset_speed=2e-3) == -1
    assert slip_onset_index(t, -v, t_pull=0.03, onset_speed=0.5e-3) == 6  # |speed|
    two = np.stack([np.zeros_like(v), v], axis=1)  # slip.py's two pads: either one
    assert slip_onset_index(t, two, t_pull=0.03, onset_speed=0.5e-3) == 6
    # A threshold per sample: half the pull speed, at least the floor.
    pull = np.array([0, 0, 0, 0.1, 0.2, 0.4, 2.0, 0.3, 0.3, 0.3]) * 1e-3
    thr = onset_threshold(pull, 0.5, 0.15e-3)
    np.testing.assert_allclose(thr, np.maximum(0.5 * pull, 0.15e-3))
    assert slip_onset_index(t, v, t_pull=0.03, onset_speed=thr) == 4  # 0.2 > max(0.1, 0.15)
    assert slip_onset_index(t, v, t_pull=0.03, onset_speed=onset_threshold(pull, 1.0, 0.25e-3)) == 8


def test_held_index_contact_markers_and_peak_shear():
    assert held_index(7, 3, 10) == 6 and held_index(3, 3, 10) == 3 and held_index(-1, 3, 10) == -1
    assert held_index(9, 3, 10, lag=1) == 9 and held_index(12, 3, 10, lag=1) == 9
    dn = np.array([0.2, 0.1, 0.09, -0.3, 0.0]) * 1e-3
    np.testing.assert_array_equal(contact_markers(dn, 0.5), [True, True, False, False, False])
    np.testing.assert_array_equal(contact_markers(dn, 0.0), [True, True, True, False, False])
    both = contact_markers(np.stack([dn, 2 * dn[::-1]]), 0.5)  # per pad: its own deepest
    np.testing.assert_array_equal(both, [[True, True, False, False, False],
                                         [False, False, False, True, True]])
    dS = np.array([[0, 5, 1], [3, 1, 1], [2, 2, 4], [9, 9, 9]], float)
    np.testing.assert_array_equal(peak_shear(dS, 1, 2), [3, 2, 4])
    with pytest.raises(ValueError):
        peak_shear(dS, 2, 1)
    with pytest.raises(ValueError):
        peak_shear(dS, 0, 4)


def _synthetic_slip_trial(rng, lag_period: bool) -> SlipTrial:
    T, n, t_pull, dt = 60, 49, 0.1, 0.003
    t = np.arange(1, T + 1) * dt
    dN = rng.uniform(-0.1e-3, 1e-3, (T, 2, n))
    dS = rng.uniform(0, 1.5e-3, (T, 2, n))
    rel = rng.uniform(-0.5e-3, 0.5e-3, (T, 2))
    rel[45, 1] = 4e-3  # onset on the right pad
    onset = slip_onset_index(t, rel, t_pull, 2.5e-3)
    period = 2 * dt if lag_period else dt
    k_pull = int(np.searchsorted(t, t_pull - 1e-9))
    peak = held_index(onset, k_pull, T, lag=1 if lag_period else 0)
    contact = contact_markers(dN[peak], 0.5)
    z2 = np.zeros((T, 2))
    return SlipTrial(grasp_force=8.0, block_mu=0.4, gel_mu=0.8, mu_combined=combine_mu(0.8, 0.4),
                     block_size=np.array([0.015, 0.024, 0.02]), contact_area=3.6e-4, delta0_predicted=1.92,
                     pull_speed=5e-3, onset_speed=2.5e-3, t_pull=t_pull, time_step=dt, sensor_period=period,
                     t=t, dN=dN, dS=dS, slip=z2, rel_speed=rel, pad_shear=z2, pull_target=np.zeros(T),
                     normal_force=z2, friction_force=z2, markers_rest=np.zeros((n, 3)), onset_index=onset,
                     contact=contact)


@pytest.mark.parametrize("lag_period", [False, True])
def test_the_readout_is_slip_py_s(lag_period):
    """slip.py's SlipTrial and these functions read the same δ^M and ΔN from the same data."""
    tr = _synthetic_slip_trial(np.random.default_rng(3), lag_period)
    assert tr.onset_index == 45
    assert tr.peak_index == held_index(tr.onset_index, tr.pull_index, len(tr.t), lag=1 if lag_period else 0)
    dM = peak_shear(tr.dS, tr.pull_index, tr.peak_index)[tr.contact]
    np.testing.assert_array_equal(tr.dM, dM)
    np.testing.assert_array_equal(tr.dN_onset, tr.dN[tr.peak_index][tr.contact])
    assert tr.contact.sum() > 10


class _Fake:
    def __init__(self, N, dN, dM, slipped=True):
        self.normal_force, self.dN_onset, self.dM, self.slipped = N, np.asarray(dN), np.asarray(dM), slipped
        self.full_friction_index = -1


def test_fit_trials_on_exact_data():
    trials = [_Fake(4.0, [1e-4, 2e-4], [2e-4, 4e-4]), _Fake(8.0, [3e-4, 4e-4], [6e-4, 8e-4]),
              _Fake(12.0, [1.0], [5.0], slipped=False)]
    fit = fit_trials(trials)
    assert math.isclose(fit["delta0"], 2.0) and math.isclose(fit["r2"], 1.0)
    assert math.isclose(fit["delta0_means"], 2.0) and math.isclose(fit["r2_means"], 1.0)
    assert fit["n_points"] == 4 and fit["n_trials"] == 2 and fit["normal_forces"] == [4.0, 8.0]
    np.testing.assert_allclose(fit["ratios"], [2.0, 2.0])
    with pytest.raises(ValueError, match="no trial slipped"):
        fit_trials([_Fake(4.0, [1.0], [1.0], slipped=False)])
    with pytest.raises(ValueError, match="full friction"):
        fit_trials(trials, at="full_friction")
    with pytest.raises(ValueError, match="at must be"):
        fit_trials(trials, at="peak")


# ----------------------------------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("change, field", [
    ({"normal_force": 0.0}, "FemSlipParams.normal_force"),
    ({"normal_force": -3.0}, "FemSlipParams.normal_force"),
    ({"normal_force": math.nan}, "FemSlipParams.normal_force"),
    ({"normal_force": True}, "FemSlipParams.normal_force"),
    ({"plate_mu": -0.1}, "FemSlipParams.plate_mu"),
    ({"plate_mu": "0.4"}, "FemSlipParams.plate_mu"),
    ({"pull_rate": 0.0}, "FemSlipParams.pull_rate"),
    ({"onset_speed": -1e-3}, "FemSlipParams.onset_speed"),
    ({"onset_fraction": 0.0}, "FemSlipParams.onset_fraction"),
    ({"onset_fraction": 1.5}, "FemSlipParams.onset_fraction"),
    ({"min_onset_speed": 0.0}, "FemSlipParams.min_onset_speed"),
    ({"gap": -1e-4}, "FemSlipParams.gap"),
    ({"plate_size": (0.015,)}, "FemSlipParams.plate_size"),
    ({"plate_size": 0.015}, "FemSlipParams.plate_size"),
    ({"plate_size": (0.015, -0.02)}, r"FemSlipParams.plate_size\[1\]"),
    ({"contact_fraction": 1.5}, "FemSlipParams.contact_fraction"),
    ({"full_friction_fraction": 0.0}, "FemSlipParams.full_friction_fraction"),
    ({"max_slide": 0.0}, "FemSlipParams.max_slide"),
    ({"post_onset_time": 0.1, "max_post_onset_time": 0.05}, "FemSlipParams.max_post_onset_time"),
    ({"time_step": 0.0}, "FemSlipParams.time_step"),
    ({"simulation_time": 0.1}, "FemSlipParams.simulation_time"),
    ({"fem": FemParams(resolution=(4, 0, 1))}, r"FemSlipParams.fem.resolution\[1\]"),
    ({"fem": FemParams(resolution=(4, 4))}, "FemSlipParams.fem.resolution"),
    ({"fem": FemParams(poissons_ratio=0.5)}, "FemSlipParams.fem.poissons_ratio"),
    ({"fem": FemParams(youngs_modulus=-1.0)}, "FemSlipParams.fem.youngs_modulus"),
    ({"fem": None}, "FemSlipParams.fem"),
    ({"fem": FemParams(material="rubber")}, "FemSlipParams.fem.material"),
    ({"gel": GelParams(mu=-0.5)}, "FemSlipParams.gel.mu"),
])
def test_bad_parameters_name_their_field(change, field):
    params = FemSlipParams(**{"normal_force": 8.0, **change})
    with pytest.raises(ValueError, match=field):
        params.validate()
    with pytest.raises(ValueError, match=field):  # before anything is built
        run_fem_slip_trial(params)


def test_run_takes_only_params():
    with pytest.raises(TypeError, match="FemSlipParams"):
        run_fem_slip_trial({"normal_force": 8.0})
    FemSlipParams(normal_force=8.0).validate()  # the defaults are valid


@pytest.mark.parametrize("args", [["--normal_forces", "4,x"], ["--normal_forces", "0"],
                                  ["--normal_forces", ""], ["--mu", "-0.4"], ["--mu", "nan"],
                                  ["--resolution", "4x4"], ["--resolution", "4x0x1"],
                                  ["--pull_rate", "0"], ["--time_step", "-1"], ["--onset_speed", "0"],
                                  ["--simulation_time", "0.1"]])
def test_script_rejects_bad_arguments(args, tmp_path, capsys):
    script = load_script(SCRIPT, "fem_slip_test_script")
    with pytest.raises(SystemExit) as e:
        script.main([*args, "--out", str(tmp_path / "x.jsonl")])
    assert e.value.code == 2
    assert not (tmp_path / "x.jsonl").exists()


# ----------------------------------------------------------------------------------------------
# The trial: a direct short run and the script's smoke run
# ----------------------------------------------------------------------------------------------

def test_a_trial_cut_before_the_limit_does_not_slip():
    """Capped 0.05 s into the pull (1.5 N of a 3.2 N limit) the plate must stay put."""
    params = FemSlipParams(normal_force=6.0, fem=FemParams(resolution=(4, 4, 1)), simulation_time=0.2)
    tr = run_fem_slip_trial(params)
    assert not tr.slipped and tr.peak_index == -1 and math.isnan(tr.onset_time)
    assert tr.summary()["slipped"] is False
    with pytest.raises(ValueError, match="did not slip"):
        tr.dN_onset
    assert np.abs(tr.slip).max() < 0.05e-3
    assert abs(tr.contact_normal[-1] - 6.0) < 0.1


@pytest.fixture(scope="module")
def smoke(tmp_path_factory, run_script):
    d = tmp_path_factory.mktemp("fem_slip")
    out, table, npz = d / "fem_slip.jsonl", d / "fem_slip.md", d / "fem_slip.npz"
    proc = run_script(SCRIPT, "--smoke", "--out", str(out), "--table", str(table), "--npz", str(npz),
                      timeout=120)
    return proc, out, table, npz


def test_smoke_run_writes_complete_records(smoke):
    proc, out, table, _ = smoke
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["kind"] for r in records] == ["run", "trial", "trial", "fit"]
    assert records[0]["resolution"] == [4, 4, 1] and records[0]["normal_forces"] == [4.0, 8.0]
    for r in records[1:3]:
        assert r["slipped"] and r["attempts"][-1]["error"] is None
        assert math.isfinite(r["ratio"]) and r["ratio"] > 0 and r["n_markers"] > 0
        assert 0 < r["dN_mean_mm"] < 1 and 0 < r["dM_mean_mm"] < 2
    fit = records[-1]
    assert fit["n_trials"] == 2 and math.isfinite(fit["delta0_fit"]) and fit["delta0_fit"] > 0
    assert fit["station"] == {"rigid": 1.849, "distributed": 1.218} and fit["paper_delta0"] == 1.5
    assert json.loads(proc.stdout.strip().splitlines()[-1])["fits"][0]["delta0_fit"] == fit["delta0_fit"]
    text = table.read_text()
    assert "ΔS/ΔN at slip" in text and f"**{fit['delta0_fit']:.3f}**" in text
    # --table_from rewrites the same table from the records alone.
    again = out.with_name("again.md")
    script = load_script(SCRIPT, "fem_slip_test_script")
    assert script.main(["--table_from", str(out), "--table", str(again)]) == 0
    assert again.read_text() == text


def test_smoke_trials_hold_then_slide(smoke):
    """Physics, not bookkeeping: held before and early in the ramp, sliding after onset, near the
    Coulomb limit, and the solver's friction reaches Drake's combined μ."""
    proc, out, _, npz = smoke
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = np.load(npz)
    for N in (4, 8):
        tr = FemSlipTrial.from_arrays(data, f"mu0.4_N{N}_")
        assert tr.slipped and tr.onset_index > tr.pull_index
        k0, k1 = tr.pull_index, tr.onset_index
        mu_N = tr.mu_combined * N
        # Before the ramp: pressed (normal force as commanded), no tangential load, no motion.
        assert abs(tr.contact_normal[k0 - 1] - N) < 0.02 * N
        assert np.abs(tr.plate_q[:k0, 1]).max() < 1e-6 and np.abs(tr.rel_speed[:k0]).max() < 1e-4
        # Held while the ramp is below half the limit: the plate creeps ≪ its shear travel.
        half = k0 + int(np.searchsorted(tr.applied_force[k0:], 0.5 * mu_N))
        assert np.abs(tr.slip[k0:half]).max() < 0.1 * tr.plate_q[half, 1]
        # Onset near the Coulomb limit (the ramp's force, the pull damping takes ≈ 0.1 N of it).
        assert 0.7 * mu_N < tr.applied_force[k1] < 1.15 * mu_N
        # After onset it slides: faster than the threshold to the end, and more than it crept.
        assert np.all(np.abs(tr.rel_speed[k1:]) > tr.onset_threshold[k1:])
        assert tr.slip[-1] - tr.slip[k1] > 2 * tr.slip[k1] > 0
        # The friction force reaches μ·F_n (Drake's 2μ₁μ₂/(μ₁+μ₂) holds for deformable contact).
        kf = tr.full_friction_index
        assert kf > half
        ratio = tr.contact_friction[kf : kf + 3] / tr.contact_normal[kf : kf + 3]
        assert np.all(np.abs(ratio / tr.mu_combined - 1) < 0.05)
        # The readout: ΔS/ΔN at slip finite and positive, read at the last held sample.
        assert tr.peak_index == k1 - 1 and math.isfinite(tr.ratio) and tr.ratio > 0
        dn, dm = tr.readout(tr.peak_index)
        np.testing.assert_array_equal(dn, tr.dN_onset)
        np.testing.assert_array_equal(dm, tr.dM)

"""tacman_drake.marker_filter.StaticAverager (pure numpy) against analytic values: the averaged
noise of a contact standing still (an EMA of memory N: σ/√(2N − 1)), the false-alarm rate of its
two χ² tests, a step and a one-marker jump passed through at once, the lag of a slow drift within
the documented bound, missing markers, the bit-exact identity, and input validation; and the
pre-processing system with it (tacman_drake.preprocess)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from tacman_drake.marker_filter import MarkerFilterParams, StaticAverager, StaticAverageParams
from tacman_drake.preprocess import TactilePreprocessor

from tactile_inputs import REST

N = len(REST)
SIGMA = 1e-4  # m: the robust suite's 2ζ row


def _averager(window=20, **kw):
    return StaticAverager(N, StaticAverageParams(window=window, **kw), REST)


def _run(a, truths, seed=0, sigma=SIGMA):
    rng = np.random.default_rng(seed)
    return np.stack([a.update(t + rng.normal(0.0, sigma, t.shape)) for t in truths])


def test_noise_of_a_contact_standing_still_falls_as_the_ema_of_its_window():
    rng = np.random.default_rng(0)
    for window in (5, 20):
        a = _averager(window)
        err, windows, since = [], 0, 0
        for _ in range(3000):
            out = a.update(REST + rng.normal(0.0, SIGMA, REST.shape))
            since = 0 if a.windows != windows else since + 1
            windows = a.windows
            if since >= 5 * window:  # the EMA's start-up gone (a false alarm restarts the window)
                err.append(out - REST)
        rms = float(np.sqrt(np.mean(np.square(err))))
        assert len(err) > 1000
        assert rms == pytest.approx(SIGMA / np.sqrt(2 * window - 1), rel=0.08)
        assert a.measurement_std == pytest.approx(SIGMA, rel=0.1)  # ten frames at rest: ≈ 3.4 % s.e.


def test_false_alarms_at_their_stated_rate():
    for seed in (3, 5, 8):
        a = _averager(20)
        _run(a, [REST] * 5000, seed=seed)
        # two tests at 1e-3 each: about 10 false alarms in 5000 frames, more or fewer as σ̂ comes
        # out low or high (3–27 over twelve seeds); a miscalibrated test ends the window nearly
        # every frame, a blind one never (the first window is not an alarm)
        assert 2 <= a.windows - 1 <= 40, (seed, a.windows)


def test_a_step_and_a_one_marker_jump_pass_through_at_once():
    a = _averager(20)
    rng = np.random.default_rng(1)
    for _ in range(60):
        a.update(REST + rng.normal(0, SIGMA, REST.shape))
    step = REST + np.array([0.0, 2 * SIGMA, 0.0])  # the pad shears by 2σ in one frame
    z = step + rng.normal(0, SIGMA, REST.shape)
    assert np.array_equal(a.update(z), z) and a.frames_averaged.max() == 1
    for _ in range(30):
        a.update(step + rng.normal(0, SIGMA, REST.shape))
    z = step + rng.normal(0, SIGMA, REST.shape)
    z[17, 2] += 8 * SIGMA  # one marker slips
    assert np.array_equal(a.update(z), z)


@pytest.mark.parametrize("seed", [0, 2, 4, 6])
def test_a_slow_drift_of_the_pad_lags_within_the_documented_figure(seed):
    a = _averager(20)
    drift = 0.05 * SIGMA  # per frame: too slow for one frame to show
    truths = [REST + np.array([0.0, drift * k, 0.0]) for k in range(2000)]
    out = _run(a, truths, seed=seed)
    lag = (out[:, :, 1] - np.stack(truths)[:, :, 1]).mean(axis=1)[100:] / a.measurement_std
    assert np.abs(lag).max() < 0.75  # the modes test's common-shift resolution, in σ̂ (0.63–0.70)
    assert np.abs(lag).mean() < 0.3  # half a window's drift on average (0.23–0.25)
    assert a.windows > 50  # the drift does end windows (≈ 100 in 2000 frames)


def test_missing_markers_read_missing_and_rejoin():
    a = _averager(20)
    rng = np.random.default_rng(4)
    for _ in range(40):
        a.update(REST + rng.normal(0, SIGMA, REST.shape))
    z = REST + rng.normal(0, SIGMA, REST.shape)
    z[5] = np.nan
    out = a.update(z)
    assert np.isnan(out[5]).all() and np.isfinite(np.delete(out, 5, axis=0)).all()
    counts = a.frames_averaged
    assert counts[5] < counts[6]  # it kept its window, one frame short
    out = a.update(REST + rng.normal(0, SIGMA, REST.shape))
    assert np.isfinite(out).all()


def test_identity_without_noise_or_window():
    frames = [REST + np.array([0.0, 1e-5 * k, 0.0]) for k in range(30)]
    for a in (_averager(20), _averager(1)):
        for z in frames:
            assert np.array_equal(a.update(z), z)
        assert a.identity


@pytest.mark.parametrize("name, value", [("window", -1), ("window", 2.5), ("false_alarm", 0.0),
                                         ("false_alarm", 1.0), ("calibration_frames", 1),
                                         ("noise_floor", -1.0)])
def test_params_validate_names_the_field(name, value):
    with pytest.raises(ValueError, match=f"preprocess.static_average.{name}"):
        StaticAverageParams(**{name: value}).validate()


def test_markers_on_one_line_use_the_modes_they_can_show():
    a = _averager(20)
    rng = np.random.default_rng(6)
    line = np.full((N, 3), np.nan)
    row = np.arange(7)  # the first grid row alone: the fit has rank 2
    for _ in range(40):  # calibrated on these seven markers too
        z = line.copy()
        z[row] = REST[row] + rng.normal(0, SIGMA, (7, 3))
        a.update(z)
    assert a.frames_averaged[row].min() >= 20
    windows = a.windows
    z = line.copy()
    z[row] = REST[row] + rng.normal(0, SIGMA, (7, 3)) + np.array([0.0, 3 * SIGMA, 0.0])
    assert np.array_equal(a.update(z), z, equal_nan=True) and a.windows == windows + 1


def test_bad_frames():
    a = _averager(20)
    with pytest.raises(ValueError, match="shape"):
        a.update(np.zeros((N - 1, 3)))
    with pytest.raises(ValueError, match="rest"):
        StaticAverager(N, StaticAverageParams(window=20), REST[:-1])
    with pytest.raises(ValueError, match="rest"):
        TactilePreprocessor(N, static_average=StaticAverageParams(window=20))
    with pytest.raises(ValueError, match="preprocess.static_average.false_alarm"):
        TactilePreprocessor(N, rest=REST, static_average=StaticAverageParams(false_alarm=2.0))


def test_preprocessor_averages_a_still_contact_and_keeps_the_stamps():
    pre = TactilePreprocessor(N, MarkerFilterParams(), period=0.01, rest=REST, temporal_filter=False,
                              static_average=StaticAverageParams(window=20))
    ctx = pre.CreateDefaultContext()
    rng = np.random.default_rng(5)

    def feed(k):
        for side in ("left", "right"):
            z = REST + rng.normal(0, SIGMA, REST.shape)
            pre.GetInputPort(f"markers_{side}").FixValue(ctx, z.ravel())
            pre.GetInputPort(f"frame_stamp_{side}").FixValue(ctx, np.array([0.01 * k, k], float))

    feed(0)
    sim = Simulator(pre, ctx)
    sim.Initialize()
    errors = []
    for k in range(1, 200):
        feed(k)
        sim.AdvanceTo(0.01 * k + 0.005)
        if k > 100:
            errors.append(pre.GetOutputPort("markers_right").Eval(ctx).reshape(N, 3) - REST)
        assert pre.GetOutputPort("frame_stamp_left").Eval(ctx)[1] == k
    assert float(np.sqrt(np.mean(np.square(errors)))) < 0.25 * SIGMA  # 1/√39 = 0.16 in steady state
    assert [a.windows >= 1 for a in pre.averagers(ctx)] == [True, True]


def test_a_committed_averaged_row_record_reproduces():
    """Tac-Man's `noise_2zeta_averaged` record of prismatic_1 (docs/results, becb6c0), rerun:
    the same outcome in every field that is not the run's (the noise row raw ends it at 0.6 %)."""
    import json
    from pathlib import Path

    from tacman_drake.batch.suite import episodes, run_suite_episode

    path = Path(__file__).resolve().parents[1] / "docs" / "results" / "eval_robust_tacman_averaged.jsonl"
    (ref,) = [r for r in map(json.loads, path.read_text().splitlines())
              if r["row"] == "noise_2zeta_averaged" and r["scenario"] == "prismatic_1"]
    (spec,) = episodes("robust", ["tacman"], rows="noise_2zeta_averaged", only=["prismatic_1"])
    assert spec["key"] == ref["key"]
    got = run_suite_episode(spec)
    for field in ("success", "termination", "time_to_success_s", "cycles", "sr_w", "max_slip_mm",
                  "max_dN_mm", "max_dS_mm", "initial_contact"):
        assert got[field] == ref[field], field
    assert (ref["success"], ref["time_to_success_s"], ref["cycles"]) == (True, 13.95, 3)


def test_the_recovery_script_summarises_and_refuses_bad_input(capsys):
    """diagrams/recovery_under_noise.py: the summary of a run's recoveries (the numbers
    robustness.md quotes from its output), and --time ≤ 0 refused before anything runs."""
    from pathlib import Path

    from scripts import load_script

    script = load_script(Path(__file__).resolve().parents[1] / "diagrams" / "recovery_under_noise.py",
                         "recovery_under_noise_script")
    result = {"record": {"cycles": 3, "progress": 0.1}, "iterations": [1, 6, 2],
              "checks": [0.2, 0.7, 0.6, 0.3], "max_iterations": 6, "resume_level": 0.5}
    s = script.summary(result)
    assert (s["recoveries"], s["one_iteration"], s["at_max_iterations"], s["fd_checks"]) == (3, 1, 1, 4)
    assert (s["fd_check_min"], s["fd_check_median"], s["fd_check_max"]) == (0.2, 0.45, 0.7)
    assert script.main(["--time", "0"]) == 2
    assert "--time must be > 0" in capsys.readouterr().err

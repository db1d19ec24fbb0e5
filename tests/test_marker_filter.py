"""tacman_drake.marker_filter (pure numpy) against analytic values: the MAD noise estimate, the
bit-exact identity, the CWNA Kalman steady state (discrete Riccati and Lyapunov equations), the
innovation gate, coasting over missing markers and input validation."""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are, solve_discrete_lyapunov

from tacman_drake.marker_filter import (INITIAL_VELOCITY_STD, MarkerFilter, MarkerFilterParams,
                                        estimate_noise_std, smooth_shear)

N = 49
SIGMA = 2e-5  # m, tracker noise
RATE = 25.0  # Hz
SPEED = 5e-3  # m/s
GRID = np.stack(np.meshgrid(np.linspace(-6e-3, 6e-3, 7), np.linspace(-6e-3, 6e-3, 7)), -1).reshape(-1, 2)
REST = np.column_stack([GRID, np.full(N, 1e-3)])  # (49, 3) markers at rest, m
DIRECTION = np.array([0.6, -0.8, 0.0])
# acceleration_std for the tracking index λ = acceleration_std·dt^1.5/σ = 0.2 at 25 Hz
SMOOTH = MarkerFilterParams(acceleration_std=0.2 * SIGMA / (1 / RATE) ** 1.5)


def _truth(k, calibration=3, rate=RATE, speed=SPEED):
    """Marker positions (49, 3) at frame k: at rest during calibration, then constant velocity."""
    moving = max(k - calibration + 1, 0) / rate  # s since the last calibration frame
    return REST + speed * moving * DIRECTION


def _frames(n_frames, seed=0, sigma=SIGMA, **kw):
    rng = np.random.default_rng(seed)
    truth = np.stack([_truth(k, **kw) for k in range(n_frames)])
    return truth, truth + rng.normal(0.0, sigma, truth.shape)


def _run(filt, frames, rate=RATE, t0=0.3):
    return np.stack([filt.update(z, t0 + k / rate) for k, z in enumerate(frames)])


def _steady_state(lam):
    """For dt = 1, σ = 1, q = λ²: the DARE's prior P⁻, the gain K, the filter's posterior P⁺, and
    the actual error covariance when the truth has no acceleration (Lyapunov equation)."""
    F = np.array([[1.0, 1.0], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = lam ** 2 * np.array([[1 / 3, 1 / 2], [1 / 2, 1.0]])
    P = solve_discrete_are(F.T, H.T, Q, np.array([[1.0]]))
    S = P[0, 0] + 1.0
    K = P[:, [0]] / S
    P_post = P - K @ H @ P
    A = (np.eye(2) - K @ H) @ F
    actual = solve_discrete_lyapunov(A, K @ K.T)
    return P, K, P_post, actual


# ---------------------------------------------------------------------------------------- noise


def test_noise_estimate_of_known_sigma():
    rng = np.random.default_rng(1)
    estimates = np.array([estimate_noise_std(list(REST + rng.normal(0, SIGMA, (3, N, 3))))
                          for _ in range(400)])
    assert abs(np.median(estimates) / SIGMA - 1) < 0.02  # unbiased
    assert np.mean(np.abs(estimates / SIGMA - 1) < 0.10) > 0.8  # MAD of 294 differences: ≈ 7 % sd
    one = estimate_noise_std(list(REST + np.random.default_rng(7).normal(0, SIGMA, (3, N, 3))))
    assert abs(one / SIGMA - 1) < 0.10


def test_noise_estimate_is_robust_to_a_few_moving_markers_and_nan():
    rng = np.random.default_rng(2)
    frames = REST + rng.normal(0, SIGMA, (3, N, 3))
    clean = estimate_noise_std(list(frames))
    moved = frames.copy()
    moved[:, :3] += np.arange(3)[:, None, None] * 1e-3 * np.array([1.0, 1.0, 0.0])  # 1 mm per frame
    robust = estimate_noise_std(list(moved))
    assert abs(robust / SIGMA - 1) < 0.10
    assert abs(robust / clean - 1) < 0.06  # 12 of 294 differences are outliers
    naive = np.std(np.diff(moved, axis=0)) / np.sqrt(2)
    assert naive > 5 * SIGMA  # what a non-robust estimate would say (≈ 7 σ)
    moved[1, 10:14] = np.nan
    assert abs(estimate_noise_std(list(moved)) / SIGMA - 1) < 0.10


def test_noise_estimate_bad_input():
    with pytest.raises(ValueError, match=">= 2 frames"):
        estimate_noise_std([REST])
    with pytest.raises(ValueError, match="shapes"):
        estimate_noise_std([REST, REST[:-1]])
    with pytest.raises(ValueError, match="finite"):
        estimate_noise_std([np.full((N, 3), np.nan)] * 3)
    assert estimate_noise_std([REST, REST, REST]) == 0.0


# ---------------------------------------------------------------------------------------- identity


def test_noise_free_frames_pass_bit_identical():
    truth, _ = _frames(40)
    truth[10:13, 5] = np.nan
    truth[20, :] = np.nan
    truth[25, 7, 1] = np.inf
    filt = MarkerFilter(N, MarkerFilterParams())
    for k, z in enumerate(truth):
        out = filt.update(z, 0.04 * k)
        assert np.array_equal(out, z, equal_nan=True)
        assert out is not z
    assert filt.identity and filt.measurement_std == 0.0


def test_noise_below_the_floor_is_identity_and_calibration_frames_are_raw():
    _, noisy = _frames(20, sigma=1e-8)
    filt = MarkerFilter(N, MarkerFilterParams())
    out = _run(filt, noisy)
    assert filt.identity and 0 < filt.measurement_std < 1e-6
    assert np.array_equal(out, noisy)
    _, noisy = _frames(20)
    filt = MarkerFilter(N, SMOOTH)
    assert np.isnan(filt.measurement_std) and filt.calibrating
    out = _run(filt, noisy)
    assert np.array_equal(out[:3], noisy[:3])  # calibration: raw
    assert not filt.identity and abs(filt.measurement_std / SIGMA - 1) < 0.25
    assert np.array_equal(out[3], noisy[3])  # initialised at the first measurement after calibration
    assert not np.array_equal(out[4:], noisy[4:])


# ---------------------------------------------------------------------------------------- steady state


@pytest.mark.parametrize("rate, acceleration_std, bound", [(RATE, SMOOTH.acceleration_std, 0.7),
                                                           (100.0, SMOOTH.acceleration_std, 0.7),
                                                           (RATE, 0.05, 1.05)],
                         ids=["25Hz-lambda0.2", "100Hz-lambda0.025", "25Hz-default"])
def test_constant_velocity_noise_reduction_matches_riccati(rate, acceleration_std, bound):
    n_frames, settle = 100, 40
    truth, noisy = _frames(n_frames, seed=3, rate=rate)
    filt = MarkerFilter(N, MarkerFilterParams(acceleration_std=acceleration_std))
    out = _run(filt, noisy, rate=rate)
    err = (out - truth)[settle:]
    rms = np.sqrt(np.mean(err ** 2)) / SIGMA
    bias = np.abs(err.mean(axis=(0, 1))).max() / SIGMA  # per axis, over markers and frames
    raw = np.sqrt(np.mean((noisy - truth)[settle:] ** 2)) / SIGMA
    # Analytic, in the filter's own σ̂ (the gain) and the true σ (the noise it filters).
    dt = 1 / rate
    sigma_hat = filt.measurement_std
    lam = acceleration_std * dt ** 1.5 / sigma_hat
    _, K, P_post, actual = _steady_state(lam)
    dare_std = np.sqrt(P_post[0, 0])  # in units of σ̂
    actual_rms = np.sqrt(actual[0, 0])  # Lyapunov, per unit noise variance: in units of the true σ
    print(f"{rate} Hz, acceleration_std {acceleration_std:.3g}: λ {lam:.3f}, RMS/σ {rms:.3f} "
          f"(raw {raw:.3f}), bias/σ {bias:.3f}, DARE √P11⁺/σ̂ {dare_std:.3f}, "
          f"CV-truth analytic {actual_rms:.3f}")
    assert rms < bound and bias < 0.3
    assert rms < 0.9 * raw or acceleration_std == 0.05  # the default barely smooths at 25 Hz
    # The filter's own covariance converged to the Riccati solution of the CWNA model, but for the
    # odd marker whose P a false rejection set back (≈ 2·10⁻⁴ per marker and frame at 4 σ̂, more when
    # σ̂ from 3 frames comes out low; at 100 Hz P then takes long to reconverge).
    converged = np.isclose(filt.position_std, dare_std * sigma_hat, rtol=1e-6, atol=0)
    assert converged.mean() > 0.8
    np.testing.assert_allclose(np.median(filt.position_std), dare_std * sigma_hat, rtol=1e-6)
    assert abs(rms / dare_std - 1) < 0.3  # the brief's comparison: the filter's own steady variance
    assert abs(rms / actual_rms - 1) < 0.08  # the exact one: no acceleration in the truth
    np.testing.assert_allclose(filt.velocity.mean(axis=0), SPEED * DIRECTION, atol=0.1 * SPEED)


def test_first_filtered_step_is_the_kalman_formula():
    """Frame 4 (the second after calibration), by hand with matrices: tests F, Q and the update."""
    truth, noisy = _frames(5, seed=4)
    filt = MarkerFilter(N, SMOOTH)
    dt = 1 / RATE
    out = _run(filt, noisy)
    R = filt.measurement_std ** 2
    q = SMOOTH.acceleration_std ** 2
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    P = F @ np.diag([R, INITIAL_VELOCITY_STD ** 2]) @ F.T + Q
    K = P[:, 0] / (P[0, 0] + R)
    expected = noisy[3] + K[0] * (noisy[4] - noisy[3])
    np.testing.assert_allclose(out[4], expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(filt.velocity, K[1] * (noisy[4] - noisy[3]), rtol=1e-9)
    P_post = P - np.outer(K, P[0])
    np.testing.assert_allclose(filt.position_std, np.sqrt(P_post[0, 0]), rtol=1e-9)


def test_irregular_stamps_use_the_actual_time_step():
    """A dropped frame (dt doubled) is predicted over 2·dt: the estimate stays on the track."""
    truth, noisy = _frames(80, seed=5)
    keep = np.ones(80, dtype=bool)
    keep[[30, 31, 45, 60, 61, 62]] = False
    filt = MarkerFilter(N, SMOOTH)
    out = np.stack([filt.update(noisy[k], 0.3 + k / RATE) for k in np.flatnonzero(keep)])
    err = (out - truth[keep])[30:]
    assert np.sqrt(np.mean(err ** 2)) < 0.75 * SIGMA
    assert np.abs(err.mean(axis=(0, 1))).max() < 0.3 * SIGMA


# ---------------------------------------------------------------------------------------- outliers


def test_single_frame_spike_is_rejected():
    truth, noisy = _frames(60, seed=6)
    spiked = noisy.copy()
    spiked[40, 12] += 1e-3 * np.array([1.0, 0.0, 0.0])
    clean_out = _run(MarkerFilter(N, SMOOTH), noisy)
    out = _run(MarkerFilter(N, SMOOTH), spiked)
    assert np.abs(out[40:, 12] - truth[40:, 12]).max() < 3 * SIGMA
    assert np.abs(out[40:, 12] - clean_out[40:, 12]).max() < 3 * SIGMA
    others = np.arange(N) != 12
    assert np.array_equal(out[:, others], clean_out[:, others])
    assert np.array_equal(out[:40], clean_out[:40])


def test_persistent_jump_is_accepted_after_max_rejections():
    p = SMOOTH
    jump_at, jump = 40, 1e-3 * np.array([0.0, 1.0, 0.0])
    truth, noisy = _frames(60, seed=8)
    truth[jump_at:, 20] += jump
    noisy[jump_at:, 20] += jump
    out = _run(MarkerFilter(N, p), noisy)
    old = truth[:, 20] - jump
    for k in range(jump_at, jump_at + p.max_rejections):  # rejected: the old track is predicted
        assert np.abs(out[k, 20] - old[k]).max() < 5 * SIGMA  # 1-3 steps ahead: 0.76-1.08 σ rms
    k = jump_at + p.max_rejections  # re-initialised at the measurement
    assert np.array_equal(out[k, 20], noisy[k, 20])
    assert np.abs(out[k:, 20] - truth[k:, 20]).max() < 3.5 * SIGMA
    assert np.abs(out[k + 10:, 20] - truth[k + 10:, 20]).max() < 2.5 * SIGMA


def test_max_rejections_zero_resets_at_once():
    truth, noisy = _frames(50, seed=9)
    noisy[40, 3] += 1e-3
    out = _run(MarkerFilter(N, dataclasses.replace(SMOOTH, max_rejections=0)), noisy)
    assert np.array_equal(out[40, 3], noisy[40, 3])


# ---------------------------------------------------------------------------------------- missing


def test_missing_marker_is_bridged_for_max_coast_frames_then_nan():
    p = SMOOTH
    truth, noisy = _frames(70, seed=10)
    noisy[40:45, 7] = np.nan  # 5 frames missing (> max_coast = 2)
    noisy[50:52, 8] = np.nan  # 2 frames missing (= max_coast)
    noisy[55, 9, 2] = np.nan  # one coordinate: the whole marker is missing
    noisy[3:6, 30] = np.nan  # missing at the first frame after calibration
    out = _run(MarkerFilter(N, p), noisy)
    bridged = out[40:40 + p.max_coast, 7]
    assert np.isfinite(bridged).all()
    assert np.abs(bridged - truth[40:40 + p.max_coast, 7]).max() < 4 * SIGMA  # 1-2 steps: 0.76, 0.92 σ
    assert np.isnan(out[40 + p.max_coast:45, 7]).all()
    assert np.array_equal(out[45, 7], noisy[45, 7])  # re-initialised at the measurement
    assert np.isfinite(out[50:52, 8]).all() and np.abs(out[50:53, 8] - truth[50:53, 8]).max() < 4 * SIGMA
    assert not np.array_equal(out[52, 8], noisy[52, 8])  # still filtered, not re-initialised
    assert np.isfinite(out[55, 9]).all() and np.abs(out[55, 9] - truth[55, 9]).max() < 3 * SIGMA
    assert np.isnan(out[3:6, 30]).all() and np.array_equal(out[6, 30], noisy[6, 30])
    assert np.isfinite(np.delete(out, [7, 30], axis=1)).all()


def test_max_coast_zero_reports_nan_at_once():
    _, noisy = _frames(30, seed=11)
    noisy[20, 4] = np.nan
    out = _run(MarkerFilter(N, dataclasses.replace(SMOOTH, max_coast=0)), noisy)
    assert np.isnan(out[20, 4]).all() and np.array_equal(out[21, 4], noisy[21, 4])


# ---------------------------------------------------------------------------------------- copy


def test_copy_is_independent_and_equal():
    _, noisy = _frames(40, seed=12)
    filt = MarkerFilter(N, SMOOTH)
    _run(filt, noisy[:20])
    twin = filt.copy()
    a = [filt.update(z, 0.3 + k / RATE) for k, z in enumerate(noisy[20:], start=20)]
    b = [twin.update(z, 0.3 + k / RATE) for k, z in enumerate(noisy[20:], start=20)]
    assert np.array_equal(a, b)
    early = MarkerFilter(N, SMOOTH)
    early.update(noisy[0], 0.0)
    twin = early.copy()
    twin.update(noisy[1], 0.04)
    twin.update(noisy[2], 0.08)
    assert early.calibrating and not twin.calibrating
    twin.update(noisy[3] + 1.0, 0.12)
    early.update(noisy[1], 0.04)  # the original still accepts its own next stamp
    assert early.calibrating


# ---------------------------------------------------------------------------------------- bad input


def test_bad_frames_and_stamps():
    filt = MarkerFilter(N, SMOOTH)
    for bad in (np.zeros((N, 2)), np.zeros((N + 1, 3)), np.zeros(3 * N)):
        with pytest.raises(ValueError, match=r"shape \(49, 3\)"):
            filt.update(bad, 0.0)
    filt.update(REST, 0.0)
    for t in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="frame time"):
            filt.update(REST, t)
    _run(filt, [REST] * 5, t0=1.0)
    with pytest.raises(ValueError, match="increase strictly"):
        filt.update(REST, 1.0 + 4 / RATE)
    with pytest.raises(ValueError, match="n_markers"):
        MarkerFilter(0, SMOOTH)


@pytest.mark.parametrize("name, value", [("acceleration_std", -0.1), ("acceleration_std", 0.0),
                                         ("gate_sigmas", -4.0), ("max_rejections", -1),
                                         ("max_coast", -1), ("max_coast", 1.5), ("noise_floor", -1e-6),
                                         ("noise_floor", float("nan")), ("calibration_frames", -3),
                                         ("calibration_frames", 1)])
def test_params_validate_names_the_field(name, value):
    p = dataclasses.replace(MarkerFilterParams(), **{name: value})
    with pytest.raises(ValueError, match=rf"preprocess\.{name}\b"):
        p.validate()
    with pytest.raises(ValueError, match=rf"preprocess\.{name}\b"):
        MarkerFilter(N, p)


def test_default_params_are_valid():
    MarkerFilterParams().validate()
    dataclasses.replace(MarkerFilterParams(), max_rejections=0, max_coast=0, noise_floor=0.0).validate()


# --- smooth_shear ------------------------------------------------------------------------------

def test_smooth_shear_keeps_a_linear_field_inside_and_averages_the_neighbours():
    rest = np.column_stack([np.zeros(N), GRID])  # rows along S z, columns along S y, as the pad
    p = rest.copy()
    p[:, 0] = np.linspace(0, 1e-3, N)  # ΔN: anything, untouched
    p[:, 1] += 1e-4 + 0.02 * rest[:, 1]  # a linear ΔS field
    p[:, 2] += -5e-5 + 0.03 * rest[:, 2]
    s = smooth_shear(p, rest, (7, 7), 1)
    assert np.array_equal(s[:, 0], p[:, 0])
    inner = np.array([0 < i < 6 and 0 < j < 6 for i in range(7) for j in range(7)])
    assert np.allclose(s[inner], p[inner], atol=1e-15)  # a linear field is its own 3 × 3 mean
    # the corner (0, 0): the mean of its 2 × 2 block, by hand
    block = [0, 1, 7, 8]
    assert np.allclose(s[0, 1:], rest[0, 1:] + (p[block, 1:] - rest[block, 1:]).mean(axis=0), atol=1e-15)
    assert np.array_equal(smooth_shear(p, rest, (7, 7), 0), p)


def test_smooth_shear_leaves_missing_markers_out():
    rest = np.column_stack([np.zeros(N), GRID])
    p = rest.copy()
    p[:, 1] += 2e-4
    p[24, 1] += 5e-3  # one tracker outlier at the centre
    p[26] = np.nan  # and a missing neighbour
    s = smooth_shear(p, rest, (7, 7), 1)
    assert np.all(np.isnan(s[26]))
    assert s[25, 1] - rest[25, 1] == pytest.approx(2e-4 + 5e-3 / 8)  # 8 finite in its 3 × 3 (26 missing)

"""TactilePreprocessor as a system: fixed inputs, periodic updates (tacman_drake.preprocess)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from tacman_drake.marker_filter import MarkerFilterParams
from tacman_drake.preprocess import TactilePreprocessor

from tactile_inputs import REST

N = len(REST)


class Rig:
    def __init__(self, first=REST):
        self.p = TactilePreprocessor(N, MarkerFilterParams(acceleration_std=5e-4), period=0.01, rest=REST)
        self.ctx = self.p.CreateDefaultContext()
        self.feed(first, [0.0, 0])
        self.sim = Simulator(self.p, self.ctx)
        self.sim.Initialize()

    def feed(self, markers, stamp):
        for side in ("left", "right"):
            self.p.GetInputPort(f"markers_{side}").FixValue(self.ctx, np.asarray(markers).ravel())
            self.p.GetInputPort(f"frame_stamp_{side}").FixValue(self.ctx, np.asarray(stamp, float))

    def out(self):
        return (self.p.GetOutputPort("markers_left").Eval(self.ctx).reshape(N, 3).copy(),
                self.p.GetOutputPort("frame_stamp_left").Eval(self.ctx).copy())


def test_noise_free_frames_pass_bit_for_bit_with_their_stamps():
    rig = Rig()
    for k in range(1, 12):
        z = REST.copy()
        z[:, 1] += 1e-4 * k  # the gel shears: moving, noise-free
        rig.feed(z, [0.04 * k, k])
        rig.sim.AdvanceTo(0.04 * k + 0.005)
        m, stamp = rig.out()
        assert np.array_equal(m, z) and stamp[1] == k and stamp[0] == pytest.approx(0.04 * k)
    assert rig.p.filters(rig.ctx)[0].identity


def test_noise_is_cut_and_a_repeated_stamp_publishes_nothing():
    rng = np.random.default_rng(0)
    sigma, errors = 2e-5, []
    rig = Rig(REST + rng.normal(0, sigma, REST.shape))  # the tracker's noise from the first frame on
    for k in range(1, 80):
        truth = REST.copy()
        truth[:, 1] += 5e-3 * 0.04 * max(0, k - 10)  # at rest, then 5 mm/s
        rig.feed(truth + rng.normal(0, sigma, truth.shape), [0.04 * k, k])
        rig.sim.AdvanceTo(0.04 * k + 0.005)
        if k > 40:
            errors.append(rig.out()[0] - truth)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms < 0.75 * sigma  # the filter's steady state at λ = 0.2: 0.62 σ (marker_filter)
    assert rig.p.filters(rig.ctx)[0].measurement_std == pytest.approx(sigma, rel=0.15)
    before = rig.out()
    rig.feed(REST + 1e-3, [0.04 * 79, 79])  # the same stamp again, other content
    rig.sim.AdvanceTo(0.04 * 79 + 0.03)
    after = rig.out()
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])


def test_shear_smoothing_cuts_shear_noise_by_the_neighbourhood_and_leaves_normal_alone():
    """Temporal filter off, 3 × 3 shear smoothing: on a uniform shear with
    independent marker noise σ, the tangential error falls to σ·√(mean 1/count) (9 neighbours
    inside, 4 at the corners, 6 on the edges) and ΔN keeps its raw noise, frame by frame."""
    rng = np.random.default_rng(1)
    sigma = 1e-4
    p = TactilePreprocessor(N, MarkerFilterParams(), period=0.01, rest=REST, grid=(7, 7),
                            shear_smoothing=1, temporal_filter=False)
    ctx = p.CreateDefaultContext()
    sim = Simulator(p, ctx)
    dS, dN = [], []
    for k in range(1, 200):
        truth = REST.copy()
        truth[:, 0] += 8e-4
        truth[:, 1] += 3e-4  # a uniform shear, as the rigid pad shows it
        z = truth + rng.normal(0, sigma, truth.shape)
        for side in ("left", "right"):
            p.GetInputPort(f"markers_{side}").FixValue(ctx, z.ravel())
            p.GetInputPort(f"frame_stamp_{side}").FixValue(ctx, [0.01 * k, k])
        sim.AdvanceTo(0.01 * k + 0.005)
        out = p.GetOutputPort("markers_right").Eval(ctx).reshape(N, 3)
        dS.append(out[:, 1:] - truth[:, 1:])
        dN.append(out[:, 0] - z[:, 0])
    counts = np.array([(3 - (i in (0, 6))) * (3 - (j in (0, 6))) for i in range(7) for j in range(7)])
    expected = sigma * np.sqrt(np.mean(1.0 / counts))
    assert float(np.sqrt(np.mean(np.square(dS)))) == pytest.approx(expected, rel=0.05)
    assert np.array_equal(np.array(dN), np.zeros_like(np.array(dN)))  # ΔN passed through untouched


def test_shear_smoothing_needs_the_grid():
    with pytest.raises(ValueError, match="shear_smoothing needs"):
        TactilePreprocessor(N, MarkerFilterParams(), rest=REST, shear_smoothing=1)

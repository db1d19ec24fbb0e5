"""Tactile pre-processing: a per-marker constant-velocity Kalman filter with innovation gating.

A GelSight-type tracker reports each frame the positions of the gel's markers, an ``(n, 3)``
array in m; a row is NaN (any coordinate non-finite) when the tracker lost that marker in that
frame. :class:`MarkerFilter` smooths the tracker noise, rejects single-frame outliers (a marker
matched to its neighbour, a specular blob) and bridges short drop-outs. Pure numpy; every
coordinate of every marker runs its own two-state filter, vectorised over all ``n·3``
coordinates (covariance arrays ``P11``, ``P12``, ``P22`` of shape ``(n, 3)``).

Units: positions m, velocities m/s, times s, ``acceleration_std`` m/s^(3/2) = (m/s²)/√Hz.

Model (per coordinate, state ``[p, v]``): continuous white-noise acceleration (the CWNA model,
Bar-Shalom, *Estimation with Applications to Tracking and Navigation*, § 6.2.2), discretised
exactly over the time step ``dt`` between two frames (taken from the frames' stamps, so dropped
frames and jitter are handled)::

    F = [[1, dt], [0, 1]],   Q = q·[[dt³/3, dt²/2], [dt²/2, dt]],   q = acceleration_std²,
    z = p + w,   w ~ N(0, R),   R = σ̂²,

with σ̂ the tracker noise, estimated by :func:`estimate_noise_std` from the first
``calibration_frames`` frames, which must be taken with the gel at rest. ``acceleration_std`` is
the square root of the acceleration's (two-sided) power spectral density: over a time T the
model lets a marker's velocity wander by acceleration_std·√T (1 σ). It is *not* the
piecewise-constant-acceleration variant (Q = σ_a²·[[dt⁴/4, dt³/2], [dt³/2, dt²]]).

The filter is the identity, bit for bit, when the estimated noise is below ``noise_floor``
(a simulated noise-free sensor): then nothing, not even the gate, touches the data.

Outliers: a measured marker whose innovation ``y = z − p̂⁻`` exceeds ``gate_sigmas·√S``
(``S = P11⁻ + R``) in *any* of its three coordinates is rejected as a whole and its prediction is
reported. After ``max_rejections`` consecutive rejections, the next out-of-gate measurement is
taken as a real jump (gross slip, re-seated marker): the marker is re-initialised at it, i.e. a
persistent jump is reported ``max_rejections`` frames late. Missing markers are predicted for
``max_coast`` frames, then reported NaN until measured again, when they are re-initialised.
(Re-)initialisation: ``p = z``, ``v = 0``, ``P = diag(R, INITIAL_VELOCITY_STD²)``; the output at
that frame is ``z`` itself.

Lag against noise, honestly. The steady state depends only on the tracking index
``λ = acceleration_std·dt^(3/2)/σ``. With the steady gains ``α = K_p`` and ``β = K_v·dt``
(from the discrete Riccati equation), the table gives the filter's own position standard
deviation √P11⁺/σ, the actual RMS error when the truth moves at exactly constant velocity (then
the assumed process noise is absent and the error is below the filter's own P; from the
Lyapunov equation of the closed loop), the steady lag behind a constant acceleration ``a``,
``(1 − α)/β · a·dt²`` (a constant velocity is tracked without bias), the gate ``4·√S/σ`` (how
large a one-frame innovation must be to be rejected at ``gate_sigmas = 4``), and the closed
loop's spectral radius ρ (errors decay as ρ^k per frame)::

    λ      α      β     √P11⁺/σ  RMS/σ (CV truth)  lag/(a·dt²)  4√S/σ   ρ
    0.1   0.361  0.080   0.600    0.538             8.00          5.0   0.80
    0.2   0.469  0.146   0.685    0.620             3.64          5.5   0.73
    0.5   0.632  0.303   0.795    0.735             1.21          6.6   0.61
    1     0.757  0.493   0.870    0.819             0.49          8.1   0.49
    2     0.864  0.737   0.930    0.893             0.18         10.9   0.37
    5     0.956  1.051   0.978    0.961             0.04         19.0   0.21
    20    0.996  1.246   0.998    0.996             0.00         64.2   0.23

A two-state filter on a low frame rate cannot do much better than this: halving the noise costs
a lag of several a·dt². Example, σ = 20 µm at 25 Hz (dt = 40 ms): acceleration_std = 5·10⁻⁴
(λ = 0.2) cuts the noise to 0.62 σ but lags 3.64·a·dt² = 0.58 mm behind a marker accelerating
at 0.1 m/s², and rejects as an outlier any change of the marker's velocity by more than
≈ 5.5·σ/dt ≈ 2.7 mm/s from one frame to the next (taken after max_rejections frames, by the
re-initialisation). The default 0.05 gives λ = 20 at 25 Hz (no smoothing to speak of, a gate
of ≈ 1.3 mm: it then mostly bridges drop-outs) and λ = 2.5 at 100 Hz (0.9 σ, gate ≈ 12 σ).
Pick acceleration_std for the marker accelerations the task produces, not for the noise.

The gate also rejects good measurements: at gate_sigmas = 4 a marker (three coordinates) is
falsely rejected in ≈ 2·10⁻⁴ of its frames, more when σ̂ (a median over the calibration frames'
differences, ≈ 7 % standard error for 49 markers and 3 frames) comes out low. Such a frame is
merely predicted. Stamps must increase strictly: drop a repeated frame before :meth:`update`.
"""


import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from tacman_drake.validation import check_positive_fields

INITIAL_VELOCITY_STD = 1.0
"""Velocity standard deviation (m/s) at (re-)initialisation: far above any marker speed, so the
first two measurements after it fix the velocity."""

_MAD_TO_STD = 0.6744897501960817
"""Median of |N(0, 1)|, Φ⁻¹(3/4): median absolute deviation / this = standard deviation."""

_ARRAYS = ("_x", "_v", "_P11", "_P12", "_P22", "_live", "_coast", "_rejections")


@dataclass
class MarkerFilterParams:
    """The scenario's ``preprocess`` block: see the module docstring for the model."""

    acceleration_std: float = 0.05
    """√q, square root of the power spectral density of the white-noise marker acceleration,
    m/s^(3/2) = (m/s²)/√Hz, the same for every coordinate. Larger: less lag, less smoothing,
    a wider gate."""
    gate_sigmas: float = 4.0
    """Innovation gate, in standard deviations of the predicted measurement (√S)."""
    max_rejections: int = 3
    """Consecutive rejected frames after which the next out-of-gate measurement re-initialises
    the marker (a real jump, e.g. gross slip). 0: an out-of-gate measurement always resets."""
    max_coast: int = 2
    """Frames a missing marker is bridged by prediction before it is reported missing (NaN)."""
    noise_floor: float = 1e-6
    """m: an estimated measurement noise below this is taken as none, and the filter is then the
    identity (output == input, bit for bit). ``inf`` turns the filter off."""
    calibration_frames: int = 3
    """Frames at rest at the start (returned unchanged) from which the noise is estimated, >= 2."""

    def validate(self) -> None:
        """Raises ValueError naming the field (``preprocess.<name>``) of the first bad value."""
        check_positive_fields(self, "preprocess.", ("acceleration_std", "gate_sigmas"))
        for name, low in (("max_rejections", 0), ("max_coast", 0), ("calibration_frames", 2)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"preprocess.{name} must be an integer >= {low}, got {value!r}")
        value = self.noise_floor
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ValueError(f"preprocess.noise_floor must be a number >= 0 (m), got {value!r}")


def estimate_noise_std(frames: list[np.ndarray]) -> float:
    """Robust estimate (m) of the per-coordinate tracker noise from >= 2 frames of markers at
    rest: the median absolute frame-to-frame difference / (0.6745·√2), over all coordinates
    finite in both frames of a pair. Being a median, a few markers that move (fewer than about a
    quarter of the coordinates) change it little; 0.0 when most coordinates repeat exactly.
    Raises ValueError for fewer than 2 frames, frames of different shapes, or no coordinate
    finite in two consecutive frames."""
    arrays = [np.asarray(f, dtype=float) for f in frames]
    if len(arrays) < 2:
        raise ValueError(f"estimate_noise_std needs >= 2 frames, got {len(arrays)}")
    if any(a.shape != arrays[0].shape for a in arrays):
        raise ValueError(f"estimate_noise_std: frames of different shapes {[a.shape for a in arrays]}")
    d = np.abs(np.diff(np.stack(arrays), axis=0))
    d = d[np.isfinite(d)]
    if d.size == 0:
        raise ValueError("estimate_noise_std: no marker coordinate is finite in two consecutive frames")
    return float(np.median(d) / (_MAD_TO_STD * math.sqrt(2.0)))


class _CalibratedAtRest:
    """What the filter and the static average share: the first ``calibration_frames`` frames,
    taken at rest, are collected (and passed on unchanged) and σ̂ = :func:`estimate_noise_std` of
    them; σ̂ below ``noise_floor`` makes the step the identity for ever."""

    def _start_calibration(self, frames: int, noise_floor: float, identity: bool = False) -> None:
        self._calibration: list[np.ndarray] | None = []  # None once calibrated
        self._calibration_frames, self._noise_floor = int(frames), float(noise_floor)
        self._sigma = math.nan
        self._identity = identity

    @property
    def measurement_std(self) -> float:
        """The estimated tracker noise σ̂ (m) per coordinate; nan before calibration ends."""
        return self._sigma

    @property
    def identity(self) -> bool:
        """True when the output is the input, bit for bit (σ̂ found below noise_floor, or the
        step turned off)."""
        return self._identity

    @property
    def calibrating(self) -> bool:
        """True while the first calibration_frames frames are being collected."""
        return self._calibration is not None

    def _copy_calibration(self, new) -> None:
        if self._calibration is not None:
            new._calibration = [f.copy() for f in self._calibration]

    def _calibrate(self, z: np.ndarray) -> bool:
        """Collects ``z`` if still calibrating (True: pass it on unchanged); σ̂ once enough are in."""
        if self._calibration is None:
            return False
        self._calibration.append(z.copy())
        if len(self._calibration) >= self._calibration_frames:
            sigma = estimate_noise_std(self._calibration)
            self._calibration = None
            self._sigma = sigma
            self._identity = not (sigma >= self._noise_floor and sigma > 0)
        return True


class MarkerFilter(_CalibratedAtRest):
    """The filter of the module docstring for ``n_markers`` markers; feed it with :meth:`update`."""

    def __init__(self, n_markers: int, params: MarkerFilterParams):
        if isinstance(n_markers, bool) or not isinstance(n_markers, (int, np.integer)) or n_markers < 1:
            raise ValueError(f"n_markers must be a positive integer, got {n_markers!r}")
        params.validate()
        self._params = dataclasses.replace(params)
        self._n = int(n_markers)
        self._t = None  # stamp of the last frame, s
        self._start_calibration(params.calibration_frames, params.noise_floor)
        self._R = math.nan
        shape = (self._n, 3)
        self._x = np.zeros(shape)  # position estimate, m (valid where _live)
        self._v = np.zeros(shape)  # velocity estimate, m/s
        self._P11 = np.zeros(shape)  # m²
        self._P12 = np.zeros(shape)  # m²/s
        self._P22 = np.zeros(shape)  # m²/s²
        self._live = np.zeros(self._n, dtype=bool)  # initialised and not coasted out
        self._coast = np.zeros(self._n, dtype=np.int64)  # consecutive missing frames
        self._rejections = np.zeros(self._n, dtype=np.int64)  # consecutive rejected frames

    @property
    def velocity(self) -> np.ndarray:
        """The velocity estimate (n, 3), m/s, at the last frame; NaN rows for markers not tracked
        (and everywhere while calibrating or when the filter is the identity)."""
        return np.where(self._live[:, None], self._v, np.nan)

    @property
    def position_std(self) -> np.ndarray:
        """The filter's own standard deviation of the position estimate, √P11 (n, 3), m; NaN rows
        for markers not tracked."""
        return np.where(self._live[:, None], np.sqrt(self._P11), np.nan)

    def copy(self) -> "MarkerFilter":
        """An independent copy (state arrays copied), e.g. to run a what-if branch."""
        new = object.__new__(MarkerFilter)
        new.__dict__.update(self.__dict__)
        new._params = dataclasses.replace(self._params)
        for name in _ARRAYS:
            setattr(new, name, getattr(self, name).copy())
        self._copy_calibration(new)
        return new

    def update(self, z: np.ndarray, t: float) -> np.ndarray:
        """Feeds the frame ``z`` (n, 3), m, captured at ``t`` (s, strictly increasing: a repeated
        or earlier stamp raises ValueError) and returns the estimate at ``t``, a new (n, 3) array
        with NaN rows for markers not tracked.

        During the first calibration_frames frames the output is ``z`` unchanged while the frames
        are collected; then σ̂ = :func:`estimate_noise_std` of them. If σ̂ < noise_floor the
        filter stays the identity for ever (the output is a copy of ``z``, bit-identical, NaNs
        included). Otherwise every marker is initialised at its first measurement after
        calibration and filtered, gated and coasted as the module docstring describes."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self._n, 3):
            raise ValueError(f"marker frame must have shape ({self._n}, 3), got {z.shape}")
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"frame time must be finite, got {t}")
        if self._t is not None and not t > self._t:
            raise ValueError(f"frame times must increase strictly: got t = {t!r} after {self._t!r}")
        dt = None if self._t is None else t - self._t
        self._t = t
        if self._calibrate(z):
            self._R = self._sigma * self._sigma
            return z.copy()
        if self._identity:
            return z.copy()
        return self._step(z, dt)

    def _step(self, z: np.ndarray, dt: float) -> np.ndarray:
        p = self._params
        x, v, P11, P12, P22 = self._x, self._v, self._P11, self._P12, self._P22
        R = self._R
        # Predict every marker (the values of markers not live are placeholders, kept finite).
        q = p.acceleration_std ** 2
        x += v * dt
        P11 += dt * (2.0 * P12 + dt * P22) + q * dt ** 3 / 3.0
        P12 += dt * P22 + q * dt ** 2 / 2.0
        P22 += q * dt
        # Classify the markers.
        finite = np.isfinite(z).all(axis=1)
        zf = np.where(finite[:, None], z, 0.0)
        y = zf - x
        S = P11 + R
        out_of_gate = (np.abs(y) > p.gate_sigmas * np.sqrt(S)).any(axis=1)
        measured = finite & self._live
        accept = measured & ~out_of_gate
        gated = measured & out_of_gate
        reset = gated & (self._rejections >= p.max_rejections)
        rejected = gated & ~reset
        init = (finite & ~self._live) | reset
        missing = self._live & ~finite
        # Kalman update of the accepted markers (scalar measurement per coordinate, H = [1, 0]).
        a = accept[:, None]
        k1 = P11 / S
        k2 = P12 / S
        x[...] = np.where(a, x + k1 * y, x)
        v[...] = np.where(a, v + k2 * y, v)
        P22[...] = np.where(a, P22 - k2 * P12, P22)
        P11[...] = np.where(a, k1 * R, P11)  # P11·R/S
        P12[...] = np.where(a, k2 * R, P12)  # P12·R/S
        # (Re-)initialisation at the measurement.
        i = init[:, None]
        x[...] = np.where(i, zf, x)
        v[...] = np.where(i, 0.0, v)
        P11[...] = np.where(i, R, P11)
        P12[...] = np.where(i, 0.0, P12)
        P22[...] = np.where(i, INITIAL_VELOCITY_STD ** 2, P22)
        # Counters.
        self._rejections[rejected] += 1
        self._rejections[accept | init] = 0
        self._coast[missing] += 1
        self._coast[accept | init] = 0
        self._live |= init
        lost = missing & (self._coast > p.max_coast)
        self._live[lost] = False
        self._coast[lost] = 0
        self._rejections[lost] = 0
        if lost.any():  # park the lost markers' state at finite placeholders
            x[lost] = 0.0
            v[lost] = 0.0
            P11[lost] = P12[lost] = P22[lost] = 0.0
        return np.where(self._live[:, None], x, np.nan)


def smooth_shear(p_SM: np.ndarray, rest: np.ndarray, grid: tuple[int, int], radius: int) -> np.ndarray:
    """The frame ``p_SM`` (n, 3), m, with each marker's tangential displacement ΔS = p_SM.yz −
    rest.yz replaced by its mean over the finite markers of the (2·radius + 1)² grid
    neighbourhood around it (truncated at the pad's edge); the normal component (x, ΔN) is left
    as it is. ``grid`` = (rows, cols), markers numbered row-major as ``GelParams.marker_positions``
    lays them out. A missing marker (NaN row) stays missing and counts in no neighbourhood.

    Why the tangential part only: a gel layer spreads a tangential load over about its thickness
    (4 mm here, 3 mm marker spacing), so ΔS varies little from one marker to the next (the FEM
    pad's shear field falls 0.303 → 0.221 mm from the centre to the edge ring, 3 spacings),
    while a tracker's noise is independent per marker: a 3 × 3 mean cuts the noise by up to 3×
    and biases a linear field not at all inside the grid. ΔN is not smooth — it drops to zero at
    the contact's edge within one spacing — and is passed unchanged. radius 0: the frame itself."""
    p = np.asarray(p_SM, dtype=float)
    r0 = np.asarray(rest, dtype=float)
    rows, cols = grid
    if p.shape != (rows * cols, 3) or r0.shape != p.shape:
        raise ValueError(f"smooth_shear: frame {p.shape} and rest {r0.shape} must both be ({rows * cols}, 3)")
    if isinstance(radius, bool) or not isinstance(radius, (int, np.integer)) or radius < 0:
        raise ValueError(f"smooth_shear: radius must be an integer >= 0, got {radius!r}")
    out = p.copy()
    if radius == 0:
        return out
    finite = np.isfinite(p).all(axis=1).reshape(rows, cols)
    d = np.where(finite[..., None], (p[:, 1:] - r0[:, 1:]).reshape(rows, cols, 2), 0.0)
    total = np.zeros_like(d)
    count = np.zeros((rows, cols))
    for di in range(-radius, radius + 1):
        for dj in range(-radius, radius + 1):
            src_i = slice(max(0, di), rows + min(0, di))
            dst_i = slice(max(0, -di), rows + min(0, -di))
            src_j = slice(max(0, dj), cols + min(0, dj))
            dst_j = slice(max(0, -dj), cols + min(0, -dj))
            total[dst_i, dst_j] += d[src_i, src_j]
            count[dst_i, dst_j] += finite[src_i, src_j]
    mean = total / np.maximum(count, 1.0)[..., None]
    keep = finite.ravel()
    out[keep, 1:] = r0[keep, 1:] + mean.reshape(-1, 2)[keep]
    return out


@dataclass
class StaticAverageParams:
    """The scenario's ``preprocess.static_average`` block (:class:`StaticAverager`): averaging of
    the frames a pad shows while its contact stands still; ``window`` 0 (default) turns it off."""

    window: int = 0
    """Memory of the average, frames: the mean of the window's frames until it holds this many,
    then an exponential average (weight (1 − 1/window) per frame); 0: off, 1: the frame itself."""
    false_alarm: float = 1e-3
    """Probability per frame that a contact standing still is taken for one that moved, for each
    of the two change tests (the frame's rigid-motion modes, and its markers one by one)."""
    calibration_frames: int = 10
    """Frames at rest at the start (returned unchanged) from which σ̂ is estimated, >= 2 (ten
    frames estimate σ̂ to ≈ 3 %: the tests' false-alarm rate assumes σ̂ is right)."""
    noise_floor: float = 1e-6
    """m: an estimated noise below this is taken as none, and the averager is then the identity
    (output == input, bit for bit)."""

    def validate(self) -> None:
        """Raises ValueError naming the field (``preprocess.static_average.<name>``)."""
        prefix = "preprocess.static_average."
        for name, low in (("window", 0), ("calibration_frames", 2)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"{prefix}{name} must be an integer >= {low}, got {value!r}")
        value = self.false_alarm
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
            raise ValueError(f"{prefix}false_alarm must be a probability in (0, 1), got {value!r}")
        value = self.noise_floor
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ValueError(f"{prefix}noise_floor must be a number >= 0 (m), got {value!r}")


class StaticAverager(_CalibratedAtRest):
    """The mean of a pad's frames since its contact last moved: the noise of a contact that stands
    still falls as 1/√(frames), and a contact that moves is passed through at once.

    Each frame z (n, 3), m, is compared with the running mean m̄ of the current window. If nothing
    moved, the innovation z − m̄ of each finite marker is taken as N(0, σ̂²·(1 + 1/c)·I₃), c that
    marker's weight in the window and σ̂ the tracker noise estimated at rest from the first
    ``calibration_frames`` frames (:func:`estimate_noise_std`); exact while the window fills,
    conservative once it is full (the mean's variance is then σ̂²/(2·window − 1), less than σ̂²/c).
    Two χ² tests, each at ``false_alarm``, decide that the contact moved:

    - *modes*: the innovation's least-squares fit, per coordinate, by a + b·y₀ + c·z₀ over the
      markers' rest positions (y₀, z₀) — a pad translation, twist, tilt or a press gradient —
      whose nine coefficients are χ²₉ under "nothing moved";
    - *markers*: one marker's χ²₃ above the Bonferroni level for n markers (a local slip, a
      re-seated marker).

    When either fires the window ends: the frame starts a new one and is output as it is, with
    no lag. Otherwise it joins the window and the output is the window's mean (an exponential
    average of memory ``window`` frames once that many are in: weight (1 − 1/window) per frame).

    What it costs: a contact drifting too slowly for one frame to show it is reported late, by
    what the tests pass unnoticed — typically, for a common shift of the pad, ≈ σ̂·√(χ²₉ level /
    n) (≈ 0.75 σ̂ for 49 markers at 10⁻³; the test fires on about half the frames from ≈ 0.64 σ̂),
    but for a slow slip of one marker or a few, seen only by the marker test, up to its level,
    ≈ √24.4 σ̂ ≈ 4.9 σ̂ — while the noise of a still contact falls to σ̂/√(2·window − 1). A marker missing
    in a frame is reported missing (NaN) in that frame and keeps its window; one missing since the
    window began joins it at its next measurement. Identity, bit for bit, when σ̂ < noise_floor (a
    noise-free sensor) or ``window`` ≤ 1. The output frame keeps the newest frame's stamp:
    within a window nothing moved, to the tests' resolution.
    """

    def __init__(self, n_markers: int, params: StaticAverageParams, rest: np.ndarray):
        if isinstance(n_markers, bool) or not isinstance(n_markers, (int, np.integer)) or n_markers < 1:
            raise ValueError(f"n_markers must be a positive integer, got {n_markers!r}")
        params.validate()
        rest = np.asarray(rest, dtype=float)
        if rest.shape != (n_markers, 3):
            raise ValueError(f"rest must have shape ({n_markers}, 3), got {rest.shape}")
        from scipy.stats import chi2

        self._params = dataclasses.replace(params)
        self._n = int(n_markers)
        self._design = np.column_stack([np.ones(self._n), rest[:, 1] - rest[:, 1].mean(),
                                        rest[:, 2] - rest[:, 2].mean()])  # (n, 3): 1, y₀, z₀
        # χ² levels of the modes test by the rank of the fit (3: the markers seen span the plane;
        # fewer when they lie on a line or are one marker), and of one marker's χ²₃ (Bonferroni).
        self._modes_levels = {r: float(chi2.isf(params.false_alarm, 3 * r)) for r in (1, 2, 3)}
        self._marker_level = float(chi2.isf(params.false_alarm / self._n, 3))
        self._start_calibration(params.calibration_frames, params.noise_floor, identity=params.window <= 1)
        self._sum = np.zeros((self._n, 3))  # weighted sum of the window's frames, m
        self._count = np.zeros(self._n)  # each marker's weight in the window (frames)
        self.windows = 0  # windows started since calibration (a change detected, or the first)

    @property
    def frames_averaged(self) -> np.ndarray:
        """Each marker's weight (frames) in the current window, (n,)."""
        return self._count.copy()

    def copy(self) -> "StaticAverager":
        """An independent copy."""
        new = object.__new__(StaticAverager)
        new.__dict__.update(self.__dict__)
        new._sum, new._count = self._sum.copy(), self._count.copy()
        self._copy_calibration(new)
        return new

    def moved(self, z: np.ndarray) -> bool:
        """Whether the frame ``z`` (n, 3) fails either test against the current window (True
        with no window, or no marker finite in both)."""
        finite = np.isfinite(z).all(axis=1)
        seen = finite & (self._count > 0)
        if seen.sum() < 3:
            return True
        c = self._count[seen]
        w = 1.0 / (self._sigma ** 2 * (1.0 + 1.0 / c))  # each marker's innovation precision, 1/m²
        y = z[seen] - self._sum[seen] / c[:, None]
        if np.max(np.sum(y * y, axis=1) * w) > self._marker_level:
            return True
        A = self._design[seen]
        AtW = A.T * w
        N = AtW @ A
        rhs = AtW @ y  # (3 modes, 3 coordinates)
        rank = int(np.linalg.matrix_rank(A))
        if rank == 3:
            coef = np.linalg.solve(N, rhs)
        else:  # the markers seen lie on a line: the modes they can show, χ² with 3·rank dof
            coef = np.linalg.pinv(N, hermitian=True) @ rhs
        return float(np.sum(coef * rhs)) > self._modes_levels[rank]

    def update(self, z: np.ndarray) -> np.ndarray:
        """Feeds one new frame ``z`` (n, 3), m (NaN rows: markers lost) and returns the output
        frame, a new (n, 3) array."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self._n, 3):
            raise ValueError(f"marker frame must have shape ({self._n}, 3), got {z.shape}")
        if self._identity:
            return z.copy()
        if self._calibrate(z):
            return z.copy()
        finite = np.isfinite(z).all(axis=1)
        if self.moved(z):
            self.windows += 1
            self._sum = np.where(finite[:, None], z, 0.0)
            self._count = finite.astype(float)
            return z.copy()
        window = self._params.window
        full = self._count >= window
        if full.any():  # forget geometrically: the window's weight stays at `window` frames
            keep = np.where(full, (window - 1.0) / np.maximum(self._count, 1.0), 1.0)
            self._sum *= keep[:, None]
            self._count *= keep
        self._sum[finite] += z[finite]
        self._count[finite] += 1.0
        out = np.full((self._n, 3), np.nan)
        out[finite] = self._sum[finite] / self._count[finite, None]
        return out

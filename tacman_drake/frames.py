"""Tactile frames as a camera delivers them: stamps, schedules, and the robot side's bookkeeping.

Pure numpy / scipy (no pydrake): the sensor (:class:`tacman_drake.sensor.GelSightSensor`) uses
:func:`frame_fate` to decide when each captured frame arrives; the methods use
:class:`FrameClock` to tell a new frame from a repeated, dropped or late one and to measure the
frame rate and age from the stamps alone, and :class:`PoseHistory` to pair a frame with the
gripper pose at its capture time.

A frame's **stamp** is ``[t_capture, sequence]``: the exposure time (s, on the robot's clock) and
the camera's frame counter (frame k is exposed at k·period; a frame that is dropped leaves a gap
in the counter; a repeated frame keeps its old stamp). These two numbers are what a real driver
gives (a UVC camera's presentation time stamp and frame counter).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

STAMP_SIZE = 2
"""``frame_stamp`` ports: [t_capture (s), sequence number]."""

_TOL = 1e-9  # s: two times closer than this are the same instant


@dataclass(frozen=True)
class SensorProfile:
    """A camera-based tactile sensor's timing and tracking noise, as ``sensor.profile`` names it."""

    period: float
    """The camera's nominal frame period, s."""
    latency: float = 0.0
    """Mean exposure-to-arrival delay of a frame, s."""
    latency_jitter: float = 0.0
    """Standard deviation of the delay, s."""
    frame_drop: float = 0.0
    """Fraction of frames that never arrive."""
    frame_repeat: float = 0.0
    """Fraction of frames the driver repeats (the old frame, its old stamp and sequence number)."""
    noise_std: float = 0.0
    """The marker tracker's per-coordinate noise, m."""
    dropout: float = 0.0
    """Fraction of markers lost per frame."""
    sources: str = ""
    """Where each number comes from."""


SENSOR_PROFILES = {
    "ideal": SensorProfile(
        period=0.01,
        sources="No sensor one can buy: a fresh, noise-free frame every 10 ms with no delay — the "
                "sensor of every result before issue 18, kept as the default."),
    "gelsight_mini": SensorProfile(
        period=0.04, latency=0.040, latency_jitter=0.005, frame_drop=0.3, frame_repeat=0.05,
        noise_std=2.0e-5, dropout=0.02,
        sources="25 Hz: GelSight Mini datasheet (max 25 fps); frame_drop 0.3 → 17.5 Hz delivered, as "
                "users measure on Linux (15–18 fps, gelsightinc/gsrobotics issue #6). latency 40 ms, "
                "jitter 5 ms: an estimate — one frame of exposure and readout plus USB UVC transfer and "
                "marker tracking (not a published measurement). frame_repeat 5 %: an estimate of a "
                "tracker re-publishing its last result when a grab times out. noise 0.02 mm: an "
                "estimate — 0.3 px centroid precision at ≈ 0.06 mm/px (320 × 240 px over the Mini's "
                "18.6 × 14.3 mm field); dropout 2 %: an estimate of markers lost by a blob tracker."),
    "digit": SensorProfile(
        period=1.0 / 60.0, latency=0.025, latency_jitter=0.003, frame_drop=0.05, frame_repeat=0.02,
        noise_std=2.0e-5, dropout=0.02,
        sources="60 Hz: DIGIT (Lambeta et al., RA-L 2020: QVGA at 60 fps). latency 25 ms, jitter 3 ms, "
                "frame_drop 5 %, frame_repeat 2 %, noise 0.02 mm and dropout 2 %: estimates as for "
                "gelsight_mini (one frame period plus ≈ 8 ms of transfer and tracking), not measured."),
}
"""The named sensor profiles (``sensor.profile``). A profile is laid over the scenario's own
``sensor`` fields as perturbations are: the period replaced (the fields' own period must be the
default), latency added, jitter and noise as root sums of squares, drop / repeat / dropout as
independent losses."""


@dataclass(frozen=True)
class FrameFate:
    """What happens to frame k after exposure: ``arrival`` (s; ``math.inf`` if it never
    arrives) and ``repeat`` (the driver hands over the previous frame again in its place)."""

    capture: float
    arrival: float
    repeat: bool

    @property
    def dropped(self) -> bool:
        return not math.isfinite(self.arrival)


def frame_fate(k: int, *, period: float, latency: float = 0.0, jitter: float = 0.0,
               drop: float = 0.0, repeat: float = 0.0, seed: int = 0, stream: int = 0) -> FrameFate:
    """The fate of frame ``k`` (exposed at ``k·period``), reproducible from (seed, stream, k).

    Arrival = capture + max(0, latency + N(0, jitter²)) (s), the normal truncated at ±4σ: a frame
    whose jitter outlasts the next frame's arrives after it (a *late* frame, older stamp than
    its predecessor). ``drop``: probability that the frame never arrives (the counter skips it);
    ``repeat``: probability that the driver delivers the previous frame again instead. Frame 0
    is never dropped or repeated (the tracker's first frame)."""
    capture = k * period
    if k == 0:
        return FrameFate(0.0, max(0.0, latency), False)
    if drop > 0 and np.random.default_rng([seed, stream, k, 2]).random() < drop:
        return FrameFate(capture, math.inf, False)
    delay = latency
    if jitter > 0:
        z = float(np.clip(np.random.default_rng([seed, stream, k, 3]).normal(), -4.0, 4.0))
        delay = latency + jitter * z
    rep = repeat > 0 and np.random.default_rng([seed, stream, k, 4]).random() < repeat
    return FrameFate(capture, capture + max(0.0, delay), bool(rep))


def frames_in_flight(period: float, latency: float, jitter: float) -> int:
    """An upper bound on the frames captured but not yet arrived at any instant."""
    return int(math.ceil((latency + 4.0 * jitter) / period - _TOL)) + 1


def update_ticks(period: float, latency: float, jitter: float, resolution: float) -> int:
    """Sensor updates per frame period: 1 when every arrival falls on a capture instant (no
    jitter, latency a whole number of periods), else enough that arrivals are resolved to
    ``resolution`` (s) or better."""
    n = latency / period
    if jitter == 0 and abs(n - round(n)) < 1e-9:
        return 1
    return max(1, int(math.ceil(period / resolution - 1e-9)))


class FrameClock:
    """The robot side of one pad's frame stream: which frames are new, how old they are, and
    when the stream has gone stale — from the stamps alone.

    :meth:`observe` takes the stamp on the port at a controller tick. A frame is **new** when its
    sequence number is higher than every one accepted before; a repeated frame (same number) or a
    late one (lower number: overtaken by a newer frame) is *no new frame*, never a fault. The
    nominal frame period is measured from the stamps ((t_a − t_b)/(seq_a − seq_b) over the
    accepted frames, so dropped frames do not bias it); the pad is **stale** when no new frame
    has arrived for ``stale_periods`` measured periods (and at least ``min_timeout`` s).
    An unconnected stamp port is the ideal sensor: every tick is a new frame captured
    ``ideal_age`` s before.
    """

    __slots__ = ("seq", "t_capture", "t_arrival", "first_seq", "first_t", "n_new")

    def __init__(self):
        self.seq = -1.0
        self.t_capture = math.nan
        self.t_arrival = math.nan  # controller time at which the newest frame was first seen
        self.first_seq = math.nan
        self.first_t = math.nan
        self.n_new = 0

    def copy(self) -> "FrameClock":
        c = FrameClock.__new__(FrameClock)
        for name in FrameClock.__slots__:
            setattr(c, name, getattr(self, name))
        return c

    def observe(self, stamp, t: float) -> bool:
        """Feeds the stamp seen at controller time ``t``; True if it is a new frame. Raises
        ValueError for a stamp that is not two finite numbers."""
        stamp = np.asarray(stamp, dtype=float)
        if stamp.shape != (STAMP_SIZE,) or not np.all(np.isfinite(stamp)):
            raise ValueError(f"frame stamp must be two finite numbers [t_capture, sequence], got {stamp}")
        t_cap, seq = float(stamp[0]), float(stamp[1])
        if seq <= self.seq:
            return False
        if not self.n_new:
            self.first_seq, self.first_t = seq, t_cap
        self.seq, self.t_capture, self.t_arrival = seq, t_cap, t
        self.n_new += 1
        return True

    def period(self) -> float:
        """The nominal frame period measured from the stamps (s), NaN before two frames."""
        if self.n_new < 2 or not self.seq > self.first_seq:
            return math.nan
        return (self.t_capture - self.first_t) / (self.seq - self.first_seq)

    def age(self, t: float) -> float:
        """How old the newest frame is at ``t`` (s): t − t_capture."""
        return t - self.t_capture

    def stale(self, t: float, stale_periods: float, min_timeout: float) -> Optional[float]:
        """Seconds since the last new frame if that is past the stale limit, else None."""
        if self.n_new == 0:
            return None
        period = self.period()
        limit = max(min_timeout, stale_periods * period) if math.isfinite(period) else min_timeout
        since = t - self.t_arrival
        return since if since >= limit - _TOL else None


class PoseHistory:
    """The gripper's measured poses over the last ``horizon`` seconds, for pairing a frame with
    the pose at its capture time: :meth:`at` interpolates (translation linearly, rotation by
    slerp) between the samples around ``t`` and clamps outside them."""

    __slots__ = ("t", "X", "n")

    def __init__(self, capacity: int):
        self.t = np.full(capacity, np.nan)
        self.X = np.tile(np.eye(4), (capacity, 1, 1))
        self.n = 0

    def copy(self) -> "PoseHistory":
        c = PoseHistory.__new__(PoseHistory)
        c.t, c.X, c.n = self.t.copy(), self.X.copy(), self.n
        return c

    @staticmethod
    def state_field(capacity: int):
        """The :mod:`tacman_drake.state_codec` field of an optional PoseHistory of ``capacity``
        samples (times, 4×4 poses, count)."""
        from tacman_drake.state_codec import Array, Record, Scalar

        def make(t, X, n):
            h = PoseHistory.__new__(PoseHistory)
            h.t, h.X, h.n = t, X, n
            return h

        return Record((("t", Array((capacity,))), ("X", Array((capacity, 4, 4))), ("n", Scalar("int"))),
                      make=make, parts=lambda h: {"t": h.t, "X": h.X, "n": h.n}, optional=True)

    def push(self, t: float, X: np.ndarray) -> None:
        """Adds the 4×4 pose measured at ``t`` (after every earlier sample)."""
        cap = len(self.t)
        if self.n == cap:
            self.t[:-1], self.X[:-1] = self.t[1:], self.X[1:]
            self.n -= 1
        self.t[self.n], self.X[self.n] = t, X
        self.n += 1

    def at(self, t: float) -> np.ndarray:
        """The 4×4 pose at time ``t`` (exact at a sample time)."""
        if self.n == 0:
            raise ValueError("PoseHistory is empty")
        ts = self.t[: self.n]
        if t <= ts[0] + _TOL:
            return self.X[0].copy()
        if t >= ts[-1] - _TOL:
            return self.X[self.n - 1].copy()
        j = int(np.searchsorted(ts, t))
        if abs(ts[j] - t) <= _TOL:
            return self.X[j].copy()
        if abs(ts[j - 1] - t) <= _TOL:
            return self.X[j - 1].copy()
        a = (t - ts[j - 1]) / (ts[j] - ts[j - 1])
        X0, X1 = self.X[j - 1], self.X[j]
        out = np.eye(4)
        out[:3, 3] = (1 - a) * X0[:3, 3] + a * X1[:3, 3]
        out[:3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix([X0[:3, :3], X1[:3, :3]]))(a).as_matrix()
        return out

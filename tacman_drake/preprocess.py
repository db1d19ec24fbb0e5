"""TactilePreprocessor: the pre-processing step between the sensors' ports and the tactile methods.

The paper extracts the contact deviations from raw sensor data through a pre-processing step; on
a real robot that step runs beside the marker tracker, on the robot's side of the LCM boundary.
This system is that step: per pad, every new frame (a higher sequence number on ``frame_stamp_*``)
goes through a :class:`tacman_drake.marker_filter.MarkerFilter` — a per-marker constant-velocity
Kalman filter with outlier gating whose measurement noise is estimated from the first frames, at
rest — and is published with the frame's own stamp. A repeated or late frame publishes nothing
new. The system updates every ``period`` s, so a filtered frame appears up to one period after the
raw one; its stamp still says when it was captured, so the methods' reading of the frame's age
includes that lag.

With a noise-free sensor the estimated noise is zero and the filter is the identity, bit for bit
(only the one-period delay remains, which the stamps show).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from tacman_drake.frames import STAMP_SIZE
from tacman_drake.marker_filter import (MarkerFilter, MarkerFilterParams, StaticAverager, StaticAverageParams,
                                         smooth_shear)

SIDES = ("left", "right")


class TactilePreprocessor(LeafSystem):
    """Per-pad marker filtering keyed on the frames' sequence numbers (module docstring).

    .. pydrake_system::

        name: TactilePreprocessor
        input_ports:
        - markers_left
        - markers_right
        - frame_stamp_left
        - frame_stamp_right
        output_ports:
        - markers_left
        - markers_right
        - frame_stamp_left
        - frame_stamp_right

    - ``markers_*``: p_SM of the pad's markers (3·n, m, sensor frame S), raw in, filtered out
      (a marker the filter reports missing is NaN).
    - ``frame_stamp_*``: [t_capture (s), sequence number], passed with the frame it belongs to.

    ``rest``: the markers' undeformed p_SM (n, 3), what the outputs read before the first update.
    ``temporal_filter`` false skips the Kalman filter. ``static_average`` (a
    :class:`~tacman_drake.marker_filter.StaticAverageParams`; its ``window`` 0, the default, is off)
    then averages the frames while the pad's contact stands still
    (:class:`~tacman_drake.marker_filter.StaticAverager`). ``shear_smoothing`` (grid radius; 0 off)
    replaces each (filtered) marker's tangential
    displacement by its grid neighbourhood's mean (:func:`~tacman_drake.marker_filter.smooth_shear`;
    needs ``rest`` and ``grid`` = (rows, cols)).

    Outputs are state, updated every ``period`` s (no direct feedthrough).
    """

    def __init__(self, n_markers: int, params: MarkerFilterParams | None = None, *, period: float = 0.005,
                 rest=None, grid: tuple[int, int] | None = None, shear_smoothing: int = 0,
                 temporal_filter: bool = True, static_average: StaticAverageParams | None = None):
        super().__init__()
        if not period > 0:
            raise ValueError(f"preprocess.period must be > 0 s, got {period}")
        if shear_smoothing and (rest is None or grid is None or grid[0] * grid[1] != n_markers):
            raise ValueError("preprocess.shear_smoothing needs the markers' rest positions and their "
                             f"grid (rows, cols) of {n_markers} markers, got grid {grid}")
        self._grid = grid
        self._smoothing = int(shear_smoothing)
        self._temporal = bool(temporal_filter)
        self._params = params or MarkerFilterParams()
        self._params.validate()
        if static_average is not None:
            static_average.validate()
        self._static = static_average if static_average is not None and static_average.window > 1 else None
        if self._static is not None and rest is None:
            raise ValueError("preprocess.static_average needs the markers' rest positions (rest=)")
        self._n = int(n_markers)
        n3 = 3 * self._n
        self._in = {}
        for side in SIDES:
            self._in[f"markers_{side}"] = self.DeclareVectorInputPort(f"markers_{side}", n3)
        for side in SIDES:
            self._in[f"frame_stamp_{side}"] = self.DeclareVectorInputPort(f"frame_stamp_{side}", STAMP_SIZE)
        # Discrete state: per pad [markers (3n), t_capture, seq]; seq -1: nothing published yet.
        # Before the first update the outputs read ``rest`` (the undeformed p_SM, (n, 3)), as the
        # sensor's own outputs do before its first frame.
        rest = np.zeros(n3) if rest is None else np.asarray(rest, dtype=float).ravel()
        if rest.shape != (n3,):
            raise ValueError(f"rest must hold {self._n} markers, got {rest.size // 3}")
        self._rest = rest.reshape(self._n, 3)
        x0 = np.concatenate([rest, [0.0, -1.0]] * 2)
        self._size = n3 + STAMP_SIZE
        self._xd = self.DeclareDiscreteState(x0)
        self._filters = self.DeclareAbstractState(AbstractValue.Make(
            [MarkerFilter(self._n, self._params), MarkerFilter(self._n, self._params)]))
        self._averagers = None
        if self._static is not None:
            self._averagers = self.DeclareAbstractState(AbstractValue.Make(
                [StaticAverager(self._n, self._static, self._rest) for _ in SIDES]))
        for k, side in enumerate(SIDES):
            lo = k * self._size
            self.DeclareVectorOutputPort(
                f"markers_{side}", n3,
                lambda c, o, lo=lo: o.SetFromVector(c.get_discrete_state(self._xd).value()[lo : lo + n3]),
                prerequisites_of_calc={self.xd_ticket()})
        for k, side in enumerate(SIDES):
            lo = k * self._size + n3
            self.DeclareVectorOutputPort(
                f"frame_stamp_{side}", STAMP_SIZE,
                lambda c, o, lo=lo: o.SetFromVector(
                    c.get_discrete_state(self._xd).value()[lo : lo + STAMP_SIZE]),
                prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def filters(self, context) -> list:
        """The two pads' MarkerFilter (left, right), for inspection."""
        return context.get_abstract_state(self._filters).get_value()

    def averagers(self, context) -> list | None:
        """The two pads' StaticAverager (left, right), for inspection; None when off."""
        return None if self._averagers is None else context.get_abstract_state(self._averagers).get_value()

    def _update(self, context, state):
        x = np.array(context.get_discrete_state(self._xd).value(), copy=True)
        filters = list(self.filters(context))  # each copied before it is updated (below)
        averagers = None if self._averagers is None else list(self.averagers(context))
        n3 = 3 * self._n
        changed = False
        for k, side in enumerate(SIDES):
            lo = k * self._size
            stamp = np.asarray(self._in[f"frame_stamp_{side}"].Eval(context), dtype=float)
            if not np.all(np.isfinite(stamp)):  # a corrupt stamp is passed on: the method faults on it
                x[lo + n3 : lo + self._size] = stamp
                changed = True
                continue
            if stamp[1] <= x[lo + n3 + 1]:
                continue  # repeated or late: nothing new
            z = np.asarray(self._in[f"markers_{side}"].Eval(context), dtype=float).reshape(self._n, 3)
            out = z
            if self._temporal:
                filters[k] = filters[k].copy()
                try:
                    out = filters[k].update(z, float(stamp[0]))
                except ValueError:  # e.g. no marker seen during calibration: pass the raw frame on
                    out = z
            if averagers is not None:
                averagers[k] = averagers[k].copy()
                try:
                    out = averagers[k].update(out)
                except ValueError:  # no marker finite during calibration: pass the frame on
                    pass
            if self._smoothing:
                out = smooth_shear(out, self._rest, self._grid, self._smoothing)
            x[lo : lo + n3] = out.ravel()
            x[lo + n3 : lo + self._size] = stamp
            changed = True
        if changed:
            state.get_mutable_discrete_state(self._xd).SetFromVector(x)
            state.get_mutable_abstract_state(self._filters).set_value(filters)
            if averagers is not None:
                state.get_mutable_abstract_state(self._averagers).set_value(averagers)


def make_preprocessor(scenario) -> TactilePreprocessor:
    """The pre-processing step a scenario's ``preprocess`` block describes, for its gel's marker
    grid (the same system in an episode diagram and on the robot's side of the LCM boundary)."""
    gel, pre = scenario.gel, scenario.preprocess
    return TactilePreprocessor(gel.marker_rows * gel.marker_cols, pre.filter, period=pre.period,
                               rest=gel.marker_positions(), grid=(gel.marker_rows, gel.marker_cols),
                               shear_smoothing=pre.shear_smoothing, temporal_filter=pre.temporal_filter,
                               static_average=pre.static_average)

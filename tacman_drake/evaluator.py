"""EpisodeEvaluator: the ground-truth judge of an episode, as a Drake system.

It is wired to the plant's state and body poses and to the sensors' raw marker ports — never to a
controller, and no controller is wired to it. Every ``period`` seconds it folds one sample into
its accumulators (its discrete state): the object's progress, since when the object has been at
or past its target, each pad's slip and twist against the handle since the grasp settled, the
largest ΔN and ΔS the sensors showed, and the contact at the settled grasp. Its ``summary``
output is the accumulators with the present instant folded in (so it is current at any sample
instant, including the last one of a run that ends between samples).

The fold itself is :func:`fold_sample`, a pure function of the accumulator vector and one
sample, tested on its own. :class:`EvaluatorSummary` reads the ``summary`` vector by name.
"""

from dataclasses import dataclass
from typing import Optional

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem

from tacman_drake import contact

CONTACT_EPSILON = contact.SIM_EPSILON  # m: a marker counts as touching in the record from here
EVALUATOR_PERIOD = 0.05  # s: the evaluator samples ground truth and the markers this often

SUMMARY_NAMES = ("t_last", "samples", "progress", "t_above", "max_slip", "max_twist", "max_dN",
                 "max_dS", "settled", "n_markers_left", "n_markers_right", "dN_settled")
"""The ``summary`` output: time of the newest sample (s; NaN before the first), samples folded, the
object's progress at it (m or rad), since when the object has been at or past its target (s; NaN:
it is not), the largest slip of the handle in a pad's frame across the pad normal (m) and twist
about it (rad) since the grasp settled, the largest ΔN and ΔS (over touching markers) the sensors
showed since then (m), 1 once the grasp has settled, the touching markers on each pad and the
largest ΔN at the settled grasp (m)."""
_N = len(SUMMARY_NAMES)
_I = {name: i for i, name in enumerate(SUMMARY_NAMES)}
_REF = slice(_N, _N + 24)  # X_PH at the settled grasp, per pad: [R (9, row-major), p (3)]


@dataclass(frozen=True)
class EvaluatorSummary:
    """The ``summary`` vector by name (units as :data:`SUMMARY_NAMES`); ``t_above`` None when the
    object is not at its target."""

    t_last: float
    samples: int
    progress: float
    t_above: Optional[float]
    max_slip: float
    max_twist: float
    max_dN: float
    max_dS: float
    settled: bool
    n_markers_left: int
    n_markers_right: int
    dN_settled: float

    @staticmethod
    def from_vector(v) -> "EvaluatorSummary":
        v = np.asarray(v, dtype=float)
        if v.shape[0] < _N:
            raise ValueError(f"an evaluator summary has {_N} entries, got {v.shape[0]}")
        d = dict(zip(SUMMARY_NAMES, v[:_N].tolist()))
        for k in ("samples", "n_markers_left", "n_markers_right"):
            d[k] = int(d[k])
        d["settled"] = bool(d["settled"])
        d["t_above"] = None if np.isnan(d["t_above"]) else d["t_above"]
        return EvaluatorSummary(**d)

    def initial_contact(self) -> Optional[dict]:
        """The contact at the settled grasp, as the result record shows it (None before it)."""
        if not self.settled:
            return None
        return {"n_markers_left": self.n_markers_left, "n_markers_right": self.n_markers_right,
                "dN_max_mm": round(1e3 * self.dN_settled, 4)}


def initial_accumulators(n_markers: int) -> np.ndarray:
    """The accumulator vector before the first sample: no sample, no C_0."""
    acc = np.zeros(_N + 24 + 6 * n_markers)
    acc[_I["t_last"]] = acc[_I["progress"]] = acc[_I["t_above"]] = np.nan
    return acc


def finite_max(values, default: float = 0.0) -> float:
    """The largest finite value (markers a tracker lost read NaN), or ``default`` if none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else default


def twist_angle(R: RotationMatrix) -> float:
    """|rotation about the pad normal x| of the relative rotation R (rad): the handle's twist
    in the grip (the in-plane tilts are the squeeze's, not slip)."""
    aa = R.ToAngleAxis()
    return abs(float(aa.axis()[0] * aa.angle()))


def _pack(X: RigidTransform) -> np.ndarray:
    return np.concatenate([X.rotation().matrix().ravel(), X.translation()])


def _unpack(v) -> RigidTransform:
    return RigidTransform(RotationMatrix(np.reshape(v[:9], (3, 3))), np.asarray(v[9:12]))


def fold_sample(acc: np.ndarray, t: float, q: float, X_PH, markers, *, target: float, t_settled: float,
                n_markers: int) -> np.ndarray:
    """The accumulators with one sample folded in (a new array; ``acc`` is not changed).

    The first sample (no C_0 yet) only records the markers as C_0, the reading before contact.
    Later samples: ``q`` the object's progress, ``X_PH`` the handle's pose in each pad's frame
    P (left, right), ``markers`` each pad's p_SM (n, 3). From the first sample at or after
    ``t_settled`` (s), slip, twist and the ΔN/ΔS maxima accumulate against that sample's grasp.
    """
    a = np.array(acc, dtype=float)
    c0 = a[_N + 24:].reshape(2, n_markers, 3)
    a[_I["t_last"]] = t
    if np.isnan(acc[_I["t_last"]]):  # the reading before any contact: C_0
        c0[:] = [np.asarray(m, dtype=float).reshape(n_markers, 3) for m in markers]
        return a
    a[_I["samples"]] += 1
    a[_I["progress"]] = q
    if q >= target:
        a[_I["t_above"]] = t if np.isnan(a[_I["t_above"]]) else a[_I["t_above"]]
    else:
        a[_I["t_above"]] = np.nan
    m_now = [np.asarray(m, dtype=float).reshape(n_markers, 3) for m in markers]
    if not a[_I["settled"]] and t >= t_settled - 1e-9:
        ml, mr = m_now
        a[_I["settled"]] = 1.0
        a[_I["n_markers_left"]] = int(np.sum(ml[:, 0] >= CONTACT_EPSILON))
        a[_I["n_markers_right"]] = int(np.sum(mr[:, 0] >= CONTACT_EPSILON))
        a[_I["dN_settled"]] = max(finite_max(ml[:, 0]), finite_max(mr[:, 0]))
        a[_REF] = np.concatenate([_pack(X) for X in X_PH])
    if a[_I["settled"]]:
        ref = a[_REF]
        max_slip, max_twist = a[_I["max_slip"]], a[_I["max_twist"]]
        for k, X in enumerate(X_PH):  # slip: the handle moving in each pad's frame P
            X0 = _unpack(ref[12 * k:12 * k + 12])
            max_slip = max(max_slip, float(np.linalg.norm(X.translation()[1:] - X0.translation()[1:])))
            max_twist = max(max_twist, twist_angle(X0.rotation().inverse() @ X.rotation()))
        max_dN, max_dS = a[_I["max_dN"]], a[_I["max_dS"]]
        for m, m0 in zip(m_now, c0):  # what the sensors saw, after the grasp settled
            touching = contact.contact_mask(m, CONTACT_EPSILON)
            max_dN = max(max_dN, finite_max(m[:, 0]))
            if np.any(touching):
                max_dS = max(max_dS, finite_max(contact.shear(m, m0)[touching]))
        a[_I["max_slip"]], a[_I["max_twist"]] = max_slip, max_twist
        a[_I["max_dN"]], a[_I["max_dS"]] = max_dN, max_dS
    return a


class EpisodeEvaluator(LeafSystem):
    """The ground-truth evaluator of an episode (module docstring).

    .. pydrake_system::

        name: EpisodeEvaluator
        input_ports:
        - plant_state
        - body_poses
        - markers_left
        - markers_right
        output_ports:
        - summary

    - ``plant_state``: the plant's full state [q; v]; ``body_poses``: the plant's body poses in W
      (``MultibodyPlant.get_body_poses_output_port``); ``markers_*``: the sensors' p_SM (3·n, m).
    - ``summary``: :data:`SUMMARY_NAMES` (then internal entries), the accumulators with the present
      instant folded in when it is later than the newest sample.

    ``plant``: the station's plant (for the object's positions and the bodies' indices);
    ``object_instance``: the articulated object; ``pads``: the two pads' reference bodies (left,
    right); ``handle``: the handle body; ``kinematics``: the object's
    :class:`~tacman_drake.objects.ObjectKinematics` (progress and target); ``t_settled`` (s):
    when the grasp has settled; ``period`` (s): the sampling period (first sample at t = 0: C_0).
    """

    def __init__(self, plant, object_instance, pads, handle, kinematics, *, n_markers: int,
                 t_settled: float, period: float = EVALUATOR_PERIOD):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        self._plant = plant
        self._instance = object_instance
        self._pads = [b.index() for b in pads]
        self._handle = handle.index()
        self._kinematics = kinematics
        self._target = float(kinematics.target)
        self._t_settled = float(t_settled)
        self._n = int(n_markers)
        self.period = float(period)
        nx = plant.num_multibody_states()
        self._state = self.DeclareVectorInputPort("plant_state", nx)
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._markers = [self.DeclareVectorInputPort(f"markers_{side}", 3 * self._n)
                         for side in ("left", "right")]
        init = initial_accumulators(self._n)
        self._acc = self.DeclareDiscreteState(init)
        self.DeclareVectorOutputPort("summary", BasicVector(init.size), self._calc_summary)
        # Unrestricted: Drake computes every unrestricted update of an instant from the same context,
        # before the discrete ones, so the sample sees the state as it arrived at the instant (what
        # the monitor sees), not one the other systems' updates already changed.
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._update)

    @property
    def kinematics(self):
        """The object's :class:`~tacman_drake.objects.ObjectKinematics` (ground truth)."""
        return self._kinematics

    @property
    def target(self) -> float:
        """The object's target progress (m or rad)."""
        return self._target

    def progress(self, context) -> float:
        """The object's progress now (m or rad), from the ``plant_state`` input."""
        x = self._state.Eval(context)
        q = self._plant.GetPositionsFromArray(self._instance, x[:self._plant.num_positions()])
        return self._kinematics.progress(q)

    def _fold(self, context, acc) -> np.ndarray:
        t = context.get_time()
        markers = [port.Eval(context) for port in self._markers]
        if np.isnan(acc[_I["t_last"]]):
            return fold_sample(acc, t, np.nan, None, markers, target=self._target,
                               t_settled=self._t_settled, n_markers=self._n)
        poses = self._poses.Eval(context)
        X_PH = [poses[int(p)].inverse() @ poses[int(self._handle)] for p in self._pads]
        return fold_sample(acc, t, self.progress(context), X_PH, markers, target=self._target,
                           t_settled=self._t_settled, n_markers=self._n)

    def _update(self, context, state):
        acc = context.get_discrete_state(self._acc).get_value()
        state.get_mutable_discrete_state(self._acc).SetFromVector(self._fold(context, acc))

    def _calc_summary(self, context, output):
        acc = context.get_discrete_state(self._acc).get_value()
        t_last = acc[_I["t_last"]]
        if np.isfinite(t_last) and context.get_time() > t_last + 1e-9:
            acc = self._fold(context, acc)
        output.SetFromVector(acc)

    def summary(self, context) -> EvaluatorSummary:
        """The ``summary`` output by name."""
        return EvaluatorSummary.from_vector(self.get_output_port().Eval(context))

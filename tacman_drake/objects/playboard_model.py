"""The playboard's kinematic model for the evaluator and the model-based baseline:
:class:`Playboard` (train positions along the groove, progress, target, ``X_WH(s)``, a
perturbed copy). Frames and conventions: :mod:`.playboard`."""

import dataclasses
import math

import numpy as np

from tacman_drake.objects.playboard import (PLAYBOARD_MODEL_NAME, TRAIN_JOINT_NAME, PlayboardParams,
                                            PlayboardGeometry, geometry_sdf)

__all__ = ["Playboard"]


# =============================================================================================
# 5. The model for the evaluator and the model-based baseline.
# =============================================================================================


class Playboard:
    """Kinematic model of one playboard (the object prior; Tac-Man never sees it).

    Attributes:
        params: the :class:`PlayboardParams`.
        control_points: (n + 1, 2) world-xy control points [m].
        curve: the :class:`BezierCurve` through them (world xy).
        path: the groove centre line (:class:`GroovePath`, world xy) including its run-outs.
        s_start: arc length of the train's start position, = arc_length(η) [m].
        target: d_E [m], the progress at which the front pin centre reaches B(1).
        max_progress: progress at which the front pin touches the far end wall [m].
        sdf: the model's SDFormat text (with the groove).
    """

    model_name = PLAYBOARD_MODEL_NAME
    joint_name = TRAIN_JOINT_NAME

    def __init__(self, params: PlayboardParams):
        self._geo = PlayboardGeometry(params)
        g = self._geo
        self.params = params
        self.control_points = g.ctrl_W.copy()
        self.curve = g.curve
        self.path = g.path
        self.s_start = g.s_start
        self.target = g.target
        self.max_progress = g.s_stop - g.s_start
        (fx, fy), self._F_yaw = g.F_in_B
        self._F_xy = np.array([fx, fy]) + g.center_xy
        c, s = math.cos(self._F_yaw), math.sin(self._F_yaw)
        self._R_WF = np.array([[c, -s], [s, c]])
        self._sdf = None
        self._kin = None

    # -- SDF --------------------------------------------------------------------------------
    @property
    def sdf(self) -> str:
        if self._sdf is None:
            self._sdf = geometry_sdf(self._geo, True)
        return self._sdf

    def make_sdf(self, include_groove: bool = True) -> str:
        return self.sdf if include_groove else geometry_sdf(self._geo, False)

    # -- train pose ---------------------------------------------------------------------------
    def _check_progress(self, progress: float) -> float:
        s = self.s_start + float(progress)
        lo, hi = self._geo.train.s[0], self._geo.train.s[-1]
        if not lo <= s <= hi:
            raise ValueError(f"progress {progress} outside [{lo - self.s_start:.4f}, "
                             f"{hi - self.s_start:.4f}] m")
        return s

    def train_positions(self, progress: float) -> np.ndarray:
        """The planar joint's (x [m], y [m], θ [rad]) with the train at ``progress`` [m] along
        the groove from its start (reference point's projection at s_start + progress, both
        pins on the centre line). ``train_positions(0) == 0``."""
        s = self._check_progress(progress)
        xy, psi, _, _ = self._geo.train.at(s)
        p_F = self._R_WF.T @ (xy - self._F_xy)
        return np.array([p_F[0], p_F[1], psi - self._F_yaw])

    def pin_positions_W(self, progress: float) -> np.ndarray:
        """(2, 2) world xy of the [rear, front] pin centres at ``progress`` [m]."""
        s = self._check_progress(progress)
        _, _, a, b = self._geo.train.at(s)
        return np.asarray(self.path.point(np.array([a, b])))

    def reference_point_W(self, q_train) -> np.ndarray:
        """World xy of the train's reference point for planar-joint positions q_train."""
        q = np.asarray(q_train, float).reshape(-1)
        return self._F_xy + self._R_WF @ q[:2]

    def pins_W(self, q_train) -> np.ndarray:
        """(2, 2) world xy of the [rear, front] pin centres for planar-joint positions q."""
        q = np.asarray(q_train, float).reshape(-1)
        ref = self.reference_point_W(q)
        yaw = self._F_yaw + q[2]
        x_T = np.array([math.cos(yaw), math.sin(yaw)])
        half = 0.5 * self.params.pin_spacing
        return np.stack([ref - half * x_T, ref + half * x_T])

    def progress(self, q_train) -> float:
        """Arc length [m] travelled along the groove from the start, for planar-joint positions
        q_train = (x, y, θ): projection of the reference point minus s_start (can be slightly
        negative if pushed back)."""
        return float(self.path.project(self.reference_point_W(q_train))) - self.s_start

    def success(self, q_train) -> bool:
        """progress(q) ≥ target (front pin centre at or past B(1))."""
        return self.progress(q_train) >= self.target

    # -- handle pose ----------------------------------------------------------------------------
    def _kinematics(self):
        if self._kin is None:
            from pydrake.multibody.parsing import Parser
            from pydrake.multibody.plant import MultibodyPlant

            plant = MultibodyPlant(0.0)
            (model,) = Parser(plant).AddModelsFromString(self.make_sdf(False), "sdf")
            plant.Finalize()
            ctx = plant.CreateDefaultContext()
            joint = plant.GetJointByName(TRAIN_JOINT_NAME, model)
            self._kin = (plant, ctx, joint, plant.GetFrameByName("handle_frame", model))
        return self._kin

    def X_WH(self, progress: float):
        """RigidTransform of ``handle_frame`` in world with the train at ``progress`` [m]
        (evaluated on a MultibodyPlant parsed from this playboard's SDF)."""
        plant, ctx, _, frame = self._kinematics()
        plant.SetPositions(ctx, self.train_positions(progress))
        return frame.CalcPoseInWorld(ctx)

    # -- variants -----------------------------------------------------------------------------
    def with_control_points(self, ctrl_W) -> "Playboard":
        """The same playboard with other world-xy control points ((n, 2) metres, n − 1 = the new
        order, 2 … 5), used as is (no rejection): e.g. the pre-planned baseline's noisy prior.
        Every other parameter is kept."""
        ctrl = np.asarray(ctrl_W, float)
        if ctrl.ndim != 2 or ctrl.shape[1] != 2:
            raise ValueError(f"ctrl_W must have shape (order + 1, 2), got {ctrl.shape}")
        rel = (ctrl - np.asarray(self.params.center_xyz[:2], float)).reshape(-1)
        return Playboard(dataclasses.replace(self.params, order=ctrl.shape[0] - 1,
                                             control_points=[float(v) for v in rel]))

    def perturbed(self, xi_std: float, rng) -> "Playboard":
        """The paper's pre-planned-baseline prior: every control point but the first gets
        independent N(0, xi_std²) noise on x and y [m] (paper: variance 0.01, i.e. xi_std = 0.1).
        ``rng``: a numpy Generator, or an int seed for a fresh one (deterministic)."""
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(int(rng))
        ctrl = self.control_points.copy()
        ctrl[1:] += rng.normal(0.0, float(xi_std), size=ctrl[1:].shape)
        return self.with_control_points(ctrl)

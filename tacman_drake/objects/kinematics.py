"""Kinematic model of an articulated object: the handle pose as a function of its progress.

This is the *object prior* — what a model-based method is given, what places the robot at the
start grasp, and what the evaluator uses to turn the object's ground-truth joint positions into
progress (d_A of SR_W). Tac-Man never sees it.

Progress s is the primary joint's position (m or rad) for every kind but the playboard, whose
progress is the arc length the train has travelled along its groove (m).
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from tacman_drake.objects.articulated import make_object_sdf
from tacman_drake.objects.params import ObjectParams, joint_name, joint_type, success_threshold
from tacman_drake.objects.playboard_model import Playboard


class ObjectKinematics:
    """X_WH(s): pose of ``handle_frame`` in world at progress s; and progress from positions."""

    def __init__(self, params: ObjectParams):
        self.params = params
        self._plant = MultibodyPlant(0.0)
        (instance,) = Parser(self._plant).AddModelsFromString(make_object_sdf(params), "sdf")
        self._plant.Finalize()
        self._context = self._plant.CreateDefaultContext()
        self._handle = self._plant.GetFrameByName("handle_frame")
        self._board = None
        if params.kind == "playboard":
            self._board = Playboard(params.resolved_playboard)
            self._primary = None
        else:
            joint = self._plant.GetJointByName(joint_name(params.kind), instance)
            self._primary = joint.position_start()
        self.num_positions = self._plant.num_positions()

    @property
    def board(self):
        """The :class:`~tacman_drake.objects.playboard.Playboard` of a playboard object, else None."""
        return self._board

    @property
    def target(self) -> float:
        """d_E: the progress that counts as success (m or rad)."""
        if self._board is not None:
            return float(self._board.target)
        return success_threshold(self.params.kind)

    def positions(self, s: float) -> np.ndarray:
        """The object's generalized positions at progress s (couplers applied)."""
        if self._board is not None:
            return np.asarray(self._board.train_positions(s), dtype=float)
        q = np.zeros(self.num_positions)
        q[self._primary] = s
        if self.params.kind == "ice_machine":
            tilt = self._plant.GetJointByName("lid_tilt")
            q[tilt.position_start()] = self.params.slide_tilt_ratio * s
        return q

    def progress(self, q: np.ndarray) -> float:
        """Progress (m or rad) from the object's generalized positions q (ground truth)."""
        q = np.asarray(q, dtype=float)
        if self._board is not None:
            return float(self._board.progress(q))
        return float(q[self._primary])

    def joint_axis_W(self):
        """Ground truth of the primary joint at the closed state, for the evaluator:
        ``("prismatic", axis_W, None)`` with axis_W the unit direction the handle moves as it
        opens, ``("revolute", axis_W, point_W)`` with the hinge's unit axis (opening = positive
        rotation about it) and a point on it, or None for the other kinds (ice machine, vise,
        playboard)."""
        kind = joint_type(self.params.kind)
        if kind not in ("prismatic", "revolute"):
            return None
        self._plant.SetPositions(self._context, self.positions(0.0))
        joint = self._plant.GetJointByName(joint_name(self.params.kind))
        X_WF = joint.frame_on_parent().CalcPoseInWorld(self._context)
        if kind == "prismatic":
            return "prismatic", X_WF.rotation() @ np.asarray(joint.translation_axis(), dtype=float), None
        return ("revolute", X_WF.rotation() @ np.asarray(joint.revolute_axis(), dtype=float),
                X_WF.translation())

    def X_WH(self, s: float) -> RigidTransform:
        self._plant.SetPositions(self._context, self.positions(s))
        return self._handle.CalcPoseInWorld(self._context)

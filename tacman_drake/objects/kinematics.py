"""Kinematic model of an articulated object: the handle pose as a function of the joint position.

This is the *object prior* — what a model-based method is given and what places the robot at the
start grasp. Tac-Man never sees it.
"""

from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from tacman_drake.objects.articulated import ObjectParams, joint_name, make_object_sdf


class ObjectKinematics:
    """X_WH(s): pose of ``handle_frame`` in world at joint position s (m or rad)."""

    def __init__(self, params: ObjectParams):
        self._plant = MultibodyPlant(0.0)
        Parser(self._plant).AddModelsFromString(make_object_sdf(params), "sdf")
        self._plant.Finalize()
        self._context = self._plant.CreateDefaultContext()
        assert self._plant.num_positions() == 1, joint_name(params.kind)  # the object's one DoF
        self._handle = self._plant.GetFrameByName("handle_frame")

    def X_WH(self, s: float) -> RigidTransform:
        self._plant.SetPositions(self._context, [s])
        return self._handle.CalcPoseInWorld(self._context)

"""Baselines that drive the same station ports as Tac-Man.

``PreplannedController``: the prior-based baseline of §V-B. It is given a kinematic model of the
object (joint type, axis, hinge — here the true one, optionally corrupted by noise ξ) and follows
the handle's predicted path open-loop: X_WG(t) = X_WH(s(t))·X_HG1, with the grasp fixed at the
start. It reads no tactile signal and no object state.
"""

import zlib
from typing import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from scipy.spatial.transform import Rotation

from tacman_drake.schema import method_callback


class GraspForceRamp:
    """f(t) = F·min(1, t/T): the squeeze every method applies first (N)."""

    def __init__(self, force: float, ramp_time: float):
        self.force = float(force)
        self.ramp_time = float(ramp_time)

    def __call__(self, t: float) -> float:
        if self.ramp_time <= 0:
            return self.force
        return self.force * min(1.0, t / self.ramp_time)


class PreplannedController(LeafSystem):
    """Open-loop pull along a model of the handle's path.

    .. pydrake_system::

        name: PreplannedController
        output_ports:
        - X_WG_command
        - grasp_force

    ``path(s)`` gives the model's X_WG at path parameter s (joint units: m or rad); s ramps from 0
    to ``s_end`` at ``speed`` (joint units per second) after ``t_start`` seconds (the grasp ramp
    and settling).
    """

    def __init__(self, path: Callable[[float], RigidTransform], s_end: float, speed: float,
                 t_start: float, grasp: GraspForceRamp):
        super().__init__()
        self._path = path
        self._s_end = float(s_end)
        self._speed = float(speed)
        self._t_start = float(t_start)
        self._grasp = grasp
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       method_callback(self._calc_pose))
        self.DeclareVectorOutputPort("grasp_force", 1, method_callback(self._calc_force))

    def path_parameter(self, t: float) -> float:
        return float(np.clip((t - self._t_start) * self._speed, 0.0, self._s_end))

    def finish_time(self) -> float:
        return self._t_start + self._s_end / self._speed

    def _calc_pose(self, context, output):
        output.set_value(self._path(self.path_parameter(context.get_time())))

    def _calc_force(self, context, output):
        output.SetFromVector([self._grasp(context.get_time())])


def make_preplanned(scenario, X_WG0: RigidTransform) -> PreplannedController:
    """The pre-planned baseline of ``scenario``, grasped at X_WG0.

    It follows :func:`tacman_drake.priors.make_prior` of the object, corrupted by
    ``run.prior_xi_std`` (one draw per episode, seeded by ``run.seed`` and the scenario name) and
    ``run.prior_radius_scale``, its whole path turned about the initial grasp point by
    ``run.prior_turn_G`` (what ``perturb.direction_deg`` sets).
    """
    from tacman_drake.priors import make_prior

    run = scenario.run
    prior = make_prior(scenario.object, xi_std=run.prior_xi_std, radius_scale=run.prior_radius_scale,
                       rng=np.random.default_rng([run.seed, zlib.crc32(scenario.name.encode())]))
    X_HG = prior.X_WH(0.0).inverse() @ X_WG0

    def path(s):
        return prior.X_WH(s) @ X_HG

    if any(run.prior_turn_G):  # the model misaligned like r: about p_WG0
        R_WG0 = X_WG0.rotation()
        R_G = Rotation.from_rotvec(run.prior_turn_G).as_matrix()
        R_W = RotationMatrix(R_WG0.matrix() @ R_G @ R_WG0.matrix().T)
        X_turn = (RigidTransform(X_WG0.translation()) @ RigidTransform(R_W)
                  @ RigidTransform(-X_WG0.translation()))

        def path(s, f=path):
            return X_turn @ f(s)

    grasp = GraspForceRamp(scenario.grasp.force, scenario.grasp.ramp_time)
    t_start = scenario.grasp.ramp_time + scenario.grasp.settle_time
    return PreplannedController(path, prior.s_end, run.pull_speed / prior.handle_speed, t_start, grasp)

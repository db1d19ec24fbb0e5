"""Cartesian impedance control (Hogan 1985) and the impedance-pull baseline of §V-B.

Two layers, as on a torque-controlled arm:

* ``CartesianImpedanceController`` is the arm's low-level law, inside the station when
  ``arm.control == "impedance"``. Around the commanded pose X_WGd (the impedance's equilibrium,
  the station's ``X_WG_command`` input) it makes the grasp frame G behave like a 6-DoF
  spring-damper::

      e  = [e_R; p_WGd − p_WG],   e_R = log(R_WGd·R_WGᵀ)^∨         (in W)
      F  = K·e − D(q)·V_WG,        K = diag(K_r·I₃, K_t·I₃)           (F = [torque; force] on G, in W)
      τ  = J_Gᵀ·F + g(q) + (I − J_Gᵀ·J̄ᵀ)·(K_n·(q_posture − q) − D_n·v)

  with J_G the spatial-velocity Jacobian of G in W (rotational rows first, as Drake's
  SpatialVelocity), g(q) the gravity-holding torque, J̄ = M⁻¹J_GᵀΛ the dynamically consistent
  inverse and Λ = (J_G M⁻¹ J_Gᵀ)⁻¹ the operational-space inertia. D(q) = 2ζ·L·(L⁻¹KL⁻ᵀ)^½·Lᵀ
  (Λ = LLᵀ) gives every Cartesian mode the damping ratio ζ ("double diagonalisation",
  Albu-Schäffer et al. 2003). No velocity feed-forward: the damper acts on the absolute velocity
  of G, so a pull at speed u lags the equilibrium by ≈ D·u/K.

* ``ImpedancePullController`` is the baseline method: it squeezes, waits, then moves the
  equilibrium pose in a straight line along the preliminary direction (the same ``direction_G``
  as Tac-Man), orientation held. It reads nothing: no tactile signal, no object model.

The math (``rotation_error``, ``impedance_wrench``, ``operational_space_inertia``,
``critical_damping``, ``nullspace_torque``, ``impedance_torque``, ``closed_loop_spectral_radius``)
is numpy only and tested on its own.

Discrete-time realisation: the torque is a direct-feedthrough output of the plant's state, so
each 3 ms plant step applies τ(x_n) held over the step (zero-order hold, no added delay). SAP
integrates the plant implicitly, but this τ is an explicit force: its stability depends on the
step. For a mode of natural frequency ω with ratio ζ the symplectic-Euler step the plant takes is
stable for ω²h² + 4ζωh < 4, i.e. ωh < 0.83 at ζ = 1. ``closed_loop_spectral_radius`` checks
the whole linearised 7-DoF loop (K, D(q), null-space terms, the joints' implicit viscous damping);
the station rejects gains whose radius at the start pose is ≥ 1.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from tacman_drake.baselines import GraspForceRamp
from tacman_drake.schema import method_callback

# ---------------------------------------------------------------------------------------------
# Pure math (numpy).


def _vee(A: np.ndarray) -> np.ndarray:
    return np.array([A[2, 1], A[0, 2], A[1, 0]])


def rotation_error(R_WGd: np.ndarray, R_WG: np.ndarray) -> np.ndarray:
    """e_R = log(R_WGd·R_WGᵀ)^∨ [rad], expressed in W: the rotation vector (angle·axis, angle in
    [0, π]) that turns the current orientation R_WG into the desired R_WGd."""
    R = np.asarray(R_WGd, dtype=float) @ np.asarray(R_WG, dtype=float).T
    s = _vee(R - R.T)  # = 2·sin θ·n
    c = 0.5 * (np.trace(R) - 1.0)  # = cos θ
    theta = math.atan2(0.5 * np.linalg.norm(s), c)  # well conditioned at 0 and π (acos is not)
    if theta < 1e-7:  # log ≈ (R − Rᵀ)/2 to second order
        return 0.5 * s
    if math.pi - theta < 1e-4:  # sin θ → 0: axis from sym(R) = cos θ·I + (1 − cos θ)·n·nᵀ
        B = (0.5 * (R + R.T) - c * np.eye(3)) / (1.0 - c)  # = n·nᵀ
        k = int(np.argmax(np.diag(B)))
        n = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
        n /= np.linalg.norm(n)
        if n @ s < 0:  # s fixes the sign of n when θ < π (at θ = π both signs are the same rotation)
            n = -n
        return theta * n
    return theta / (2.0 * math.sin(theta)) * s


def stiffness_matrix(K_r: float, K_t: float) -> np.ndarray:
    """K = diag(K_r·I₃ [N·m/rad], K_t·I₃ [N/m]) in Drake's spatial order (rotation first)."""
    return np.diag([K_r] * 3 + [K_t] * 3).astype(float)


def impedance_wrench(R_WGd, p_WGd, R_WG, p_WG, V_WG, K_r: float, K_t: float, D) -> np.ndarray:
    """F_G_W = K·e − D·V_WG: the spatial force [torque (N·m); force (N)] the arm applies at G.

    ``V_WG`` is G's spatial velocity in W, [ω (rad/s); v (m/s)]. ``D`` is a 6×6 damping matrix
    or a 6-vector of its diagonal ([N·m·s/rad]×3, [N·s/m]×3).
    """
    e = np.concatenate([rotation_error(R_WGd, R_WG),
                        np.asarray(p_WGd, dtype=float) - np.asarray(p_WG, dtype=float)])
    D = np.asarray(D, dtype=float)
    D = np.diag(D) if D.ndim == 1 else D
    return stiffness_matrix(K_r, K_t) @ e - D @ np.asarray(V_WG, dtype=float)


def operational_space_inertia(J: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Λ = (J·M⁻¹·Jᵀ)⁻¹: the inertia G presents to a wrench (kg, kg·m, kg·m² blocks)."""
    Li = J @ np.linalg.solve(M, J.T)
    Li = 0.5 * (Li + Li.T)
    return np.linalg.inv(Li)


def critical_damping(Lambda: np.ndarray, K: np.ndarray, zeta: float) -> np.ndarray:
    """D with ratio ζ in every mode of (Λ, K): D = 2ζ·L·(L⁻¹KL⁻ᵀ)^½·Lᵀ, Λ = LLᵀ.

    In the modal coordinates Φ of the generalised eigenproblem (ΦᵀΛΦ = I, ΦᵀKΦ = Ω²) this is
    ΦᵀDΦ = 2ζΩ; in one dimension it is the familiar 2ζ√(k·m).
    """
    Lambda = 0.5 * (np.asarray(Lambda, float) + np.asarray(Lambda, float).T)
    L = np.linalg.cholesky(Lambda)
    Linv = np.linalg.inv(L)
    A = Linv @ K @ Linv.T
    w, U = np.linalg.eigh(0.5 * (A + A.T))
    sqrtA = (U * np.sqrt(np.clip(w, 0.0, None))) @ U.T
    return 2.0 * zeta * L @ sqrtA @ L.T


def inertia_and_damping(J: np.ndarray, M: np.ndarray, K: np.ndarray, zeta: float):
    """(M⁻¹, Λ, D) in one pass: the same D as ``critical_damping(Λ, K, ζ)``, factoring
    Λ⁻¹ = J·M⁻¹·Jᵀ = C·Cᵀ instead of Λ (any factor Λ = L·Lᵀ works; here L = C⁻ᵀ), which saves
    the solver calls that dominate this 6×6 arithmetic when it runs every plant step."""
    Minv = np.linalg.inv(M)
    Li = J @ Minv @ J.T
    C = np.linalg.cholesky(0.5 * (Li + Li.T))
    Cinv = np.linalg.inv(C)
    w, U = np.linalg.eigh(C.T @ K @ C)
    Lambda = Cinv.T @ Cinv
    D = 2.0 * zeta * Cinv.T @ ((U * np.sqrt(np.clip(w, 0.0, None))) @ U.T) @ Cinv
    return Minv, Lambda, D


def nullspace_torque(J: np.ndarray, M: np.ndarray, Lambda: np.ndarray, tau0: np.ndarray) -> np.ndarray:
    """(I − Jᵀ·J̄ᵀ)·τ₀ with J̄ = M⁻¹JᵀΛ: the part of τ₀ that accelerates no Cartesian coordinate of
    G (dynamically consistent projection)."""
    tau0 = np.asarray(tau0, dtype=float)
    return tau0 - J.T @ (Lambda @ (J @ np.linalg.solve(M, tau0)))


def impedance_torque(J, M, g, F, q, v, q_posture, K_n: float, D_n: float) -> np.ndarray:
    """τ = Jᵀ·F + g + null-space posture torque (N·m); ``g`` is the torque that holds gravity."""
    Lambda = operational_space_inertia(J, M)
    tau0 = K_n * (np.asarray(q_posture) - np.asarray(q)) - D_n * np.asarray(v)
    return J.T @ F + np.asarray(g) + nullspace_torque(J, M, Lambda, tau0)


def closed_loop_spectral_radius(M, J, K, D, K_n: float, D_n: float, h: float,
                                joint_damping=0.0) -> float:
    """Spectral radius of the linearised, sampled impedance loop about an equilibrium.

    Linearised law: τ = −(JᵀKJ + P·K_n)·δq − (JᵀDJ + P·D_n)·v with P = I − JᵀJ̄ᵀ (e ≈ −J·δq,
    V = J·v). The plant's step with a zero-order-held τ and implicit joint damping B:
    (M + hB)·v⁺ = M·v + h·τ,  δq⁺ = δq + h·v⁺. Stable iff the radius is < 1.
    """
    M = np.asarray(M, float)
    n = M.shape[0]
    Lambda = operational_space_inertia(J, M)
    P = np.eye(n) - J.T @ Lambda @ J @ np.linalg.inv(M)
    Kq = J.T @ K @ J + K_n * P
    Dq = J.T @ D @ J + D_n * P
    B = np.diag(np.broadcast_to(np.asarray(joint_damping, float), (n,)))
    A = np.linalg.inv(M + h * B)
    Avq = -h * A @ Kq           # v⁺ in terms of δq
    Avv = A @ (M - h * Dq)      # v⁺ in terms of v
    top = np.hstack([np.eye(n) + h * Avq, h * Avv])
    bottom = np.hstack([Avq, Avv])
    return float(np.max(np.abs(np.linalg.eigvals(np.vstack([top, bottom])))))


def modal_frequencies(Lambda: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Natural frequencies ω [rad/s] of the Cartesian spring on the inertia Λ, ascending."""
    w2 = np.linalg.eigvals(np.linalg.solve(Lambda, K)).real
    return np.sqrt(np.sort(np.clip(w2, 0.0, None)))


# ---------------------------------------------------------------------------------------------
# The arm's torque law (a station subsystem).


class CartesianImpedanceController(LeafSystem):
    """Cartesian impedance at the grasp frame G: arm state + equilibrium pose → joint torques.

    .. pydrake_system::

        name: CartesianImpedanceController
        input_ports:
        - arm_state
        - X_WG_desired
        output_ports:
        - actuation
        - F_G_W
        - status

    ``arm_state`` = [q, v] (7 + 7) of the arm; ``X_WG_desired`` the equilibrium pose (abstract
    RigidTransform). ``actuation`` = τ (N·m, 7) for the plant's arm actuation port (the plant
    clamps it to the actuators' effort limits, 39 / 9 N·m); ``F_G_W`` = the impedance wrench
    [torque; force] (N·m, N) at G in W, a diagnostic. Both are direct feedthrough: the plant
    samples τ(x_n) at each of its steps. Kinematics, M, g come from ``control_plant`` (the
    robot's own arm-only model with the gripper lumped, ``arm.make_arm_control_plant``).

    A ``X_WG_desired`` with a NaN or an infinity in it is refused: the law holds the last finite
    equilibrium (the pose at ``q_posture`` before any), so the arm stays where it was told last
    instead of being driven by a non-finite torque. ``status`` (state, updated every
    ``period`` s, the plant's step, so it shows a refusal from the next period on) = [3 while the
    command is refused, else 0; number of periods refused so far, counted in plant steps where
    the position arm's commander counts its 10 ms periods], the codes of
    :class:`~tacman_drake.arm.ArmPoseCommander`'s ``status``; the station exports it as
    ``diff_ik_status``. A finite command is used as it comes, so the
    torque is the same function of the inputs as without the guard.
    """

    def __init__(self, control_plant: MultibodyPlant, *, K_t: float, K_r: float, damping_ratio: float,
                 K_null: float, D_null: float, q_posture: Sequence[float],
                 frame_name: str = "grasp_frame", period: float = 0.003):
        super().__init__()
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a finite time > 0 s, got {period}")
        self._plant = control_plant
        self._ctx = control_plant.CreateDefaultContext()
        self._G = control_plant.GetFrameByName(frame_name)
        self._W = control_plant.world_frame()
        self._n = control_plant.num_positions()
        self._K = stiffness_matrix(K_r, K_t)
        self._K_r, self._K_t = float(K_r), float(K_t)
        self._zeta = float(damping_ratio)
        self._K_n, self._D_n = float(K_null), float(D_null)
        self._q_posture = np.array(q_posture, dtype=float)
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * self._n)
        self._pose_port = self.DeclareAbstractInputPort("X_WG_desired", AbstractValue.Make(RigidTransform()))
        control_plant.SetPositions(self._ctx, self._q_posture)
        X0 = control_plant.CalcRelativeTransform(self._ctx, self._W, self._G)
        self._hold = self.DeclareDiscreteState(X0.GetAsMatrix34().ravel())  # last finite X_WG_desired
        self._status = self.DeclareDiscreteState(np.zeros(2))
        self.DeclareVectorOutputPort("actuation", self._n, self._calc_actuation)
        self.DeclareVectorOutputPort("F_G_W", 6, self._calc_wrench)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    @property
    def nullspace_damping(self) -> float:
        """D_null, N·m·s/rad: the null-space posture damping this law applies."""
        return self._D_n

    def _terms(self, context):
        x = self._state_port.Eval(context)
        q, v = x[: self._n], x[self._n:]
        plant, ctx = self._plant, self._ctx
        plant.SetPositionsAndVelocities(ctx, x)
        X_WG = plant.CalcRelativeTransform(ctx, self._W, self._G)
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, self._G, np.zeros(3),
                                              self._W, self._W)
        Minv, Lambda, D = inertia_and_damping(J, plant.CalcMassMatrix(ctx), self._K, self._zeta)
        X_WGd = self._desired(context)
        F = impedance_wrench(X_WGd.rotation().matrix(), X_WGd.translation(), X_WG.rotation().matrix(),
                             X_WG.translation(), J @ v, self._K_r, self._K_t, D)
        return q, v, J, Minv, Lambda, F

    def _desired(self, context) -> RigidTransform:
        """X_WG_desired, or the last finite one while it is not finite."""
        X = self._pose_port.Eval(context)
        if np.all(np.isfinite(X.GetAsMatrix34())):
            return X
        return RigidTransform(np.reshape(context.get_discrete_state(self._hold).value(), (3, 4)))

    def _update(self, context, discrete_state):
        X = self._pose_port.Eval(context).GetAsMatrix34()
        code, refused = context.get_discrete_state(self._status).value()
        if np.all(np.isfinite(X)):
            discrete_state.get_mutable_vector(self._hold).SetFromVector(X.ravel())
            if code:
                discrete_state.get_mutable_vector(self._status).SetFromVector([0.0, refused])
        else:
            discrete_state.get_mutable_vector(self._status).SetFromVector([3.0, refused + 1])

    def _calc_actuation(self, context, output):
        q, v, J, Minv, Lambda, F = self._terms(context)
        g = -self._plant.CalcGravityGeneralizedForces(self._ctx)  # the torque that holds gravity
        tau0 = self._K_n * (self._q_posture - q) - self._D_n * v
        tau_null = tau0 - J.T @ (Lambda @ (J @ (Minv @ tau0)))  # = nullspace_torque(J, M, Λ, τ₀)
        output.SetFromVector(J.T @ F + g + tau_null)

    def _calc_wrench(self, context, output):
        output.SetFromVector(self._terms(context)[-1])

    def spectral_radius_at(self, q, time_step: float, joint_damping=0.0) -> float:
        """``closed_loop_spectral_radius`` of this law at configuration q for a plant step."""
        self._plant.SetPositions(self._ctx, np.asarray(q, dtype=float))
        self._plant.SetVelocities(self._ctx, np.zeros(self._n))
        J = self._plant.CalcJacobianSpatialVelocity(self._ctx, JacobianWrtVariable.kV, self._G,
                                                    np.zeros(3), self._W, self._W)
        M = self._plant.CalcMassMatrix(self._ctx)
        D = critical_damping(operational_space_inertia(J, M), self._K, self._zeta)
        return closed_loop_spectral_radius(M, J, self._K, D, self._K_n, self._D_n, time_step,
                                           joint_damping)


# ---------------------------------------------------------------------------------------------
# The baseline method.


class ImpedancePullController(LeafSystem):
    """The impedance-control baseline (§V-B): a straight pull of the equilibrium pose.

    .. pydrake_system::

        name: ImpedancePullController
        output_ports:
        - X_WG_command
        - grasp_force

    Holds X_WG0 while ``grasp`` squeezes; from ``t_start`` [s] the equilibrium moves along the
    preliminary direction r (``direction_G``, in the gripper frame G at the start; the same
    meaning and default as ``TacManParams.direction_G``: straight back from the handle) at
    ``speed`` [m/s] until it is ``distance`` [m] from X_WG0; orientation held at R_WG0::

        X_WG_command(t) = (R_WG0, p_WG0 + s(t)·R_WG0·r/|r|),  s = clip((t − t_start)·speed, 0, distance)

    It needs the station built with ``arm.control = "impedance"`` (``impedance_scenario``): on
    the position-controlled arm the same command is a stiff pre-planned straight line.
    """

    def __init__(self, X_WG0: RigidTransform, grasp: GraspForceRamp, t_start: float, *,
                 direction_G=(0.0, 0.0, -1.0), speed: float = 0.04, distance: float = 0.3):
        super().__init__()
        r = np.asarray(direction_G, dtype=float).ravel()
        if r.shape != (3,) or not np.all(np.isfinite(r)) or not np.linalg.norm(r) > 0:
            raise ValueError(f"direction_G must be a non-zero 3-vector, got {direction_G!r}")
        for name, value in (("speed", speed), ("distance", distance)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (math.isfinite(t_start) and t_start >= 0):
            raise ValueError(f"t_start must be >= 0 s, got {t_start!r}")
        self._X_WG0 = RigidTransform(X_WG0)
        self._r_W = X_WG0.rotation().matrix() @ (r / np.linalg.norm(r))
        self._speed, self._distance, self._t_start = float(speed), float(distance), float(t_start)
        self._grasp = grasp
        self.DeclareAbstractOutputPort("X_WG_command", lambda: AbstractValue.Make(RigidTransform()),
                                       method_callback(self._calc_pose))
        self.DeclareVectorOutputPort("grasp_force", 1, method_callback(self._calc_force))

    @property
    def direction_W(self) -> np.ndarray:
        """The pull direction in W (unit)."""
        return self._r_W.copy()

    def path_parameter(self, t: float) -> float:
        """Distance s [m] of the equilibrium from X_WG0 at time t."""
        return float(np.clip((t - self._t_start) * self._speed, 0.0, self._distance))

    def finish_time(self) -> float:
        return self._t_start + self._distance / self._speed

    def X_WG_command(self, t: float) -> RigidTransform:
        return RigidTransform(self._X_WG0.rotation(),
                              self._X_WG0.translation() + self.path_parameter(t) * self._r_W)

    def _calc_pose(self, context, output):
        output.set_value(self.X_WG_command(context.get_time()))

    def _calc_force(self, context, output):
        output.SetFromVector([self._grasp(context.get_time())])


def impedance_scenario(scenario):
    """A copy of ``scenario`` whose arm is impedance-controlled (other fields shared)."""
    return dataclasses.replace(scenario, arm=dataclasses.replace(scenario.arm, control="impedance"))


def make_impedance_pull(scenario, X_WG0: RigidTransform, distance: float = 0.3) -> ImpedancePullController:
    """The baseline with the scenario's squeeze, start time, preliminary direction and pull speed.

    ``distance`` [m]: how far the equilibrium travels. A prior-free method cannot know the
    object's stroke; 0.3 m = 1.2 × the 250 mm prismatic success threshold.
    """
    grasp = GraspForceRamp(scenario.grasp.force, scenario.grasp.ramp_time)
    return ImpedancePullController(
        X_WG0, grasp, scenario.grasp.ramp_time + scenario.grasp.settle_time,
        direction_G=scenario.controller.direction_G, speed=scenario.run.pull_speed, distance=distance)

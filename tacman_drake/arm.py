"""The arm: the Gen3 and the gripper in a plant, the start grasp, IK, and the Cartesian command path.

``add_arm_and_gripper`` parses both models into a plant; ``initial_grasp_pose`` is the start
grasp X_WG1 an object's handle frame gives; ``solve_arm_ik`` its joint configuration;
``ArmPoseCommander`` turns an ``X_WG_command`` into the arm's desired state with Drake's
differential IK on an arm-only plant (``make_arm_control_plant``); ``GraspFramePose`` reads
X_WG from the plant's body poses. The impedance alternative's pieces (zero PD gains, the torque
law and its null-space damping) are here too; :mod:`.station` puts them together.
"""

from __future__ import annotations


import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
    InverseKinematics,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JointActuatorIndex, PdControllerGains, SpatialInertia
from pydrake.solvers import Solve
from pydrake.systems.framework import LeafSystem

from tacman_drake.gripper import make_gripper_sdf
from tacman_drake.impedance import CartesianImpedanceController
from tacman_drake.objects import ObjectKinematics
from tacman_drake.resources import GEN3_URL, add_package, model_path
from tacman_drake.scenario import Scenario


GEN3_SDF = model_path("gen3/gen3.sdf")  # package://tacman_drake/gen3/gen3.sdf
# Grasp frame G in the gripper's approach convention: fingers close along world z (left finger
# on top), approach along world +x. Columns are G's axes in W.
R_WG_FRONTAL = RotationMatrix(np.column_stack([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]))


def _add_gen3(plant: MultibodyPlant):
    """The arm, parsed from ``package://tacman_drake/gen3/gen3.sdf`` (its model instance)."""
    parser = Parser(plant, "arm")
    add_package(parser)
    return parser.AddModels(url=GEN3_URL)[0]


def _X_WBase(scenario: Scenario) -> RigidTransform:
    return RigidTransform(RollPitchYaw(0, 0, scenario.arm.base_yaw), scenario.arm.base_xyz)


def add_arm_and_gripper(plant: MultibodyPlant, scenario: Scenario):
    """Adds the arm (welded at its base) and the gel gripper (welded to the flange)."""
    arm = _add_gen3(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", arm), _X_WBase(scenario))
    gripper = Parser(plant, "gripper").AddModelsFromString(make_gripper_sdf(scenario.gripper), "sdf")[0]
    plant.WeldFrames(plant.GetFrameByName("tool_frame", arm), plant.GetFrameByName("gripper_base", gripper))
    return arm, gripper


def make_arm_control_plant(scenario: Scenario, payload: SpatialInertia | None = None) -> MultibodyPlant:
    """Arm-only plant for differential IK and gravity compensation.

    The gripper is lumped as one rigid body on the flange and G is a fixed frame ``grasp_frame``
    on the flange: exactly the robot's own kinematic model. ``payload``: the gripper's spatial
    inertia about the flange (``tool_frame``), expressed in it, as a torque-controlled arm's
    payload setting; None (the position path): a box of the gripper's total mass centred halfway
    to G (the real gripper's centre of mass is nearer the flange).
    """
    plant = MultibodyPlant(0.0)
    arm = _add_gen3(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", arm), _X_WBase(scenario))
    tool = plant.GetFrameByName("tool_frame", arm)
    L = scenario.gripper.finger_length
    if payload is None:
        lump = plant.AddRigidBody("gripper_lumped", arm, SpatialInertia.SolidBoxWithMass(
            scenario.gripper.total_mass(), 0.09, 0.06, L))
        plant.WeldFrames(tool, lump.body_frame(), RigidTransform([0, 0, L / 2]))
    else:
        lump = plant.AddRigidBody("gripper_lumped", arm, payload)
        plant.WeldFrames(tool, lump.body_frame(), RigidTransform())
    plant.AddFrame(FixedOffsetFrame("grasp_frame", tool, RigidTransform([0, 0, L])))
    plant.Finalize()
    return plant


def initial_grasp_pose(scenario: Scenario) -> RigidTransform:
    """X_WG1: the manually configured initial grasp (§III-B), centred on the closed handle."""
    X_WH = ObjectKinematics(scenario.object).X_WH(0.0)
    # The handle frame's x points into the object and its z across the bar, so the frontal
    # grasp of a world-aligned handle, R_HG = R_WG_FRONTAL, fits every handle pose.
    X_WG = RigidTransform(X_WH.rotation() @ R_WG_FRONTAL, X_WH.translation())
    return X_WG @ RigidTransform(scenario.grasp.offset_G)


_SOLUTION_FOUND = DifferentialInverseKinematicsStatus.kSolutionFound

IK_RESTARTS = 8  # extra initial guesses of solve_arm_ik when the first one fails


def solve_arm_ik(control_plant: MultibodyPlant, X_WG: RigidTransform, q_seed) -> np.ndarray:
    """Joint positions putting G at X_WG (1e-6 m, 1e-5 rad), near q_seed."""
    ik = InverseKinematics(control_plant)
    G = control_plant.GetFrameByName("grasp_frame")
    ik.AddPositionConstraint(G, [0, 0, 0], control_plant.world_frame(), X_WG.translation() - 1e-6,
                             X_WG.translation() + 1e-6)
    ik.AddOrientationConstraint(G, RotationMatrix(), control_plant.world_frame(), X_WG.rotation(), 1e-5)
    q = ik.q()
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(len(q_seed)), np.asarray(q_seed), q)
    # The nonlinear solve is local: start from q_seed, then from a few fixed perturbations of it
    # (deterministic), always pulled towards q_seed by the cost.
    rng = np.random.default_rng(0)
    guesses = [np.asarray(q_seed, dtype=float)] + [
        np.asarray(q_seed, dtype=float) + rng.uniform(-0.6, 0.6, len(q_seed)) for _ in range(IK_RESTARTS)]
    for guess in guesses:
        prog.SetInitialGuess(q, guess)
        result = Solve(prog)
        if result.is_success():
            return result.GetSolution(q)
    raise ValueError(f"no arm configuration reaches the grasp pose {X_WG.translation()} m "
                     "(move the object or arm.base_xyz)")


class ArmPoseCommander(LeafSystem):
    """Differential IK from a desired grasp-frame pose to the arm's PD desired state.

    Each period it solves Drake's ``DoDifferentialInverseKinematics`` QP (joint position,
    velocity limits and null-space centering from ``ArmParams``) on the robot's own kinematic
    model, integrates the commanded joint positions and emits ``[q_d, v_d]``. Unlike
    ``DifferentialInverseKinematicsIntegrator``, its default state is the station's start
    configuration, so a fresh context needs no manual ``SetPositions``.

    ``desired_state`` is the state [q_k+1, v] itself with ``arm.command_interpolation: hold``
    (held over the period: q_d steps by v·period at each update); with ``linear`` it is the
    first-order hold q_d(t) = q_k+1 − v·(t_k + period − t) between the update at t_k and the
    next (continuous in t, reaching q_k+1 as the next update starts), v_d = v, computed from the
    state and the time, so still no direct feedthrough.

    .. pydrake_system::

        name: ArmPoseCommander
        input_ports:
        - X_WG_desired
        output_ports:
        - desired_state
        - status

    ``status`` (state): [code of the last solve (0 solution found, 1 no solution, 2 stuck, 3 a
    non-finite X_WG_desired, refused), number of periods it has held so far]. A hold keeps the
    joints where they are: the station reports it on ``diff_ik_status`` so a method can tell an
    arm at its limits from a handle that stopped. A command with a NaN or an infinity in it (a
    method that faulted before it had a pose to hold) is never handed to the QP.
    """

    def __init__(self, control_plant: MultibodyPlant, scenario: Scenario, q0: np.ndarray):
        super().__init__()
        self._plant = control_plant
        self._plant_context = control_plant.CreateDefaultContext()
        self._frame_G = control_plant.GetFrameByName("grasp_frame")
        self._dt = scenario.arm.diff_ik_period
        n = control_plant.num_positions()
        p = DifferentialInverseKinematicsParameters(n, n)
        p.set_time_step(self._dt)
        vmax = scenario.arm.joint_velocity_limit * np.ones(n)
        p.set_joint_velocity_limits((-vmax, vmax))
        p.set_joint_position_limits((control_plant.GetPositionLowerLimits(),
                                     control_plant.GetPositionUpperLimits()))
        p.set_nominal_joint_position(np.asarray(scenario.arm.q_nominal))
        p.set_joint_centering_gain(scenario.arm.joint_centering_gain * np.eye(n))
        self._params = p
        self._n = n
        X0 = control_plant.CalcRelativeTransform(
            self._context_at(q0), control_plant.world_frame(), self._frame_G)
        self._desired = self.DeclareAbstractInputPort("X_WG_desired", AbstractValue.Make(X0))
        self._state = self.DeclareDiscreteState(np.concatenate([q0, np.zeros(n)]))
        self._status = self.DeclareDiscreteState(np.zeros(2))
        if scenario.arm.command_interpolation == "linear":
            self._t_update = self.DeclareDiscreteState(np.zeros(1))  # t_k, s: the last update's time
            self.DeclareVectorOutputPort("desired_state", 2 * n, self._calc_interpolated,
                                         {self.time_ticket(), self.xd_ticket()})
        else:
            self._t_update = None
            self.DeclareStateOutputPort("desired_state", self._state)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)

    def _calc_interpolated(self, context, output):
        """``command_interpolation: linear``: q_d(t) = q_k+1 − v·(t_k + period − t), v_d = v."""
        n = self._n
        x = context.get_discrete_state(self._state).value()  # [q_k+1, v]
        t_k = context.get_discrete_state(self._t_update).value()[0]
        left = self._dt - min(max(context.get_time() - t_k, 0.0), self._dt)  # of the period, s
        output.SetFromVector(np.concatenate([x[:n] - left * x[n:], x[n:]]))

    def _context_at(self, q):
        self._plant.SetPositions(self._plant_context, q)
        return self._plant_context

    def _update(self, context, discrete_state):
        n = self._n
        x = context.get_discrete_state(self._state).value()  # [q, v]
        self._plant.SetPositionsAndVelocities(self._plant_context, x)
        X_WG_desired = self._desired.Eval(context)
        if not np.all(np.isfinite(X_WG_desired.GetAsMatrix34())):
            v_next, code = np.zeros(n), 3.0  # refused: hold (Drake's QP aborts the process on a NaN)
        else:
            result = DoDifferentialInverseKinematics(
                self._plant, self._plant_context, X_WG_desired, self._frame_G, self._params)
            if result.status == _SOLUTION_FOUND:
                v_next = np.asarray(result.joint_velocities).ravel()
                code = 0.0
            else:
                v_next = np.zeros(n)  # hold: no feasible motion towards the command
                code = 1.0 if result.status == DifferentialInverseKinematicsStatus.kNoSolutionFound else 2.0
        x_next = discrete_state.get_mutable_vector(self._state).get_mutable_value()
        x_next[:n] = x[:n] + self._dt * v_next
        x_next[n:] = v_next
        if self._t_update is not None:
            discrete_state.get_mutable_vector(self._t_update).SetFromVector([context.get_time()])
        status = context.get_discrete_state(self._status).value()  # [code, holds]
        if code or status[0]:  # (``discrete_state`` comes in as the context's: [0, holds] stays as it is)
            discrete_state.get_mutable_vector(self._status).SetFromVector(
                [code, status[1] + 1 if code else status[1]])


class GraspFramePose(LeafSystem):
    """X_WG from body poses: the robot's forward kinematics of its measured joints.

    .. pydrake_system::

        name: GraspFramePose
        input_ports:
        - body_poses
        output_ports:
        - X_WG
    """

    def __init__(self, plant: MultibodyPlant, gripper_instance):
        super().__init__()
        self._base = int(plant.GetBodyByName("gripper_base", gripper_instance).index())
        self._X_BG = plant.GetFrameByName("grasp_frame", gripper_instance).GetFixedPoseInBodyFrame()
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()] * plant.num_bodies()))
        self.DeclareAbstractOutputPort("X_WG", lambda: AbstractValue.Make(RigidTransform()), self._calc)

    def _calc(self, context, output):
        output.set_value(self._poses.Eval(context)[self._base] @ self._X_BG)


def remove_pd_gains(plant: MultibodyPlant, model_instance) -> None:
    """Removes the implicit joint PD of ``model_instance``'s actuators (before Finalize).

    Zero gains remove a controller (``JointActuator.set_controller_gains``); the effort limits
    stay, and the plant still clamps the actuation input to them. Merely leaving the instance's
    desired-state port unconnected ("disarmed" PD) is documented to work too, but in pydrake
    1.51.1 SAP then aborts at the first step (``sap_contact_problem.h:245 get_constraint():
    constraint_index < num_constraints()``) whenever another instance (here the gripper's pad
    shear joints) keeps armed PD actuators.
    """
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() == model_instance:
            actuator.set_controller_gains(PdControllerGains(p=0.0, d=0.0))


NULLSPACE_DAMPING_HALVINGS = 6
"""How many times the impedance law's null-space damping may be halved to stabilise its loop."""


def make_impedance_controller(control_plant: MultibodyPlant, scenario: Scenario, q_arm0: np.ndarray):
    """The arm's Cartesian impedance law from ``scenario.arm``, checked against the plant step.

    The torque is explicit (zero-order held over ``plant_config.time_step``), so a gain can be
    unstable where the inertia it acts on is small. The Cartesian gains are the baseline's
    documented ones and are never changed: gains whose sampled loop at the start pose is unstable
    raise ValueError. The null-space damping D_n only keeps the redundant elbow quiet; at some
    start poses the self-motion is mostly the wrist (≈ 0.4 g·m² at prismatic_6's), where the
    default 1 N·m·s/rad is explicit-unstable, so D_n is halved (up to
    NULLSPACE_DAMPING_HALVINGS times) until the loop is stable. Returns (controller, D_n used).
    """
    a = scenario.arm
    h = scenario.plant_config.time_step
    joints = [control_plant.get_joint(i) for i in control_plant.GetJointIndices()]
    damping = np.asarray([j.default_damping() for j in joints if j.num_velocities() == 1])
    D_null = a.impedance_nullspace_damping
    for halving in range(NULLSPACE_DAMPING_HALVINGS + 1):
        controller = CartesianImpedanceController(
            control_plant, K_t=a.impedance_translational_stiffness, K_r=a.impedance_rotational_stiffness,
            damping_ratio=a.impedance_damping_ratio, K_null=a.impedance_nullspace_stiffness,
            D_null=D_null, q_posture=q_arm0, period=h)
        rho = controller.spectral_radius_at(q_arm0, h, damping)
        if rho < 1.0:
            return controller, D_null
        if halving == 0:
            rho_default = rho
        D_null *= 0.5
    raise ValueError(
        f"arm.impedance_* gains are unstable at plant_config.time_step = {h} s: the sampled "
        f"impedance loop at the start pose has spectral radius {rho_default:.3f} >= 1 (still "
        f"{rho:.3f} with the null-space damping halved {NULLSPACE_DAMPING_HALVINGS} times; the "
        "torque is explicit; lower arm.impedance_rotational_stiffness / translational_stiffness / "
        "damping_ratio or the time step)")

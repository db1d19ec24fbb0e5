"""The Tac-Man station: arm + gel gripper + articulated object + two GelSight sensors.

``MakeTacManStation(scenario)`` returns one Diagram named ``station``. It holds no task
controller: plug one into ``X_WG_command`` and ``grasp_force`` (see ``tacman_drake.baselines``).

.. pydrake_system::

    name: station
    input_ports:
    - X_WG_command
    - grasp_force
    output_ports:
    - markers_left
    - markers_right
    - pressure_left
    - pressure_right
    - X_GS_left
    - X_GS_right
    - X_WG_measured
    - diff_ik_status
    - arm_state
    - contact_results
    - body_poses
    - plant_state
    - query_object

Command path (``scenario.arm.control``): ``X_WG_command`` is an abstract RigidTransform, the
desired pose of the grasp frame G in world.

* ``position`` (default): → ``ArmPoseCommander`` (Drake's differential-IK QP on its own arm-only
  plant) → the arm's PD actuators (desired state), plus gravity compensation from
  ``InverseDynamics`` on the same arm-only plant (gripper lumped on the flange).
* ``impedance``: ``X_WG_command`` is the equilibrium pose of a Cartesian spring-damper at G.
  ``CartesianImpedanceController`` (subsystem ``arm_impedance``, tacman_drake.impedance) turns
  the arm state into torques τ = J_Gᵀ·F + g(q) + null-space posture torque on the actuation
  port; the arm's joint PD gains are removed (zero gains) before Finalize.

``grasp_force`` (N, ≥ 0 closes) is the squeeze of each pad. The pad shear joints get a
zero desired state: their PD gains are the gel's stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
    InverseKinematics,
)
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JointActuatorIndex, PdControllerGains, SpatialInertia
from pydrake.solvers import Solve
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from tacman_drake.gripper import SIDES, make_gripper_sdf
from tacman_drake.impedance import CartesianImpedanceController
from tacman_drake.objects import ObjectKinematics, make_object_sdf
from tacman_drake.perturb import apply_perturbations
from tacman_drake.replay import add_contact_visualizer
from tacman_drake.resources import GEN3_URL, add_package, model_path
from tacman_drake.scenario import Scenario
from tacman_drake.sensor import GelSightSensor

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

    .. pydrake_system::

        name: ArmPoseCommander
        input_ports:
        - X_WG_desired
        output_ports:
        - desired_state
        - status

    ``status`` (state): [code of the last solve (0 solution found, 1 no solution, 2 stuck), number
    of periods it has held so far]. A hold keeps the joints where they are: the station reports it
    on ``diff_ik_status`` so a method can tell an arm at its limits from a handle that stopped.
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
        self.DeclareAbstractInputPort("X_WG_desired", AbstractValue.Make(X0))
        self._state = self.DeclareDiscreteState(np.concatenate([q0, np.zeros(n)]))
        self._status = self.DeclareDiscreteState(np.zeros(2))
        self.DeclareStateOutputPort("desired_state", self._state)
        self.DeclareStateOutputPort("status", self._status)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, 0.0, self._update)

    def _context_at(self, q):
        self._plant.SetPositions(self._plant_context, q)
        return self._plant_context

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value()
        q, v = x[: self._n], x[self._n :]
        X_WG_desired = self.get_input_port().Eval(context)
        ctx = self._context_at(q)
        self._plant.SetVelocities(ctx, v)
        result = DoDifferentialInverseKinematics(
            self._plant, ctx, X_WG_desired, self._frame_G, self._params)
        holds = context.get_discrete_state(self._status).value()[1]
        if result.status == DifferentialInverseKinematicsStatus.kSolutionFound:
            v_next = np.asarray(result.joint_velocities).ravel()
            code = 0.0
        else:
            v_next = np.zeros(self._n)  # hold: no feasible motion towards the command
            code = 1.0 if result.status == DifferentialInverseKinematicsStatus.kNoSolutionFound else 2.0
            holds += 1
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([q + self._dt * v_next, v_next]))
        discrete_state.get_mutable_vector(self._status).SetFromVector([code, holds])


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
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()] * plant.num_bodies()))
        self.DeclareAbstractOutputPort("X_WG", lambda: AbstractValue.Make(RigidTransform()), self._calc)

    def _calc(self, context, output):
        poses = self.get_input_port().Eval(context)
        output.set_value(poses[self._base] @ self._X_BG)


def _remove_pd_gains(plant: MultibodyPlant, model_instance) -> None:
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


def _make_impedance_controller(control_plant: MultibodyPlant, scenario: Scenario, q_arm0: np.ndarray):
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
            D_null=D_null, q_posture=q_arm0)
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


class BasePush(LeafSystem):
    """The environment's push on a ``sliding`` object's carcass (``ObjectParams.base_push``).

    Emits one ``ExternallyAppliedSpatialForce`` on the carcass: the push's world-frame force at
    its point fixed on the carcass, scaled by the push's trapezoid in time (no torque besides
    the force's own moment about the body origin); an empty list outside the push. Feeds the
    plant's ``applied_spatial_force`` input. Nothing is pinned: the carcass moves only if the
    force beats the feet's friction.

    .. pydrake_system::

        name: BasePush
        output_ports:
        - applied_spatial_force
    """

    def __init__(self, plant: MultibodyPlant, object_instance, push):
        super().__init__()
        self._push = push
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = plant.GetBodyByName("carcass", object_instance).index()
        self._force.p_BoBq_B = np.asarray(push.point, dtype=float)
        self._F = np.asarray(push.force, dtype=float)
        self.DeclareAbstractOutputPort("applied_spatial_force",
                                       lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                                       self._calc)

    def forces(self, t: float) -> list:
        """The push's ExternallyAppliedSpatialForce list at time t (empty outside the push)."""
        k = self._push.magnitude_scale(t)
        if k <= 0.0:
            return []
        self._force.F_Bq_W = SpatialForce(np.zeros(3), k * self._F)
        return [self._force]

    def _calc(self, context, output):
        output.set_value(self.forces(context.get_time()))


class HandlePush(LeafSystem):
    """A push on the object's handle body mid-task (``Scenario.handle_push``, set by
    ``perturb.push_n``): the environment, not a method.

    Watches the object's ground-truth progress in the plant's state (the world's own state: no
    controller sees this system) and, from the first time it reaches ``start_fraction`` of the
    success target, applies ``force_W`` (N, world frame) at the handle frame's origin for
    ``duration`` s. The trigger time is discrete state (NaN until it fires), checked once per
    plant step (the state changes at no other time).
    Its output lists the base push too (``BasePush``), so one port feeds the plant.

    .. pydrake_system::

        name: HandlePush
        input_ports:
        - plant_state
        output_ports:
        - applied_spatial_force
    """


    def __init__(self, plant: MultibodyPlant, object_instance, object_params, push, base_push=None):
        super().__init__()
        self._push = push
        self._base = base_push
        self._plant = plant
        self._instance = object_instance
        self._kinematics = ObjectKinematics(object_params)
        self._plant_context = plant.CreateDefaultContext()
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = plant.GetBodyByName("handle", object_instance).index()
        self._force.p_BoBq_B = np.zeros(3)
        self._F = np.asarray(push.force_W, dtype=float)
        self._state_port = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._t0 = self.DeclareDiscreteState([np.nan])
        self.DeclarePeriodicDiscreteUpdateEvent(plant.time_step(), 0.0, self._update)
        self.DeclareAbstractOutputPort("applied_spatial_force",
                                       lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                                       self._calc, prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        if np.isfinite(context.get_discrete_state(self._t0).value()[0]):
            return
        self._plant.SetPositionsAndVelocities(self._plant_context, self._state_port.Eval(context))
        q = self._kinematics.progress(self._plant.GetPositions(self._plant_context, self._instance))
        if q >= self._push.start_fraction * self._kinematics.target:
            discrete_state.get_mutable_vector(self._t0).SetFromVector([context.get_time()])

    def start_time(self, context):
        """When the push began, s (None if the object never reached the trigger)."""
        t0 = float(context.get_discrete_state(self._t0).value()[0])
        return t0 if np.isfinite(t0) else None

    def _calc(self, context, output):
        forces = []
        t = context.get_time()
        if self._base is not None:
            forces += self._base.forces(t)
        t0 = context.get_discrete_state(self._t0).value()[0]
        if np.isfinite(t0) and t0 <= t < t0 + self._push.duration:
            self._force.F_Bq_W = SpatialForce(np.zeros(3), self._F)
            forces.append(self._force)
        output.set_value(forces)


@dataclass
class StationInfo:
    """What a caller needs besides the diagram: model instances and the start state."""

    arm: object
    gripper: object
    object_instance: object
    q_arm0: np.ndarray
    X_WG0: RigidTransform
    finger_q0: float
    impedance_nullspace_damping: float | None = None
    """The null-space damping the impedance law uses, N·m·s/rad (``arm.control: impedance``;
    below ``arm.impedance_nullspace_damping`` where the default would be unstable)."""


def MakeTacManStation(scenario: Scenario, meshcat: Meshcat | None = None, *, return_info: bool = False,
                      sensors: bool = True):
    """Builds the station Diagram (named ``station``) for ``scenario``.

    Default state: the arm holds G at the initial grasp pose X_WG1 with the fingers open by
    ``grasp.clearance`` around the handle; command ``X_WG_command`` = X_WG1 and a ramped
    ``grasp_force`` to grasp.

    ``sensors=False`` leaves the two GelSight systems out (no ``markers_*``, ``pressure_*``,
    ``X_GS_*`` ports): the same physics for an open-loop command, what ``tacman-drake bench``
    times as the plant-only cost.
    """
    scenario.validate()
    scenario.arm.validate()
    scenario, _ = apply_perturbations(scenario)  # requested perturbations → concrete fields
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    arm, gripper = add_arm_and_gripper(plant, scenario)
    obj = Parser(plant, "object").AddModelsFromString(make_object_sdf(scenario.object), "sdf")[0]
    if scenario.arm.control == "impedance":
        _remove_pd_gains(plant, arm)
    plant.Finalize()
    base_push = BasePush(plant, obj, scenario.object.base_push) if scenario.object.base_push.active else None
    if scenario.handle_push.active:  # the environment pushes the handle mid-task (and the base)
        push = builder.AddNamedSystem("handle_push", HandlePush(plant, obj, scenario.object,
                                                                scenario.handle_push, base_push))
        builder.Connect(plant.get_state_output_port(), push.GetInputPort("plant_state"))
        builder.Connect(push.get_output_port(), plant.get_applied_spatial_force_input_port())
    elif base_push is not None:  # the environment pushes the (sliding) carcass
        push = builder.AddNamedSystem("base_push", base_push)
        builder.Connect(push.get_output_port(), plant.get_applied_spatial_force_input_port())

    # Start state: IK for the initial grasp, fingers open around the handle.
    control_plant = make_arm_control_plant(scenario)
    X_WG0 = initial_grasp_pose(scenario)
    q_arm0 = solve_arm_ik(control_plant, X_WG0, scenario.arm.q_nominal)
    plant.SetDefaultPositions(arm, q_arm0)
    finger_q0 = scenario.object.handle.height / 2 + scenario.grasp.clearance
    for side in SIDES:
        plant.GetJointByName(f"{side}_finger_joint", gripper).set_default_translation(finger_q0)

    # Arm command path.
    D_null = None
    if scenario.arm.control == "position":
        diff_ik = builder.AddNamedSystem("diff_ik", ArmPoseCommander(control_plant, scenario, q_arm0))
        builder.Connect(diff_ik.GetOutputPort("desired_state"), plant.get_desired_state_input_port(arm))
        gravity = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
            control_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        builder.Connect(plant.get_state_output_port(arm), gravity.get_input_port_estimated_state())
        builder.Connect(gravity.get_output_port_generalized_force(), plant.get_actuation_input_port(arm))
        builder.ExportInput(diff_ik.get_input_port(), "X_WG_command")
        builder.ExportOutput(diff_ik.GetOutputPort("status"), "diff_ik_status")
    else:  # "impedance": torque control; the arm has no PD (see _remove_pd_gains), its
        # desired-state port stays unconnected and its actuation port carries the whole torque.
        # The torque law's model carries the gripper's true payload (mass, CoM, inertia about the
        # flange, fingers at their start opening): the box lumping above puts the CoM 5 cm too far
        # out, a 0.46 N·m wrist torque error that sagged G by 15 mrad against K_r = 30 N·m/rad.
        default_context = plant.CreateDefaultContext()
        payload = plant.CalcSpatialInertia(default_context, plant.GetFrameByName("tool_frame", arm),
                                           plant.GetBodyIndices(gripper))
        law, D_null = _make_impedance_controller(make_arm_control_plant(scenario, payload), scenario, q_arm0)
        impedance = builder.AddNamedSystem("arm_impedance", law)
        builder.Connect(plant.get_state_output_port(arm), impedance.GetInputPort("arm_state"))
        builder.Connect(impedance.GetOutputPort("actuation"), plant.get_actuation_input_port(arm))
        builder.ExportInput(impedance.GetInputPort("X_WG_desired"), "X_WG_command")
        no_ik = builder.AddNamedSystem("no_diff_ik", ConstantVectorSource(np.zeros(2)))
        builder.ExportOutput(no_ik.get_output_port(), "diff_ik_status")  # torque control: never holds

    # Gripper: grasp force → finger actuators (closing is −q); pads get a zero PD target.
    n_u = plant.num_actuated_dofs(gripper)
    B = np.zeros((n_u, 1))
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(gripper)]
    for k, actuator in enumerate(actuators):
        if actuator.joint().name().endswith("_finger_joint"):
            B[k, 0] = -1.0
    force = builder.AddNamedSystem("grasp_force_to_actuation", MatrixGain(B))
    builder.Connect(force.get_output_port(), plant.get_actuation_input_port(gripper))
    builder.ExportInput(force.get_input_port(), "grasp_force")
    zero = builder.AddNamedSystem("gel_rest_state", ConstantVectorSource(
        np.zeros(plant.get_desired_state_input_port(gripper).size())))
    builder.Connect(zero.get_output_port(), plant.get_desired_state_input_port(gripper))

    # Sensors.
    s = scenario.sensor
    for k, side in enumerate(SIDES if sensors else ()):
        sensor = builder.AddNamedSystem(f"gelsight_{side}", GelSightSensor(
            plant, side, scenario.gel, period=s.period, noise_std=s.noise_std, seed=s.seed + 7919 * k,
            gripper_instance=gripper, dropout=s.dropout, latency=s.latency, frame_drop=s.frame_drop,
            fault=s.fault))
        builder.Connect(plant.get_contact_results_output_port(), sensor.get_contact_results_input_port())
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.ExportOutput(sensor.get_markers_output_port(), f"markers_{side}")
        builder.ExportOutput(sensor.get_pressure_output_port(), f"pressure_{side}")
        builder.ExportOutput(sensor.get_X_GS_output_port(), f"X_GS_{side}")

    pose = builder.AddNamedSystem("grasp_frame_pose", GraspFramePose(plant, gripper))
    builder.Connect(plant.get_body_poses_output_port(), pose.get_input_port())
    builder.ExportOutput(pose.get_output_port(), "X_WG_measured")
    builder.ExportOutput(plant.get_state_output_port(arm), "arm_state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                       MeshcatVisualizerParams(role=Role.kIllustration))
        add_contact_visualizer(builder, plant, meshcat)  # contact forces, into the same recording

    diagram = builder.Build()
    diagram.set_name("station")
    if return_info:
        return diagram, StationInfo(arm, gripper, obj, q_arm0, X_WG0, finger_q0, D_null)
    return diagram

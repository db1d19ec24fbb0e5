"""The Tac-Man station: arm + gel gripper + articulated object + two GelSight sensors.

``MakeTacManStation(scenario)`` returns one Diagram named ``station``. It holds no task
controller: plug one into ``X_WG_command`` and ``grasp_force`` (see ``tacman_drake.baselines``).

.. pydrake_system::

    name: station
    input_ports:
    - X_WG_command
    - grasp_force
    output_ports:
    - diff_ik_status
    - markers_left
    - pressure_left
    - X_GS_left
    - frame_stamp_left
    - markers_right
    - pressure_right
    - X_GS_right
    - frame_stamp_right
    - X_WG_measured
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

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, ModelInstanceIndex
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from tacman_drake.arm import (
    ArmPoseCommander,
    GraspFramePose,
    make_impedance_controller,
    remove_pd_gains,
    add_arm_and_gripper,
    initial_grasp_pose,
    make_arm_control_plant,
    solve_arm_ik,
)
from tacman_drake.gripper import SIDES
from tacman_drake.objects import ObjectKinematics, make_object_sdf
from tacman_drake.perturb import resolve_scenario
from tacman_drake.replay import add_contact_visualizer
from tacman_drake.scenario import Scenario
from tacman_drake.sensor import GelSightSensor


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
                                       self._calc,
                                       prerequisites_of_calc={self.xd_ticket(), self.time_ticket()})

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


START_GRASP_FRAME = "start_grasp_frame"
"""The plant's world-fixed frame at the start grasp X_WG1 (the pose the arm's start configuration
was solved for), so that :func:`station_info` reads it back instead of recomputing it."""


def station_info(station) -> StationInfo:
    """What a caller needs besides the station Diagram, read from it: the model instances
    (``arm::gen3``, ``gripper::gripper``, ``object::KIND``), the arm's and fingers' start
    positions (the plant's defaults), the start grasp X_WG1 (the plant's
    :data:`START_GRASP_FRAME`) and, under impedance control, the null-space damping its torque
    law settled on."""
    plant = station.GetSubsystemByName("plant")
    arm = plant.GetModelInstanceByName("arm::gen3")
    gripper = plant.GetModelInstanceByName("gripper::gripper")
    (obj,) = [i for i in map(ModelInstanceIndex, range(plant.num_model_instances()))
              if plant.GetModelInstanceName(i).startswith("object::")]
    defaults = plant.CreateDefaultContext()
    finger_q0 = plant.GetJointByName(f"{SIDES[0]}_finger_joint", gripper).get_translation(defaults)
    X_WG0 = plant.GetFrameByName(START_GRASP_FRAME).GetFixedPoseInBodyFrame()
    D_null = (station.GetSubsystemByName("arm_impedance").nullspace_damping
              if station.HasSubsystemNamed("arm_impedance") else None)
    return StationInfo(arm, gripper, obj, plant.GetPositions(defaults, arm), X_WG0, finger_q0, D_null)


def MakeTacManStation(scenario: Scenario, meshcat: Meshcat | None = None, *, sensors: bool = True):
    """Builds the station Diagram (named ``station``) for ``scenario``; :func:`station_info`
    reads its model instances and start state back (the start grasp X_WG1 is the plant's
    :data:`START_GRASP_FRAME`).

    Default state: the arm holds G at the initial grasp pose X_WG1 with the fingers open by
    ``grasp.clearance`` around the handle; command ``X_WG_command`` = X_WG1 and a ramped
    ``grasp_force`` to grasp.

    ``sensors=False`` leaves the two GelSight systems out (no ``markers_*``, ``pressure_*``,
    ``X_GS_*`` ports): the same physics for an open-loop command, what ``tacman-drake bench``
    times as the plant-only cost.

    A scenario :func:`~tacman_drake.perturb.resolve_scenario` returned is built as it is; any
    other is resolved here first (validated, its perturbations applied). Raises ValueError naming
    the offending field.
    """
    scenario, _ = resolve_scenario(scenario)  # requested perturbations → concrete fields, once
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    arm, gripper = add_arm_and_gripper(plant, scenario)
    obj = Parser(plant, "object").AddModelsFromString(make_object_sdf(scenario.object), "sdf")[0]
    if scenario.arm.control == "impedance":
        remove_pd_gains(plant, arm)
    X_WG0 = initial_grasp_pose(scenario)
    plant.AddFrame(FixedOffsetFrame(START_GRASP_FRAME, plant.world_frame(), X_WG0))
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
    q_arm0 = solve_arm_ik(control_plant, X_WG0, scenario.arm.q_nominal)
    plant.SetDefaultPositions(arm, q_arm0)
    finger_q0 = scenario.object.handle.height / 2 + scenario.grasp.clearance
    for side in SIDES:
        plant.GetJointByName(f"{side}_finger_joint", gripper).set_default_translation(finger_q0)

    # Arm command path.
    if scenario.arm.control == "position":
        diff_ik = builder.AddNamedSystem("diff_ik", ArmPoseCommander(control_plant, scenario, q_arm0))
        builder.Connect(diff_ik.GetOutputPort("desired_state"), plant.get_desired_state_input_port(arm))
        gravity = builder.AddNamedSystem("gravity_compensation", InverseDynamics(
            control_plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        builder.Connect(plant.get_state_output_port(arm), gravity.get_input_port_estimated_state())
        builder.Connect(gravity.get_output_port_generalized_force(), plant.get_actuation_input_port(arm))
        builder.ExportInput(diff_ik.get_input_port(), "X_WG_command")
        builder.ExportOutput(diff_ik.GetOutputPort("status"), "diff_ik_status")
    else:  # "impedance": torque control; the arm has no PD (see remove_pd_gains), its
        # desired-state port stays unconnected and its actuation port carries the whole torque.
        # The torque law's model carries the gripper's true payload (mass, CoM, inertia about the
        # flange, fingers at their start opening): the box lumping above puts the CoM 5 cm too far
        # out, a 0.46 N·m wrist torque error that sagged G by 15 mrad against K_r = 30 N·m/rad.
        default_context = plant.CreateDefaultContext()
        payload = plant.CalcSpatialInertia(default_context, plant.GetFrameByName("tool_frame", arm),
                                           plant.GetBodyIndices(gripper))
        law, _ = make_impedance_controller(make_arm_control_plant(scenario, payload), scenario, q_arm0)
        impedance = builder.AddNamedSystem("arm_impedance", law)
        builder.Connect(plant.get_state_output_port(arm), impedance.GetInputPort("arm_state"))
        builder.Connect(impedance.GetOutputPort("actuation"), plant.get_actuation_input_port(arm))
        builder.ExportInput(impedance.GetInputPort("X_WG_desired"), "X_WG_command")
        # torque control: no IK to hold, but a non-finite command is refused (code 3)
        builder.ExportOutput(impedance.GetOutputPort("status"), "diff_ik_status")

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
            fault=s.fault, latency_jitter=s.latency_jitter, frame_repeat=s.frame_repeat,
            arrival_resolution=s.arrival_resolution, scene_graph=scene_graph))
        builder.Connect(plant.get_contact_results_output_port(), sensor.get_contact_results_input_port())
        builder.Connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        builder.ExportOutput(sensor.get_markers_output_port(), f"markers_{side}")
        builder.ExportOutput(sensor.get_pressure_output_port(), f"pressure_{side}")
        builder.ExportOutput(sensor.get_X_GS_output_port(), f"X_GS_{side}")
        builder.ExportOutput(sensor.get_frame_stamp_output_port(), f"frame_stamp_{side}")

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
    return diagram
